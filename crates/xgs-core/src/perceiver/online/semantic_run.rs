//! The semantic side of a run's outputs: the mIoU of decoded rendered features against
//! ground-truth classes on frames that are not keyframes, and the semantic panels of
//! `renders/` (class colours with known classes, else a 3-component PCA of the features).

use std::path::{Path, PathBuf};

use crate::Result;
use crate::camera::Intrinsics;
use crate::io::frame::SemanticInput;
use crate::io::trajectory::Trajectory;
use crate::perceiver::mapping::mapper::Mapper;
use crate::perceiver::mapping::snapshot::gpu_camera;
use crate::perceiver::semantic::eval::{
    ClassList, IouCounts, argmax_classes, class_colour, pca_colours, write_panel,
};

/// Evaluation frames kept from a run: every 3rd frame that is not a keyframe, up to 12.
pub fn wanted(index: usize, kept: usize) -> bool {
    index % 3 == 1 && kept < 12
}

/// Stride of semantic renders for outputs: full resolution unless `P·D` exceeds 16M floats.
fn output_stride(k: &Intrinsics, dim: usize) -> u32 {
    let mut s = 1u32;
    while (k.width / s) as usize * (k.height / s) as usize * dim > 16 << 20 && s < 8 {
        s *= 2;
    }
    s
}

/// mIoU over `eval` (trajectory index, semantic input) and semantic panels of `panel_frames`
/// (keyframe indices) written into `out/renders/`.
pub fn semantic_outputs(
    mapper: &mut Mapper,
    out: &Path,
    intrinsics: &Intrinsics,
    trajectory: &Trajectory,
    eval: &[(usize, SemanticInput)],
    classes: Option<&ClassList>,
    panel_frames: &[usize],
) -> Result<(Option<f64>, Vec<PathBuf>)> {
    let panel_poses: Vec<(usize, crate::se3::Pose)> = panel_frames
        .iter()
        .filter_map(|f| mapper.keyframes().get(f).map(|k| (*f, k.pose)))
        .collect();
    let Some(map) = mapper.gpu_map().map(|g| g.duplicate(mapper.gpu())) else {
        return Ok((None, Vec::new()));
    };
    let Some(sem) = mapper.semantic.as_mut().filter(|s| s.active()) else {
        return Ok((None, Vec::new()));
    };
    let Some(mut renders) = sem.feature_renders(&map)? else {
        return Ok((None, Vec::new()));
    };
    // Class embeddings from the first region table that covers every class.
    let emb = classes.and_then(|c| eval.iter().find_map(|(_, i)| c.embeddings(i)));
    let mut counts = IouCounts::default();
    if let (Some(c), Some((dim, table))) = (classes, &emb) {
        let of = c.class_of_region();
        for (idx, input) in eval {
            let SemanticInput::Regions {
                width,
                height,
                region_ids,
                ..
            } = input
            else {
                continue;
            };
            let Some(pose) = trajectory.poses.get(*idx) else {
                continue;
            };
            let cam = gpu_camera(pose, intrinsics);
            let (w, h, f) = renders.render(&cam, 1)?;
            let pred = argmax_classes(&f, table, *dim);
            let truth: Vec<Option<usize>> = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .map(|(x, y)| {
                    let rx = (x as u64 * *width as u64 / w as u64) as u32;
                    let ry = (y as u64 * *height as u64 / h as u64) as u32;
                    let id = region_ids[(ry * width + rx) as usize];
                    (id != SemanticInput::BACKGROUND)
                        .then(|| of.get(id as usize).copied())
                        .flatten()
                })
                .collect();
            counts.add(&pred, &truth, c.classes.len());
        }
    }
    let mut panels = Vec::new();
    for (f, pose) in panel_poses {
        let cam = gpu_camera(&pose, intrinsics);
        let dim = emb.as_ref().map_or(0, |e| e.0).max(1);
        let s = output_stride(intrinsics, dim.max(64));
        let (w, h, feats) = renders.render(&cam, s)?;
        let d = feats.len() / (w * h).max(1) as usize;
        let colours = match &emb {
            Some((dim, table)) => argmax_classes(&feats, table, *dim)
                .into_iter()
                .map(class_colour)
                .collect(),
            None => pca_colours(&feats, d),
        };
        let rel = PathBuf::from("renders").join(format!("kf_{f:05}_semantic.png"));
        write_panel(&out.join(&rel), w, h, &colours)?;
        panels.push(rel);
    }
    Ok((counts.miou(), panels))
}
