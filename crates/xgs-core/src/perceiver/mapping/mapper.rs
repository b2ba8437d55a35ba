//! Mapping: per new keyframe, grow and prune the map on the CPU, then optimise it on the GPU
//! over the keyframe window (plus a few random older keyframes), and publish frozen snapshots
//! for tracking: one right after insertion (tracking need not wait for the optimisation),
//! more while it optimises, one when it is done.
//!
//! Map edits (occluder/opacity/size pruning, insertion where the map is thin) happen once per
//! keyframe on a host copy — a few megabytes, negligible next to the 150 iterations that
//! follow. Each iteration optimises one keyframe: every other iteration the newest (its new
//! Gaussians need the most work), in between the others in turn, so a window of 8 + 2 costs
//! 150 renders rather than MonoGS's 1500.
//!
//! This file holds the mapper's state and what every step shares (installing an edited map on
//! the GPU, rendering it, publishing a snapshot); each step's `impl Mapper` lives beside it
//! (`keyframe`, `edit`, `optimise`, `semantics`) so that it reads on its own, while the state
//! stays in one place because every step touches it.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::StdRng;
use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
use xgs_raster::optim::{Optimizer, PoseVariable, Target};
use xgs_raster::{Gaussians, GpuContext, GpuGaussians, RenderOptions, RenderOutput, Renderer};

use super::snapshot::{MapSnapshot, gpu_camera};
use crate::camera::Intrinsics;
use crate::depth::DepthImage;
use crate::error::Source;
use crate::perceiver::config::SlamConfig;
use crate::perceiver::files::metrics::Metrics;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::keyframes::KeyframeWindow;
use crate::perceiver::frame::prepared_frame::{loss_weights, unit_rgb};
use crate::se3::Pose;
use crate::{Error, Result};

/// The depth assumed for unseen pixels in RGB-only mode before the map says otherwise (MonoGS's
/// monocular initialisation also starts from a constant depth).
pub(super) const RGB_ONLY_INITIAL_DEPTH: f32 = 2.0;

/// What mapping keeps of a keyframe (on the host: older keyframes stay optimisable).
#[derive(Clone, Debug)]
pub struct StoredKeyframe {
    pub frame: usize,
    pub stamp: f64,
    /// Camera-to-world.
    pub pose: Pose,
    pub rgb: image::RgbImage,
    /// Geometry depth of the mode (sensor / prior), `None` in RGB-only mode.
    pub depth: Option<DepthImage>,
    pub exposure: Exposure,
    /// Touched counts of the tracker's render, for the window's first covisibility test.
    pub touched: Vec<u32>,
    /// Named in errors.
    pub source: Source,
    /// The keyframe's semantic input (the semantic phase's targets and codebook update).
    pub semantic: Option<crate::io::frame::SemanticInput>,
    /// Pixels the image observes ([`crate::io::Frame::observed`]); `None`: all.
    pub observed: Option<Arc<[bool]>>,
}

impl StoredKeyframe {
    pub(super) fn target_data(&self) -> (Vec<[f32; 3]>, Vec<f32>) {
        let rgb = unit_rgb(&self.rgb)
            .into_iter()
            .map(|c| self.exposure.correct(c))
            .collect();
        let depth = match &self.depth {
            Some(d) => d.data.clone(),
            None => vec![0.0; (self.rgb.width() * self.rgb.height()) as usize],
        };
        (rgb, depth)
    }
}

