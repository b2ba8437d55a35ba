//! The splat viewer end to end, on a tiny synthetic run: the report's embedded viewer in
//! headless Chromium (WebGL2 on SwiftShader) draws a keyframe's view as xgs's own rasterizer
//! renders it (≥ 25 dB PSNR) without one network request; `xgs view` serves a run folder and
//! an Inria-layout PLY written with Python's plyfile, refuses bad PLYs with a message naming
//! the file and answers 404 to every path outside its folder; `xgs run --view` streams an
//! update for every keyframe. Chromium and plyfile come from `scripts/setup.sh --test`; the
//! GPU renders need an adapter (lavapipe will do). Without any of them the tests fail.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use xgs_core::view::decode_chunk;

fn xgs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args(args)
        .output()
        .expect("xgs runs")
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// A 64×48 synthetic sequence of 6 frames.
fn sequence(dir: &Path) -> PathBuf {
    let seq = dir.join("seq");
    let o = xgs(&[
        "synth",
        "--out",
        &s(&seq),
        "--frames",
        "6",
        "--width",
        "64",
        "--height",
        "48",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    seq
}

/// One run shared by the tests of this file (made once: it is the slow part).
fn run_folder() -> &'static Path {
    static RUN: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &RUN.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let seq = sequence(tmp.path());
        let out = tmp.path().join("run");
        let o = xgs(&[
            "run",
            &s(&seq),
            "--out",
            &s(&out),
            "--quiet",
            "--no-semantics",
            "--refine",
            "20",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (tmp, out)
    })
    .1
}

fn chromium() -> String {
    std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".into())
}

/// Headless Chromium with WebGL2 on SwiftShader (no GPU needed).
fn headless(args: &[&str]) -> Output {
    Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--no-first-run",
            "--use-gl=angle",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--allow-file-access-from-files",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
        ])
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start {} ({e}): install it with scripts/setup.sh --test",
                chromium()
            )
        })
}

fn attr(dom: &str, name: &str) -> Option<String> {
    let key = format!("{name}=\"");
    let start = dom.find(&key)? + key.len();
    Some(dom[start..].split('"').next()?.to_string())
}

/// The canvas scale of the comparison: the run's 64×48 camera drawn at 256×192.
const SCALE: u32 = 4;

fn psnr(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    assert_eq!(a.dimensions(), b.dimensions());
    let mse: f64 = a
        .pixels()
        .zip(b.pixels())
        .flat_map(|(p, q)| (0..3).map(move |c| (p[c] as f64 - q[c] as f64).powi(2)))
        .sum::<f64>()
        / (3.0 * a.width() as f64 * a.height() as f64);
    10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10()
}

/// xgs's render of the run's map at keyframe `k`'s pose through the run's camera × SCALE.
fn xgs_render(run: &Path, k: usize) -> image::RgbImage {
    let map = xgs_core::map::read_map(&run.join("map")).unwrap();
    let kfs =
        xgs_core::perceiver::files::outputs::read_keyframes(&run.join("keyframes.txt")).unwrap();
    let metrics =
        xgs_core::perceiver::files::outputs::read_metrics(&run.join("metrics.json")).unwrap();
    let cam = metrics.camera.expect("metrics.json has the run's camera");
    let cam = cam.scaled_to(cam.width * SCALE, cam.height * SCALE);
    let gpu = xgs_raster::GpuContext::new(None).expect("a GPU adapter (lavapipe will do)");
    let g = xgs_raster::GpuGaussians::upload(&gpu, &map.gaussians).unwrap();
    let camera = xgs_core::perceiver::mapping::snapshot::gpu_camera(&kfs[k].pose, &cam);
    let out = xgs_raster::Renderer::new(&gpu)
        .render(&g, &camera, &xgs_raster::RenderOptions::default())
        .unwrap();
    let to8 = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    image::RgbImage::from_fn(out.width, out.height, |x, y| {
        image::Rgb(out.rgb[(y * out.width + x) as usize].map(to8))
    })
}

/// Records every resource the page loads, CSP violations and script errors into the DOM.
const WATCH: &str = r#"<script>
window.__seen = { errors: [], violations: [] };
window.addEventListener('error', function (e) { window.__seen.errors.push(String(e.message || e.target.src)); }, true);
document.addEventListener('securitypolicyviolation', function (e) { window.__seen.violations.push(e.blockedURI + ' ' + e.violatedDirective); });
setTimeout(function () {
  var p = document.createElement('pre');
  p.id = 'xgs-watch';
  window.__seen.resources = performance.getEntriesByType('resource').map(function (r) { return r.name; });
  p.textContent = JSON.stringify(window.__seen);
  document.body.appendChild(p);
}, 3000);
</script>"#;

