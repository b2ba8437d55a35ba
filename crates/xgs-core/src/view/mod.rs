//! The splat viewer's side in Rust: what the WebGL2 viewer (`viewer/*.js`, embedded here) is
//! given to draw, in which bytes, and the HTML that hosts it.
//!
//! A [`ViewScene`] is a map made ready for a browser: its Gaussians quantised into chunks
//! ([`encode_chunk`]: 16-bit positions, 8-bit log-scales, rotation, opacity, DC colour, top
//! codeword and relevance, about 19 bytes a Gaussian) and a small JSON [`SceneMeta`]
//! (trajectories, keyframes, camera, class names); `perceiver::files::view_source` makes one from a run
//! folder, a map folder or a PLY. The report embeds both in its page
//! ([`embedded_viewer_html`], base64, offline); `xgs view` serves them over HTTP
//! ([`server_page_html`] fetches the chunks with a progress bar, and follows a live run over
//! Server-Sent Events). The viewer projects each Gaussian the way `shaders/project.wgsl` does
//! (EWA with the frustum clamp and the 0.3 px² dilation, the same alpha clamp and cut-offs)
//! and blends the depth-sorted splats back to front, which is the rasterizer's front-to-back
//! sum in the other order; so its image of a keyframe's view is xgs's render of it up to
//! quantisation (the browser test holds it to ≥ 25 dB PSNR).

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;
use xgs_raster::{Gaussians, SH_C0};

use crate::camera::Intrinsics;
use crate::io::trajectory::Trajectory;
use crate::map::MapData;
use crate::se3::Pose;
use crate::{Error, Result};

#[cfg(test)]
mod tests;

/// The viewer: WebGL2 renderer, sort worker, controls and UI, one self-contained script made
/// of the plain scripts in `viewer/`, joined in this order (scene.js first: the others use its
/// constants as they load) inside one strict function. Their top-level functions see one
/// another by name, and only what it returns, `XGSViewer`, reaches the page's globals.
pub const VIEWER_JS: &str = concat!(
    "var XGSViewer = (function () {\n'use strict';\n\n",
    include_str!("viewer/scene.js"),
    "\n",
    include_str!("viewer/camera.js"),
    "\n",
    include_str!("viewer/render.js"),
    "\n",
    include_str!("viewer/ui.js"),
    "\nreturn { embedded: embedded, served: served, decodeChunk: decodeChunk, depthSort: depthSort };\n})();\n",
);

/// Gaussians per chunk: a progress bar moves in steps of this many, and a 1M map is 16
/// requests.
pub const CHUNK_GAUSSIANS: usize = 65_536;
/// The report embeds at most this many Gaussians…
pub const REPORT_MAX_GAUSSIANS: usize = 500_000;
/// …and at most this many bytes of map (base64 included), so the page stays openable.
pub const REPORT_MAX_BYTES: usize = 30_000_000;

/// Magic of a chunk, then its version.
const MAGIC: &[u8; 4] = b"XGV1";
/// Bytes before the per-Gaussian arrays (magic, count, flags, bounds; a multiple of 4).
const HEADER_BYTES: usize = 48;
/// Chunk flag: one top-codeword byte per Gaussian follows the colours.
const FLAG_CODES: u32 = 1;
/// Chunk flag: one relevance byte per Gaussian follows (after the codes, if any).
const FLAG_RELEVANCE: u32 = 2;
/// Code byte of a Gaussian without semantics (or never supervised).
pub const NO_CODE: u8 = 255;

/// A camera pose for the page: camera-to-world, `[tx, ty, tz, qx, qy, qz, qw]` (TUM order).
pub type PoseRow = [f64; 7];

/// One keyframe for "jump to keyframe N".
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KeyframeMeta {
    /// Frame index in the sequence.
    pub frame: usize,
    /// Camera-to-world.
    pub pose: PoseRow,
}

