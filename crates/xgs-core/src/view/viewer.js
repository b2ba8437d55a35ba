/* xgs splat viewer: a WebGL2 renderer of a 3D Gaussian map, with the run's trajectories and
 * keyframe frusta, orbit / pan / zoom / fly controls and colour modes (RGB, depth, semantic
 * codeword, query relevance). One file, no dependencies, nothing fetched but the scene itself
 * (and not even that when the scene is embedded in the page).
 *
 * It draws each Gaussian as the rasterizer does (shaders/project.wgsl, rasterize.wgsl): the
 * 3D covariance R S Sᵀ Rᵀ turned by the view, projected with the Jacobian of the pinhole
 * (whose x/y are clamped to 1.3× the field of view), plus 0.3 px² on the diagonal; a quad over
 * the box where alpha ≥ 1/255; per pixel (centre n + 0.5) alpha = min(0.99, o·exp(power)),
 * dropped below 1/255. The splats are sorted by camera depth of their centres (on a Web
 * Worker; on the page with #sync=1) into the order the rasterizer blends them front to back,
 * then drawn in reverse with "over" blending, which sums the same terms. Blending runs in a
 * half-float target where the browser has one, so 8-bit rounding does not pile up over
 * hundreds of layers. Cameras are OpenCV's (x right, y down, z forward), poses camera-to-world.
 *
 * Address parameters (after #, joined by &): xgs-view=1 shows the viewer alone filling the
 * window; kf=N starts at keyframe N; size=camera sizes the canvas to the run's camera
 * (scale=K multiplies it); sync=1 sorts on the page; overlays=0 hides lines; ui=0 hides the
 * controls; mode=rgb|depth|semantic|relevance; bench=1 redraws every frame (FPS shown);
 * back=D and tilt=A step back D metres and orbit A degrees down from the start view.
 */
