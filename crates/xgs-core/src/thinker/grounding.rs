//! 3D visual grounding evaluated on a synthetic scene (`xgs synth`), whose instance masks,
//! class table and camera path are the ground truth.
//!
//! For every class seen in the evaluated frames (those that are not keyframes), the class's
//! embedding (its row of the scene's feature table) is the prompt:
//! - pixel IoU: the relevance image thresholded at the prompt's δ vs the class's instance
//!   mask, summed over all evaluated frames (intersections and unions added, then divided);
//! - 3D precision/recall: Gaussians with relevance > δ vs the Gaussians of the class, a
//!   Gaussian's class being the majority vote of the ground-truth instance at its centre's
//!   pixel in every evaluated frame where its depth matches the ground truth (within
//!   [`DEPTH_MATCH`]); unseen Gaussians get no class and are left out of both.
//!
//! mIoU is the mean of the per-class IoUs. δ is fixed or, by default, calibrated per prompt
//! on the map's codebook ([`super::calibrate`]).
//!
//! The negatives of each prompt follow a [`Protocol`]: LangSplat's four canonical phrases
//! only, or (open-vocabulary benchmarks' closed set) those plus every other class of the
//! scene, so a prompt must beat its look-alikes ("globe" vs "ball") as well.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use xgs_raster::GpuContext;

use super::calibrate::Threshold;
use super::gpu::Thinker;
use super::prompt::Prompt;
use crate::camera::Intrinsics;
use crate::camera::to_gpu_camera;
use crate::io::npy::read_npy_f32;
use crate::io::trajectory::Trajectory;
use crate::map::MapData;
use crate::synth::NO_INSTANCE;
use crate::{Error, Result};

/// A Gaussian's centre votes for a pixel's instance when its depth is within this (metres)
/// plus 2 % of the ground truth.
pub const DEPTH_MATCH: f64 = 0.05;

/// One synthetic scene as the evaluation reads it.
pub struct Scene {
    pub dir: PathBuf,
    pub intrinsics: Intrinsics,
    pub trajectory: Trajectory,
    /// `rgb.txt` stems in order (frame i ↔ trajectory pose i).
    pub stems: Vec<String>,
    /// Class of each instance id.
    pub instance_classes: Vec<String>,
    /// Class → embedding (the feature table's row of its first instance).
    pub embeddings: BTreeMap<String, Vec<f32>>,
}

fn read_text(p: &Path) -> Result<String> {
    std::fs::read_to_string(p).map_err(|e| Error::io(p, e))
}

impl Scene {
    pub fn read(dir: &Path) -> Result<Scene> {
        #[derive(serde::Deserialize)]
        struct Cam {
            fx: f64,
            fy: f64,
            cx: f64,
            cy: f64,
            width: u32,
            height: u32,
        }
        let cp = dir.join("camera.toml");
        let c: Cam =
            toml::from_str(&read_text(&cp)?).map_err(|e| Error::corrupt(&cp, e.to_string()))?;
        let intrinsics = Intrinsics {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
            distortion: None,
        };
        let trajectory = Trajectory::read_tum(&dir.join("groundtruth.txt"))?;
        let rp = dir.join("rgb.txt");
        let stems: Vec<String> = read_text(&rp)?
            .lines()
            .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
            .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
            .collect();
        if stems.is_empty() || stems.len() != trajectory.len() {
            return Err(Error::mismatch(
                &rp,
                format!(
                    "{} frames, groundtruth.txt has {} poses",
                    stems.len(),
                    trajectory.len()
                ),
            ));
        }
        let jp = dir.join("semantic/classes.json");
        let v: serde_json::Value = serde_json::from_str(&read_text(&jp)?)
            .map_err(|e| Error::corrupt(&jp, e.to_string()))?;
        let instance_classes: Vec<String> = v
            .get("instances")
            .and_then(|a| serde_json::from_value(a.clone()).ok())
            .ok_or_else(|| Error::corrupt(&jp, "no \"instances\" list"))?;
        let fp = dir.join(format!("semantic/features/{}.npy", stems[0]));
        let (rows, dim, table) = read_npy_f32(&fp)?;
        if rows != instance_classes.len() {
            return Err(Error::mismatch(
                &fp,
                format!("{rows} rows for {} instances", instance_classes.len()),
            ));
        }
        let mut embeddings = BTreeMap::new();
        for (r, c) in instance_classes.iter().enumerate() {
            embeddings
                .entry(c.clone())
                .or_insert_with(|| table[r * dim..(r + 1) * dim].to_vec());
        }
        Ok(Scene {
            dir: dir.to_path_buf(),
            intrinsics,
            trajectory,
            stems,
            instance_classes,
            embeddings,
        })
    }