#[test]
fn report_viewer_draws_a_keyframe_as_xgs_renders_it_offline() {
    let run = run_folder();
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(
        html.contains("Content-Security-Policy"),
        "the report states it fetches nothing"
    );
    assert!(html.contains("<h2>Timeline</h2>"));
    assert!(!html.contains("No 3D view"), "the map went into the viewer");
    let keyframes =
        xgs_core::perceiver::files::outputs::read_keyframes(&run.join("keyframes.txt")).unwrap();
    assert!(keyframes.len() >= 2, "{keyframes:?}");
    let k = keyframes.len() - 1;

    // The viewer alone at keyframe k, sorted on the page so the first frame is final.
    let (w, h) = (64 * SCALE, 48 * SCALE);
    let url = format!(
        "file://{}#xgs-view=1&size=camera&scale={SCALE}&kf={k}&sync=1&overlays=0&ui=0",
        run.join("report.html").display()
    );
    let shot = run.parent().unwrap().join("viewer.png");
    let o = headless(&[
        "--virtual-time-budget=10000",
        &format!("--window-size={w},{h}"),
        &format!("--screenshot={}", shot.display()),
        &url,
    ]);
    let viewer = image::open(&shot)
        .unwrap_or_else(|e| {
            panic!(
                "no screenshot ({e}); chromium stderr:\n{}",
                String::from_utf8_lossy(&o.stderr)
            )
        })
        .to_rgb8();
    let reference = xgs_render(run, k);
    let db = psnr(&viewer, &reference);
    eprintln!("viewer vs xgs render at keyframe {k}: {db:.2} dB PSNR");
    if let Ok(keep) = std::env::var("XGS_VIEWER_SCREENSHOT") {
        std::fs::copy(&shot, &keep).unwrap();
        reference.save(format!("{keep}.xgs.png")).unwrap();
    }
    assert!(db >= 25.0, "viewer vs xgs: {db:.2} dB");
    // Not a black frame that happens to match a dark render.
    let lit = viewer
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 40))
        .count();
    assert!(lit > (w * h / 2) as usize, "{lit} lit pixels");

    // Offline: everything the page loads is in the folder or in the page itself.
    let watched = run.join("report-watch.html");
    std::fs::write(
        &watched,
        html.replacen("<head>", &format!("<head>{WATCH}"), 1),
    )
    .unwrap();
    let o = headless(&[
        "--virtual-time-budget=8000",
        "--dump-dom",
        &format!("file://{}", watched.display()),
    ]);
    let dom = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        attr(&dom, "data-xgs-ready").as_deref(),
        Some("1"),
        "viewer never drew; {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(attr(&dom, "data-xgs-error"), None);
    let json = dom
        .split("<pre id=\"xgs-watch\">")
        .nth(1)
        .and_then(|s| s.split("</pre>").next())
        .expect("the watch script ran")
        .replace("&amp;", "&")
        .replace("&lt;", "<")
        .replace("&gt;", ">");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["errors"], serde_json::json!([]), "{v}");
    assert_eq!(v["violations"], serde_json::json!([]), "{v}");
    let resources = v["resources"].as_array().unwrap();
    assert!(
        resources.iter().all(|r| {
            let r = r.as_str().unwrap();
            r.starts_with("file://") || r.starts_with("data:") || r.starts_with("blob:")
        }),
        "the page fetched from elsewhere: {resources:?}"
    );
    // The keyframe renders are the only files it reads.
    assert!(
        resources
            .iter()
            .all(|r| r.as_str().unwrap().contains("/renders/")
                || !r.as_str().unwrap().starts_with("file://")),
        "{resources:?}"
    );
}

