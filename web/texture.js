// Draws a textured triangle mesh: the picture of a cut-out, carried by the
// deformed vertices. The rest positions are the texture coordinates in the
// picture's pixels (y down), as the server defines them.
//
// WebGL when the browser has it (one draw call per frame, bilinear sampling,
// premultiplied alpha, the view's transform in the vertex shader, so that a
// frame costs one upload of the #V×2 pose when it changed and none when only
// the view moved). WebGL draws over the background and its pixels are read
// back and put on the 2-D canvas, under the handles: with a software
// renderer readPixels + putImageData takes about a third of the time of
// drawImage of the WebGL canvas. A draft while dragging is read back into
// a pixel buffer (WebGL 2) and shown on a later frame, once the renderer
// has finished it: the page's thread goes on meanwhile (a readPixels that
// waits took 9.6 ms of every frame beside the server's solve, the median
// on this project's 2-core test machines). Otherwise a 2-D canvas fallback that draws each triangle
// as a clipped, affinely transformed copy of the picture. Both draw the
// triangles in a given order (depth.js), later ones on top.
//
// A transform is {scale, offset: [x, y]}: mesh units → device pixels of the
// target canvas, p ↦ p·scale + offset.

import { cellFor, clusterVertices, clusteredCorners, meshArea } from './lod.js';

const VERTEX_SHADER = `
attribute vec2 position;  // mesh units
attribute vec2 texcoord;  // texture coordinates in [0, 1]
uniform vec2 scale;       // mesh units → clip space, per axis
uniform vec2 shift;
varying vec2 uv;
void main() {
  uv = texcoord;
  gl_Position = vec4(position * scale + shift, 0.0, 1.0);
}`;

const FRAGMENT_SHADER = `
precision mediump float;
uniform sampler2D picture;
varying vec2 uv;
void main() { gl_FragColor = texture2D(picture, uv); }`;

// Meshes of this many triangles or more are drawn from a display mesh of
// about COARSE_CLUSTERS vertices while dragged (lod.js). A software
// renderer's time for a draft goes mostly to the triangles, not the pixels:
// beside the server's solve on two cores, 3,000 clusters (about 6,000
// triangles) gave 44 frames a second with the shape moved, 6,000 gave 34–36,
// and 6,000 at a third fewer pixels 36–37.
const COARSE_MIN_TRIANGLES = 60000;
const COARSE_CLUSTERS = 3000;
const DRAFT_RESOLUTION = 0.5; // of the canvas's pixels, for a display mesh while dragged

function compile(gl, type, source) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(shader));
  return shader;
}

/// The triangles' corners as an index buffer's content, in `order` (an
/// array of triangle indices; null for the triangles' own order).
function cornerIndices(triangles, order) {
  const count = order ? order.length : triangles.length;
  const corners = new Uint32Array(count * 3);
  for (let i = 0; i < count; ++i) {
    const t = triangles[order ? order[i] : i];
    corners[3 * i] = t[0];
    corners[3 * i + 1] = t[1];
    corners[3 * i + 2] = t[2];
  }
  return corners;
}

/// The buffers of one mesh drawn with WebGL: texture coordinates and
/// positions of the vertices `reps` of the full mesh (all of them for
/// null), and the triangles' corners as indices into them.
class GlGeometry {
  constructor(gl, image, rest, reps) {
    this.gl = gl;
    this.reps = reps;
    const count = reps ? reps.length : rest.length;
    const uv = new Float32Array(count * 2);
    for (let i = 0; i < count; ++i) {
      const [u, v] = rest[reps ? reps[i] : i];
      uv[2 * i] = u / image.width;
      uv[2 * i + 1] = v / image.height;
    }
    this.texcoords = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.texcoords);
    gl.bufferData(gl.ARRAY_BUFFER, uv, gl.STATIC_DRAW);
    this.xy = new Float32Array(count * 2);
    this.positions = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.bufferData(gl.ARRAY_BUFFER, this.xy.byteLength, gl.DYNAMIC_DRAW);
    this.indices = gl.createBuffer();
    this.count = 0;
    this.pose = null; // the pose in `positions`
  }

  /// The triangles to draw, as corner indices (Uint32Array), in drawing order.
  setCorners(corners) {
    const { gl } = this;
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indices);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, corners, gl.STATIC_DRAW);
    this.count = corners.length;
  }

  /// Uploads the pose (#V×2 of the full mesh), each vertex through `warp`
  /// ([x, y] → [x', y'], or null; draft.js), unless it is the one uploaded
  /// last. O(#vertices drawn).
  setPose(vertices, warp = null) {
    if (vertices === this.pose && warp === this.warp) return;
    const { gl, xy, reps } = this;
    const count = xy.length / 2;
    const moved = [0, 0];
    for (let i = 0; i < count; ++i) {
      let p = vertices[reps ? reps[i] : i];
      if (warp) p = warp(p, moved);
      xy[2 * i] = p[0];
      xy[2 * i + 1] = p[1];
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.bufferSubData(gl.ARRAY_BUFFER, 0, xy);
    this.pose = vertices;
    this.warp = warp;
  }
}