pub struct Mapper {
    pub(super) gpu: GpuContext,
    pub(super) cfg: SlamConfig,
    pub(super) intrinsics: Intrinsics,
    /// What mapping takes from the tracking configuration, fixed at the start.
    pub(super) terms: TrackingTerms,
    /// The map on the GPU and what optimises and renders it.
    pub(super) gpu_map: GpuMap,
    pub(super) window: KeyframeWindow,
    pub(super) keyframes: BTreeMap<usize, StoredKeyframe>,
    /// How much optimisation is owed, and what an iteration costs.
    pub(super) budget: Budget,
    /// Window bundle adjustment's pose variables.
    pub(super) ba: BundleAdjustment,
    /// Semantic distillation (`None` when `semantic.enabled` is off).
    pub semantic: Option<crate::perceiver::semantic::phase::SemanticPhase>,
    /// Counters and timers for the metrics.
    pub stats: MapperStats,
    pub(super) rng: StdRng,
    /// Scene size for the oversized-Gaussian test, fixed at the first keyframe.
    pub(super) extent: Option<f64>,
}

/// The tracking settings the mapping loss and bundle adjustment share with tracking.
pub(super) struct TrackingTerms {
    /// L1 colour everywhere, L1 depth where the depth is valid, weighted as tracking weighs them.
    pub(super) loss: LossRgbdConfig,
    /// Tracking's translation learning rate and its rotation-to-translation ratio.
    pub(super) lr_translation: f64,
    pub(super) rotation_ratio: f64,
    /// Exposure compensation is on.
    pub(super) exposure: bool,
}

impl TrackingTerms {
    fn new(cfg: &SlamConfig) -> TrackingTerms {
        let t = &cfg.tracking;
        let (lambda_rgb, lambda_depth) = loss_weights(t, cfg.mode);
        TrackingTerms {
            loss: LossRgbdConfig {
                lambda_rgb,
                lambda_depth,
                alpha_threshold: 0.0,
                rgb_uses_depth_mask: false,
            },
            lr_translation: t.lr_translation,
            rotation_ratio: t.lr_rotation / t.lr_translation,
            exposure: t.exposure,
        }
    }
}

/// The map on the GPU, its optimiser and the keyframes' uploaded targets.
pub(super) struct GpuMap {
    pub(super) gaussians: Option<GpuGaussians>,
    pub(super) opt: Option<Optimizer>,
    /// Renders with readback (insertion masks, touched counts), outside the optimiser's
    /// GPU-driven renderer.
    pub(super) renderer: Renderer,
    pub(super) targets: HashMap<usize, Target>,
    /// Increases with every map edit.
    pub(super) version: u64,
}

/// The optimisation owed and what it costs.
#[derive(Default)]
pub(super) struct Budget {
    /// The optimisation the newest keyframe still owes (see [`Mapper::begin_keyframe`]).
    pub(super) work: Option<Work>,
    /// Wall milliseconds of one mapping iteration, a running mean (`schedule.target_fps`
    /// budgets from it).
    pub(super) iteration_ms: Option<f64>,
    /// The mapper runs on its own thread beside tracking, where `schedule.target_fps`
    /// applies ([`Mapper::run_beside_tracking`]).
    pub(super) beside_tracking: bool,
}

/// Window bundle adjustment (`mapping.refine_poses`): the pose variable of every window
/// keyframe but the run's first (it fixes the gauge), made when the keyframe is first
/// optimised and dropped when it leaves the window.
#[derive(Default)]
pub(super) struct BundleAdjustment {
    pub(super) poses: HashMap<usize, PoseVariable>,
}

/// What mapping counts and times.
pub struct MapperStats {
    pub timings: Metrics,
    pub gaussians_inserted: usize,
    pub gaussians_pruned: usize,
    /// Gaussians added by clone / split (a split's parent counts as pruned).
    pub gaussians_densified: usize,
    /// Mapping iterations run so far (all keyframes).
    pub iterations_done: u64,
    /// Start and end of every optimisation chunk, milliseconds since `epoch` (the metrics'
    /// timeline).
    pub timeline: Vec<crate::perceiver::files::metrics::TimelineEvent>,
    /// The clock the timeline counts from (the Perceiver shares it).
    pub epoch: Instant,
}

