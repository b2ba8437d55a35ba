//! `report.html`: one self-contained page a person would rather read than `metrics.json` —
//! a top-down (x/z) SVG plot of the estimated trajectory against ground truth, the metrics
//! and per-component timing tables, the tracking/mapping timeline, the keyframe renders
//! (GT | render | depth) and the map itself in the splat viewer ([`crate::view`]).
//!
//! No scripts, styles or fonts from elsewhere: it must open from a copied folder offline. Its
//! Content-Security-Policy says so to the browser too (nothing may be fetched but the
//! folder's own images; no connection may be opened).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::metrics::{COMPONENTS, Metrics};
use super::svg::{depth_scale_svg, escape, timeline_svg, trajectory_svg};
use crate::io::trajectory::Trajectory;

fn opt(v: Option<f64>, digits: usize, unit: &str) -> String {
    v.map_or("—".into(), |x| format!("{x:.digits$}{unit}"))
}

/// Components timed on the GPU (timestamp queries); the rest are wall-clock.
const GPU_TIMED: [&str; 4] = ["tracking_fwd", "tracking_bwd", "mapping_fwd", "mapping_bwd"];

fn component_meaning(name: &str) -> &'static str {
    match name {
        "tracking" => "whole tracking step per frame",
        "tracking_fwd" => "tracking: render",
        "tracking_bwd" => "tracking: pose-only backward",
        "mapping_fwd" => "mapping: render",
        "mapping_bwd" => "mapping: full backward",
        "insertion" => "new Gaussians from thin pixels",
        "pruning" => "occluder/opacity/scale pruning",
        "color_refinement" => "end-of-run color refinement",
        _ => "",
    }
}

/// The whole page. `renders` are the keyframe images (relative paths) with the depth panel's
/// colour range in metres.
pub fn report_html(
    estimate: &Trajectory,
    gt: Option<&Trajectory>,
    m: &Metrics,
    renders: &[(PathBuf, Option<(f32, f32)>)],
) -> String {
    report_html_with(estimate, gt, m, renders, None, None)
}

/// The report's 3D section: the viewer with the map, or why there is none.
pub enum MapView<'a> {
    /// The map, ready for the viewer.
    Scene(&'a crate::view::ViewScene),
    /// The map could not be read (the run still has its report).
    Unavailable(String),
}

/// [`report_html`] with the map in the splat viewer.
pub fn report_html_with(
    estimate: &Trajectory,
    gt: Option<&Trajectory>,
    m: &Metrics,
    renders: &[(PathBuf, Option<(f32, f32)>)],
    view: Option<MapView>,
    heldout: Option<&Path>,
) -> String {
    let mut h = String::from(PAGE_HEAD);
    if m.partial {
        h.push_str("<p class=\"partial\"><b>PARTIAL RUN</b>: stopped before the end (Ctrl-C). These are the frames so far, without the final color refinement; <code>checkpoint/</code> is kept, continue with <code>xgs run … --resume</code>.</p>\n");
    }
    write_run_section(&mut h, m);
    write_metrics_section(&mut h, m);
    write_trajectory_section(&mut h, estimate, gt);
    if let Some(view) = &view {
        write_map_section(&mut h, view);
    }
    if let Some(svg) = timeline_svg(&m.timeline) {
        let _ = writeln!(
            h,
            "<h2>Timeline</h2>\n<p>What the tracking and mapping threads did when (hover a bar for its frame or keyframe).</p>\n{svg}"
        );
    }
    write_phases_section(&mut h, m);
    write_components_section(&mut h, m);
    write_renders_section(&mut h, renders);
    if let Some(r) = heldout {
        write_heldout_section(&mut h, m, r);
    }
    h.push_str("</body></html>\n");
    h
}

/// The page up to its first heading: the offline-only policy, the title and the styles.
const PAGE_HEAD: &str = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src 'self' data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'; worker-src blob:\">\
<title>xgs run report</title>\
<style>body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;margin:1em 0}\
td,th{border:1px solid #ccc;padding:4px 10px;text-align:right}th{background:#eee}td:first-child{text-align:left}\
td.l{text-align:left}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}figure{margin:1em 0;max-width:1000px}\
.panels{display:grid;grid-template-columns:1fr 1fr 1fr;text-align:center;font-weight:bold}\
figure img{width:100%;display:block;image-rendering:pixelated}.notes{color:#a40}\
.partial{background:#fee;border:2px solid #c00;padding:.5em 1em}.xgs-viewer{height:540px;max-width:1000px}</style></head><body>\n<h1>xgs run report</h1>\n";

