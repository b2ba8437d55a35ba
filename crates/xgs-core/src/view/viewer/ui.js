/* xgs splat viewer, ui.js: the Viewer itself (its state and frame loop), its panel (mode,
 * keyframe, overlay switches, stats, legend, progress bar), the run's metadata, and the two
 * ways a page starts it: embedded (the report: the scene is in the page) and served (`xgs
 * view`: chunks and live updates fetched from the server). view/mod.rs returns embedded and
 * served (and decodeChunk, depthSort) as XGSViewer.
 *
 * Address parameters (after #, joined by &): xgs-view=1 shows the viewer alone filling the
 * window; kf=N starts at keyframe N; size=camera sizes the canvas to the run's camera
 * (scale=K multiplies it); sync=1 sorts on the page; overlays=0 hides lines; ui=0 hides the
 * controls; mode=rgb|depth|semantic|relevance; bench=1 redraws every frame (FPS shown);
 * back=D and tilt=A step back D metres and orbit A degrees down from the start view.
 */

function params() {
  var out = {};
  (location.hash || '').replace(/^#/, '').split('&').forEach(function (kv) {
    if (!kv) return;
    var i = kv.indexOf('=');
    out[decodeURIComponent(i < 0 ? kv : kv.slice(0, i))] = i < 0 ? '1' : decodeURIComponent(kv.slice(i + 1));
  });
  return out;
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
