/* xgs splat viewer, render.js: the WebGL2 side. The shaders (the splat projection of
 * shaders/project.wgsl and the alpha of rasterize.wgsl; the trajectory and frustum lines; the
 * blit of the half-float target), the colour maps of the modes, the Gaussians and their colours
 * in textures, the lines in a buffer, the sorted order in the instance buffer, and draw.
 * The Viewer.prototype methods here belong to the Viewer of ui.js. */

// ---------------------------------------------------------------- shaders
var SPLAT_VS = [
  '#version 300 es',
  'precision highp float; precision highp int; precision highp sampler2D;',
  'uniform sampler2D u_a, u_b, u_c;',
  'uniform sampler2D u_col;',
  'uniform mat3 u_rot; uniform vec3 u_trans; uniform vec4 u_intr; uniform vec2 u_size;',
  'uniform int u_mode; uniform vec2 u_depth;',
  'in vec2 a_corner; in uint a_index;',
  'out vec3 v_col; out vec2 v_d; out vec3 v_conic; out float v_opacity;',
  'vec3 turbo(float t) {',
  '  t = clamp(t, 0.0, 1.0);',
  '  const vec4 kr = vec4(0.13572138, 4.61539260, -42.66032258, 132.13108234);',
  '  const vec4 kg = vec4(0.09140261, 2.19418839, 4.84296658, -14.18503333);',
  '  const vec4 kb = vec4(0.10667330, 12.64194608, -60.58204836, 110.36276771);',
  '  const vec2 kr2 = vec2(-152.94239396, 59.28637943);',
  '  const vec2 kg2 = vec2(4.27729857, 2.82956604);',
  '  const vec2 kb2 = vec2(-89.90310912, 27.34824973);',
  '  vec4 v4 = vec4(1.0, t, t * t, t * t * t); vec2 v2 = v4.zw * v4.z;',
  '  return vec3(dot(v4, kr) + dot(v2, kr2), dot(v4, kg) + dot(v2, kg2), dot(v4, kb) + dot(v2, kb2));',
  '}',
  'void main() {',
  '  gl_Position = vec4(0.0, 0.0, 2.0, 1.0);',
  '  ivec2 tc = ivec2(int(a_index % ' + TEX_W + 'u), int(a_index / ' + TEX_W + 'u));',
  '  vec4 A = texelFetch(u_a, tc, 0); vec4 B = texelFetch(u_b, tc, 0); vec4 C = texelFetch(u_c, tc, 0);',
  '  vec3 pc = u_rot * A.xyz + u_trans;',
  '  if (!(pc.z >= ' + NEAR.toFixed(6) + ' && pc.z <= ' + FAR.toFixed(1) + ')) return;',
  '  float opacity = A.w;',
  '  if (!(opacity >= ' + ALPHA_MIN.toFixed(9) + ')) return;',
  '  mat3 S = mat3(B.x, B.y, B.z, B.y, B.w, C.x, B.z, C.x, C.y);',
  '  mat3 Sc = u_rot * S * transpose(u_rot);',
  '  float fx = u_intr.x, fy = u_intr.y, cx = u_intr.z, cy = u_intr.w, wf = u_size.x, hf = u_size.y;',
  '  float tan_x = 0.5 * wf / fx, tan_y = 0.5 * hf / fy;',
  '  float lim_xp = (wf - cx) / fx + 0.3 * tan_x, lim_xn = cx / fx + 0.3 * tan_x;',
  '  float lim_yp = (hf - cy) / fy + 0.3 * tan_y, lim_yn = cy / fy + 0.3 * tan_y;',
  '  float rz = 1.0 / pc.z;',
  '  float tx = pc.z * clamp(pc.x * rz, -lim_xn, lim_xp);',
  '  float ty = pc.z * clamp(pc.y * rz, -lim_yn, lim_yp);',
  '  vec3 j0 = vec3(fx * rz, 0.0, -fx * tx * rz * rz);',
  '  vec3 j1 = vec3(0.0, fy * rz, -fy * ty * rz * rz);',
  '  float a = dot(j0, Sc * j0) + 0.3, b = dot(j0, Sc * j1), c = dot(j1, Sc * j1) + 0.3;',
  '  float det = a * c - b * b;',
  '  if (!(det > 0.0)) return;',
  '  v_conic = vec3(c / det, -b / det, a / det);',
  '  vec2 xy = vec2(fx * pc.x * rz + cx, fy * pc.y * rz + cy);',
  '  float extent = sqrt(2.0 * log(255.0 * opacity));',
  '  vec2 r = extent * sqrt(vec2(a, c));',
  '  v_d = a_corner * r;',
  '  vec2 p = xy + v_d;',
  '  gl_Position = vec4(p.x / wf * 2.0 - 1.0, 1.0 - p.y / hf * 2.0, 0.0, 1.0);',
  '  v_opacity = opacity;',
  '  vec4 col = texelFetch(u_col, tc, 0);',
  '  v_col = u_mode == 1 ? turbo((pc.z - u_depth.x) / max(u_depth.y - u_depth.x, 1e-6)) : col.rgb;',
  '}'
].join('\n');