/// The pending optimisation of the newest keyframe: which keyframes the schedule alternates
/// over and how many iterations are left.
pub(super) struct Work {
    pub(super) newest: usize,
    pub(super) others: Vec<usize>,
    /// Random older keyframes whose targets are dropped once the work is done.
    pub(super) older: Vec<usize>,
    pub(super) remaining: u32,
    /// Iterations already run (the schedule's position).
    pub(super) done: u32,
}

impl Mapper {
    pub fn new(gpu: &GpuContext, intrinsics: &Intrinsics, cfg: &SlamConfig) -> Mapper {
        let semantic = cfg.semantic.enabled.then(|| {
            crate::perceiver::semantic::phase::SemanticPhase::new(
                gpu,
                &cfg.semantic,
                cfg.mapping.semantic_iterations,
                (intrinsics.width, intrinsics.height),
                cfg.seed,
            )
        });
        Mapper {
            gpu: gpu.clone(),
            cfg: cfg.clone(),
            intrinsics: *intrinsics,
            terms: TrackingTerms::new(cfg),
            gpu_map: GpuMap {
                gaussians: None,
                opt: None,
                renderer: Renderer::new(gpu),
                targets: HashMap::new(),
                version: 0,
            },
            window: KeyframeWindow::new(&cfg.keyframes),
            keyframes: BTreeMap::new(),
            budget: Budget::default(),
            ba: BundleAdjustment::default(),
            semantic,
            stats: MapperStats {
                timings: Metrics::default(),
                gaussians_inserted: 0,
                gaussians_pruned: 0,
                gaussians_densified: 0,
                iterations_done: 0,
                timeline: Vec::new(),
                epoch: Instant::now(),
            },
            rng: StdRng::seed_from_u64(cfg.seed),
            extent: None,
        }
    }

    /// Restores the state of a checkpoint: the map, the window (touched counts included),
    /// the keyframes whose images the caller re-read from the sequence and the semantic state
    /// (the window's keyframes supervise again, the codebook keeps its EMA state).
    pub fn restore(
        &mut self,
        map: &Gaussians,
        window: KeyframeWindow,
        keyframes: Vec<StoredKeyframe>,
        semantic: Option<&crate::perceiver::semantic::phase::SemanticState>,
    ) -> Result<Arc<MapSnapshot>> {
        self.window = window;
        for kf in keyframes {
            self.keyframes.insert(kf.frame, kf);
        }
        self.extent = self.keyframes.values().next().map(|k| self.extent_from(k));
        // The logits travel beside the geometry, never as its feature channels.
        let geometry = Gaussians {
            channels: 0,
            features: Vec::new(),
            ..map.clone()
        };
        self.install(&geometry)?;
        if let (Some(s), Some(state)) = (&mut self.semantic, semantic) {
            s.restore(state)?;
            for k in self.window.keyframes() {
                if let Some(kf) = self.keyframes.get(&k.frame)
                    && let Some(input) = &kf.semantic
                {
                    s.observe(k.frame, input, &kf.source.to_string(), false)?;
                }
            }
        }
        self.snapshot()
    }

    /// The mapping loss of this mode: L1 colour everywhere, L1 depth where the depth is valid.
    pub fn loss_config(&self) -> LossRgbdConfig {
        self.terms.loss
    }