/// WebGL drawing into an offscreen canvas that the caller composites. Needs
/// 32-bit indices: WebGL 2, or WebGL 1 with OES_element_index_uint. A mesh
/// of COARSE_MIN_TRIANGLES or more also gets a clustered display mesh
/// (lod.js) of about COARSE_CLUSTERS vertices, drawn while it is dragged.
class GlMesh {
  constructor(gl, canvas) {
    this.gl = gl;
    this.canvas = canvas;
    const program = gl.createProgram();
    gl.attachShader(program, compile(gl, gl.VERTEX_SHADER, VERTEX_SHADER));
    gl.attachShader(program, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT_SHADER));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
    this.program = program;
    this.position = gl.getAttribLocation(program, 'position');
    this.texcoord = gl.getAttribLocation(program, 'texcoord');
    this.scale = gl.getUniformLocation(program, 'scale');
    this.shift = gl.getUniformLocation(program, 'shift');
    this.texture = gl.createTexture();
    this.full = null;
    this.coarse = null;  // the display mesh, for large meshes
    this.drawn = {};     // what `pixels` holds: {vertices, warp, key}
    // WebGL 2: a buffer that drafts are read back into asynchronously, and
    // the read-back on its way, {drawn, sync} (draw).
    this.pack = typeof WebGL2RenderingContext !== 'undefined' && gl instanceof WebGL2RenderingContext
      ? gl.createBuffer() : null;
    this.packBytes = 0;
    this.pending = null;
  }

  /// The picture and the triangles with their rest positions (texture pixels).
  setMesh(image, rest, triangles) {
    const { gl } = this;
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, true);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, gl.RGBA, gl.UNSIGNED_BYTE, image);
    // Any size of picture: no mipmaps, clamped edges.
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    this.triangles = triangles;
    this.full = new GlGeometry(gl, image, rest, null);
    this.clusters = null;
    this.coarse = null;
    if (triangles.length >= COARSE_MIN_TRIANGLES) {
      this.clusters = clusterVertices(rest, cellFor(meshArea(rest, triangles), COARSE_CLUSTERS));
      this.coarse = new GlGeometry(gl, image, rest, this.clusters.reps);
    }
    this.setOrder(null);
  }

  /// Gives the context back to the browser, which keeps only a few (16 in
  /// Chromium) and drops the oldest beyond that.
  dispose() {
    const lose = this.gl.getExtension('WEBGL_lose_context');
    if (lose) lose.loseContext();
    this.canvas.width = this.canvas.height = 0;
  }

  /// Draws the triangles in `order` (triangle indices, null for their own order).
  setOrder(order) {
    this.drawn = {};
    this.full.setCorners(cornerIndices(this.triangles, order));
    if (this.coarse) this.coarse.setCorners(clusteredCorners(this.clusters.of, this.triangles, order));
  }

  /// The number of triangles drawn of the full mesh, and of the display mesh while dragged.
  get triangleCounts() {
    return { full: this.full.count / 3, coarse: this.coarse ? this.coarse.count / 3 : this.full.count / 3 };
  }

  /// Draws the mesh at `vertices` through `transform` over `background`
  /// ([r, g, b], 0–255) for a width × height canvas; returns the pixels as
  /// ImageData, top row first. With `coarse`, a mesh that has a display mesh
  /// draws that at DRAFT_RESOLUTION of the size (the ImageData is smaller
  /// then): a software renderer's time goes mostly into filling pixels.
  /// The display mesh is drawn through `warp` (draft.js; null for none),
  /// which costs O(#display vertices) a frame; the full mesh ignores it.
  draw(vertices, transform, fullWidth, fullHeight, coarse, background, warp = null) {
    const { gl, canvas } = this;
    const draft = coarse && this.coarse ? DRAFT_RESOLUTION : 1;
    const width = Math.ceil(fullWidth * draft);
    const height = Math.ceil(fullHeight * draft);
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    if (!this.pixels || this.pixels.width !== width || this.pixels.height !== height) {
      this.drop();
      this.pixels = new ImageData(width, height);
      this.bytes = new Uint8Array(this.pixels.data.buffer);
      this.drawn = {};
    }
    const mesh = draft < 1 ? this.coarse : this.full;
    if (draft === 1) warp = null;
    this.collect();
    // The same picture as last time (a frame that moved only the pins, drawn
    // over it by the caller): no drawing and no read-back, which leave a
    // software renderer's cores to the server's solve.
    const key = [transform.scale, ...transform.offset, width, height, draft, ...background].join();
    const wanted = { vertices, warp, key };
    if (this.drawn.vertices === vertices && this.drawn.warp === warp && this.drawn.key === key) return this.pixels;
    // A draft over one of the same size is read back asynchronously (WebGL
    // 2): the frame shows the last picture that arrived, and the caller asks
    // again while `busy`. One read-back at a time.
    const later = draft < 1 && this.pack && this.drawn.key === key;
    if (later && this.pending) return this.pixels;
    this.drop();
    mesh.setPose(vertices, warp);
    gl.viewport(0, 0, width, height);
    gl.clearColor(background[0] / 255, background[1] / 255, background[2] / 255, 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.useProgram(this.program);
    // Device pixels (y down) → clip space with y down too, so that
    // readPixels, which starts at clip y = −1, gives the top row first.
    const scale = transform.scale * draft;
    const offset = [transform.offset[0] * draft, transform.offset[1] * draft];
    gl.uniform2f(this.scale, (2 * scale) / width, (2 * scale) / height);
    gl.uniform2f(this.shift, (2 * offset[0]) / width - 1, (2 * offset[1]) / height - 1);
    gl.bindBuffer(gl.ARRAY_BUFFER, mesh.positions);
    gl.enableVertexAttribArray(this.position);
    gl.vertexAttribPointer(this.position, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, mesh.texcoords);
    gl.enableVertexAttribArray(this.texcoord);
    gl.vertexAttribPointer(this.texcoord, 2, gl.FLOAT, false, 0, 0);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);  // premultiplied "over"
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, mesh.indices);
    gl.drawElements(gl.TRIANGLES, mesh.count, gl.UNSIGNED_INT, 0);
    // Opaque over the background, so premultiplied and straight alpha agree.
    if (later) {
      gl.bindBuffer(gl.PIXEL_PACK_BUFFER, this.pack);
      if (this.packBytes !== this.bytes.length) {
        gl.bufferData(gl.PIXEL_PACK_BUFFER, this.bytes.length, gl.STREAM_READ);
        this.packBytes = this.bytes.length;
      }
      gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, 0);
      gl.bindBuffer(gl.PIXEL_PACK_BUFFER, null);
      this.pending = { drawn: wanted, sync: gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0) };
      gl.flush();
      return this.pixels;
    }
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, this.bytes);
    this.drawn = wanted;
    return this.pixels;
  }

  /// Whether an asynchronous read-back is still to arrive (draw again to show it).
  get busy() { return Boolean(this.pending); }

  /// Takes the pending read-back into `pixels` once the renderer has finished it.
  collect() {
    const { gl, pending } = this;
    if (!pending) return;
    const status = gl.clientWaitSync(pending.sync, 0, 0);
    if (status !== gl.ALREADY_SIGNALED && status !== gl.CONDITION_SATISFIED) return;
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, this.pack);
    gl.getBufferSubData(gl.PIXEL_PACK_BUFFER, 0, this.bytes);
    gl.bindBuffer(gl.PIXEL_PACK_BUFFER, null);
    gl.deleteSync(pending.sync);
    this.drawn = pending.drawn;
    this.pending = null;
  }

  /// Forgets a pending read-back (a picture of another size, or one drawn now instead).
  drop() {
    if (!this.pending) return;
    this.gl.deleteSync(this.pending.sync);
    this.pending = null;
  }
}

