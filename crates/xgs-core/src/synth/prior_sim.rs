//! SIMULATED vision-foundation-model priors, for testing the prior pathway without a VFM: depth
//! from a sequence's sensor depth with a global scale error and per-pixel noise, poses from its
//! ground truth with the same scale error on translation plus noise. Nothing here predicts
//! anything; every folder written says so in `SIMULATED.txt`.
//!
//! The folder follows `io/prior.rs`: `depth/<rgb stem>.exr` (float32 metres; for MCAP the stem
//! is `io::mcap::frame_stem`, the colour stamp) and `poses.txt` (TUM, on the sequence's clock). Depth is simulated from the images as stored (the sequence
//! is opened without undistortion), because the reader remaps priors exactly as it remaps the
//! stored depth; simulating from undistorted depth would undistort twice.

use std::io::Cursor;
use std::path::Path;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use crate::depth::DepthImage;
use crate::io::frame::{Frame, Layout, Prior};
use crate::io::trajectory::Trajectory;
use crate::io::write_atomic;
use crate::io::{OpenOptions, open_sequence};
use crate::se3::Pose;
use crate::{Error, Result};

/// Name of the marker file in every simulated prior folder.
pub const MARKER: &str = "SIMULATED.txt";

/// How wrong the simulated "foundation model" is.
#[derive(Clone, Debug, PartialEq)]
pub struct SimPriorConfig {
    /// Global scale error of depth and translation (1 = metric).
    pub scale: f64,
    /// Relative per-pixel Gaussian depth noise (standard deviation of the factor `1 + ε`).
    pub noise: f64,
    /// Per-axis Gaussian translation noise, metres (added after scaling).
    pub pose_noise_m: f64,
    /// Per-axis Gaussian rotation noise, radians (rotation vector, applied in the camera frame).
    pub pose_noise_rad: f64,
    /// Seeds the noise.
    pub seed: u64,
}

impl Default for SimPriorConfig {
    fn default() -> Self {
        SimPriorConfig {
            scale: 1.05,
            noise: 0.02,
            pose_noise_m: 0.0,
            pose_noise_rad: 0.0,
            seed: 0,
        }
    }
}

impl SimPriorConfig {
    /// Errors ([`crate::Error::Config`]) on a non-finite or out-of-range value.
    pub fn validate(&self) -> Result<()> {
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(Error::Config(format!(
                "simulated prior: scale {} must be positive and finite",
                self.scale
            )));
        }
        for (name, v) in [
            ("noise", self.noise),
            ("pose_noise_m", self.pose_noise_m),
            ("pose_noise_rad", self.pose_noise_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Config(format!(
                    "simulated prior: {name} {v} must be finite and ≥ 0"
                )));
            }
        }
        Ok(())
    }
}

fn gauss(rng: &mut impl Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        sigma * rng.sample::<f64, _>(StandardNormal)
    } else {
        0.0
    }
}

/// The simulated prior of one frame: depth = sensor depth × scale × (1 + noise·N(0, 1)) (0 stays
/// 0; a factor driven below 0 by huge noise gives 0 = no prediction), pose = ground truth with
/// translation × scale + N(0, pose_noise_m) per axis and rotation perturbed by N(0,
/// pose_noise_rad) per axis. `None` when the frame has neither depth nor ground truth. Call
/// [`SimPriorConfig::validate`] first (the writer does).
pub fn simulate_prior(frame: &Frame, cfg: &SimPriorConfig, rng: &mut impl Rng) -> Option<Prior> {
    let depth = frame.depth.as_ref().map(|d| DepthImage {
        width: d.width,
        height: d.height,
        data: d
            .data
            .iter()
            .map(|&z| {
                if z > 0.0 {
                    let f = 1.0 + gauss(rng, cfg.noise);
                    ((z as f64) * cfg.scale * f).max(0.0) as f32
                } else {
                    0.0
                }
            })
            .collect(),
    });
    let pose = frame.gt_pose.map(|gt| {
        let mut t = gt.translation.vector * cfg.scale;
        t.iter_mut()
            .for_each(|v| *v += gauss(rng, cfg.pose_noise_m));
        let w = nalgebra::Vector3::from_fn(|_, _| gauss(rng, cfg.pose_noise_rad));
        let r = gt.rotation * nalgebra::UnitQuaternion::from_scaled_axis(w);
        Pose::from_parts(t.into(), r)
    });
    if depth.is_none() && pose.is_none() {
        return None;
    }
    Some(Prior {
        depth,
        confidence: None,
        pose,
    })
}

