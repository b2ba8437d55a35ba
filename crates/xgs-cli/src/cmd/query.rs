//! `xgs query`: text grounding in a semantic map from a prompt embedding. Writes the selected
//! Gaussians (PLY subset + indices), relevance heatmaps over views and the match's box.

use std::path::{Path, PathBuf};

use anyhow::Context;
use xgs_core::io::npy::write_npy_f32;
use xgs_core::io::write_atomic;
use xgs_core::map::{MapData, read_map, write_ply};
use xgs_core::thinker::prompt::read_embeddings;
use xgs_core::thinker::select::{Selection, heatmap_overlay, orbit_cameras, subset};
use xgs_core::thinker::{Prompt, Thinker, Threshold};
use xgs_raster::{Camera, GpuContext};

#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    #[command(flatten)]
    pub gpu: crate::cmd::GpuArgs,
    /// Map folder (map.json, map.ply, codebook.npy) with semantics.
    pub map: PathBuf,
    /// Prompt embedding: .npy, 1-D (D) or 1×D, float32/float64, from the map's encoder.
    #[arg(long)]
    pub embedding: PathBuf,
    /// Negative phrases' embeddings (.npy, K×D), from the map's encoder. Default:
    /// MAP/negatives.npy, which a run writes when its semantic input has
    /// semantic/negatives.npy (`xgs synth` writes one) and `python -m xgs.thinker negatives
    /// MAP` writes with a text encoder.
    #[arg(long)]
    pub negatives: Option<PathBuf>,
    /// Relevance threshold δ of the Gaussian mask and the heatmaps' outline: `calibrated`
    /// (the prompt's own, from the map's codebook: midway between the best-matching codeword
    /// and the nearest other concept, at least 0.5) or a number in [0, 1).
    #[arg(long, default_value = "calibrated")]
    pub threshold: Threshold,
    /// Output folder (default: MAP/query).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A view for a heatmap (JSON: viewmat (world-to-camera 4×4), K (3×3), width, height —
    /// the format `xgs bench raster --save-scene` writes). Repeatable; default: --views views
    /// around the match.
    #[arg(long)]
    pub camera: Vec<PathBuf>,
    /// Number of automatic views around the match.
    #[arg(long, default_value_t = 4, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u8).range(0..=64), usize::from))]
    pub views: usize,
    #[arg(long, default_value_t = 320, value_parser = super::values::at_least_1::<u32>)]
    pub width: u32,
    #[arg(long, default_value_t = 240, value_parser = super::values::at_least_1::<u32>)]
    pub height: u32,
}

fn read_camera(path: &Path) -> anyhow::Result<Camera> {
    #[derive(serde::Deserialize)]
    struct J {
        viewmat: [[f32; 4]; 4],
        #[serde(rename = "K")]
        k: [[f32; 3]; 3],
        width: u32,
        height: u32,
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let j: J = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a camera JSON", path.display()))?;
    let v = &j.viewmat;
    let ok = v
        .iter()
        .flatten()
        .chain(j.k.iter().flatten())
        .all(|x| x.is_finite());
    anyhow::ensure!(
        ok && j.k[0][0] > 0.0
            && j.k[1][1] > 0.0
            && (1..=16384).contains(&j.width)
            && (1..=16384).contains(&j.height),
        "{}: camera needs finite values, fx, fy > 0 and a size of 1..=16384",
        path.display()
    );
    Ok(Camera {
        rotation: [
            [v[0][0], v[0][1], v[0][2]],
            [v[1][0], v[1][1], v[1][2]],
            [v[2][0], v[2][1], v[2][2]],
        ],
        translation: [v[0][3], v[1][3], v[2][3]],
        fx: j.k[0][0],
        fy: j.k[1][1],
        cx: j.k[0][2],
        cy: j.k[1][2],
        width: j.width,
        height: j.height,
        near: 0.01,
        far: 1000.0,
    })
}

fn png(path: &Path, w: u32, h: u32, rgb: Vec<u8>) -> anyhow::Result<()> {
    let img = image::RgbImage::from_raw(w, h, rgb).context("heatmap size")?;
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)?;
    write_atomic(path, &buf.into_inner())?;
    Ok(())
}

pub fn run(a: &QueryArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    let map = read_map(&a.map)?;
    let inputs = QueryInputs::read(a, &map)?;
    let gpu = GpuContext::new(adapter)?;
    let mut thinker = Thinker::new(&gpu, &map)?;
    let relevance = thinker.relevance(&inputs.prompt)?;
    let delta = thinker.threshold(&inputs.prompt, a.threshold)?;
    let sel = Selection::new(&map.gaussians, &relevance, delta);
    let out = a.out.clone().unwrap_or_else(|| a.map.join("query"));
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    write_npy_f32(&out.join("relevance.npy"), &relevance, relevance.len(), 1)?;
    write_ply(&out.join("selected.ply"), &subset(&map, &sel.indices))?;
    let cams = if inputs.cameras.is_empty() {
        views_around(&map, &sel, a)
    } else {
        inputs.cameras
    };
    let views = write_heatmaps(&mut thinker, &inputs.prompt, &cams, &out, delta)?;
    write_match(a, &out, &inputs.negatives, &sel, views)?;
    println!(
        "{} of {} Gaussians above δ = {} (max relevance {:.3}); {} heatmap(s); wrote {}",
        sel.count,
        map.gaussians.len(),
        delta,
        sel.max_relevance,
        cams.len(),
        out.join("match.json").display()
    );
    if let (Some(c), Some(lo), Some(hi)) = (sel.centroid, sel.box_min, sel.box_max) {
        println!("centroid {c:?}, box {lo:?} .. {hi:?}");
    }
    Ok(())
}

