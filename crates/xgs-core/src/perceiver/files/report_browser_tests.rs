//! `report.html` in headless Chromium: it renders (screenshot), logs no console errors and
//! every image loads. Chromium comes from `scripts/setup.sh --test`; without it the test fails
//! rather than skips. Set `XGS_REPORT_SCREENSHOT=path.png` to keep the screenshot.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Translation3, UnitQuaternion};

use super::metrics::{Metrics, RunInfo};
use super::outputs::{REPORT_NAME, RunOutputs, write_outputs};
use super::renders::write_keyframe_render;
use crate::io::trajectory::Trajectory;
use crate::map::{MapData, write_map};
use crate::se3::Pose;

fn traj(n: usize, wobble: f64) -> Trajectory {
    let mut t = Trajectory::default();
    for i in 0..n {
        let a = i as f64 * 0.2;
        t.stamps.push(i as f64 * 0.1);
        t.poses.push(Pose::from_parts(
            Translation3::new(a.cos() + wobble * a.sin(), 0.0, 0.5 * a.sin()),
            UnitQuaternion::identity(),
        ));
    }
    t
}

fn chromium() -> String {
    std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".into())
}

fn headless(args: &[&str]) -> std::process::Output {
    Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--allow-file-access-from-files",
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

/// A run folder as `xgs run` leaves it, with one real render image and map.
fn run_folder(dir: &Path) {
    let (w, h) = (16u32, 12u32);
    let gt = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x * 15) as u8, (y * 20) as u8, 90])
    });
    let n = (w * h) as usize;
    let rgb: Vec<[f32; 3]> = (0..n).map(|i| [i as f32 / n as f32, 0.5, 0.2]).collect();
    let depth: Vec<f32> = (0..n).map(|i| 1.0 + i as f32 / n as f32).collect();
    let render = PathBuf::from("renders/kf_00000.png");
    write_keyframe_render(&dir.join(&render), &gt, &rgb, &depth, &vec![1.0; n]).unwrap();
    let mut g = xgs_raster::Gaussians::default();
    g.means.push([0.0, 0.0, 1.0]);
    g.quats.push([1.0, 0.0, 0.0, 0.0]);
    g.log_scales.push([-3.0; 3]);
    g.opacity_logits.push(0.0);
    g.sh.push([0.1, 0.2, 0.3]);
    write_map(
        &dir.join("map"),
        &MapData {
            gaussians: g,
            semantic: None,
        },
    )
    .unwrap();
    let mut m = Metrics {
        psnr: Some(25.0),
        ssim: Some(0.9),
        fps: 0.0123,
        frames: 30,
        keyframes: 3,
        gaussians: 1,
        device: Some("llvmpipe (test)".into()),
        phases_s: vec![
            ("starting".into(), 0.5),
            ("first-keyframe mapping".into(), 300.0),
            ("tracking".into(), 120.0),
            ("refinement".into(), 450.0),
            ("writing outputs".into(), 2.0),
        ],
        run: Some(RunInfo {
            sequence: "data/rgbd_dataset_freiburg1_xyz".into(),
            command_line: "xgs run data/rgbd_dataset_freiburg1_xyz --out run".into(),
            date_utc: "2026-12-15 14:00:00".into(),
            xgs_version: "xgs 0.1.0".into(),
            config_toml: crate::perceiver::SlamConfig::default().to_toml_string(),
        }),
        ..Default::default()
    };
    m.add_time("tracking_fwd", 3.0);
    m.add_time("insertion", 1.0);
    write_outputs(
        dir,
        &RunOutputs {
            trajectory: traj(30, 0.02),
            ground_truth: Some(traj(30, 0.0)),
            metrics: m,
            renders: vec![render],
            render_depth_m: vec![Some((1.0, 2.0))],
            ..Default::default()
        },
    )
    .unwrap();
}

/// Records load errors, script errors and console.error, then lists what it saw in the DOM.
const CHECK_SCRIPT: &str = r#"<script>
window.__errors = [];
window.addEventListener('error', function (e) {
  window.__errors.push(e.target && e.target.src ? 'failed to load ' + e.target.src : String(e.message));
}, true);
var __ce = console.error;
console.error = function () { window.__errors.push('console.error: ' + Array.from(arguments).join(' ')); __ce.apply(console, arguments); };
window.addEventListener('load', function () {
  var bad = Array.from(document.images).filter(function (i) { return !i.complete || i.naturalWidth === 0; })
    .map(function (i) { return i.getAttribute('src'); });
  var p = document.createElement('pre');
  p.id = 'xgs-check';
  p.textContent = JSON.stringify({ errors: window.__errors, bad_images: bad, images: document.images.length,
    svgs: document.querySelectorAll('svg').length, height: document.body.scrollHeight });
  document.body.appendChild(p);
});
</script>"#;

#[test]
fn report_renders_in_headless_chromium_without_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_folder(dir);
    let html = std::fs::read_to_string(dir.join(REPORT_NAME)).unwrap();
    // The instrumented copy sits beside the report so relative links resolve the same way.
    let check = dir.join("report-check.html");
    std::fs::write(
        &check,
        html.replacen("<head>", &format!("<head>{CHECK_SCRIPT}"), 1),
    )
    .unwrap();
    let url = format!("file://{}", check.display());
    let o = headless(&["--virtual-time-budget=5000", "--dump-dom", &url]);
    let dom = String::from_utf8_lossy(&o.stdout);
    let json = dom
        .split("<pre id=\"xgs-check\">")
        .nth(1)
        .and_then(|s| s.split("</pre>").next())
        .unwrap_or_else(|| {
            panic!(
                "no check result in the DOM; chromium stderr:\n{}",
                String::from_utf8_lossy(&o.stderr)
            )
        })
        .replace("&amp;", "&")
        .replace("&lt;", "<")
        .replace("&gt;", ">");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["errors"], serde_json::json!([]), "{v}");
    assert_eq!(v["bad_images"], serde_json::json!([]), "{v}");
    assert_eq!(v["images"], 1, "{v}");
    // The trajectory plot and the depth colour scale.
    assert!(v["svgs"].as_u64().unwrap() >= 2, "{v}");

    let shot = dir.join("report.png");
    let o = headless(&[
        &format!("--screenshot={}", shot.display()),
        "--window-size=1200,2400",
        "--hide-scrollbars",
        &format!("file://{}", dir.join(REPORT_NAME).display()),
    ]);
    let img = image::open(&shot)
        .unwrap_or_else(|e| {
            panic!(
                "no screenshot ({e}); chromium stderr:\n{}",
                String::from_utf8_lossy(&o.stderr)
            )
        })
        .to_rgb8();
    assert_eq!(img.dimensions(), (1200, 2400));
    // Something was drawn: more than the background colour.
    let first = *img.get_pixel(0, 0);
    let other = img.pixels().filter(|p| **p != first).count();
    assert!(
        other > 10_000,
        "screenshot nearly blank ({other} non-background pixels)"
    );
    if let Ok(keep) = std::env::var("XGS_REPORT_SCREENSHOT") {
        std::fs::copy(&shot, keep).unwrap();
    }
}