/// What was run, on which adapter, the output files and the configuration.
fn write_run_section(h: &mut String, m: &Metrics) {
    h.push_str("<h2>Run</h2>\n<table>\n");
    let row = |h: &mut String, k: &str, v: &str| {
        let _ = writeln!(h, "<tr><td>{k}</td><td class=\"l\">{v}</td></tr>");
    };
    if let Some(r) = &m.run {
        row(
            h,
            "Sequence",
            &format!("<code>{}</code>", escape(&r.sequence)),
        );
        row(
            h,
            "Command line",
            &format!("<code>{}</code>", escape(&r.command_line)),
        );
        row(h, "Date (UTC)", &escape(&r.date_utc));
        row(h, "Version", &escape(&r.xgs_version));
    }
    row(h, "Adapter", &escape(m.device.as_deref().unwrap_or("—")));
    row(
        h,
        "Files",
        "<a href=\"map/map.ply\">map/map.ply</a> (3DGS PLY) · <a href=\"map/map.json\">map/map.json</a> · \
<a href=\"trajectory.txt\">trajectory.txt</a> (TUM) · <a href=\"keyframes.txt\">keyframes.txt</a> · \
<a href=\"metrics.json\">metrics.json</a>",
    );
    h.push_str("</table>\n");
    if let Some(r) = &m.run
        && !r.config_toml.is_empty()
    {
        let _ = writeln!(
            h,
            "<details><summary>Configuration</summary><pre>{}</pre></details>",
            escape(&r.config_toml)
        );
    }
}

/// The accuracy and size table, then the run's notes.
fn write_metrics_section(h: &mut String, m: &Metrics) {
    let lost = if m.lost_frames.is_empty() {
        "none".to_string()
    } else {
        m.lost_frames
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rows = [
        ("ATE RMSE", opt(m.ate_rmse_m.map(|x| x * 100.0), 3, " cm")),
        ("PSNR (keyframes)", opt(m.psnr, 2, " dB")),
        ("SSIM (keyframes)", opt(m.ssim, 4, "")),
        (
            "ATE RMSE, Sim(3)-aligned",
            opt(m.ate_sim3_m.map(|x| x * 100.0), 3, " cm"),
        ),
        ("PSNR (non-keyframes)", opt(m.nonkeyframe_psnr, 2, " dB")),
        ("SSIM (non-keyframes)", opt(m.nonkeyframe_ssim, 4, "")),
        (
            "FPS (frames per wall second of the frame loop)",
            format!("{:.3}", m.fps),
        ),
        ("Frames", m.frames.to_string()),
        ("Keyframes", m.keyframes.to_string()),
        ("Gaussians", m.gaussians.to_string()),
        ("Lost frames", escape(&lost)),
    ];
    h.push_str("<h2>Metrics</h2>\n<table><tr><th>Metric</th><th>Value</th></tr>\n");
    for (k, v) in rows {
        let _ = writeln!(h, "<tr><td>{k}</td><td>{v}</td></tr>");
    }
    h.push_str("</table>\n");
    if !m.notes.is_empty() {
        h.push_str("<ul class=\"notes\">\n");
        for n in &m.notes {
            let _ = writeln!(h, "<li>{}</li>", escape(n));
        }
        h.push_str("</ul>\n");
    }
}

fn write_trajectory_section(h: &mut String, estimate: &Trajectory, gt: Option<&Trajectory>) {
    let _ = writeln!(
        h,
        "<h2>Trajectory (top-down, x/z)</h2>\n{}",
        trajectory_svg(estimate, gt)
    );
    if gt.is_none() {
        h.push_str("<p>No ground truth: the estimate alone is shown.</p>\n");
    } else {
        h.push_str("<p>The estimate after SE(3) alignment to the ground truth (as <code>evo_ape -a</code>).</p>\n");
    }
}

fn write_map_section(h: &mut String, view: &MapView) {
    match view {
        MapView::Scene(scene) => {
            let _ = writeln!(
                h,
                "<h2>Map (3D)</h2>\n<p>{} of the map's {} Gaussians{}; drag to orbit, right-drag to pan, wheel to zoom, WASD to fly; the estimated trajectory in red, ground truth in blue, keyframes as frusta.</p>",
                scene.meta.gaussians,
                scene.meta.total,
                if scene.meta.gaussians < scene.meta.total {
                    " (subsampled by opacity × size, so the page stays small)"
                } else {
                    ""
                }
            );
            h.push_str(&crate::view::embedded_viewer_html(scene));
        }
        MapView::Unavailable(why) => {
            let _ = writeln!(
                h,
                "<h2>Map (3D)</h2>\n<p class=\"notes\">No 3D view: {}</p>",
                escape(why)
            );
        }
    }
}

/// Wall seconds per phase of the run with their shares; nothing without phases.
fn write_phases_section(h: &mut String, m: &Metrics) {
    if m.phases_s.is_empty() {
        return;
    }
    let total: f64 = m.phases_s.iter().map(|(_, s)| s).sum();
    h.push_str("<h2>Wall time per phase</h2>\n<table><tr><th>Phase</th><th>Wall (s)</th><th>Share</th></tr>\n");
    for (name, s) in &m.phases_s {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{s:.2}</td><td>{:.1}%</td></tr>",
            escape(name),
            100.0 * s / total.max(1e-12)
        );
    }
    let _ = writeln!(
        h,
        "<tr><th>total</th><th>{total:.2}</th><th></th></tr>\n</table>"
    );
}