var SPLAT_FS = [
  '#version 300 es',
  'precision highp float;',
  'in vec3 v_col; in vec2 v_d; in vec3 v_conic; in float v_opacity;',
  'out vec4 o;',
  'void main() {',
  '  float power = -0.5 * (v_conic.x * v_d.x * v_d.x + v_conic.z * v_d.y * v_d.y) - v_conic.y * v_d.x * v_d.y;',
  '  if (power > 0.0) discard;',
  '  float alpha = min(' + ALPHA_MAX.toFixed(2) + ', v_opacity * exp(power));',
  '  if (alpha < ' + ALPHA_MIN.toFixed(9) + ') discard;',
  '  o = vec4(v_col * alpha, alpha);',
  '}'
].join('\n');

var LINE_VS = [
  '#version 300 es',
  'precision highp float;',
  'uniform mat3 u_rot; uniform vec3 u_trans; uniform vec4 u_intr; uniform vec2 u_size;',
  'in vec3 a_pos;',
  'void main() {',
  '  vec3 q = u_rot * a_pos + u_trans;',
  // The pinhole in clip space (w = z), so a line that passes behind the camera is clipped.
  '  float n = ' + NEAR.toFixed(6) + ', f = ' + FAR.toFixed(1) + ';',
  '  gl_Position = vec4((2.0 * (u_intr.x * q.x + u_intr.z * q.z)) / u_size.x - q.z,',
  '                     q.z - (2.0 * (u_intr.y * q.y + u_intr.w * q.z)) / u_size.y,',
  '                     q.z * (f + n) / (f - n) - 2.0 * f * n / (f - n), q.z);',
  '}'
].join('\n');
var LINE_FS = '#version 300 es\nprecision highp float;\nuniform vec4 u_colour;\nout vec4 o;\nvoid main() { o = u_colour; }';

var BLIT_VS = '#version 300 es\nout vec2 v_uv;\nvoid main() { vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));' +
  ' v_uv = p; gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0); }';
var BLIT_FS = '#version 300 es\nprecision highp float;\nuniform sampler2D u_tex;\nin vec2 v_uv;\nout vec4 o;\n' +
  'void main() { o = vec4(clamp(texture(u_tex, v_uv).rgb, 0.0, 1.0), 1.0); }';

