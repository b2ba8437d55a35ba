//! `report.html`: one self-contained page a person would rather read than `metrics.json` —
//! a top-down (x/z) SVG plot of the estimated trajectory against ground truth, the metrics
//! and per-component timing tables, and the keyframe renders (GT | render | depth).
//!
//! No scripts, styles or fonts from elsewhere: it must open from a copied folder offline.

use std::fmt::Write as _;
use std::path::PathBuf;

use super::outputs::{COMPONENTS, Metrics};
use crate::io::trajectory::Trajectory;

const PLOT_W: f64 = 640.0;
const PLOT_H: f64 = 480.0;
const MARGIN: f64 = 56.0;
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
/// from above: x to the right, z up, equal scale on both axes, in metres.
pub fn trajectory_svg(estimate: &Trajectory, gt: Option<&Trajectory>) -> String {
    let xz = |t: &Trajectory| -> Vec<(f64, f64)> {
        t.poses
            .iter()
            .map(|p| (p.translation.vector.x, p.translation.vector.z))
            .filter(|(x, z)| x.is_finite() && z.is_finite())
            .collect()
    };
    let est = xz(estimate);
    let reference = gt.map(xz);
    let all = est.iter().chain(reference.iter().flatten());
    let (mut x0, mut x1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, z) in all {
        (x0, x1, z0, z1) = (x0.min(x), x1.max(x), z0.min(z), z1.max(z));
    }
    if x0 > x1 {
        (x0, x1, z0, z1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Pad so a static or straight-line trajectory still gets a readable square of plot.
    let span = (x1 - x0).max(z1 - z0).max(0.01);
    let (cx, cz) = (0.5 * (x0 + x1), 0.5 * (z0 + z1));
    let (iw, ih) = (PLOT_W - 2.0 * MARGIN, PLOT_H - 2.0 * MARGIN);
    let scale = iw.min(ih) / (1.1 * span);
    let (hx, hz) = (0.5 * iw / scale, 0.5 * ih / scale);
    let (x0, x1, z0, z1) = (cx - hx, cx + hx, cz - hz, cz + hz);
    let sx = |x: f64| MARGIN + (x - x0) * scale;
    let sy = |z: f64| PLOT_H - MARGIN - (z - z0) * scale;

    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{PLOT_W}" height="{PLOT_H}" viewBox="0 0 {PLOT_W} {PLOT_H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(
        s,
        r##"<rect x="{MARGIN}" y="{MARGIN}" width="{iw}" height="{ih}" fill="#fafafa" stroke="#888"/>"##
    );
    let step = tick_step(2.0 * hx.max(hz));
    let mut t = (x0 / step).ceil() * step;
    while t <= x1 + 1e-12 {
        let px = sx(t);
        let _ = write!(
            s,
            r##"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}" stroke="#ddd"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            MARGIN,
            PLOT_H - MARGIN,
            PLOT_H - MARGIN + 16.0,
            fmt_tick(t, step)
        );
        t += step;
    }
    let mut t = (z0 / step).ceil() * step;
    while t <= z1 + 1e-12 {
        let py = sy(t);
        let _ = write!(
            s,
            r##"<line x1="{MARGIN}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            PLOT_W - MARGIN,
            MARGIN - 6.0,
            py + 4.0,
            fmt_tick(t, step)
        );
        t += step;
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">x (m)</text><text x="14" y="{:.1}" transform="rotate(-90 14 {:.1})" text-anchor="middle">z (m)</text>"#,
        PLOT_W / 2.0,
        PLOT_H - 12.0,
        PLOT_H / 2.0,
        PLOT_H / 2.0
    );
    let polyline = |s: &mut String, pts: &[(f64, f64)], colour: &str, class: &str| {
        let mut p = String::new();
        for &(x, z) in pts {
            let _ = write!(p, "{:.2},{:.2} ", sx(x), sy(z));
        }
        let _ = write!(
            s,
            r#"<polyline class="{class}" fill="none" stroke="{colour}" stroke-width="1.5" points="{}"/>"#,
            p.trim_end()
        );
    };
    let mut legend = vec![("estimate", EST_COLOUR)];
    if let Some(r) = &reference {
        polyline(&mut s, r, GT_COLOUR, "ground-truth");
        legend.push(("ground truth", GT_COLOUR));
    }
    polyline(&mut s, &est, EST_COLOUR, "estimate");
    for (i, (name, colour)) in legend.iter().enumerate() {
        let y = MARGIN + 16.0 + 18.0 * i as f64;
        let x = PLOT_W - MARGIN - 120.0;
        let _ = write!(
            s,
            r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{colour}" stroke-width="3"/><text x="{:.1}" y="{:.1}">{name}</text>"#,
            x + 24.0,
            x + 30.0,
            y + 4.0
        );
    }
    s.push_str("</svg>");
    s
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

/// The whole page.
pub fn report_html(
    estimate: &Trajectory,
    gt: Option<&Trajectory>,
    m: &Metrics,
    renders: &[PathBuf],
) -> String {
    let mut h = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>xgs run report</title>\
<style>body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;margin:1em 0}\
td,th{border:1px solid #ccc;padding:4px 10px;text-align:right}th{background:#eee}td:first-child{text-align:left}\
img{width:100%;max-width:1000px;display:block;margin:.5em 0;image-rendering:pixelated}.notes{color:#a40}</style></head><body>\n<h1>xgs run report</h1>\n",
    );
    if let Some(d) = &m.device {
        let _ = writeln!(h, "<p>Device: {}</p>", escape(d));
    }
    let _ = writeln!(
        h,
        "<h2>Trajectory (top-down, x/z)</h2>\n{}",
        trajectory_svg(estimate, gt)
    );
    if gt.is_none() {
        h.push_str("<p>No ground truth: the estimate alone is shown.</p>\n");
    }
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
        ("FPS", format!("{:.2}", m.fps)),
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
    h.push_str("<h2>Time per component</h2>\n<table><tr><th>Component</th><th>Total (ms)</th><th>Calls</th><th>Mean (ms)</th></tr>\n");
    let known = COMPONENTS.iter().map(|c| c.to_string());
    let extra = m
        .timings_ms
        .keys()
        .filter(|k| !COMPONENTS.contains(&k.as_str()))
        .cloned();
    for name in known.chain(extra) {
        let t = m.timings_ms.get(&name).copied().unwrap_or_default();
        let mean = if t.calls > 0 {
            t.total_ms / t.calls as f64
        } else {
            0.0
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{:.1}</td><td>{}</td><td>{mean:.3}</td></tr>",
            escape(&name),
            t.total_ms,
            t.calls
        );
    }
    h.push_str("</table>\n");
    if !renders.is_empty() {
        h.push_str("<h2>Keyframe renders (ground truth | render | depth)</h2>\n");
        for r in renders {
            // Forward slashes so the page works when the folder is opened on any system.
            let src = r.to_string_lossy().replace('\\', "/");
            let _ = writeln!(
                h,
                "<figure><img src=\"{0}\" alt=\"{0}\"><figcaption>{0}</figcaption></figure>",
                escape(&src)
            );
        }
    }
    h.push_str("</body></html>\n");
    h
}