/// Every known component (timed or not) and then any other timed one, with GPU and wall
/// totals.
fn write_components_section(h: &mut String, m: &Metrics) {
    h.push_str("<h2>Time per component</h2>\n<p>GPU: kernel time from timestamp queries (0 where the adapter has none); wall: host clock around the step, including submission and waiting.</p>\n<table><tr><th>Component</th><th>Clock</th><th>Total (ms)</th><th>Calls</th><th>Mean (ms)</th><th>What</th></tr>\n");
    let known = COMPONENTS.iter().map(|c| c.to_string());
    let extra = m
        .timings_ms
        .keys()
        .filter(|k| !COMPONENTS.contains(&k.as_str()))
        .cloned();
    let (mut gpu_total, mut wall_total) = (0.0, 0.0);
    for name in known.chain(extra) {
        let t = m.timings_ms.get(&name).copied().unwrap_or_default();
        let mean = if t.calls > 0 {
            t.total_ms / t.calls as f64
        } else {
            0.0
        };
        let gpu = GPU_TIMED.contains(&name.as_str());
        if gpu {
            gpu_total += t.total_ms;
        } else if name != "tracking" {
            wall_total += t.total_ms;
        }
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{:.1}</td><td>{}</td><td>{mean:.3}</td><td class=\"l\">{}</td></tr>",
            escape(&name),
            if gpu { "GPU" } else { "wall" },
            t.total_ms,
            t.calls,
            component_meaning(&name)
        );
    }
    let _ = writeln!(
        h,
        "<tr><th>GPU total</th><th>GPU</th><th>{gpu_total:.1}</th><th></th><th></th><th></th></tr>\
<tr><th>wall total (without tracking)</th><th>wall</th><th>{wall_total:.1}</th><th></th><th></th><th></th></tr>\n</table>"
    );
}

/// One figure per keyframe image, with its depth colour scale when it has one.
fn write_renders_section(h: &mut String, renders: &[(PathBuf, Option<(f32, f32)>)]) {
    if renders.is_empty() {
        return;
    }
    h.push_str("<h2>Keyframe renders</h2>\n");
    for (i, (r, range)) in renders.iter().enumerate() {
        // Forward slashes so the page works when the folder is opened on any system.
        let src = r.to_string_lossy().replace('\\', "/");
        let _ = writeln!(
            h,
            "<figure><div class=\"panels\"><span>ground truth</span><span>render</span><span>depth</span></div>\
<img src=\"{0}\" alt=\"{0}: ground truth | render | depth\"><figcaption>{0}{1}</figcaption></figure>",
            escape(&src),
            range.map_or(String::new(), |(lo, hi)| format!(
                "<br>{}",
                depth_scale_svg(lo, hi, i)
            ))
        );
    }
}

/// The held-out frame's image `r` (a relative path).
fn write_heldout_section(h: &mut String, m: &Metrics, r: &Path) {
    let src = r.to_string_lossy().replace('\\', "/");
    let psnr = m.nonkeyframe_psnr.map_or(String::new(), |p| {
        format!(" (the run's non-keyframes: {p:.2} dB mean)")
    });
    let _ = writeln!(
        h,
        "<h2>Held-out frame</h2>\n<p>A frame mapping never fitted, rendered at its tracked \
pose: the one with the median PSNR{psnr}. Error: mean absolute colour difference, ×{gain} (turbo); \
black where the image observes nothing.</p>\n<figure><div class=\"panels\"><span>ground truth</span>\
<span>render</span><span>error</span></div><img src=\"{0}\" alt=\"{0}: ground truth | render | error\">\
<figcaption>{0}</figcaption></figure>",
        escape(&src),
        gain = super::renders::ERROR_GAIN,
    );
}