function compile(gl, vs, fs) {
  function sh(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('shader: ' + gl.getShaderInfoLog(s));
    return s;
  }
  var p = gl.createProgram();
  gl.attachShader(p, sh(gl.VERTEX_SHADER, vs));
  gl.attachShader(p, sh(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error('link: ' + gl.getProgramInfoLog(p));
  var u = {}, nu = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (var i = 0; i < nu; i++) {
    var name = gl.getActiveUniform(p, i).name.replace(/\[0\]$/, '');
    u[name] = gl.getUniformLocation(p, name);
  }
  return { p: p, u: u };
}

/* Colour of codeword k: hues spread by the golden angle, so neighbours differ. */
function codeColour(k) {
  if (k === 255) return [110, 110, 110];
  var h = (k * 0.618033988749895) % 1, s = 0.65, l = 0.55;
  function f(n) {
    var kk = (n + h * 12) % 12, a = s * Math.min(l, 1 - l);
    return Math.round(255 * (l - a * Math.max(-1, Math.min(kk - 3, 9 - kk, 1))));
  }
  return [f(0), f(8), f(4)];
}
function heat(t) {
  // Black-red-yellow-white: relevance reads as "hot".
  return [Math.min(1, 3 * t), Math.min(1, Math.max(0, 3 * t - 1)), Math.min(1, Math.max(0, 3 * t - 2))];
}

Viewer.prototype.initGl = function () {
  var gl = this.canvas.getContext('webgl2', {
    antialias: false, alpha: false, depth: false, stencil: false, premultipliedAlpha: false,
    preserveDrawingBuffer: true
  });
  if (!gl) throw new Error('this browser has no WebGL2');
  this.gl = gl;
  this.halfFloat = !!gl.getExtension('EXT_color_buffer_float');
  this.splat = compile(gl, SPLAT_VS, SPLAT_FS);
  this.line = compile(gl, LINE_VS, LINE_FS);
  this.blit = compile(gl, BLIT_VS, BLIT_FS);
  this.vao = gl.createVertexArray();
  gl.bindVertexArray(this.vao);
  var corners = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, corners);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]), gl.STATIC_DRAW);
  var la = gl.getAttribLocation(this.splat.p, 'a_corner');
  gl.enableVertexAttribArray(la);
  gl.vertexAttribPointer(la, 2, gl.FLOAT, false, 0, 0);
  this.indexBuf = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, this.indexBuf);
  var li = gl.getAttribLocation(this.splat.p, 'a_index');
  gl.enableVertexAttribArray(li);
  gl.vertexAttribIPointer(li, 1, gl.UNSIGNED_INT, 0, 0);
  gl.vertexAttribDivisor(li, 1);
  gl.bindVertexArray(null);
  this.lineVao = gl.createVertexArray();
  this.lineBuf = gl.createBuffer();
  gl.bindVertexArray(this.lineVao);
  gl.bindBuffer(gl.ARRAY_BUFFER, this.lineBuf);
  var lp = gl.getAttribLocation(this.line.p, 'a_pos');
  gl.enableVertexAttribArray(lp);
  gl.vertexAttribPointer(lp, 3, gl.FLOAT, false, 0, 0);
  gl.bindVertexArray(null);
  this.tex = [gl.createTexture(), gl.createTexture(), gl.createTexture(), gl.createTexture()];
  this.fbo = null;
};

Viewer.prototype.upload = function (d) {
  var gl = this.gl, n = d.n, h = Math.max(1, Math.ceil(n / TEX_W)), sz = TEX_W * h;
  var A = new Float32Array(4 * sz), B = new Float32Array(4 * sz), C = new Float32Array(4 * sz);
  for (var i = 0; i < n; i++) {
    A[4 * i] = d.mean[3 * i]; A[4 * i + 1] = d.mean[3 * i + 1]; A[4 * i + 2] = d.mean[3 * i + 2];
    A[4 * i + 3] = d.opacity[i];
    B[4 * i] = d.cov[6 * i]; B[4 * i + 1] = d.cov[6 * i + 1]; B[4 * i + 2] = d.cov[6 * i + 2];
    B[4 * i + 3] = d.cov[6 * i + 3]; C[4 * i] = d.cov[6 * i + 4]; C[4 * i + 1] = d.cov[6 * i + 5];
  }
  var self_ = this;
  [A, B, C].forEach(function (arr, k) {
    gl.bindTexture(gl.TEXTURE_2D, self_.tex[k]);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, TEX_W, h, 0, gl.RGBA, gl.FLOAT, arr);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  });
  this.texH = h;
  this.uploadColours();
};