    pub fn instance_mask(&self, frame: usize) -> Result<Vec<u16>> {
        let p = self.dir.join(format!("instance/{}.png", self.stems[frame]));
        let img = image::open(&p).map_err(|e| Error::corrupt(&p, e.to_string()))?;
        let img = img.into_luma16();
        if img.width() != self.intrinsics.width || img.height() != self.intrinsics.height {
            return Err(Error::mismatch(
                &p,
                "instance mask size differs from camera.toml",
            ));
        }
        Ok(img.into_raw())
    }

    pub fn depth(&self, frame: usize) -> Result<Vec<f64>> {
        let p = self.dir.join(format!("depth/{}.png", self.stems[frame]));
        let img = image::open(&p).map_err(|e| Error::corrupt(&p, e.to_string()))?;
        Ok(img
            .into_luma16()
            .into_raw()
            .into_iter()
            .map(|d| f64::from(d) / crate::synth::DEPTH_SCALE)
            .collect())
    }
}

/// Reads a keyframe list: one frame index per line (first column), `#` comments.
pub fn read_keyframes(path: &Path) -> Result<Vec<usize>> {
    read_text(path)?
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let tok = l.split_whitespace().next().unwrap_or_default();
            tok.parse::<usize>()
                .map_err(|_| Error::corrupt(path, format!("'{tok}' is not a frame index")))
        })
        .collect()
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ClassResult {
    pub class: String,
    /// The prompt's relevance threshold δ.
    pub threshold: f32,
    pub iou: f64,
    pub precision: f64,
    pub recall: f64,
    pub gt_pixels: u64,
    pub gt_gaussians: usize,
    pub selected_gaussians: usize,
}

/// Which negatives each class prompt is contrasted with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// The canonical negatives only ("object", "things", "stuff", "texture": LangSplat).
    Canonical,
    /// The canonical negatives and the scene's other class names (the scene's vocabulary).
    #[default]
    Classes,
}

impl Protocol {
    /// The name `xgs eval grounding --protocol` takes and reports.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Canonical => "canonical",
            Protocol::Classes => "classes",
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GroundingReport {
    /// The negatives' protocol.
    pub protocol: Protocol,
    /// Negatives per prompt.
    pub negatives: usize,
    pub threshold: Threshold,
    pub frames: Vec<usize>,
    pub classes: Vec<ClassResult>,
    pub miou: f64,
    pub mean_precision: f64,
    pub mean_recall: f64,
}

/// Evaluates `map` on `scene` over `frames`, prompting with each class's embedding against
/// `negatives` (`K×D`, the canonical ones) and, under [`Protocol::Classes`], the scene's other
/// classes; each prompt's δ by `threshold`, for both pixels and Gaussians.
pub fn evaluate(
    gpu: &GpuContext,
    map: &MapData,
    scene: &Scene,
    frames: &[usize],
    negatives: &[f32],
    threshold: Threshold,
    protocol: Protocol,
) -> Result<GroundingReport> {
    check_frames(scene, frames)?;
    let mut thinker = Thinker::new(gpu, map)?;
    let truth = GroundTruth::read(map, scene, frames)?;
    let mut classes = Vec::new();
    let mut n_negatives = 0;
    for (class, emb) in &scene.embeddings {
        let seen = truth.pixels_of(class);
        if seen == 0 {
            continue;
        }
        let negs = prompt_negatives(scene, class, negatives, protocol);
        let prompt = Prompt::new(emb, &negs)?;
        n_negatives = prompt.num_negatives();
        let delta = thinker.threshold(&prompt, threshold)?;
        classes.push(truth.score(&mut thinker, &prompt, class, seen, delta)?);
    }
    let mean = |f: fn(&ClassResult) -> f64| {
        if classes.is_empty() {
            0.0
        } else {
            classes.iter().map(f).sum::<f64>() / classes.len() as f64
        }
    };
    Ok(GroundingReport {
        protocol,
        negatives: n_negatives,
        threshold,
        frames: frames.to_vec(),
        miou: mean(|c| c.iou),
        mean_precision: mean(|c| c.precision),
        mean_recall: mean(|c| c.recall),
        classes,
    })
}

/// Some frames, all in the scene.
fn check_frames(scene: &Scene, frames: &[usize]) -> Result<()> {
    if frames.is_empty() {
        return Err(Error::Config(
            "grounding: no frames to evaluate (all are keyframes?)".into(),
        ));
    }
    if let Some(&f) = frames.iter().find(|&&f| f >= scene.stems.len()) {
        return Err(Error::Config(format!(
            "grounding: frame {f} is past the scene's {} frames",
            scene.stems.len()
        )));
    }
    Ok(())
}

/// `class`'s negatives under `protocol`: the canonical `negatives`, then (for
/// [`Protocol::Classes`]) every other class's embedding.
fn prompt_negatives(scene: &Scene, class: &str, negatives: &[f32], protocol: Protocol) -> Vec<f32> {
    let mut negs = negatives.to_vec();
    if protocol == Protocol::Classes {
        for (other, e) in &scene.embeddings {
            if other != class {
                negs.extend_from_slice(e);
            }
        }
    }
    negs
}

/// What the evaluated frames are scored against.
struct GroundTruth<'a> {
    scene: &'a Scene,
    /// The frames' cameras, for the relevance images.
    cams: Vec<xgs_raster::Camera>,
    /// The frames' instance masks.
    masks: Vec<Vec<u16>>,
    /// Each Gaussian's class, by [`gaussian_classes`].
    labels: Vec<Option<String>>,
}