/// The 2-D canvas fallback: per triangle, clip to it (grown by about a pixel
/// so that neighbours overlap instead of leaving seams) and draw the picture
/// through the affine map from its rest triangle.
class CanvasMesh {
  setMesh(image, rest, triangles) {
    this.image = image;
    this.rest = rest;
    this.triangles = triangles;
    this.order = null;
  }

  setOrder(order) {
    this.order = order;
  }

  drawInto(ctx, vertices, { scale, offset }) {
    const { image, rest, triangles, order } = this;
    const toPixel = (q) => [q[0] * scale + offset[0], q[1] * scale + offset[1]];
    const count = order ? order.length : triangles.length;
    for (let i = 0; i < count; ++i) {
      const [a, b, c] = triangles[order ? order[i] : i];
      const p = [toPixel(vertices[a]), toPixel(vertices[b]), toPixel(vertices[c])];
      const u = [rest[a], rest[b], rest[c]];
      // Solve [x y] = M [u v 1] for the 2×3 M from the three corners.
      const du1 = u[1][0] - u[0][0], dv1 = u[1][1] - u[0][1];
      const du2 = u[2][0] - u[0][0], dv2 = u[2][1] - u[0][1];
      const det = du1 * dv2 - du2 * dv1;
      if (Math.abs(det) < 1e-12) continue;
      const dx1 = p[1][0] - p[0][0], dy1 = p[1][1] - p[0][1];
      const dx2 = p[2][0] - p[0][0], dy2 = p[2][1] - p[0][1];
      const m11 = (dx1 * dv2 - dx2 * dv1) / det, m12 = (dx2 * du1 - dx1 * du2) / det;
      const m21 = (dy1 * dv2 - dy2 * dv1) / det, m22 = (dy2 * du1 - dy1 * du2) / det;
      const tx = p[0][0] - m11 * u[0][0] - m12 * u[0][1];
      const ty = p[0][1] - m21 * u[0][0] - m22 * u[0][1];
      const cx = (p[0][0] + p[1][0] + p[2][0]) / 3, cy = (p[0][1] + p[1][1] + p[2][1]) / 3;
      ctx.save();
      ctx.beginPath();
      p.forEach(([x, y], k) => {
        const d = Math.hypot(x - cx, y - cy) || 1;
        const grow = 1 / d;
        const gx = x + (x - cx) * grow, gy = y + (y - cy) * grow;
        if (k === 0) ctx.moveTo(gx, gy); else ctx.lineTo(gx, gy);
      });
      ctx.closePath();
      ctx.clip();
      ctx.setTransform(m11, m21, m12, m22, tx, ty);
      ctx.drawImage(image, 0, 0);
      ctx.restore();
    }
  }
}

