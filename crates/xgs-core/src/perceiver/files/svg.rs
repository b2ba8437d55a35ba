//! The report's figures as inline SVG: the top-down trajectory plot, the tracking/mapping
//! timeline and the depth colour scale; and [`escape`], which their labels and the page's
//! text share.

use std::fmt::Write as _;

use super::metrics::TimelineEvent;
use super::renders::turbo;
use crate::io::trajectory::Trajectory;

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

const PLOT_W: f64 = 640.0;
const PLOT_H: f64 = 480.0;
const MARGIN: f64 = 56.0;
/// Above the plot box only the top tick label needs room.
const TOP: f64 = 12.0;
/// Room right of the plot for the legend.
const LEGEND_W: f64 = 120.0;
const EST_COLOUR: &str = "#d62728";
const GT_COLOUR: &str = "#1f77b4";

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

/// A horizontal turbo colour scale from `lo` to `hi` metres (the depth panel's colours).
pub(super) fn depth_scale_svg(lo: f32, hi: f32, id: usize) -> String {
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