Viewer.prototype.uploadColours = function () {
  var d = this.data, gl = this.gl;
  if (!d) return;
  var n = d.n, sz = TEX_W * this.texH, col = new Uint8Array(4 * sz), mode = this.mode;
  var counts = {};
  for (var i = 0; i < n; i++) {
    var r = d.rgb[3 * i], g = d.rgb[3 * i + 1], b = d.rgb[3 * i + 2];
    if (mode === 'semantic' && d.code) {
      var k = d.code[i], cc = codeColour(k);
      counts[k] = (counts[k] || 0) + 1;
      r = cc[0]; g = cc[1]; b = cc[2];
    } else if (mode === 'relevance' && d.rel) {
      var t = d.rel[i] / 255, hh = heat(t), grey = 0.4 * (0.299 * r + 0.587 * g + 0.114 * b);
      r = Math.round(grey * (1 - t) + 255 * hh[0] * t);
      g = Math.round(grey * (1 - t) + 255 * hh[1] * t);
      b = Math.round(grey * (1 - t) + 255 * hh[2] * t);
    }
    col[4 * i] = r; col[4 * i + 1] = g; col[4 * i + 2] = b; col[4 * i + 3] = 255;
  }
  gl.bindTexture(gl.TEXTURE_2D, this.tex[3]);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, TEX_W, this.texH, 0, gl.RGBA, gl.UNSIGNED_BYTE, col);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  this.legend(counts);
};

Viewer.prototype.buildLines = function () {
  var m = this.meta, segs = [], groups = [];
  function strip(rows, colour, name) {
    if (rows.length < 2) return;
    var start = segs.length / 3;
    for (var i = 0; i + 1 < rows.length; i++) {
      segs.push(rows[i][0], rows[i][1], rows[i][2], rows[i + 1][0], rows[i + 1][1], rows[i + 1][2]);
    }
    groups.push({ name: name, colour: colour, first: start, count: segs.length / 3 - start });
  }
  strip(m.ground_truth || [], [0.35, 0.6, 1.0, 1.0], 'gt');
  strip(m.trajectory || [], [1.0, 0.25, 0.2, 1.0], 'est');
  var cam = m.camera || { width: 4, height: 3, fx: 4, fy: 4, cx: 2, cy: 1.5 };
  var s = this.sceneScale() * 0.04;
  var start = segs.length / 3;
  (m.keyframes || []).forEach(function (k) {
    var R = quatMat(k.pose[3], k.pose[4], k.pose[5], k.pose[6]), c = [k.pose[0], k.pose[1], k.pose[2]];
    var pts = [[0, 0], [cam.width, 0], [cam.width, cam.height], [0, cam.height]].map(function (uv) {
      var d = [(uv[0] - cam.cx) / cam.fx * s, (uv[1] - cam.cy) / cam.fy * s, s];
      return add(c, mulv(R, d), 1);
    });
    for (var i = 0; i < 4; i++) {
      segs.push.apply(segs, c.concat(pts[i]));
      segs.push.apply(segs, pts[i].concat(pts[(i + 1) % 4]));
    }
  });
  groups.push({ name: 'frusta', colour: [1.0, 0.85, 0.3, 1.0], first: start, count: segs.length / 3 - start });
  this.lineGroups = groups;
  var gl = this.gl;
  gl.bindBuffer(gl.ARRAY_BUFFER, this.lineBuf);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(segs), gl.STATIC_DRAW);
};

Viewer.prototype.uploadOrder = function () {
  var gl = this.gl;
  gl.bindBuffer(gl.ARRAY_BUFFER, this.indexBuf);
  gl.bufferData(gl.ARRAY_BUFFER, this.order, gl.DYNAMIC_DRAW);
};

Viewer.prototype.intrinsics = function (W, H) {
  var cam = this.meta.camera;
  if (!cam) { var f = 0.5 * H / Math.tan(Math.PI / 6); return [f, f, W / 2, H / 2]; }
  var s = Math.min(W / cam.width, H / cam.height);
  return [cam.fx * s, cam.fy * s, W / 2 + (cam.cx - cam.width / 2) * s, H / 2 + (cam.cy - cam.height / 2) * s];
};

Viewer.prototype.resize = function () {
  var dpr = this.p.size === 'camera' ? 1 : (window.devicePixelRatio || 1);
  var W = Math.max(1, Math.round(this.canvas.clientWidth * dpr)), H = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
  if (this.canvas.width !== W || this.canvas.height !== H) {
    this.canvas.width = W; this.canvas.height = H; this.dirty = true;
    if (this.fbo) { this.gl.deleteFramebuffer(this.fbo); this.gl.deleteTexture(this.fboTex); this.fbo = null; }
  }
  return [W, H];
};

