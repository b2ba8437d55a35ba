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

use crate::io::trajectory::Trajectory;
use crate::perceiver::files::metrics::{COMPONENTS, Metrics, TimelineEvent};
use crate::perceiver::files::renders::turbo;

const PLOT_W: f64 = 640.0;
const PLOT_H: f64 = 480.0;
const MARGIN: f64 = 56.0;
/// Above the plot box only the top tick label needs room.
const TOP: f64 = 12.0;
/// Room right of the plot for the legend.
const LEGEND_W: f64 = 120.0;
const EST_COLOUR: &str = "#d62728";
const GT_COLOUR: &str = "#1f77b4";

/// Escapes text for HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A tick spacing of 1, 2 or 5 × 10ⁿ giving about five ticks over `span`.
fn tick_step(span: f64) -> f64 {
    let raw = (span / 5.0).max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * p)
}

/// The SVG plot: `estimate` (already aligned to the ground truth) and, if given, `gt`, seen
/// from above: x to the right, z up, equal scale on both axes, in metres. The ground truth is
/// drawn first, wide and pale, so it stays visible under the estimate; the legend sits right of
/// the plot, never on a curve; the plot box takes the data's aspect, so no empty band is left.
pub fn trajectory_svg(estimate: &Trajectory, gt: Option<&Trajectory>) -> String {
    let est = top_down_points(estimate);
    let reference = gt.map(top_down_points);
    let plot = PlotBox::fit(est.iter().chain(reference.iter().flatten()));
    let (width, height) = (plot.width, plot.height);
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="12">"#
    );
    plot.write_axes(&mut s);
    let gt_style = format!(r#"stroke="{GT_COLOUR}" stroke-opacity="0.45" stroke-width="5""#);
    let est_style = format!(r#"stroke="{EST_COLOUR}" stroke-width="1.5""#);
    let mut legend = Vec::new();
    if let Some(r) = &reference {
        plot.write_polyline(&mut s, r, &gt_style, "ground-truth");
        legend.push(("ground truth", gt_style.as_str()));
    }
    plot.write_polyline(&mut s, &est, &est_style, "estimate");
    legend.push(("estimate", est_style.as_str()));
    plot.write_legend(&mut s, &legend);
    s.push_str("</svg>");
    s
}

/// The finite (x, z) positions of a trajectory's poses.
fn top_down_points(t: &Trajectory) -> Vec<(f64, f64)> {
    t.poses
        .iter()
        .map(|p| (p.translation.vector.x, p.translation.vector.z))
        .filter(|(x, z)| x.is_finite() && z.is_finite())
        .collect()
}

/// Where the trajectory plot's data lands in the SVG: the window of (x, z) it shows and the
/// pixels per metre, the same on both axes.
struct PlotBox {
    /// Left, right, bottom and top of the window, metres.
    x0: f64,
    x1: f64,
    z0: f64,
    z1: f64,
    /// Half the window's width and height, metres.
    half_x: f64,
    half_z: f64,
    /// Pixels per metre.
    scale: f64,
    /// The plot box, pixels.
    iw: f64,
    ih: f64,
    /// The whole SVG, pixels.
    width: f64,
    height: f64,
}

impl PlotBox {
    /// The window that shows all of `points` with a 10 % border (a 2 m square about the origin
    /// without any).
    fn fit<'a>(points: impl Iterator<Item = &'a (f64, f64)>) -> PlotBox {
        let (mut x0, mut x1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, z) in points {
            (x0, x1, z0, z1) = (x0.min(x), x1.max(x), z0.min(z), z1.max(z));
        }
        if x0 > x1 {
            (x0, x1, z0, z1) = (-1.0, 1.0, -1.0, 1.0);
        }
        // Pad so a static or straight-line trajectory still gets a readable box: neither side
        // shorter than a third of the other.
        let span = (x1 - x0).max(z1 - z0).max(0.01);
        let (spx, spz) = ((x1 - x0).max(span / 3.0), (z1 - z0).max(span / 3.0));
        let (cx, cz) = (0.5 * (x0 + x1), 0.5 * (z0 + z1));
        let (iw_max, ih_max) = (PLOT_W - 2.0 * MARGIN, PLOT_H - 2.0 * MARGIN);
        let scale = (iw_max / spx).min(ih_max / spz) / 1.1;
        let (iw, ih) = (1.1 * spx * scale, 1.1 * spz * scale);
        let (width, height) = (iw + 2.0 * MARGIN + LEGEND_W, ih + TOP + MARGIN);
        let (half_x, half_z) = (0.5 * iw / scale, 0.5 * ih / scale);
        PlotBox {
            x0: cx - half_x,
            x1: cx + half_x,
            z0: cz - half_z,
            z1: cz + half_z,
            half_x,
            half_z,
            scale,
            iw,
            ih,
            width,
            height,
        }
    }

    /// SVG x of world x.
    fn sx(&self, x: f64) -> f64 {
        MARGIN + (x - self.x0) * self.scale
    }

    /// SVG y of world z (SVG y grows downwards).
    fn sy(&self, z: f64) -> f64 {
        self.height - MARGIN - (z - self.z0) * self.scale
    }

    /// The plot box, its grid lines with tick labels on both axes, and the axis titles.
    fn write_axes(&self, s: &mut String) {
        let (iw, ih, height) = (self.iw, self.ih, self.height);
        let _ = write!(
            s,
            r##"<rect x="{MARGIN}" y="{TOP}" width="{iw:.1}" height="{ih:.1}" fill="#fafafa" stroke="#888"/>"##
        );
        let step = tick_step(2.0 * self.half_x.max(self.half_z));
        let mut t = (self.x0 / step).ceil() * step;
        while t <= self.x1 + 1e-12 {
            let px = self.sx(t);
            let _ = write!(
                s,
                r##"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}" stroke="#ddd"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
                TOP,
                height - MARGIN,
                height - MARGIN + 16.0,
                fmt_tick(t, step)
            );
            t += step;
        }
        let mut t = (self.z0 / step).ceil() * step;
        while t <= self.z1 + 1e-12 {
            let py = self.sy(t);
            let _ = write!(
                s,
                r##"<line x1="{MARGIN}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                MARGIN + iw,
                MARGIN - 6.0,
                py + 4.0,
                fmt_tick(t, step)
            );
            t += step;
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">x (m)</text><text x="14" y="{:.1}" transform="rotate(-90 14 {:.1})" text-anchor="middle">z (m)</text>"#,
            MARGIN + iw / 2.0,
            height - 12.0,
            TOP + ih / 2.0,
            TOP + ih / 2.0
        );
    }

    fn write_polyline(&self, s: &mut String, pts: &[(f64, f64)], style: &str, class: &str) {
        let mut p = String::new();
        for &(x, z) in pts {
            let _ = write!(p, "{:.2},{:.2} ", self.sx(x), self.sy(z));
        }
        let _ = write!(
            s,
            r#"<polyline class="{class}" fill="none" {style} stroke-linejoin="round" stroke-linecap="round" points="{}"/>"#,
            p.trim_end()
        );
    }

    /// One line sample and name per `(name, style)`, right of the plot box.
    fn write_legend(&self, s: &mut String, legend: &[(&str, &str)]) {
        for (i, (name, style)) in legend.iter().enumerate() {
            let y = TOP + 10.0 + 20.0 * i as f64;
            let x = MARGIN + self.iw + 16.0;
            let _ = write!(
                s,
                r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" {style}/><text x="{:.1}" y="{:.1}">{name}</text>"#,
                x + 24.0,
                x + 30.0,
                y + 4.0
            );
        }
    }
}

