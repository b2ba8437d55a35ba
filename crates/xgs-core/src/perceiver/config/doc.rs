//! `xgs config`'s commented TOML: every knob with what it does, its unit and its range. The
//! table is checked against the config's keys by a test, so a new knob cannot go undocumented.

use super::slam::SlamConfig;

/// `(section.key, comment)`; the comment states the unit and the accepted range.
pub const KEY_DOCS: &[(&str, &str)] = &[
    (
        "mode",
        "what the sequence supplies for geometry: \"rgbd\" (sensor depth), \"rgb_prior\" (RGB + VFM depth/pose priors), \"rgb\" (RGB only)",
    ),
    (
        "color_refinement_iterations",
        "end-of-run color refinement, iterations (0 = off; MonoGS runs 26000 on Replica)",
    ),
    (
        "seed",
        "seed of every random choice (insertion subsets, older keyframes); any integer",
    ),
    (
        "parallel",
        "map on a second thread while tracking goes on (false: one thread; slower)",
    ),
    (
        "downscale",
        "shrink every frame by this integer factor before SLAM, 1..=16 (1 = full resolution)",
    ),
    (
        "tracking.method",
        "\"gauss_newton\" (dense RGB-D odometry against one render per frame, coarse to fine) or \"adam\" (Adam on the pose through the rasterizer, one render per iteration); mode rgb always tracks with adam",
    ),
    (
        "tracking.gn_levels",
        "gauss_newton: image pyramid levels, 1..=6 (fewer when the image is small)",
    ),
    (
        "tracking.gn_iterations",
        "gauss_newton: most steps per pyramid level, 1..=100 (a converged level stops early)",
    ),
    (
        "tracking.gn_passes",
        "gauss_newton: render-and-align passes per frame, 1..=8 (each after the first renders at the last pass's pose and aligns on the two finest levels)",
    ),
    (
        "tracking.gn_convergence",
        "gauss_newton: a step below this (metres + radians) ends its level, (0, 1]",
    ),
    (
        "tracking.photometric_sigma",
        "gauss_newton: σ of the photometric residual, intensity in (0, 1]",
    ),
    (
        "tracking.geometric_sigma",
        "gauss_newton: σ of the point-to-plane residual, metres, (0, 1]",
    ),
    (
        "tracking.max_point_distance",
        "gauss_newton: points farther apart than this are not associated, metres, (0, 10]",
    ),
    (
        "tracking.refine_iterations",
        "gauss_newton: Adam iterations after it (0 = none), 0..=10000",
    ),
    (
        "tracking.refine_stride",
        "gauss_newton: the refinement on every k-th pixel of every k-th row, 1..=8",
    ),
    (
        "tracking.iterations",
        "adam: iterations per frame, 1..=10000",
    ),
    (
        "tracking.lr_rotation",
        "Adam learning rate of the pose rotation, radians per step, (0, 1]",
    ),
    (
        "tracking.lr_translation",
        "Adam learning rate of the pose translation, metres per step, (0, 1]",
    ),
    (
        "tracking.convergence",
        "stop when the pose update falls below this (radians/metres), (0, 1]",
    ),
    (
        "tracking.rgb_weight",
        "weight of L1(color) in the RGB-D tracking loss, [0, 1]",
    ),
    (
        "tracking.depth_weight",
        "weight of L1(depth, metres) in the RGB-D tracking loss, [0, 1]",
    ),
    (
        "tracking.alpha_threshold",
        "only pixels whose rendered alpha exceeds this enter the loss, [0, 1]",
    ),
    (
        "tracking.prior_depth_weight",
        "weight of L1(prior depth) in rgb_prior mode, [0, 1] (paper: 0.05)",
    ),
    (
        "tracking.exposure",
        "optimise a per-frame affine exposure (a, b); true/false",
    ),
    (
        "tracking.stride",
        "track on every k-th pixel of every k-th row, 1..=8 (1 = every pixel, the paper's)",
    ),
    (
        "keyframes.window",
        "sliding window of keyframes mapped together, count, 1..=64 (paper: 8)",
    ),
    (
        "keyframes.overlap",
        "a new keyframe needs covisibility (IoU) with the last below this, [0, 1]",
    ),
    (
        "keyframes.cutoff",
        "window keyframes overlapping the new one at most this much are evicted first, [0, 1]",
    ),
    (
        "keyframes.translation_factor",
        "translation forcing a keyframe, fraction of the median depth, (0, 10]",
    ),
    (
        "keyframes.min_translation_factor",
        "translation below which low overlap alone makes no keyframe, fraction of the median depth, [0, translation_factor]",
    ),
    (
        "keyframes.min_interval",
        "frames since the last keyframe before a new one may be taken, count, 0..=1000",
    ),
    (
        "keyframes.protected",
        "newest keyframes never evicted (counting the new one), 1..=window",
    ),
    (
        "mapping.iterations",
        "optimisation iterations per keyframe, 1..=100000 (paper: 150)",
    ),
    (
        "mapping.initial_iterations",
        "iterations on the first keyframe, which starts the map, 1..=100000",
    ),
    (
        "mapping.semantic_iterations",
        "semantic-only iterations per keyframe, 0..=100000 (paper: 50)",
    ),
    (
        "mapping.random_older",
        "random older keyframes optimised with the window each iteration, count, 0..=64",
    ),
    (
        "mapping.position_lr_scale",
        "learning-rate factor of the Gaussian positions, (0, 10] (paper: 0.2)",
    ),
    (
        "mapping.insert_downsample",
        "insertion keeps every d-th pixel (stride) or 1/d² of them (random), 1..=16",
    ),
    (
        "mapping.insert_sampling",
        "how insertion thins pixels: \"stride\" or \"random\"",
    ),
    (
        "mapping.thin_alpha",
        "pixels whose rendered alpha is below this get new Gaussians, [0, 1]",
    ),
    (
        "mapping.insert_depth_error",
        "so do pixels whose depth error exceeds this fraction of the observed depth, (0, 10]",
    ),
    (
        "mapping.occluder_margin",
        "remove Gaussians this fraction in front of the observed depth, [0, 1) (paper: 0.1)",
    ),
    (
        "mapping.prune_opacity",
        "prune Gaussians whose opacity falls below this, [0, 1)",
    ),
    (
        "mapping.prune_max_scale",
        "prune Gaussians larger than this fraction of the scene extent, (0, 10]",
    ),
    (
        "mapping.isotropic_weight",
        "weight of the isotropic scale regulariser, [0, 1000]",
    ),
    (
        "mapping.mask_unobserved",
        "leave pixels an image does not observe (an undistorted frame's black borders) out of the mapping loss, true/false",
    ),
    (
        "mapping.refine_poses",
        "window bundle adjustment: refine window keyframe poses with the map (the first keyframe fixed), true/false",
    ),
    (
        "mapping.pose_lr_scale",
        "factor on the tracking learning rates for bundle adjustment's pose steps, (0, 10]",
    ),
    (
        "mapping.refine_exposure",
        "re-fit window keyframes' affine exposure against the optimised map (the first fixed), true/false",
    ),
    (
        "mapping.densify",
        "clone / split Gaussians where the screen-space gradient is high, once per keyframe, true/false",
    ),
    (
        "mapping.densify_grad_threshold",
        "mean NDC gradient norm that triggers densification (3DGS: 0.0002), (0, 1]",
    ),
    (
        "mapping.densify_scale_fraction",
        "split Gaussians larger than this fraction of the scene extent, clone smaller ones, (0, 1]",
    ),
    (
        "mapping.max_gaussians",
        "densification stops at this many Gaussians, 1..=100000000",
    ),
    (
        "schedule.max_lag",
        "with parallel: most mapping iterations the map a frame is tracked against may still owe; tracking waits for the rest (0 = only settled maps), 0..=100000",
    ),
    (
        "schedule.initial_lag",
        "with parallel: the same bound for the first keyframe's initial optimisation (0 = all of it before the second frame), 0..=100000",
    ),
    (
        "schedule.track_during_insertion",
        "with parallel: track against the map before a new keyframe while that keyframe is inserted, instead of waiting for it, true/false",
    ),
    (
        "schedule.target_fps",
        "with parallel: frame rate to keep: a keyframe gets the mapping iterations that fit in the frames since the last one at this rate (0 = off: mapping.iterations each), [0, 10000]",
    ),
    (
        "schedule.min_iterations",
        "with target_fps: fewest mapping iterations a keyframe gets, 1..=100000",
    ),
    (
        "output.renders",
        "keyframes rendered into renders/ (ground truth | render | depth), count, 0..=1000",
    ),
    (
        "output.checkpoint_every",
        "write a checkpoint every K keyframes (0 = never)",
    ),
    (
        "semantic.enabled",
        "distil semantics when the sequence has semantic inputs (semantic/ or --semantic-dir); false = off, like --no-semantics",
    ),
    (
        "semantic.codewords",
        "codebook size L (codewords shared by every Gaussian), 1..=128 (paper: 64)",
    ),
    (
        "semantic.decay",
        "EMA decay λ of the codebook's counts and sums, in [0, 1) (paper: 0.96)",
    ),
    (
        "semantic.temperature",
        "confidence temperature τ of p = softmax(−‖x − e‖/τ), > 0 (paper: 0.7)",
    ),
    (
        "semantic.min_confidence_factor",
        "γ·L: features whose top confidence is below γ = factor / L (default 1.5/L, half again the uniform 1/L) do not update the codebook, in [0, L]",
    ),
    (
        "semantic.dead_threshold",
        "δ: a codeword whose EMA count falls below it restarts from the reservoir, ≥ 0",
    ),
    (
        "semantic.reservoir",
        "recent features kept for dead-code restarts, rows, ≥ 1",
    ),
    (
        "semantic.vq_features",
        "at most this many features of a keyframe update the codebook, ≥ 1",
    ),
    (
        "semantic.stride",
        "grid stride s of the semantic supervision (s² fewer supervised pixels), 1..=16",
    ),
    (
        "semantic.cos_weight",
        "weight of the cosine term of the semantic loss, ≥ 0 (with l1_weight not both 0)",
    ),
    (
        "semantic.l1_weight",
        "weight of the L1 term of the semantic loss, ≥ 0",
    ),
    (
        "semantic.lr",
        "Adam learning rate of the semantic logits, > 0",
    ),
    (
        "semantic.workers",
        "threads building grid targets ahead of the optimiser, ≥ 1",
    ),
];

/// The comment of `key`, if documented.
pub fn doc(key: &str) -> Option<&'static str> {
    KEY_DOCS.iter().find(|(k, _)| *k == key).map(|(_, d)| *d)
}

impl SlamConfig {
    /// [`SlamConfig::to_toml_string`] with a `# comment` line above every key.
    pub fn to_commented_toml(&self) -> String {
        let mut out = String::from(
            "# xgs SLAM configuration (read by `xgs run --config FILE`). Unknown keys and values\n\
             # outside the stated ranges are errors. Lengths in metres, angles in radians.\n\n",
        );
        let mut section = String::new();
        for line in self.to_toml_string().lines() {
            let t = line.trim();
            if let Some(name) = t.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
                section = format!("{name}.");
            } else if let Some((key, _)) = t.split_once(" = ") {
                let full = format!("{section}{key}");
                if let Some(d) = doc(&full) {
                    out.push_str(&format!("# {d}\n"));
                }
            }
            out.push_str(line);
            out.push('\n');
        }
        out
    }
}
