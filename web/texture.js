// Draws a textured triangle mesh: the picture of a cut-out, carried by the
// deformed vertices. The rest positions are the texture coordinates in the
// picture's pixels (y down), as the server defines them.
//
// WebGL when the browser has it (one draw call per frame, bilinear sampling,
// premultiplied alpha, the view's transform in the vertex shader, so that a
// frame costs one upload of the #V×2 pose when it changed and none when only
// the view moved); otherwise a 2-D canvas fallback that draws each triangle
// as a clipped, affinely transformed copy of the picture. Both draw the
// triangles in a given order (depth.js), later ones on top.
//
// A transform is {scale, offset: [x, y]}: mesh units → device pixels of the
// target canvas, p ↦ p·scale + offset.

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

/// WebGL drawing into an offscreen canvas that the caller composites. Needs
/// 32-bit indices: WebGL 2, or WebGL 1 with OES_element_index_uint.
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
    this.positions = gl.createBuffer();
    this.texcoords = gl.createBuffer();
    this.indices = gl.createBuffer();
    this.texture = gl.createTexture();
    this.count = 0;
    this.pose = null;  // the pose in `positions`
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
    const uv = new Float32Array(rest.length * 2);
    rest.forEach(([u, v], i) => {
      uv[2 * i] = u / image.width;
      uv[2 * i + 1] = v / image.height;
    });
    gl.bindBuffer(gl.ARRAY_BUFFER, this.texcoords);
    gl.bufferData(gl.ARRAY_BUFFER, uv, gl.STATIC_DRAW);
    this.triangles = triangles;
    this.xy = new Float32Array(rest.length * 2);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.bufferData(gl.ARRAY_BUFFER, this.xy.byteLength, gl.DYNAMIC_DRAW);
    this.pose = null;
    this.setOrder(null);
  }

  /// Draws the triangles in `order` (triangle indices, null for their own order).
  setOrder(order) {
    const { gl } = this;
    const corners = cornerIndices(this.triangles, order);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indices);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, corners, gl.STATIC_DRAW);
    this.count = corners.length;
  }

  /// Uploads the pose (#V×2) unless it is the one uploaded last. O(#V).
  setPose(vertices) {
    if (vertices === this.pose) return;
    const { gl, xy } = this;
    for (let i = 0; i < vertices.length; ++i) {
      xy[2 * i] = vertices[i][0];
      xy[2 * i + 1] = vertices[i][1];
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.bufferSubData(gl.ARRAY_BUFFER, 0, xy);
    this.pose = vertices;
  }

  /// Draws the mesh at `vertices` through `transform` on a width × height canvas.
  draw(vertices, transform, width, height) {
    const { gl, canvas } = this;
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    this.setPose(vertices);
    gl.viewport(0, 0, width, height);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.useProgram(this.program);
    // Device pixels (y down) → clip space (y up).
    const { scale, offset } = transform;
    gl.uniform2f(this.scale, (2 * scale) / width, (-2 * scale) / height);
    gl.uniform2f(this.shift, (2 * offset[0]) / width - 1, 1 - (2 * offset[1]) / height);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.enableVertexAttribArray(this.position);
    gl.vertexAttribPointer(this.position, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.texcoords);
    gl.enableVertexAttribArray(this.texcoord);
    gl.vertexAttribPointer(this.texcoord, 2, gl.FLOAT, false, 0, 0);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);  // premultiplied "over"
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indices);
    gl.drawElements(gl.TRIANGLES, this.count, gl.UNSIGNED_INT, 0);
    return canvas;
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
  constructor() {
    const canvas = document.createElement('canvas');
    let gl = null;
    const wanted = new URLSearchParams(window.location.search).get('renderer');
    const attributes = { premultipliedAlpha: true, antialias: true, alpha: true };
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
    this.order = null; // the triangles' draw order (setOrder)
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

  /// Draws the mesh at `vertices` onto the 2-D context `ctx`, whose transform
  /// is the identity in device pixels; `transform` {scale, offset} maps mesh
  /// units to them.
  draw(ctx, vertices, transform) {
    if (this.backend === 'webgl') {
      const canvas = this.impl.draw(vertices, transform, ctx.canvas.width, ctx.canvas.height);
      ctx.drawImage(canvas, 0, 0);
    } else {
      this.impl.drawInto(ctx, vertices, transform);
    }
  }
}