Viewer.prototype.target = function (W, H) {
  var gl = this.gl;
  if (!this.halfFloat) return null;
  if (!this.fbo) {
    this.fboTex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.fboTex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA16F, W, H, 0, gl.RGBA, gl.HALF_FLOAT, null);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    this.fbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.fbo);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, this.fboTex, 0);
    if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) {
      gl.bindFramebuffer(gl.FRAMEBUFFER, null);
      this.halfFloat = false; this.fbo = null;
      return null;
    }
  }
  return this.fbo;
};

Viewer.prototype.setCameraUniforms = function (prog, W, H) {
  var gl = this.gl, v = this.cam.view(), R = v.R;
  // GLSL matrices are column-major: column j holds R[.][j].
  gl.uniformMatrix3fv(prog.u.u_rot, false, [R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8]]);
  gl.uniform3fv(prog.u.u_trans, v.t);
  gl.uniform4fv(prog.u.u_intr, this.intrinsics(W, H));
  gl.uniform2f(prog.u.u_size, W, H);
};

Viewer.prototype.depthRange = function () {
  var d = this.data, v = this.cam.view(), lo = 1e30, hi = -1e30;
  var step = Math.max(1, Math.floor(d.n / 5000));
  for (var i = 0; i < d.n; i += step) {
    var z = v.R[6] * d.mean[3 * i] + v.R[7] * d.mean[3 * i + 1] + v.R[8] * d.mean[3 * i + 2] + v.t[2];
    if (z > NEAR && z < FAR) { lo = Math.min(lo, z); hi = Math.max(hi, z); }
  }
  return lo < hi ? [lo, hi] : [0, 1];
};

Viewer.prototype.draw = function () {
  var gl = this.gl, wh = this.resize(), W = wh[0], H = wh[1];
  var fbo = this.target(W, H);
  gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
  gl.viewport(0, 0, W, H);
  gl.clearColor(0, 0, 0, 0);
  gl.clear(gl.COLOR_BUFFER_BIT);
  var count = this.order ? this.order.length : 0;
  if (this.data && count) {
    gl.useProgram(this.splat.p);
    this.setCameraUniforms(this.splat, W, H);
    gl.uniform1i(this.splat.u.u_mode, this.mode === 'depth' ? 1 : 0);
    var dr = this.mode === 'depth' ? this.depthRange() : [0, 1];
    gl.uniform2f(this.splat.u.u_depth, dr[0], dr[1]);
    for (var k = 0; k < 4; k++) {
      gl.activeTexture(gl.TEXTURE0 + k);
      gl.bindTexture(gl.TEXTURE_2D, this.tex[k]);
    }
    gl.uniform1i(this.splat.u.u_a, 0); gl.uniform1i(this.splat.u.u_b, 1);
    gl.uniform1i(this.splat.u.u_c, 2); gl.uniform1i(this.splat.u.u_col, 3);
    gl.enable(gl.BLEND);
    // Premultiplied "over", back to front: C = c·α + (1 − α)·C_behind.
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
    gl.bindVertexArray(this.vao);
    gl.drawArraysInstanced(gl.TRIANGLE_STRIP, 0, 4, count);
    gl.bindVertexArray(null);
    gl.disable(gl.BLEND);
  }
  if (fbo) {
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, W, H);
    gl.useProgram(this.blit.p);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.fboTex);
    gl.uniform1i(this.blit.u.u_tex, 0);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }
  if (this.overlays && this.lineGroups) {
    gl.useProgram(this.line.p);
    this.setCameraUniforms(this.line, W, H);
    gl.bindVertexArray(this.lineVao);
    var self_ = this;
    this.lineGroups.forEach(function (g) {
      if (!g.count || (g.name === 'gt' && !self_.showGt)) return;
      gl.uniform4fv(self_.line.u.u_colour, g.colour);
      gl.drawArrays(gl.LINES, g.first, g.count);
    });
    gl.bindVertexArray(null);
  }
};
