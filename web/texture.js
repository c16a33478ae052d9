// Draws a textured triangle mesh: the picture of a cut-out, carried by the
// deformed vertices. The rest positions are the texture coordinates in the
// picture's pixels (y down), as the server defines them.
//
// WebGL when the browser has it (one draw call per frame, bilinear sampling,
// premultiplied alpha); otherwise a 2-D canvas fallback that draws each
// triangle as a clipped, affinely transformed copy of the picture.

const VERTEX_SHADER = `
attribute vec2 position;  // canvas pixels
attribute vec2 texcoord;  // texture coordinates in [0, 1]
uniform vec2 size;        // canvas size in pixels
varying vec2 uv;
void main() {
  uv = texcoord;
  gl_Position = vec4(position.x / size.x * 2.0 - 1.0, 1.0 - position.y / size.y * 2.0, 0.0, 1.0);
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

/// WebGL drawing into an offscreen canvas that the caller composites.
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
    this.size = gl.getUniformLocation(program, 'size');
    this.positions = gl.createBuffer();
    this.texcoords = gl.createBuffer();
    this.texture = gl.createTexture();
    this.corners = 0;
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
    // Three corners per triangle (no index buffer, so any vertex count works
    // without the 32-bit index extension).
    this.triangles = triangles;
    this.corners = triangles.length * 3;
    const uv = new Float32Array(this.corners * 2);
    triangles.forEach((t, i) => {
      for (let k = 0; k < 3; ++k) {
        uv[(3 * i + k) * 2] = rest[t[k]][0] / image.width;
        uv[(3 * i + k) * 2 + 1] = rest[t[k]][1] / image.height;
      }
    });
    gl.bindBuffer(gl.ARRAY_BUFFER, this.texcoords);
    gl.bufferData(gl.ARRAY_BUFFER, uv, gl.STATIC_DRAW);
    this.screen = new Float32Array(this.corners * 2);
  }

  /// Draws the mesh at `vertices` mapped to canvas pixels by `toPixel`.
  draw(vertices, toPixel, width, height) {
    const { gl, canvas } = this;
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    const screen = this.screen;
    this.triangles.forEach((t, i) => {
      for (let k = 0; k < 3; ++k) {
        const p = toPixel(vertices[t[k]]);
        screen[(3 * i + k) * 2] = p[0];
        screen[(3 * i + k) * 2 + 1] = p[1];
      }
    });
    gl.viewport(0, 0, width, height);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.useProgram(this.program);
    gl.uniform2f(this.size, width, height);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.bufferData(gl.ARRAY_BUFFER, screen, gl.DYNAMIC_DRAW);
    gl.enableVertexAttribArray(this.position);
    gl.vertexAttribPointer(this.position, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.texcoords);
    gl.enableVertexAttribArray(this.texcoord);
    gl.vertexAttribPointer(this.texcoord, 2, gl.FLOAT, false, 0, 0);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);  // premultiplied "over"
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.drawArrays(gl.TRIANGLES, 0, this.corners);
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
  }

  drawInto(ctx, vertices, toPixel) {
    const { image, rest } = this;
    for (const [a, b, c] of this.triangles) {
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
    try {
      if (wanted !== 'canvas')
        gl = canvas.getContext('webgl', { premultipliedAlpha: true, antialias: true, alpha: true });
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
    if (!this.impl) this.impl = new CanvasMesh();
  }

  /// @param image      a loaded HTMLImageElement or ImageBitmap
  /// @param rest       #V×2 rest positions = texture pixels
  /// @param triangles  #F×3
  setMesh(image, rest, triangles) {
    this.impl.setMesh(image, rest, triangles);
  }

  /// Draws the mesh at `vertices` onto the 2-D context `ctx`, whose transform
  /// is the identity in device pixels; `toPixel` maps mesh units to them.
  draw(ctx, vertices, toPixel) {
    if (this.backend === 'webgl') {
      const canvas = this.impl.draw(vertices, toPixel, ctx.canvas.width, ctx.canvas.height);
      ctx.drawImage(canvas, 0, 0);
    } else {
      this.impl.drawInto(ctx, vertices, toPixel);
    }
  }
}