/// A textured mesh drawer: WebGL when available, else the 2-D fallback
/// (which the page's `?renderer=canvas` also asks for).
export class TexturedMesh {
  /// `triangleCount` is the size of the mesh to come: a large one is drawn
  /// without multisampling, which a software renderer pays for per sample
  /// (the edge of a cut-out is smoothed by its picture's alpha anyway, since
  /// the mesh reaches `expand` pixels beyond it).
  constructor(triangleCount = 0) {
    const canvas = document.createElement('canvas');
    let gl = null;
    const wanted = new URLSearchParams(window.location.search).get('renderer');
    const attributes = { premultipliedAlpha: true, antialias: triangleCount < COARSE_MIN_TRIANGLES, alpha: true };
    try {
      if (wanted !== 'canvas') {
        gl = canvas.getContext('webgl2', attributes);
        if (!gl) {
          gl = canvas.getContext('webgl', attributes);
          if (gl && !gl.getExtension('OES_element_index_uint')) gl = null;
        }
      }
    } catch {
      gl = null;
    }
    this.impl = null;
    if (gl) {
      try {
        this.impl = new GlMesh(gl, canvas);
      } catch {
        this.impl = null;
      }
    }
    this.backend = this.impl ? 'webgl' : 'canvas';
    if (this.impl) TexturedMesh.open++;
    this.order = null; // the triangles' draw order (setOrder)
    this.closed = false; // dispose()
    if (!this.impl) this.impl = new CanvasMesh();
  }