/// The pinhole the viewer uses at a keyframe (the run's, after `downscale`), in the
/// rasterizer's convention: pixel `n`'s centre at `n + 0.5`, so the principal point is the
/// OpenCV one plus half a pixel (as [`crate::camera::to_gpu_camera`] moves it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CameraMeta {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Focal length x (pixels).
    pub fx: f64,
    /// Focal length y (pixels).
    pub fy: f64,
    /// Principal point x (pixels from the left edge).
    pub cx: f64,
    /// Principal point y (pixels from the top edge).
    pub cy: f64,
}

impl From<&Intrinsics> for CameraMeta {
    fn from(k: &Intrinsics) -> Self {
        CameraMeta {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx + 0.5,
            cy: k.cy + 0.5,
        }
    }
}

/// Everything but the Gaussians: what the page reads first.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SceneMeta {
    /// What is shown (a path or "live run").
    pub title: String,
    /// Gaussians drawn (after subsampling).
    pub gaussians: usize,
    /// Gaussians in the map.
    pub total: usize,
    /// Number of chunks the Gaussians come in.
    pub chunks: usize,
    /// Changes whenever the Gaussians change (live runs); the page re-fetches then.
    pub version: u64,
    /// Estimated trajectory, every frame.
    pub trajectory: Vec<PoseRow>,
    /// Ground truth, when known.
    pub ground_truth: Vec<PoseRow>,
    /// Keyframes, in order.
    pub keyframes: Vec<KeyframeMeta>,
    /// The run's camera, when known: keyframe views then use its field of view.
    pub camera: Option<CameraMeta>,
    /// Semantic codewords in the map (0: no semantic colour mode).
    pub codewords: usize,
    /// Class names of the sequence, when it has them (the semantic legend).
    pub classes: Vec<String>,
    /// The class nearest each codeword (index into `classes`), when both are known.
    pub codeword_class: Vec<usize>,
    /// Whether the chunks carry an `xgs query` relevance per Gaussian.
    pub relevance: bool,
    /// The page follows a run (Server-Sent Events at `events`).
    pub live: bool,
    /// The run this page follows has finished.
    pub done: bool,
    /// What a reader must know (e.g. "subsampled: 500000 of 2000000 Gaussians").
    pub notes: Vec<String>,
}

/// A map ready for the viewer.
#[derive(Clone, Debug, Default)]
pub struct ViewScene {
    /// The page's JSON.
    pub meta: SceneMeta,
    /// The quantised Gaussians, [`CHUNK_GAUSSIANS`] per chunk.
    pub chunks: Vec<Vec<u8>>,
}