/// What [`write_simulated_prior`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct SimPriorSummary {
    /// Frames seen.
    pub frames: usize,
    /// Depth priors written.
    pub depth_maps: usize,
    /// Pose priors written.
    pub poses: usize,
}

/// Simulates priors for every frame of the sequence at `seq` and writes them to
/// `out_prior_dir` (created if needed), ready for `OpenOptions::prior_dir`.
pub fn write_simulated_prior(
    seq: &Path,
    out_prior_dir: &Path,
    cfg: &SimPriorConfig,
) -> Result<SimPriorSummary> {
    write_simulated_prior_with(seq, out_prior_dir, cfg, &OpenOptions::default())
}

/// [`write_simulated_prior`] over the frames `opts` selects (stride, frame limit, depth scale);
/// its undistortion, prior and semantic settings are overridden.
pub fn write_simulated_prior_with(
    seq: &Path,
    out_prior_dir: &Path,
    cfg: &SimPriorConfig,
    opts: &OpenOptions,
) -> Result<SimPriorSummary> {
    cfg.validate()?;
    let opts = OpenOptions {
        undistort: false,
        load_priors: false,
        load_semantics: false,
        ..opts.clone()
    };
    let frames = open_sequence(seq, &opts)?;
    let mcap = frames.layout() == Layout::Mcap;
    let depth_dir = out_prior_dir.join("depth");
    std::fs::create_dir_all(&depth_dir).map_err(|e| Error::io(&depth_dir, e))?;
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let mut poses = Trajectory::default();
    let mut summary = SimPriorSummary {
        frames: 0,
        depth_maps: 0,
        poses: 0,
    };
    for frame in frames {
        let frame = frame?;
        summary.frames += 1;
        let Some(prior) = simulate_prior(&frame, cfg, &mut rng) else {
            continue;
        };
        if let Some(d) = &prior.depth {
            let stem = if mcap {
                crate::io::mcap::frame_stem(frame.timestamp)
            } else {
                frame
                    .source
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .ok_or_else(|| Error::invalid(&frame.source, "RGB file has no name"))?
            };
            let path = depth_dir.join(format!("{stem}.exr"));
            write_atomic(&path, &exr_bytes(d, &path)?)?;
            summary.depth_maps += 1;
        }
        if let Some(p) = prior.pose {
            poses.stamps.push(frame.timestamp);
            poses.poses.push(p);
        }
    }
    summary.poses = poses.poses.len();
    if summary.depth_maps == 0 && summary.poses == 0 {
        return Err(Error::invalid(
            seq,
            "no frame has sensor depth or ground truth to simulate a prior from",
        ));
    }
    if summary.poses > 0 {
        poses.write_tum(&out_prior_dir.join("poses.txt"))?;
    }
    let note = format!(
        "SIMULATED PRIOR — not predicted by any vision foundation model.\n\
         Written by xgs (synth::prior_sim) from the sequence {}.\n\
         depth/<stem>.exr = sensor depth × scale × (1 + noise·N(0,1)), 0 = no prediction.\n\
         poses.txt = ground truth, translation × scale + N(0, pose_noise_m) per axis,\n\
         rotation perturbed by N(0, pose_noise_rad) per axis (camera frame).\n\
         scale = {}\nnoise = {}\npose_noise_m = {}\npose_noise_rad = {}\nseed = {}\n\
         frames = {}, depth maps = {}, poses = {}\n",
        seq.display(),
        cfg.scale,
        cfg.noise,
        cfg.pose_noise_m,
        cfg.pose_noise_rad,
        cfg.seed,
        summary.frames,
        summary.depth_maps,
        summary.poses
    );
    write_atomic(&out_prior_dir.join(MARKER), note.as_bytes())?;
    Ok(summary)
}

/// A one-channel (`Y`) float32 EXR of `d`, in memory.
pub fn exr_bytes(d: &DepthImage, path: &Path) -> Result<Vec<u8>> {
    use exr::prelude::{
        AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes, SmallVec,
        WritableImage,
    };
    let (w, h) = (d.width as usize, d.height as usize);
    if d.data.len() != w * h || w == 0 || h == 0 {
        return Err(Error::mismatch(
            path,
            format!("{} values for a {w}×{h} depth map", d.data.len()),
        ));
    }
    let ch = AnyChannel::new("Y", FlatSamples::F32(d.data.clone()));
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::default(),
        AnyChannels::sort(SmallVec::from_vec(vec![ch])),
    );
    let mut buf = Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut buf)
        .map_err(|e| Error::invalid(path, format!("EXR encoding: {e}")))?;
    Ok(buf.into_inner())
}

#[cfg(test)]
#[path = "prior_sim_tests.rs"]
mod tests;
