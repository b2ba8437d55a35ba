/* xgs splat viewer: a WebGL2 renderer of a 3D Gaussian map, with the run's trajectories and
 * keyframe frusta, orbit / pan / zoom / fly controls and colour modes (RGB, depth, semantic
 * codeword, query relevance). Four plain scripts, no dependencies, nothing fetched but the
 * scene itself (and not even that when the scene is embedded in the page): scene.js (this
 * one), camera.js, render.js and ui.js, which view/mod.rs (VIEWER_JS) joins in that order
 * inside one strict function that returns XGSViewer, so they share their top-level names and
 * nothing else reaches the page's globals. The address parameters are listed in ui.js.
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
 */

/* This part: the constants the others use (first, as the shaders are built from them when the
 * script loads), the scene's data (a chunk decoded into centres, covariances, opacity, colours,
 * codes and relevance; the store that grows chunk by chunk) and the depth sort of the splats,
 * on a Web Worker or on the page. */

var ALPHA_MIN = 1 / 255, ALPHA_MAX = 0.99, NEAR = 0.01, FAR = 100;
var TEX_W = 2048, HEADER = 48;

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