/// What the query reads besides the map, all checked before the GPU opens.
struct QueryInputs {
    prompt: Prompt,
    /// Where the negatives came from (named in match.json).
    negatives: PathBuf,
    /// The views given with --camera (none: views around the match).
    cameras: Vec<Camera>,
}

impl QueryInputs {
    fn read(a: &QueryArgs, map: &MapData) -> anyhow::Result<QueryInputs> {
        let dim = map.semantic.as_ref().map(|s| s.dim).with_context(|| {
            format!(
                "{}: the map has no semantics (no codebook)",
                a.map.display()
            )
        })?;
        let (rows, d, pos) = read_embeddings(&a.embedding)?;
        anyhow::ensure!(
            rows == 1,
            "{}: {rows} embeddings; give one prompt",
            a.embedding.display()
        );
        anyhow::ensure!(
            d == dim,
            "{}: {d}-dimensional, the map's codebook is {dim}-dimensional",
            a.embedding.display()
        );
        let neg_path = a
            .negatives
            .clone()
            .unwrap_or_else(|| a.map.join("negatives.npy"));
        if a.negatives.is_none() && !neg_path.exists() {
            anyhow::bail!(
                "no negatives: {} does not exist. A run writes it when its semantic input has semantic/negatives.npy (the embeddings of \"object\", \"things\", \"stuff\", \"texture\" from the features' encoder); otherwise write it with `python -m xgs.thinker negatives {}` (MiniLM; --encoder openclip for CLIP maps) or pass --negatives FILE.npy",
                neg_path.display(),
                a.map.display()
            );
        }
        let (_, nd, neg) = read_embeddings(&neg_path)?;
        anyhow::ensure!(
            nd == dim,
            "{}: {nd}-dimensional, the map is {dim}-dimensional",
            neg_path.display()
        );
        let cameras: Vec<Camera> = a
            .camera
            .iter()
            .map(|p| read_camera(p))
            .collect::<anyhow::Result<_>>()?;
        Ok(QueryInputs {
            prompt: Prompt::new(&pos, &neg)?,
            negatives: neg_path,
            cameras,
        })
    }
}

/// --views cameras orbiting the match (or, with nothing selected, the map's mean).
fn views_around(map: &MapData, sel: &Selection, a: &QueryArgs) -> Vec<Camera> {
    let g = &map.gaussians;
    let (center, extent) = match (sel.centroid, sel.box_min, sel.box_max) {
        (Some(c), Some(lo), Some(hi)) => (c, (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f32::max)),
        _ => {
            let n = g.len().max(1) as f32;
            let c = (0..3)
                .map(|k| g.means.iter().map(|m| m[k]).sum::<f32>() / n)
                .collect::<Vec<_>>();
            ([c[0], c[1], c[2]], 2.0)
        }
    };
    orbit_cameras(center, (1.5 * extent).max(0.5), a.views, a.width, a.height)
}

/// Writes one relevance heatmap per camera into `out`; returns their entries of match.json.
fn write_heatmaps(
    thinker: &mut Thinker,
    prompt: &Prompt,
    cams: &[Camera],
    out: &Path,
    threshold: f32,
) -> anyhow::Result<Vec<serde_json::Value>> {
    let mut views = Vec::new();
    for (k, cam) in cams.iter().enumerate() {
        let img = thinker.relevance_image(prompt, cam)?;
        let name = format!("heatmap_{k:02}.png");
        png(
            &out.join(&name),
            img.width,
            img.height,
            heatmap_overlay(&img),
        )?;
        let covered = img.alpha.iter().filter(|&&a| a >= 0.5).count().max(1);
        let hot = img.relevance.iter().filter(|&&r| r > threshold).count();
        views.push(serde_json::json!({
            "file": name,
            "world_to_camera_rotation": cam.rotation,
            "world_to_camera_translation": cam.translation,
            "fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy,
            "width": cam.width, "height": cam.height,
            "pixels_above_threshold": hot,
            "fraction_of_covered": hot as f64 / covered as f64,
        }));
    }
    Ok(views)
}

/// Writes match.json, last: a folder with match.json is complete.
fn write_match(
    a: &QueryArgs,
    out: &Path,
    negatives: &Path,
    sel: &Selection,
    views: Vec<serde_json::Value>,
) -> anyhow::Result<()> {
    let json = serde_json::json!({
        "map": a.map,
        "embedding": a.embedding,
        "negatives": negatives,
        "tau": xgs_core::thinker::DEFAULT_TAU,
        // "calibrated" or the fixed δ asked for; the selection holds the δ used.
        "threshold": a.threshold,
        "selection": sel,
        "selected_ply": "selected.ply",
        "relevance": "relevance.npy",
        "views": views,
    });
    write_atomic(
        &out.join("match.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    Ok(())
}