  /// @param image      a loaded HTMLImageElement or ImageBitmap
  /// @param rest       #V×2 rest positions = texture pixels
  /// @param triangles  #F×3
  setMesh(image, rest, triangles) {
    this.order = null;
    this.impl.setMesh(image, rest, triangles);
  }

  /// Draws the triangles in `order` (an array of triangle indices by
  /// increasing depth, depth.js drawOrder), or in their own order for null.
  setOrder(order) {
    this.order = order;
    this.impl.setOrder(order);
  }

  /// Frees the drawer's WebGL context; call it when the shape is closed.
  /// A closed drawer draws nothing.
  dispose() {
    if (this.backend === 'webgl' && !this.closed) {
      this.impl.dispose();
      TexturedMesh.open--;
    }
    this.closed = true;
  }

  /// The number of WebGL contexts held by drawers not yet disposed.
  static open = 0;

  /// The number of triangles drawn: {full, coarse}, the latter while dragged.
  get triangleCounts() {
    if (this.backend === 'webgl') return this.impl.triangleCounts;
    return { full: this.impl.triangles.length, coarse: this.impl.triangles.length };
  }

  /// Draws the mesh at `vertices` onto the 2-D context `ctx`, whose transform
  /// is the identity in device pixels; `transform` {scale, offset} maps mesh
  /// units to them. WebGL replaces the canvas's pixels with the mesh over
  /// `background` ([r, g, b], 0–255), the fallback draws over what is there.
  /// With `coarse` (while dragging) WebGL draws a large mesh's display mesh,
  /// through `warp` (draft.js) when one is given; such a draft may show the
  /// picture drawn on an earlier call while the new one is read back
  /// (`busy`). Returns what the picture shown was drawn from (an object
  /// that changes whenever the picture does).
  draw(ctx, vertices, transform, { coarse = false, background = [255, 255, 255], warp = null } = {}) {
    if (this.closed) return null;
    if (this.backend === 'webgl') {
      const { width, height } = ctx.canvas;
      const pixels = this.impl.draw(vertices, transform, width, height, coarse, background, warp);
      if (pixels.width === width && pixels.height === height) {
        ctx.putImageData(pixels, 0, 0);
        return this.impl.drawn;
      }
      // A draft: scaled up by the factor it was drawn down by (its size was rounded up).
      this.scratch = this.scratch || document.createElement('canvas');
      if (this.scratch.width !== pixels.width || this.scratch.height !== pixels.height) {
        this.scratch.width = pixels.width;
        this.scratch.height = pixels.height;
        this.scratchHolds = null;
      }
      if (this.scratchHolds !== this.impl.drawn) this.scratch.getContext('2d').putImageData(pixels, 0, 0);
      this.scratchHolds = this.impl.drawn;
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(this.scratch, 0, 0, pixels.width / DRAFT_RESOLUTION, pixels.height / DRAFT_RESOLUTION);
      return this.impl.drawn;
    }
    this.impl.drawInto(ctx, vertices, transform);
    return { vertices };
  }

  /// Whether the picture of the last draw is still on its way (draw again to show it).
  get busy() { return this.backend === 'webgl' && !this.closed && this.impl.busy; }

  /// The vertices the display mesh is drawn from (Int32Array, indices into
  /// the full mesh), or null when there is none: a draw with `coarse` reads
  /// only these.
  get displayVertices() {
    return this.backend === 'webgl' && !this.closed && this.impl.coarse ? this.impl.clusters.reps : null;
  }
}