/// `xgs view ARGS… --port 0` started; returns the child and the URL it printed.
fn serve(args: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_xgs"))
        .arg("view")
        .args(args)
        .args(["--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("xgs view starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://127.0.0.1:"))
        .unwrap_or_else(|| {
            let _ = child.kill();
            let mut err = String::new();
            let _ = child.stderr.take().unwrap().read_to_string(&mut err);
            panic!("no URL in {line:?}; stderr: {err}")
        })
        .trim_end_matches('/')
        .to_string();
    (child, url)
}

/// A GET over loopback: status and body.
fn get(base: &str, path: &str) -> (u16, Vec<u8>) {
    let addr = base.trim_start_matches("http://");
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(c, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut buf = Vec::new();
    c.read_to_end(&mut buf).unwrap();
    let split = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a header");
    let head = String::from_utf8_lossy(&buf[..split]).into_owned();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .expect("a status");
    (status, buf[split + 4..].to_vec())
}

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn xgs_view_serves_a_run_folder_and_nothing_outside_it() {
    let run = run_folder();
    let outside = run.parent().unwrap().join("secret.txt");
    std::fs::write(&outside, "outside the served folder").unwrap();
    let link = run.join("link-out.txt");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&outside, &link).unwrap();
    let (child, url) = serve(&[&s(run)]);
    let _guard = Killed(child);

    let (st, page) = get(&url, "/");
    assert_eq!(st, 200);
    assert!(String::from_utf8_lossy(&page).contains("XGSViewer.served"));
    let (st, meta) = get(&url, "/_xgs/meta.json");
    assert_eq!(st, 200);
    let meta: serde_json::Value = serde_json::from_slice(&meta).unwrap();
    let map = xgs_core::map::read_map(&run.join("map")).unwrap();
    let n = meta["gaussians"].as_u64().unwrap() as usize;
    assert!(n > 100 && n <= map.gaussians.len(), "{meta}");
    assert_eq!(meta["keyframes"].as_array().unwrap().len(), 2, "{meta}");
    assert!(meta["camera"]["fx"].as_f64().unwrap() > 0.0);
    let mut decoded = 0;
    for i in 0..meta["chunks"].as_u64().unwrap() {
        let (st, body) = get(&url, &format!("/_xgs/chunk/{i}"));
        assert_eq!(st, 200);
        decoded += decode_chunk(&body, Path::new("chunk")).unwrap().len();
    }
    assert_eq!(decoded, n);
    assert_eq!(get(&url, "/_xgs/chunk/99").0, 404);
    // The folder's own files…
    let (st, ply) = get(&url, "/map/map.ply");
    assert_eq!(st, 200);
    assert_eq!(ply, std::fs::read(run.join("map/map.ply")).unwrap());
    assert_eq!(get(&url, "/report.html").0, 200);
    // …and nothing else: parent paths, encoded or not, absolute paths, a symlink out.
    for bad in [
        "/../secret.txt",
        "/%2e%2e/secret.txt",
        "/map/../../secret.txt",
        "/map/%2E%2E/%2E%2E/secret.txt",
        "//etc/passwd",
        "/%2Fetc%2Fpasswd",
        &format!("/{}", s(&outside)),
        "/link-out.txt",
        "/..%5csecret.txt",
        "/no-such-file",
    ] {
        let (st, body) = get(&url, bad);
        assert_eq!(st, 404, "{bad}: {}", String::from_utf8_lossy(&body));
    }

    // The served page in a browser: it fetches the chunks and draws them.
    let o = headless(&[
        "--virtual-time-budget=10000",
        "--dump-dom",
        &format!("{url}/#sync=1"),
    ]);
    let dom = String::from_utf8_lossy(&o.stdout);
    assert_eq!(attr(&dom, "data-xgs-error"), None);
    assert_eq!(
        attr(&dom, "data-xgs-ready").as_deref(),
        Some("1"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// An Inria-layout PLY (3DGS training output: degree-3 SH, normals) written by plyfile.
const PLYFILE_SCRIPT: &str = r#"
import sys
import numpy as np
from plyfile import PlyData, PlyElement
n = 300
rng = np.random.default_rng(0)
names = ['x', 'y', 'z', 'nx', 'ny', 'nz'] + ['f_dc_%d' % i for i in range(3)] \
    + ['f_rest_%d' % i for i in range(45)] + ['opacity'] + ['scale_%d' % i for i in range(3)] \
    + ['rot_%d' % i for i in range(4)]
v = np.zeros(n, dtype=[(k, 'f4') for k in names])
v['x'] = np.linspace(-1, 1, n); v['y'] = rng.normal(size=n) * 0.1; v['z'] = 3.0
v['f_dc_0'] = 1.0; v['opacity'] = 2.0
for i in range(3): v['scale_%d' % i] = -4.0
v['rot_0'] = 1.0
PlyData([PlyElement.describe(v, 'vertex')]).write(sys.argv[1])
"#;

#[test]
fn xgs_view_serves_an_inria_ply_and_refuses_bad_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let ply = tmp.path().join("point_cloud.ply");
    let o = Command::new("python3")
        .args(["-c", PLYFILE_SCRIPT, &s(&ply)])
        .output()
        .expect("python3 runs");
    assert!(
        o.status.success(),
        "plyfile (scripts/setup.sh --test installs it): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (child, url) = serve(&[&s(&ply)]);
    let _guard = Killed(child);
    let (st, meta) = get(&url, "/_xgs/meta.json");
    assert_eq!(st, 200);
    let meta: serde_json::Value = serde_json::from_slice(&meta).unwrap();
    assert_eq!(meta["gaussians"], 300, "{meta}");
    assert!(meta["notes"].to_string().contains("degree 3"), "{meta}");
    let (st, body) = get(&url, "/_xgs/chunk/0");
    assert_eq!(st, 200);
    let g = decode_chunk(&body, Path::new("chunk")).unwrap();
    assert_eq!(g.len(), 300);
    assert!((g[0].mean[0] + 1.0).abs() < 1e-4 && (g[299].mean[0] - 1.0).abs() < 1e-4);
    assert!((g[0].mean[2] - 3.0).abs() < 1e-4);
    assert!((g[0].log_scale[0] + 4.0).abs() < 0.05, "{:?}", g[0]);
    assert!((g[0].opacity - 0.881).abs() < 0.01);
    // The PLY itself, beside it in its folder.
    assert_eq!(get(&url, "/point_cloud.ply").0, 200);

    let good = std::fs::read(&ply).unwrap();
    let header_end = good.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty.ply", Vec::new()),
        ("text.ply", b"this is not a ply file\n".to_vec()),
        ("truncated.ply", good[..header_end + 1000].to_vec()),
        (
            "no-opacity.ply",
            String::from_utf8_lossy(&good[..header_end])
                .replace("property float opacity\n", "")
                .into_bytes(),
        ),
    ];
    for (name, bytes) in cases {
        let p = tmp.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let o = xgs(&["view", &s(&p), "--port", "0"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(name),
            "{name}: the error names the file: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    let o = xgs(&["view", &s(&tmp.path().join("missing")), "--port", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
}

#[test]
fn xgs_run_view_streams_an_update_per_keyframe() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = sequence(tmp.path());
    let out = tmp.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args([
            "run",
            &s(&seq),
            "--out",
            &s(&out),
            "--quiet",
            "--no-semantics",
        ])
        .args(["--refine", "0", "--view", "--view-wait", "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("xgs run starts");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    // The CPU profile's note may come first.
    for _ in 0..10 {
        line.clear();
        if stdout.read_line(&mut line).unwrap() == 0 || line.contains("http://") {
            break;
        }
    }
    let guard = Killed(child);
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://127.0.0.1:"))
        .unwrap_or_else(|| panic!("no URL in {line:?}"))
        .trim_end_matches('/')
        .to_string();
    let addr = url.trim_start_matches("http://").to_string();
    let mut c = TcpStream::connect(&addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(c, "GET /_xgs/events HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut events = Vec::new();
    let started = Instant::now();
    let mut r = BufReader::new(c);
    let mut l = String::new();
    // Bounded: the run is a few seconds of lavapipe work; the stream ends with a "done" event.
    while started.elapsed() < Duration::from_secs(300) {
        l.clear();
        if r.read_line(&mut l).unwrap_or(0) == 0 {
            break;
        }
        let Some(data) = l.strip_prefix("data: ") else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(data.trim()).unwrap();
        let done = v["done"] == true;
        events.push(v);
        if done {
            break;
        }
    }
    drop(guard);
    let keyframes =
        xgs_core::perceiver::files::outputs::read_keyframes(&out.join("keyframes.txt")).unwrap();
    assert!(keyframes.len() >= 2);
    assert!(
        events.last().is_some_and(|e| e["done"] == true),
        "the stream ends done: {events:?}"
    );
    let seen: Vec<usize> = events
        .iter()
        .map(|e| e["keyframes"].as_array().unwrap().len())
        .collect();
    for k in 1..=keyframes.len() {
        assert!(seen.contains(&k), "no update with {k} keyframes: {seen:?}");
    }
    // Live updates carry the map: some event before the last had Gaussians.
    assert!(
        events[..events.len() - 1]
            .iter()
            .any(|e| e["gaussians"].as_u64().unwrap() > 0 && e["version"].as_u64().unwrap() > 0),
        "{seen:?}"
    );
    let last = events.last().unwrap();
    assert_eq!(last["keyframes"].as_array().unwrap().len(), keyframes.len());
    assert!(last["trajectory"].as_array().unwrap().len() >= 6);
}