var XGSViewer = (function () {
  'use strict';

  var ALPHA_MIN = 1 / 255, ALPHA_MAX = 0.99, NEAR = 0.01, FAR = 100;
  var TEX_W = 2048, HEADER = 48;

  function params() {
    var out = {};
    (location.hash || '').replace(/^#/, '').split('&').forEach(function (kv) {
      if (!kv) return;
      var i = kv.indexOf('=');
      out[decodeURIComponent(i < 0 ? kv : kv.slice(0, i))] = i < 0 ? '1' : decodeURIComponent(kv.slice(i + 1));
    });
    return out;
  }

  // ---------------------------------------------------------------- decoding
  function b64bytes(s) {
    var bin = atob(s), n = bin.length, out = new Uint8Array(n);
    for (var i = 0; i < n; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  }

  /* One chunk (see encode_chunk in view/mod.rs) into floats: centres, the 3D covariance's six
   * entries, opacity, colour bytes, codes and relevance. */
  function decodeChunk(buf) {
    var dv = new DataView(buf);
    var magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
    if (magic !== 'XGV1') throw new Error('not a viewer chunk');
    var n = dv.getUint32(4, true), flags = dv.getUint32(8, true);
    var lo = [0, 1, 2].map(function (a) { return dv.getFloat32(12 + 4 * a, true); });
    var hi = [0, 1, 2].map(function (a) { return dv.getFloat32(24 + 4 * a, true); });
    var slo = dv.getFloat32(36, true), shi = dv.getFloat32(40, true);
    var codes = (flags & 1) !== 0, rel = (flags & 2) !== 0;
    var bytes = new Uint8Array(buf);
    var pos = HEADER, scale = pos + 6 * n, rot = scale + 3 * n, opa = rot + 4 * n, col = opa + n;
    var code = col + 3 * n, relv = code + (codes ? n : 0);
    var out = {
      n: n, mean: new Float32Array(3 * n), cov: new Float32Array(6 * n), opacity: new Float32Array(n),
      rgb: bytes.slice(col, col + 3 * n), code: codes ? bytes.slice(code, code + n) : null,
      rel: rel ? bytes.slice(relv, relv + n) : null
    };
    for (var i = 0; i < n; i++) {
      for (var a = 0; a < 3; a++) {
        var q = dv.getUint16(pos + 6 * i + 2 * a, true) / 65535;
        out.mean[3 * i + a] = lo[a] + q * (hi[a] - lo[a]);
      }
      var s = [0, 1, 2].map(function (a) { return Math.exp(slo + bytes[scale + 3 * i + a] / 255 * (shi - slo)); });
      var w = bytes[rot + 4 * i] / 127.5 - 1, x = bytes[rot + 4 * i + 1] / 127.5 - 1;
      var y = bytes[rot + 4 * i + 2] / 127.5 - 1, z = bytes[rot + 4 * i + 3] / 127.5 - 1;
      var qn = Math.sqrt(w * w + x * x + y * y + z * z) || 1;
      w /= qn; x /= qn; y /= qn; z /= qn;
      // rotation_from_quat of shaders/prelude.wgsl, row-major here: r[row][col].
      var r = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
      ];
      // Σ = M Mᵀ, M = R diag(s): Σ_ij = Σ_k R_ik s_k² R_jk.
      var m = [[0, 0], [0, 1], [0, 2], [1, 1], [1, 2], [2, 2]];
      for (var e = 0; e < 6; e++) {
        var ii = m[e][0], jj = m[e][1], v = 0;
        for (var k = 0; k < 3; k++) v += r[ii][k] * s[k] * s[k] * r[jj][k];
        out.cov[6 * i + e] = v;
      }
      out.opacity[i] = bytes[opa + i] / 255;
    }
    return out;
  }

  /* The Gaussians so far, grown chunk by chunk. */
  function Store() { this.n = 0; this.parts = []; }
  Store.prototype.add = function (c) { this.parts.push(c); this.n += c.n; };
  Store.prototype.packed = function () {
    var n = this.n, o = {
      n: n, mean: new Float32Array(3 * n), cov: new Float32Array(6 * n), opacity: new Float32Array(n),
      rgb: new Uint8Array(3 * n), code: null, rel: null
    };
    var off = 0;
    this.parts.forEach(function (c) {
      o.mean.set(c.mean, 3 * off); o.cov.set(c.cov, 6 * off); o.opacity.set(c.opacity, off);
      o.rgb.set(c.rgb, 3 * off);
      if (c.code) { if (!o.code) o.code = new Uint8Array(n).fill(255); o.code.set(c.code, off); }
      if (c.rel) { if (!o.rel) o.rel = new Uint8Array(n); o.rel.set(c.rel, off); }
      off += c.n;
    });
    return o;
  };

  // ---------------------------------------------------------------- sorting
  /* Indices of the Gaussians in front of the camera, farthest first: an LSD radix sort (two
   * 16-bit passes, stable) of the centres' camera depth as float bits gives the rasterizer's
   * front-to-back order, ties by index; reversed, it is the order for "over" blending.
   * Self-contained: the worker runs its source text. */
  function depthSort(mean, n, r, near, far) {
    var keys = new Uint32Array(n), idx = new Uint32Array(n);
    var f = new Float32Array(1), u = new Uint32Array(f.buffer), m = 0;
    for (var i = 0; i < n; i++) {
      var z = r[0] * mean[3 * i] + r[1] * mean[3 * i + 1] + r[2] * mean[3 * i + 2] + r[3];
      if (!(z >= near && z <= far)) continue;
      f[0] = z; keys[m] = u[0]; idx[m] = i; m++;
    }
    var k2 = new Uint32Array(m), i2 = new Uint32Array(m), cnt = new Uint32Array(65537);
    function pass(ks, is, kd, id, shift) {
      cnt.fill(0);
      for (var j = 0; j < m; j++) cnt[((ks[j] >>> shift) & 65535) + 1]++;
      for (var b = 0; b < 65536; b++) cnt[b + 1] += cnt[b];
      for (j = 0; j < m; j++) {
        var d = cnt[(ks[j] >>> shift) & 65535]++;
        kd[d] = ks[j]; id[d] = is[j];
      }
    }
    pass(keys, idx, k2, i2, 0);
    pass(k2, i2, keys, idx, 16);
    var out = new Uint32Array(m);
    for (var j = 0; j < m; j++) out[j] = idx[m - 1 - j];
    return out;
  }

  function workerMain() {
    var mean = null, n = 0;
    self.onmessage = function (e) {
      var d = e.data;
      if (d.mean) { mean = d.mean; n = d.n; }
      if (d.view && mean) {
        var order = depthSort(mean, n, d.view, d.near, d.far);
        self.postMessage({ order: order, id: d.id, epoch: d.epoch }, [order.buffer]);
      }
    };
  }

  /* Sorts on a Web Worker, or on the page when asked to (tests) or when no worker can start
   * (a page opened from file:// in some browsers). */
  function Sorter(sync, onSorted) {
    this.onSorted = onSorted;
    this.worker = null;
    this.busy = false;
    this.pending = null;
    this.epoch = 0;
    this.delivered = -1;
    if (!sync && typeof Worker !== 'undefined') {
      try {
        var src = 'var depthSort = ' + depthSort.toString() + ';\n(' + workerMain.toString() + ')();';
        this.worker = new Worker(URL.createObjectURL(new Blob([src], { type: 'text/javascript' })));
        var self_ = this;
        this.worker.onmessage = function (e) {
          self_.busy = false;
          clearTimeout(self_.timer);
          if (e.data.epoch === self_.epoch && e.data.id > self_.delivered) self_.deliver(e.data.order, e.data.id);
          if (self_.pending) { var p = self_.pending; self_.pending = null; self_.sort(p.view, p.id); }
        };
        // A worker that fails (some browsers refuse blob: workers on file:// pages) hands the
        // sorting back to the page, which redoes the sort it lost.
        this.worker.onerror = function (e) {
          document.documentElement.setAttribute('data-xgs-worker-error', String(e.message || 'failed'));
          e.preventDefault();
          self_.worker = null; self_.busy = false;
          if (self_.last) self_.sort(self_.last.view, self_.last.id);
        };
      } catch (err) { this.worker = null; }
    }
  }
  Sorter.prototype.deliver = function (order, id) { this.delivered = id; this.onSorted(order, id); };
  Sorter.prototype.setData = function (mean, n) {
    this.delivered = -1;
    this.mean = mean; this.n = n; this.epoch++;
    this.busy = false; this.pending = null;
    if (this.worker) this.worker.postMessage({ mean: mean.slice(), n: n });
  };
  Sorter.prototype.sort = function (view, id) {
    if (!this.mean) return;
    this.last = { view: view, id: id };
    if (!this.worker) { this.deliver(depthSort(this.mean, this.n, view, NEAR, FAR), id); return; }
    if (this.busy) { this.pending = { view: view, id: id }; return; }
    this.busy = true;
    this.worker.postMessage({ view: view, id: id, epoch: this.epoch, near: NEAR, far: FAR });
    // A worker that has not answered in a while (still starting, or a headless browser that
    // runs page time ahead of it) does not leave the view unsorted: sort this one here.
    var self_ = this;
    clearTimeout(this.timer);
    this.timer = setTimeout(function () {
      if (self_.delivered < id && self_.mean) self_.deliver(depthSort(self_.mean, self_.n, view, NEAR, FAR), id);
    }, 1500);
  };

  // ---------------------------------------------------------------- maths
  function quatMat(qx, qy, qz, qw) {
    return [
      1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
      2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
      2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    ];
  }
  function transpose3(m) { return [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]; }
  function mulv(m, v) {
    return [m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2], m[6] * v[0] + m[7] * v[1] + m[8] * v[2]];
  }
  function axisAngle(a, t) {
    var c = Math.cos(t), s = Math.sin(t), C = 1 - c, x = a[0], y = a[1], z = a[2];
    return [c + x * x * C, x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C, y * z * C - x * s,
      z * x * C - y * s, z * y * C + x * s, c + z * z * C];
  }
  function add(a, b, k) { return [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]]; }
  function norm(a) { var l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }

  /* The camera: world-to-camera rotation R (rows: right, down, forward in world), centre c,
   * orbit distance. */
  function Camera() { this.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]; this.c = [0, 0, -2]; this.dist = 2; }
  Camera.prototype.row = function (k) { return [this.R[3 * k], this.R[3 * k + 1], this.R[3 * k + 2]]; };
  Camera.prototype.target = function () { return add(this.c, this.row(2), this.dist); };
  Camera.prototype.setPose = function (p) {
    this.R = transpose3(quatMat(p[3], p[4], p[5], p[6]));
    this.c = [p[0], p[1], p[2]];
  };
  Camera.prototype.rotate = function (Q, about) {
    // Rows are axes in world: turning the camera by Q turns each of them.
    var r = [mulv(Q, this.row(0)), mulv(Q, this.row(1)), mulv(Q, this.row(2))];
    this.R = r[0].concat(r[1], r[2]);
    var d = [this.c[0] - about[0], this.c[1] - about[1], this.c[2] - about[2]];
    this.c = add(about, mulv(Q, d), 1);
  };
  Camera.prototype.view = function () {
    var t = mulv(this.R, this.c);
    return { R: this.R, t: [-t[0], -t[1], -t[2]] };
  };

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

  // ---------------------------------------------------------------- the viewer
  function Viewer(container, meta) {
    this.p = params();
    this.container = container;
    this.meta = meta;
    this.mode = this.p.mode || 'rgb';
    this.overlays = this.p.overlays !== '0';
    this.showGt = true;
    this.showFrusta = true;
    this.kf = -1;
    this.frames = 0;
    this.fps = 0;
    this.ready = false;
    this.data = null;
    this.order = null;
    this.orderId = -1;
    this.viewId = 0;
    this.dirty = true;
    this.build();
    this.initGl();
    this.initControls();
    this.setMeta(meta, true);
    var self_ = this;
    this.sorter = new Sorter(this.p.sync === '1', function (order, id) {
      self_.order = order; self_.orderId = id; self_.uploadOrder(); self_.dirty = true;
      // Draw now rather than at the next animation frame: a page in the background (or a
      // headless browser) may not run another one for a while.
      if (!self_.inFrame) self_.frame(performance.now());
    });
    requestAnimationFrame(function loop(t) { self_.frame(t); requestAnimationFrame(loop); });
  }

  Viewer.prototype.build = function () {
    var c = this.container, p = this.p, self_ = this;
    c.style.position = c.style.position || 'relative';
    c.style.background = '#000';
    c.style.overflow = 'hidden';
    if (p['xgs-view'] === '1') {
      // The viewer alone, over everything else on the page.
      c.style.position = 'fixed'; c.style.left = '0'; c.style.top = '0'; c.style.zIndex = '2147483647';
      c.style.width = '100vw'; c.style.height = '100vh'; c.style.margin = '0';
      document.documentElement.style.overflow = 'hidden';
      document.body.style.margin = '0';
    }
    this.canvas = document.createElement('canvas');
    this.canvas.style.display = 'block';
    this.canvas.style.width = '100%';
    this.canvas.style.height = '100%';
    this.canvas.tabIndex = 0;
    this.canvas.style.outline = 'none';
    c.appendChild(this.canvas);
    var ui = document.createElement('div');
    ui.style.cssText = 'position:absolute;left:8px;top:8px;color:#eee;font:12px sans-serif;background:rgba(0,0,0,.6);padding:6px 8px;border-radius:4px;max-width:60%;user-select:none';
    ui.innerHTML = '<div><select data-x="mode"></select> keyframe <button data-x="prev">◀</button>' +
      '<input data-x="kf" type="number" min="0" style="width:4em"> <button data-x="next">▶</button>' +
      ' <span data-x="kfn"></span></div>' +
      '<div><label><input type="checkbox" data-x="lines" checked> trajectory &amp; frusta</label> ' +
      '<label><input type="checkbox" data-x="gt" checked> ground truth</label></div>' +
      '<div data-x="stats"></div><div data-x="legend"></div>' +
      '<div style="color:#aaa">drag: orbit · right/shift-drag: pan · wheel: zoom · WASD QE: fly · arrows: look</div>';
    if (p.ui === '0') ui.style.display = 'none';
    c.appendChild(ui);
    var bar = document.createElement('div');
    bar.style.cssText = 'position:absolute;left:0;right:0;bottom:0;height:18px;background:rgba(0,0,0,.6);color:#eee;font:11px sans-serif;display:none';
    bar.innerHTML = '<div data-x="fill" style="height:100%;width:0;background:#2a7"></div><span data-x="ptext" style="position:absolute;left:8px;top:2px"></span>';
    c.appendChild(bar);
    this.bar = bar;
    this.el = {};
    [ui, bar].forEach(function (root) {
      root.querySelectorAll('[data-x]').forEach(function (e) { self_.el[e.getAttribute('data-x')] = e; });
    });
    if (p.size === 'camera' && this.meta.camera) {
      var k = parseFloat(p.scale || '1');
      c.style.width = this.meta.camera.width * k + 'px';
      c.style.height = this.meta.camera.height * k + 'px';
      c.style.right = 'auto'; c.style.bottom = 'auto';
    } else if (p['xgs-view'] !== '1' && !c.style.height && c.clientHeight < 50) {
      c.style.height = '540px';
    }
    this.el.mode.onchange = function () { self_.setMode(this.value); };
    this.el.prev.onclick = function () { self_.jump(self_.kf - 1); };
    this.el.next.onclick = function () { self_.jump(self_.kf + 1); };
    this.el.kf.onchange = function () { self_.jump(parseInt(this.value, 10)); };
    this.el.lines.onchange = function () { self_.overlays = this.checked; self_.dirty = true; };
    this.el.gt.onchange = function () { self_.showGt = this.checked; self_.dirty = true; };
    if (!this.overlays) this.el.lines.checked = false;
  };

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

  Viewer.prototype.legend = function (counts) {
    var el = this.el.legend, m = this.meta, html = '';
    if (this.mode === 'semantic') {
      var ks = Object.keys(counts).map(Number).sort(function (a, b) { return counts[b] - counts[a]; }).slice(0, 16);
      html = ks.map(function (k) {
        var c = codeColour(k), name = k === 255 ? 'none' : (m.codeword_class && m.codeword_class.length > k
          ? m.classes[m.codeword_class[k]] : 'codeword ' + k);
        return '<span style="display:inline-block;width:10px;height:10px;background:rgb(' + c.join(',') +
          ')"></span> ' + String(name).replace(/[<&]/g, '') + ' (' + counts[k] + ')';
      }).join('<br>');
      if (m.classes && m.classes.length && !(m.codeword_class && m.codeword_class.length)) {
        html += '<br>classes of the sequence: ' + m.classes.join(', ').replace(/[<&]/g, '');
      }
    } else if (this.mode === 'relevance') {
      html = 'relevance: <span style="background:linear-gradient(90deg,#000,#f00,#ff0,#fff);display:inline-block;width:100px;height:10px"></span> 0 → 1';
    } else if (this.mode === 'depth') {
      html = 'depth: near (blue) → far (red), over the Gaussians in view';
    }
    el.innerHTML = html;
  };

  Viewer.prototype.setMode = function (m) {
    this.mode = m;
    if (this.el.mode.value !== m) this.el.mode.value = m;
    this.uploadColours();
    this.dirty = true;
  };

  /* New metadata: trajectories and keyframes now; the Gaussians come with setData. */
  Viewer.prototype.setMeta = function (meta, first) {
    this.meta = meta;
    var modes = [['rgb', 'RGB'], ['depth', 'depth']];
    if (meta.codewords > 0) modes.push(['semantic', 'semantic (top codeword)']);
    if (meta.relevance) modes.push(['relevance', 'relevance (xgs query)']);
    var sel = this.el.mode, mode = this.mode;
    sel.innerHTML = modes.map(function (m) { return '<option value="' + m[0] + '">' + m[1] + '</option>'; }).join('');
    if (!modes.some(function (m) { return m[0] === mode; })) this.mode = 'rgb';
    sel.value = this.mode;
    var nk = meta.keyframes.length;
    this.el.kfn.textContent = nk ? '/ ' + (nk - 1) + ' (frame ' + (this.kf >= 0 && this.kf < nk ? meta.keyframes[this.kf].frame : '–') + ')' : '(none)';
    this.el.kf.max = Math.max(0, nk - 1);
    this.buildLines();
    if (first) {
      var up = [0, -1, 0];
      if (nk) { var R = transpose3(quatMat(meta.keyframes[0].pose[3], meta.keyframes[0].pose[4], meta.keyframes[0].pose[5], meta.keyframes[0].pose[6])); up = [-R[3], -R[4], -R[5]]; }
      this.up = up;
      this.cam = new Camera();
      var k = parseInt(this.p.kf || '0', 10);
      if (nk) this.jump(Math.min(Math.max(k, 0), nk - 1)); else this.kf = -1;
      // back=D steps D metres behind the start view, tilt=A orbits it A degrees down: an
      // overview that shows the trajectory (the README's screenshot).
      var back = parseFloat(this.p.back || '0'), tilt = parseFloat(this.p.tilt || '0');
      if (back) { this.cam.c = add(this.cam.c, this.cam.row(2), -back); this.cam.dist += back; }
      if (tilt) this.cam.rotate(axisAngle(norm(this.cam.row(0)), -tilt * Math.PI / 180), this.cam.target());
    }
    this.dirty = true;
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

  /* About the size of the scene: the trajectory's extent, else the map's. */
  Viewer.prototype.sceneScale = function () {
    var pts = (this.meta.trajectory || []).map(function (r) { return r.slice(0, 3); });
    if (pts.length < 2 && this.data) {
      for (var i = 0; i < this.data.n; i += Math.max(1, Math.floor(this.data.n / 2000))) {
        pts.push([this.data.mean[3 * i], this.data.mean[3 * i + 1], this.data.mean[3 * i + 2]]);
      }
    }
    if (pts.length < 2) return 1;
    var lo = [1e30, 1e30, 1e30], hi = [-1e30, -1e30, -1e30];
    pts.forEach(function (p) { for (var a = 0; a < 3; a++) { lo[a] = Math.min(lo[a], p[a]); hi[a] = Math.max(hi[a], p[a]); } });
    return Math.max(0.2, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  };

  Viewer.prototype.jump = function (k) {
    var ks = this.meta.keyframes;
    if (!ks.length || !(k >= 0)) return;
    k = Math.min(k, ks.length - 1);
    this.kf = k;
    this.cam.setPose(ks[k].pose);
    this.cam.dist = Math.max(0.1, this.sceneScale() * 0.3);
    this.el.kf.value = k;
    this.el.kfn.textContent = '/ ' + (ks.length - 1) + ' (frame ' + ks[k].frame + ')';
    this.moved();
  };

  /* A view with nothing to look at yet: from outside the map, towards its centre. */
  Viewer.prototype.frameMap = function () {
    var d = this.data;
    if (!d || !d.n || this.meta.keyframes.length) return;
    var c = [0, 0, 0];
    for (var i = 0; i < d.n; i++) { c[0] += d.mean[3 * i]; c[1] += d.mean[3 * i + 1]; c[2] += d.mean[3 * i + 2]; }
    c = c.map(function (v) { return v / d.n; });
    var s = this.sceneScale();
    this.cam.R = [1, 0, 0, 0, 1, 0, 0, 0, 1];
    this.cam.dist = s;
    this.cam.c = [c[0], c[1], c[2] - s];
    this.moved();
  };

  Viewer.prototype.moved = function () { this.viewId++; this.dirty = true; this.requestSort(); };

  Viewer.prototype.requestSort = function () {
    if (!this.data) return;
    var v = this.cam.view();
    this.sorter.sort([v.R[6], v.R[7], v.R[8], v.t[2]], this.viewId);
  };

  Viewer.prototype.setData = function (store) {
    var d = store.packed();
    var first = !this.data;
    this.data = d;
    this.upload(d);
    this.sorter.setData(d.mean, d.n);
    this.order = null;
    if (first) { this.frameMap(); this.buildLines(); }
    this.requestSort();
    this.dirty = true;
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

  Viewer.prototype.frame = function (t) {
    this.keys(t);
    var bench = this.p.bench === '1';
    if (!this.dirty && !bench) { this.lastT = t; return; }
    if (this.p.sync === '1' && this.data && this.orderId !== this.viewId) {
      this.inFrame = true;
      this.requestSort();
      this.inFrame = false;
    }
    this.dirty = false;
    this.draw();
    this.frames++;
    if (this.fpsT === undefined) { this.fpsT = t; this.fpsN = 0; }
    this.fpsN++;
    if (t - this.fpsT > 1000) { this.fps = this.fpsN * 1000 / (t - this.fpsT); this.fpsT = t; this.fpsN = 0; }
    var d = this.data, m = this.meta;
    this.el.stats.textContent = (d ? d.n : 0) + ' Gaussians drawn' + (m.total > m.gaussians ? ' (of ' + m.total + ')' : '') +
      (this.order ? ', ' + this.order.length + ' in view' : '') + (bench || this.fps ? ' · ' + this.fps.toFixed(1) + ' FPS' : '') +
      (m.live ? (m.done ? ' · run finished' : ' · live') : '') + (m.notes && m.notes.length ? ' · ' + m.notes.join('; ') : '');
    // What a test (or a script) waits for: every Gaussian loaded and drawn in this view's order.
    var done = d && (!this.loading) && this.order && this.orderId === this.viewId;
    var root = document.documentElement;
    root.setAttribute('data-xgs-frames', String(this.frames));
    root.setAttribute('data-xgs-fps', this.fps.toFixed(2));
    if (done && !this.ready) { this.ready = true; root.setAttribute('data-xgs-ready', '1'); }
  };

  Viewer.prototype.initControls = function () {
    var self_ = this, cv = this.canvas, drag = null;
    this.down = {};
    cv.addEventListener('contextmenu', function (e) { e.preventDefault(); });
    cv.addEventListener('pointerdown', function (e) {
      cv.focus();
      drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
      cv.setPointerCapture(e.pointerId);
    });
    cv.addEventListener('pointerup', function () { drag = null; });
    cv.addEventListener('pointermove', function (e) {
      if (!drag) return;
      var dx = e.clientX - drag.x, dy = e.clientY - drag.y, cam = self_.cam;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan) {
        var f = self_.intrinsics(cv.clientWidth, cv.clientHeight)[0], k = cam.dist / f;
        cam.c = add(add(cam.c, cam.row(0), -dx * k), cam.row(1), -dy * k);
      } else {
        var tgt = cam.target();
        cam.rotate(axisAngle(norm(self_.up), -dx * 0.005), tgt);
        cam.rotate(axisAngle(norm(cam.row(0)), dy * 0.005), tgt);
      }
      self_.moved();
    });
    cv.addEventListener('wheel', function (e) {
      e.preventDefault();
      var cam = self_.cam, tgt = cam.target();
      cam.dist = Math.max(1e-3, cam.dist * Math.exp(e.deltaY * 0.001));
      cam.c = add(tgt, cam.row(2), -cam.dist);
      self_.moved();
    }, { passive: false });
    cv.addEventListener('keydown', function (e) { self_.down[e.key.toLowerCase()] = true; if (e.key.indexOf('Arrow') === 0) e.preventDefault(); });
    cv.addEventListener('keyup', function (e) { self_.down[e.key.toLowerCase()] = false; });
    cv.addEventListener('blur', function () { self_.down = {}; });
  };

  /* Fly: WASD along the view, Q/E down/up, arrows turn the head; speed follows the scene. */
  Viewer.prototype.keys = function (t) {
    var dt = Math.min(0.1, ((t - (this.lastKeyT || t)) / 1000));
    this.lastKeyT = t;
    var d = this.down, cam = this.cam;
    if (!cam || !dt) return;
    var v = this.sceneScale() * 0.3 * dt, moved = false;
    var mv = function (axis, k) { cam.c = add(cam.c, cam.row(axis), k); moved = true; };
    if (d.w) mv(2, v); if (d.s) mv(2, -v); if (d.d) mv(0, v); if (d.a) mv(0, -v);
    if (d.e) mv(1, -v); if (d.q) mv(1, v);
    var turn = 1.2 * dt;
    if (d.arrowleft) { cam.rotate(axisAngle(norm(this.up), turn), cam.c); moved = true; }
    if (d.arrowright) { cam.rotate(axisAngle(norm(this.up), -turn), cam.c); moved = true; }
    if (d.arrowup) { cam.rotate(axisAngle(norm(cam.row(0)), turn), cam.c); moved = true; }
    if (d.arrowdown) { cam.rotate(axisAngle(norm(cam.row(0)), -turn), cam.c); moved = true; }
    if (moved) this.moved();
  };

  Viewer.prototype.progress = function (done, total, text) {
    this.bar.style.display = done < total ? 'block' : 'none';
    this.el.fill.style.width = (total ? 100 * done / total : 100) + '%';
    this.el.ptext.textContent = text;
  };

  function fail(container, err) {
    var p = document.createElement('pre');
    p.style.cssText = 'color:#f88;background:#200;padding:8px;margin:0;white-space:pre-wrap';
    p.textContent = 'xgs viewer: ' + (err && err.message ? err.message : err);
    container.appendChild(p);
    document.documentElement.setAttribute('data-xgs-error', String(err && err.message ? err.message : err));
    if (window.console) console.warn('xgs viewer:', err);
  }

  /* The report's viewer: the scene is in the page. */
  function embedded(container, meta, chunks) {
    try {
      var v = new Viewer(container, meta), store = new Store();
      chunks.forEach(function (c) { store.add(decodeChunk(b64bytes(c.trim()))); });
      v.setData(store);
      window.__xgsViewer = v;
      return v;
    } catch (err) { fail(container, err); return null; }
  }

  /* The viewer of `xgs view`: chunks fetched one by one (progress bar); when the server follows
   * a run, each event brings the trajectory and, when the map changed, a new version to fetch. */
  function served(container, base) {
    var v = null;
    function load(meta) {
      if (v.loading) { v.wanted = meta; return; }
      v.loading = true;
      var store = new Store(), i = 0;
      function next() {
        if (i >= meta.chunks) {
          v.loading = false;
          v.progress(1, 1, '');
          if (store.n || meta.gaussians === 0) v.setData(store);
          if (v.wanted && v.wanted.version !== meta.version) { var w = v.wanted; v.wanted = null; load(w); }
          return;
        }
        v.progress(i, meta.chunks, 'loading the map: chunk ' + (i + 1) + ' of ' + meta.chunks + ' (' + store.n + ' of ' + meta.gaussians + ' Gaussians)');
        fetch(base + 'chunk/' + i + '?v=' + meta.version).then(function (r) {
          if (r.status === 409) throw new Error('stale');
          if (!r.ok) throw new Error('chunk ' + i + ': HTTP ' + r.status);
          return r.arrayBuffer();
        }).then(function (buf) {
          store.add(decodeChunk(buf));
          i++;
          next();
        }).catch(function (err) {
          v.loading = false;
          if (String(err.message) === 'stale') {
            fetch(base + 'meta.json').then(function (r) { return r.json(); }).then(function (m) { v.setMeta(m, false); load(m); });
          } else fail(container, err);
        });
      }
      next();
    }
    fetch(base + 'meta.json').then(function (r) {
      if (!r.ok) throw new Error('meta.json: HTTP ' + r.status);
      return r.json();
    }).then(function (meta) {
      v = new Viewer(container, meta);
      window.__xgsViewer = v;
      load(meta);
      if (meta.live && !meta.done && typeof EventSource !== 'undefined') {
        var es = new EventSource(base + 'events'), version = meta.version;
        es.onmessage = function (e) {
          var m = JSON.parse(e.data), hadKf = v.meta.keyframes.length;
          v.setMeta(m, false);
          if (!hadKf && m.keyframes.length) { v.jump(0); }
          if (m.version !== version) { version = m.version; load(m); }
          if (m.done) es.close();
        };
      }
    }).catch(function (err) { fail(container, err); });
  }

  return { embedded: embedded, served: served, decodeChunk: decodeChunk, depthSort: depthSort };
})();