impl<'a> GroundTruth<'a> {
    fn read(map: &MapData, scene: &'a Scene, frames: &[usize]) -> Result<GroundTruth<'a>> {
        let cams = frames
            .iter()
            .map(|&f| to_gpu_camera(&scene.trajectory.poses[f], &scene.intrinsics, 0.01, 100.0))
            .collect();
        let masks: Vec<Vec<u16>> = frames
            .iter()
            .map(|&f| scene.instance_mask(f))
            .collect::<Result<_>>()?;
        let labels = gaussian_classes(map, scene, frames, &masks)?;
        Ok(GroundTruth {
            scene,
            cams,
            masks,
            labels,
        })
    }

    /// The class of instance `id` (`None` for the background and unknown ids).
    fn class_of(&self, id: u16) -> Option<&str> {
        (id != NO_INSTANCE)
            .then(|| {
                self.scene
                    .instance_classes
                    .get(id as usize)
                    .map(String::as_str)
            })
            .flatten()
    }

    /// Pixels of `class` over all frames.
    fn pixels_of(&self, class: &str) -> u64 {
        self.masks
            .iter()
            .flatten()
            .filter(|&&id| self.class_of(id) == Some(class))
            .count() as u64
    }

    /// `prompt` (for `class`, seen in `seen` pixels) against the masks and the Gaussians'
    /// classes.
    fn score(
        &self,
        thinker: &mut Thinker,
        prompt: &Prompt,
        class: &str,
        seen: u64,
        delta: f32,
    ) -> Result<ClassResult> {
        let (mut inter, mut union) = (0u64, 0u64);
        for (cam, mask) in self.cams.iter().zip(&self.masks) {
            let img = thinker.relevance_image(prompt, cam)?;
            for (r, &id) in img.relevance.iter().zip(mask) {
                let (p, g) = (*r > delta, self.class_of(id) == Some(class));
                inter += (p && g) as u64;
                union += (p || g) as u64;
            }
        }
        let rel = thinker.relevance(prompt)?;
        let (mut tp, mut sel, mut gt) = (0usize, 0usize, 0usize);
        for (r, l) in rel.iter().zip(&self.labels) {
            let Some(l) = l else { continue };
            let (p, g) = (*r > delta, l == class);
            tp += (p && g) as usize;
            sel += p as usize;
            gt += g as usize;
        }
        Ok(ClassResult {
            class: class.to_string(),
            threshold: delta,
            iou: if union > 0 {
                inter as f64 / union as f64
            } else {
                0.0
            },
            precision: if sel > 0 { tp as f64 / sel as f64 } else { 0.0 },
            recall: if gt > 0 { tp as f64 / gt as f64 } else { 0.0 },
            gt_pixels: seen,
            gt_gaussians: gt,
            selected_gaussians: sel,
        })
    }
}

/// Each Gaussian's ground-truth class by majority vote over the frames (module docs).
fn gaussian_classes(
    map: &MapData,
    scene: &Scene,
    frames: &[usize],
    masks: &[Vec<u16>],
) -> Result<Vec<Option<String>>> {
    let k = &scene.intrinsics;
    let mut votes: Vec<BTreeMap<u16, u32>> = vec![BTreeMap::new(); map.gaussians.len()];
    for (&f, mask) in frames.iter().zip(masks) {
        let depth = scene.depth(f)?;
        let world_to_cam = scene.trajectory.poses[f].inverse();
        for (i, m) in map.gaussians.means.iter().enumerate() {
            let p = world_to_cam
                * nalgebra::Point3::new(f64::from(m[0]), f64::from(m[1]), f64::from(m[2]));
            if p.z <= 1e-3 {
                continue;
            }
            // Integer pixel centres (the synthetic renderer's convention).
            let u = (k.fx * p.x / p.z + k.cx).round();
            let v = (k.fy * p.y / p.z + k.cy).round();
            if u < 0.0 || v < 0.0 || u >= f64::from(k.width) || v >= f64::from(k.height) {
                continue;
            }
            let px = v as usize * k.width as usize + u as usize;
            let z = depth[px];
            if z > 0.0 && (p.z - z).abs() <= DEPTH_MATCH + 0.02 * z && mask[px] != NO_INSTANCE {
                *votes[i].entry(mask[px]).or_default() += 1;
            }
        }
    }
    Ok(votes
        .into_iter()
        .map(|v| {
            v.into_iter()
                .max_by_key(|&(id, n)| (n, std::cmp::Reverse(id)))
                .and_then(|(id, _)| scene.instance_classes.get(id as usize).cloned())
        })
        .collect())
}
