/* xgs splat viewer, camera.js: the small 3-vector and 3×3 maths, the Camera (pose, orbit
 * target), where the view starts (a keyframe, or outside the map) and how input moves it:
 * drag to orbit, right/shift-drag to pan, wheel to zoom, WASD QE to fly, arrows to look.
 * The Viewer.prototype methods here belong to the Viewer of ui.js. */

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