    pub fn len(&self) -> usize {
        self.gpu_map
            .gaussians
            .as_ref()
            .map_or(0, |g| g.len as usize)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn keyframes(&self) -> &BTreeMap<usize, StoredKeyframe> {
        &self.keyframes
    }

    pub(super) fn extent_from(&self, kf: &StoredKeyframe) -> f64 {
        let median = kf
            .depth
            .as_ref()
            .and_then(|d| {
                let mut v: Vec<f32> = d.data.iter().copied().filter(|z| *z > 0.0).collect();
                if v.is_empty() {
                    return None;
                }
                let mid = v.len() / 2;
                let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
                Some(*m as f64)
            })
            .unwrap_or(RGB_ONLY_INITIAL_DEPTH as f64);
        2.0 * median
    }

    pub(super) fn camera(&self, pose: &Pose) -> xgs_raster::Camera {
        gpu_camera(pose, &self.intrinsics)
    }

    /// Renders the current map from `pose` with every output read back.
    pub(super) fn render_at(&mut self, pose: &Pose, touched: bool) -> Result<Option<RenderOutput>> {
        let cam = self.camera(pose);
        let Some(g) = &self.gpu_map.gaussians else {
            return Ok(None);
        };
        let opts = RenderOptions {
            count_touched: touched,
            ..Default::default()
        };
        Ok(Some(self.gpu_map.renderer.render(g, &cam, &opts)?))
    }

    pub(super) fn download(&self) -> Result<Gaussians> {
        match &self.gpu_map.gaussians {
            Some(g) => Ok(g.download(&self.gpu)?),
            None => Ok(Gaussians::default()),
        }
    }

    /// Marks the mapper as running on its own thread beside tracking: from then on
    /// `schedule.target_fps` sizes each keyframe's budget. Inline (`--sequential`, or a
    /// caller driving the mapper itself) every keyframe gets `mapping.iterations`, the
    /// accuracy reference the overlapped schedule is measured against.
    pub fn run_beside_tracking(&mut self) {
        self.budget.beside_tracking = true;
    }

    /// The current map on the host.
    pub fn gaussians(&self) -> Result<Gaussians> {
        self.download()
    }

    pub(super) fn install(&mut self, g: &Gaussians) -> Result<()> {
        self.gpu_map.version += 1;
        if g.is_empty() {
            self.gpu_map.gaussians = None;
            return Ok(());
        }
        let gpu_g = GpuGaussians::upload(&self.gpu, g)?;
        let newest = self
            .window
            .newest()
            .map(|k| k.pose)
            .unwrap_or_else(Pose::identity);
        let cam = self.camera(&newest);
        let opts = RenderOptions::default();
        match &mut self.gpu_map.opt {
            None => {
                let mut o = Optimizer::new(&self.gpu, &gpu_g, &cam, &opts)?;
                o.set_isotropic_weight(self.cfg.mapping.isotropic_weight as f32);
                o.set_collect_densify_stats(self.cfg.mapping.densify);
                self.gpu_map.opt = Some(o);
            }
            Some(o) => o.resize(&gpu_g, &cam, &opts)?,
        }
        self.gpu_map.gaussians = Some(gpu_g);
        Ok(())
    }

    pub fn gpu(&self) -> &GpuContext {
        &self.gpu
    }

    /// The current geometry on the GPU (semantic renders for evaluation).
    pub fn gpu_map(&self) -> Option<&GpuGaussians> {
        self.gpu_map.gaussians.as_ref()
    }

    /// A frozen copy of the map and the window for tracking (made on the GPU).
    pub fn snapshot(&self) -> Result<Arc<MapSnapshot>> {
        let g = self
            .gpu_map
            .gaussians
            .as_ref()
            .ok_or_else(|| Error::Invariant("snapshot of an empty map".into()))?;
        if self.window.is_empty() {
            return Err(Error::Invariant("snapshot without keyframes".into()));
        }
        Ok(Arc::new(MapSnapshot {
            gaussians: g.duplicate(&self.gpu),
            version: self.gpu_map.version,
            window: self.window.clone(),
            semantic: self.semantic.as_ref().and_then(|s| s.state(g.len as usize)),
        }))
    }

    /// Renders the map from any camera-to-world `pose` (evaluation of non-keyframes).
    pub fn render_pose(&mut self, pose: &Pose) -> Result<Option<RenderOutput>> {
        self.render_at(pose, false)
    }

    /// Renders keyframe `frame` from its pose (evaluation, `renders/`).
    pub fn render_keyframe(&mut self, frame: usize) -> Result<Option<RenderOutput>> {
        let pose = match self.keyframes.get(&frame) {
            Some(k) => k.pose,
            None => return Ok(None),
        };
        self.render_at(&pose, false)
    }
}