/// A pose as a [`PoseRow`].
pub fn pose_row(p: &Pose) -> PoseRow {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

/// Rows of every pose of `t`.
pub fn trajectory_rows(t: &Trajectory) -> Vec<PoseRow> {
    t.poses.iter().map(pose_row).collect()
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

fn finite_gaussian(g: &Gaussians, i: usize) -> bool {
    let k = g.sh_coeffs();
    g.means[i].iter().all(|v| v.is_finite())
        && g.quats[i].iter().all(|v| v.is_finite())
        && g.quats[i].iter().any(|&v| v != 0.0)
        && g.log_scales[i].iter().all(|v| v.is_finite())
        && g.opacity_logits[i].is_finite()
        && g.sh[i * k].iter().all(|v| v.is_finite())
}

/// Gaussians the viewer can draw: finite, and not so transparent that the rasterizer culls
/// them (opacity below 1/255).
fn drawable(g: &Gaussians, i: usize) -> bool {
    finite_gaussian(g, i)
        && sigmoid(g.opacity_logits[i]) >= xgs_raster::kernels::layout::ALPHA_MIN as f32
}

/// The indices of at most `max` drawable Gaussians of `g`, ascending: all of them when they
/// fit, else those of largest opacity × size² (size: the geometric mean of the axis scales), a
/// Gaussian's weight in an image, so a subsampled map keeps what is seen most.
pub fn subsample(g: &Gaussians, max: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..g.len()).filter(|&i| drawable(g, i)).collect();
    if idx.len() > max {
        let score = |i: usize| {
            let s = g.log_scales[i];
            sigmoid(g.opacity_logits[i]) * (2.0 * (s[0] + s[1] + s[2]) / 3.0).exp()
        };
        idx.select_nth_unstable_by(max, |&a, &b| score(b).total_cmp(&score(a)));
        idx.truncate(max);
        idx.sort_unstable();
    }
    idx
}

/// Bytes one Gaussian takes in a chunk.
pub fn bytes_per_gaussian(codes: bool, relevance: bool) -> usize {
    6 + 3 + 4 + 1 + 3 + usize::from(codes) + usize::from(relevance)
}

/// The top codeword of Gaussian `i` (argmax of its logits), [`NO_CODE`] without semantics
/// or when the codebook is larger than a byte can name.
fn top_code(g: &Gaussians, i: usize) -> u8 {
    let c = g.channels as usize;
    if c == 0 || c > NO_CODE as usize {
        return NO_CODE;
    }
    let row = &g.features[i * c..(i + 1) * c];
    let mut best = (0usize, f32::NEG_INFINITY);
    for (j, &v) in row.iter().enumerate() {
        if v > best.1 {
            best = (j, v);
        }
    }
    if best.1.is_finite() {
        best.0 as u8
    } else {
        NO_CODE
    }
}

fn q8(v: f32, lo: f32, hi: f32) -> u8 {
    let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.0 };
    (t.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// One chunk of Gaussians `idx` of `g`, with `relevance` (per Gaussian of `g`, 0..1) when
/// given. Layout (little-endian): `XGV1`, count u32, flags u32, position min f32×3, max f32×3,
/// log-scale min f32, max f32, 4 bytes padding; then per Gaussian, array by array: position
/// u16×3 (in the box), log-scale u8×3 (in the range), rotation u8×4 (w x y z, unit, w ≥ 0,
/// `(q + 1)·127.5`), opacity u8 (sigmoid × 255), colour u8×3 (the DC term as the rasterizer
/// turns it into RGB, clamped to 0..1), then the top codeword u8 and the relevance u8 if
/// flagged. Each chunk carries its own bounds, so a live map's chunks decode independently.
pub fn encode_chunk(g: &Gaussians, idx: &[usize], relevance: Option<&[f32]>) -> Vec<u8> {
    let codes = g.channels > 0 && g.channels as usize <= NO_CODE as usize;
    let n = idx.len();
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    let (mut slo, mut shi) = (f32::MAX, f32::MIN);
    for &i in idx {
        for a in 0..3 {
            lo[a] = lo[a].min(g.means[i][a]);
            hi[a] = hi[a].max(g.means[i][a]);
            slo = slo.min(g.log_scales[i][a]);
            shi = shi.max(g.log_scales[i][a]);
        }
    }
    if n == 0 {
        (lo, hi, slo, shi) = ([0.0; 3], [0.0; 3], 0.0, 0.0);
    }
    // Scales more than e^-14 below the largest draw nothing a viewer can see: spend the 8 bits
    // on the range that matters.
    slo = slo.max(shi - 14.0);
    let mut flags = 0;
    if codes {
        flags |= FLAG_CODES;
    }
    if relevance.is_some() {
        flags |= FLAG_RELEVANCE;
    }
    let mut b =
        Vec::with_capacity(HEADER_BYTES + n * bytes_per_gaussian(codes, relevance.is_some()));
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&(n as u32).to_le_bytes());
    b.extend_from_slice(&flags.to_le_bytes());
    for v in lo.iter().chain(&hi).chain([&slo, &shi]) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.resize(HEADER_BYTES, 0);
    for &i in idx {
        for a in 0..3 {
            let (l, h) = (lo[a], hi[a]);
            let t = if h > l {
                (g.means[i][a] - l) / (h - l)
            } else {
                0.0
            };
            let q = (t.clamp(0.0, 1.0) * 65535.0).round() as u16;
            b.extend_from_slice(&q.to_le_bytes());
        }
    }
    for &i in idx {
        for a in 0..3 {
            b.push(q8(g.log_scales[i][a], slo, shi));
        }
    }
    for &i in idx {
        let q = g.quats[i];
        let norm = q.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-30);
        // q and -q are the same rotation: keep w ≥ 0 so w's byte never wastes its sign.
        let s = if q[0] < 0.0 { -1.0 / norm } else { 1.0 / norm };
        for v in q {
            b.push((((v * s) + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8);
        }
    }
    for &i in idx {
        b.push((sigmoid(g.opacity_logits[i]) * 255.0).round() as u8);
    }
    let k = g.sh_coeffs();
    for &i in idx {
        for c in g.sh[i * k] {
            b.push(q8(SH_C0 * c + 0.5, 0.0, 1.0));
        }
    }
    if codes {
        for &i in idx {
            b.push(top_code(g, i));
        }
    }
    if let Some(r) = relevance {
        for &i in idx {
            b.push(q8(r.get(i).copied().unwrap_or(0.0), 0.0, 1.0));
        }
    }
    b
}

/// One decoded Gaussian (tests, and any Rust reader of the chunks).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decoded {
    /// Centre.
    pub mean: [f32; 3],
    /// Natural log of the axis scales.
    pub log_scale: [f32; 3],
    /// Unit rotation, `w x y z`.
    pub quat: [f32; 4],
    /// Opacity in 0..1.
    pub opacity: f32,
    /// RGB in 0..1.
    pub rgb: [f32; 3],
    /// Top codeword, [`NO_CODE`] if none.
    pub code: u8,
    /// Relevance in 0..1 (0 when the chunk has none).
    pub relevance: f32,
}

/// Decodes a chunk of [`encode_chunk`] the way `viewer/scene.js` does; `what` names it in errors.
pub fn decode_chunk(b: &[u8], what: &Path) -> Result<Vec<Decoded>> {
    let bad = |d: &str| Error::corrupt(what, d.to_string());
    if b.len() < HEADER_BYTES || &b[..4] != MAGIC {
        return Err(bad("not a viewer chunk (no XGV1 header)"));
    }
    let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes"));
    let f32_at = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes"));
    let n = u32_at(4) as usize;
    let flags = u32_at(8);
    let (codes, rel) = (flags & FLAG_CODES != 0, flags & FLAG_RELEVANCE != 0);
    if b.len() != HEADER_BYTES + n * bytes_per_gaussian(codes, rel) {
        return Err(bad("length does not match the count"));
    }
    let lo = [f32_at(12), f32_at(16), f32_at(20)];
    let hi = [f32_at(24), f32_at(28), f32_at(32)];
    let (slo, shi) = (f32_at(36), f32_at(40));
    let pos = HEADER_BYTES;
    let scale = pos + 6 * n;
    let rot = scale + 3 * n;
    let opa = rot + 4 * n;
    let col = opa + n;
    let code = col + 3 * n;
    let relv = code + if codes { n } else { 0 };
    Ok((0..n)
        .map(|i| {
            let p = |a: usize| {
                let o = pos + 6 * i + 2 * a;
                let q = u16::from_le_bytes([b[o], b[o + 1]]) as f32 / 65535.0;
                lo[a] + q * (hi[a] - lo[a])
            };
            let s = |a: usize| slo + b[scale + 3 * i + a] as f32 / 255.0 * (shi - slo);
            let r = |a: usize| b[rot + 4 * i + a] as f32 / 127.5 - 1.0;
            let qn = (0..4).map(|a| r(a) * r(a)).sum::<f32>().sqrt().max(1e-30);
            Decoded {
                mean: [p(0), p(1), p(2)],
                log_scale: [s(0), s(1), s(2)],
                quat: [r(0) / qn, r(1) / qn, r(2) / qn, r(3) / qn],
                opacity: b[opa + i] as f32 / 255.0,
                rgb: [0, 1, 2].map(|a| b[col + 3 * i + a] as f32 / 255.0),
                code: if codes { b[code + i] } else { NO_CODE },
                relevance: if rel { b[relv + i] as f32 / 255.0 } else { 0.0 },
            }
        })
        .collect())
}

/// The chunks of Gaussians `idx` of `g`.
pub fn encode_chunks(g: &Gaussians, idx: &[usize], relevance: Option<&[f32]>) -> Vec<Vec<u8>> {
    idx.chunks(CHUNK_GAUSSIANS)
        .map(|c| encode_chunk(g, c, relevance))
        .collect()
}

/// What goes with a map into a [`ViewScene`] besides its Gaussians.
#[derive(Clone, Debug, Default)]
pub struct SceneParts {
    /// The page title.
    pub title: String,
    /// Estimated trajectory.
    pub trajectory: Option<Trajectory>,
    /// Ground truth.
    pub ground_truth: Option<Trajectory>,
    /// Keyframes: frame and camera-to-world pose.
    pub keyframes: Vec<(usize, Pose)>,
    /// The run's camera.
    pub camera: Option<CameraMeta>,
    /// Class names (semantic legend).
    pub classes: Vec<String>,
    /// Per Gaussian of the map, `xgs query`'s relevance.
    pub relevance: Option<Vec<f32>>,
    /// At most this many Gaussians (`usize::MAX`: all).
    pub max_gaussians: usize,
}

/// Makes `map` ready for the viewer, subsampled to `parts.max_gaussians` (the count stated in
/// the notes).
pub fn build_scene(map: &MapData, parts: SceneParts) -> ViewScene {
    let g = &map.gaussians;
    let idx = subsample(g, parts.max_gaussians);
    let relevance = parts.relevance.filter(|r| r.len() == g.len());
    let chunks = encode_chunks(g, &idx, relevance.as_deref());
    let mut notes = Vec::new();
    let drawable = (0..g.len()).filter(|&i| drawable(g, i)).count();
    if idx.len() < drawable {
        notes.push(format!(
            "subsampled: the {} Gaussians of largest opacity × size² of {} drawable",
            idx.len(),
            drawable
        ));
    }
    if g.sh_degree > 0 {
        notes.push(format!(
            "colours are the SH degree-0 term (the map has degree {}: no view-dependent colour)",
            g.sh_degree
        ));
    }
    let codewords = if g.channels as usize <= NO_CODE as usize {
        g.channels as usize
    } else {
        0
    };
    let meta = SceneMeta {
        title: parts.title,
        gaussians: idx.len(),
        total: g.len(),
        chunks: chunks.len(),
        version: 0,
        trajectory: parts
            .trajectory
            .as_ref()
            .map(trajectory_rows)
            .unwrap_or_default(),
        ground_truth: parts
            .ground_truth
            .as_ref()
            .map(trajectory_rows)
            .unwrap_or_default(),
        keyframes: parts
            .keyframes
            .iter()
            .map(|(frame, p)| KeyframeMeta {
                frame: *frame,
                pose: pose_row(p),
            })
            .collect(),
        camera: parts.camera,
        codewords,
        codeword_class: codeword_classes(map, &parts.classes),
        classes: parts.classes,
        relevance: relevance.is_some(),
        live: false,
        done: true,
        notes,
    };
    ViewScene { meta, chunks }
}

/// The class nearest each codeword: by cosine between codebook rows and class-name
/// embeddings is what a legend would want, but the map holds no class embeddings; so only
/// codebooks with one codeword per class (the synthetic scenes' distillation) get a legend.
fn codeword_classes(map: &MapData, classes: &[String]) -> Vec<usize> {
    match &map.semantic {
        Some(_) if !classes.is_empty() && map.gaussians.channels as usize == classes.len() => {
            (0..classes.len()).collect()
        }
        _ => Vec::new(),
    }
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        s.push(A[(n >> 18) as usize & 63] as char);
        s.push(A[(n >> 12) as usize & 63] as char);
        s.push(if c.len() > 1 {
            A[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        s.push(if c.len() > 2 {
            A[n as usize & 63] as char
        } else {
            '='
        });
    }
    s
}

/// Text safe in HTML content.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JSON safe inside a `<script>` element (no `</script>` can end it early).
fn script_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v)
        .unwrap_or_else(|_| "null".into())
        .replace("</", "<\\/")
        .replace("<!--", "<\\!--")
}

/// The most Gaussians a report embeds: [`REPORT_MAX_GAUSSIANS`], fewer when their bytes
/// (base64) would pass [`REPORT_MAX_BYTES`].
pub fn report_cap(map: &MapData) -> usize {
    let per = bytes_per_gaussian(map.gaussians.channels > 0, false) * 4 / 3 + 1;
    REPORT_MAX_GAUSSIANS.min(REPORT_MAX_BYTES / per)
}

/// The viewer as a section of another page (the report): its own `<div>`, the scene as
/// base64 and JSON, and the script. Opens offline: nothing is fetched. `#xgs-view=1` in the
/// page's address shows the viewer alone, filling the window (see `viewer/ui.js` for the other
/// address parameters).
pub fn embedded_viewer_html(scene: &ViewScene) -> String {
    let mut h = String::new();
    h.push_str("<div class=\"xgs-viewer\" id=\"xgs-viewer\"></div>\n");
    let _ = writeln!(
        h,
        "<script type=\"application/json\" id=\"xgs-viewer-meta\">{}</script>",
        script_json(&scene.meta)
    );
    for c in &scene.chunks {
        let _ = writeln!(
            h,
            "<script type=\"application/octet-stream\" class=\"xgs-viewer-chunk\">{}</script>",
            base64(c)
        );
    }
    let _ = writeln!(h, "<script>\n{VIEWER_JS}\n</script>");
    h.push_str(
        "<script>XGSViewer.embedded(document.getElementById('xgs-viewer'), \
JSON.parse(document.getElementById('xgs-viewer-meta').textContent), \
Array.from(document.querySelectorAll('script.xgs-viewer-chunk')).map(function (s) { return s.textContent; }));</script>\n",
    );
    h
}

/// The page `xgs view` serves: the viewer filling the window, reading the scene from the
/// server (`/_xgs/meta.json`, `/_xgs/chunk/N`, and `/_xgs/events` when live).
pub fn server_page_html(title: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>xgs view: {}</title>\
<meta name=\"viewport\" content=\"width=device-width\">\
<style>html,body{{margin:0;height:100%;overflow:hidden;background:#111;font-family:sans-serif}}\
#xgs-viewer{{position:absolute;inset:0}}</style></head><body>\
<div class=\"xgs-viewer\" id=\"xgs-viewer\"></div>\n<script>\n{VIEWER_JS}\n</script>\n\
<script>XGSViewer.served(document.getElementById('xgs-viewer'), '/_xgs/');</script>\n</body></html>\n",
        escape(title)
    )
}

/// A page holding only the viewer and its scene (Python's `xgs.view`; a notebook shows it in
/// an iframe): self-contained and offline, as the report.
pub fn standalone_html(scene: &ViewScene) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; worker-src blob:\">\
<title>xgs view: {}</title><style>html,body{{margin:0;height:100%;overflow:hidden;background:#111;font-family:sans-serif}}\
.xgs-viewer{{position:absolute;inset:0}}</style></head><body>\n{}</body></html>\n",
        escape(&scene.meta.title),
        embedded_viewer_html(scene)
    )
}