fn fmt_tick(t: f64, step: f64) -> String {
    let digits = (-step.log10().floor()).max(0.0) as usize;
    // Avoid "-0.00" for a tick that is zero up to rounding.
    let t = if t.abs() < step * 1e-6 { 0.0 } else { t };
    format!("{t:.digits$}")
}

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

/// A horizontal turbo colour scale from `lo` to `hi` metres (the depth panel's colours).
fn depth_scale_svg(lo: f32, hi: f32, id: usize) -> String {
    let mut stops = String::new();
    for i in 0..=10 {
        let t = i as f32 / 10.0;
        let [r, g, b] = turbo(t);
        let _ = write!(
            stops,
            r##"<stop offset="{t:.1}" stop-color="#{r:02x}{g:02x}{b:02x}"/>"##
        );
    }
    format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="400" height="34" font-family="sans-serif" font-size="11"><defs><linearGradient id="turbo{id}">{stops}</linearGradient></defs><rect x="80" y="2" width="240" height="12" fill="url(#turbo{id})" stroke="#888"/><text x="74" y="12" text-anchor="end">{lo:.2} m</text><text x="326" y="12">{hi:.2} m</text><text x="200" y="28" text-anchor="middle">depth (black: no surface)</text></svg>"##
    )
}

/// The tracking and mapping threads over the run, one lane each (the `timeline` of
/// `metrics.json`): a bar per tracked frame and per mapping chunk, its label as a tooltip.
/// `None` without events.
pub fn timeline_svg(events: &[TimelineEvent]) -> Option<String> {
    let ok: Vec<&TimelineEvent> = events
        .iter()
        .filter(|e| e.start_ms.is_finite() && e.end_ms.is_finite() && e.end_ms >= e.start_ms)
        .collect();
    if ok.is_empty() {
        return None;
    }
    let t0 = ok.iter().map(|e| e.start_ms).fold(f64::MAX, f64::min);
    let t1 = ok.iter().map(|e| e.end_ms).fold(f64::MIN, f64::max);
    let span = (t1 - t0).max(1e-3);
    let (left, width, lane_h, top) = (90.0, 880.0, 26.0, 8.0);
    let lanes = ["tracking", "mapping"];
    let height = top + lane_h * lanes.len() as f64 + 40.0;
    let x = |t: f64| left + (t - t0) / span * width;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg class="timeline" xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{height:.0}" font-family="sans-serif" font-size="12">"#,
        left + width + 20.0
    );
    for (k, lane) in lanes.iter().enumerate() {
        let y = top + lane_h * k as f64;
        let colour = if k == 0 { EST_COLOUR } else { GT_COLOUR };
        let _ = write!(
            s,
            r##"<rect x="{left}" y="{y:.1}" width="{width}" height="{:.1}" fill="#f4f4f4"/><text x="{:.1}" y="{:.1}" text-anchor="end">{lane}</text>"##,
            lane_h - 6.0,
            left - 8.0,
            y + lane_h / 2.0
        );
        for e in ok.iter().filter(|e| e.thread == *lane) {
            let (a, b) = (x(e.start_ms), x(e.end_ms));
            let _ = write!(
                s,
                r#"<rect x="{a:.2}" y="{y:.1}" width="{:.2}" height="{:.1}" fill="{colour}" fill-opacity="0.75"><title>{}: {:.1}–{:.1} ms</title></rect>"#,
                (b - a).max(0.5),
                lane_h - 6.0,
                escape(&e.what),
                e.start_ms,
                e.end_ms
            );
        }
    }
    let axis_y = top + lane_h * lanes.len() as f64;
    let step = tick_step(span / 1000.0);
    let mut t = 0.0;
    while t <= span / 1000.0 + 1e-9 {
        let px = x(t0 + t * 1000.0);
        let _ = write!(
            s,
            r##"<line x1="{px:.1}" y1="{axis_y:.1}" x2="{px:.1}" y2="{:.1}" stroke="#888"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            axis_y + 5.0,
            axis_y + 18.0,
            fmt_tick(t, step)
        );
        t += step;
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">seconds since the Perceiver started (+{:.1} s)</text></svg>"#,
        left + width / 2.0,
        axis_y + 34.0,
        t0 / 1000.0
    );
    Some(s)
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
        gain = crate::perceiver::files::renders::ERROR_GAIN,
    );
}
