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

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::StdRng;
use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
use xgs_raster::optim::{LearningRates, Optimizer, PoseVariable, Target};
use xgs_raster::{Gaussians, GpuContext, GpuGaussians, RenderOptions, RenderOutput, Renderer};

use crate::camera::Intrinsics;
use crate::depth::DepthImage;
use crate::error::Source;
use crate::perceiver::config::SlamConfig;
use crate::perceiver::files::metrics::Metrics;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::keyframes::{Keyframe, KeyframeWindow};
use crate::perceiver::frame::prepared_frame::{loss_weights, unit_rgb};
use crate::perceiver::mapping::insert::{
    InsertInput, back_project, centre_depths, compact, occluder_mask, prune_mask,
};
use crate::perceiver::mapping::snapshot::{MapSnapshot, gpu_camera};
use crate::se3::Pose;
use crate::{Error, Result};

/// The depth assumed for unseen pixels in RGB-only mode before the map says otherwise (MonoGS's
/// monocular initialisation also starts from a constant depth).
const RGB_ONLY_INITIAL_DEPTH: f32 = 2.0;

/// Base learning rate of Gaussian positions (metres per step) before `position_lr_scale`.
const POSITION_LR: f32 = 1.6e-3;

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
    fn target_data(&self) -> (Vec<[f32; 3]>, Vec<f32>) {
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
    gpu: GpuContext,
    cfg: SlamConfig,
    intrinsics: Intrinsics,
    /// What mapping takes from the tracking configuration, fixed at the start.
    terms: TrackingTerms,
    /// The map on the GPU and what optimises and renders it.
    gpu_map: GpuMap,
    window: KeyframeWindow,
    keyframes: BTreeMap<usize, StoredKeyframe>,
    /// How much optimisation is owed, and what an iteration costs.
    budget: Budget,
    /// Window bundle adjustment's pose variables.
    ba: BundleAdjustment,
    /// Semantic distillation (`None` when `semantic.enabled` is off).
    pub semantic: Option<crate::perceiver::semantic::phase::SemanticPhase>,
    /// Counters and timers for the metrics.
    pub stats: MapperStats,
    rng: StdRng,
    /// Scene size for the oversized-Gaussian test, fixed at the first keyframe.
    extent: Option<f64>,
}

/// The tracking settings the mapping loss and bundle adjustment share with tracking.
struct TrackingTerms {
    /// L1 colour everywhere, L1 depth where the depth is valid, weighted as tracking weighs them.
    loss: LossRgbdConfig,
    /// Tracking's translation learning rate and its rotation-to-translation ratio.
    lr_translation: f64,
    rotation_ratio: f64,
    /// Exposure compensation is on.
    exposure: bool,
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
struct GpuMap {
    gaussians: Option<GpuGaussians>,
    opt: Option<Optimizer>,
    /// Renders with readback (insertion masks, touched counts), outside the optimiser's
    /// GPU-driven renderer.
    renderer: Renderer,
    targets: HashMap<usize, Target>,
    /// Increases with every map edit.
    version: u64,
}

/// The optimisation owed and what it costs.
#[derive(Default)]
struct Budget {
    /// The optimisation the newest keyframe still owes (see [`Mapper::begin_keyframe`]).
    work: Option<Work>,
    /// Wall milliseconds of one mapping iteration, a running mean (`schedule.target_fps`
    /// budgets from it).
    iteration_ms: Option<f64>,
}

/// Window bundle adjustment (`mapping.refine_poses`): the pose variable of every window
/// keyframe but the run's first (it fixes the gauge), made when the keyframe is first
/// optimised and dropped when it leaves the window.
#[derive(Default)]
struct BundleAdjustment {
    poses: HashMap<usize, PoseVariable>,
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
struct Work {
    newest: usize,
    others: Vec<usize>,
    /// Random older keyframes whose targets are dropped once the work is done.
    older: Vec<usize>,
    remaining: u32,
    /// Iterations already run (the schedule's position).
    done: u32,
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

    fn learning_rates(&self) -> LearningRates {
        LearningRates {
            means: Some(POSITION_LR * self.cfg.mapping.position_lr_scale as f32),
            ..LearningRates::default()
        }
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

    fn extent_from(&self, kf: &StoredKeyframe) -> f64 {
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

    fn camera(&self, pose: &Pose) -> xgs_raster::Camera {
        gpu_camera(pose, &self.intrinsics)
    }

    /// Renders the current map from `pose` with every output read back.
    fn render_at(&mut self, pose: &Pose, touched: bool) -> Result<Option<RenderOutput>> {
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

    fn download(&self) -> Result<Gaussians> {
        match &self.gpu_map.gaussians {
            Some(g) => Ok(g.download(&self.gpu)?),
            None => Ok(Gaussians::default()),
        }
    }

    /// The current map on the host.
    pub fn gaussians(&self) -> Result<Gaussians> {
        self.download()
    }

    fn install(&mut self, g: &Gaussians) -> Result<()> {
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

    /// Depth for insertion in RGB-only mode: the map's where it is opaque, else its median
    /// (or the initial guess on an empty map).
    fn guessed_depth(rendered: Option<&RenderOutput>, w: u32, h: u32) -> DepthImage {
        let n = (w * h) as usize;
        let Some(r) = rendered else {
            return DepthImage {
                width: w,
                height: h,
                data: vec![RGB_ONLY_INITIAL_DEPTH; n],
            };
        };
        let own: Vec<Option<f32>> = r
            .depth
            .iter()
            .zip(&r.alpha)
            .map(|(&d, &a)| (a > 0.5 && d > 0.0).then(|| d / a))
            .collect();
        let mut known: Vec<f32> = own.iter().flatten().copied().collect();
        let fill = if known.is_empty() {
            RGB_ONLY_INITIAL_DEPTH
        } else {
            let mid = known.len() / 2;
            *known.select_nth_unstable_by(mid, f32::total_cmp).1
        };
        DepthImage {
            width: w,
            height: h,
            data: own.into_iter().map(|d| d.unwrap_or(fill)).collect(),
        }
    }

    /// The semantic input of a keyframe added earlier without one
    /// ([`crate::perceiver::online::frame_loop::Perceiver::add_semantics`]): updates the codebook and supervises the keyframe
    /// while it stays in the window, running the window's semantic iterations again. Nothing
    /// when semantics are off.
    pub fn add_semantics(
        &mut self,
        frame: usize,
        input: &crate::io::frame::SemanticInput,
    ) -> Result<()> {
        let in_window = self.window.keyframes().iter().any(|k| k.frame == frame);
        let Some(s) = &mut self.semantic else {
            return Ok(());
        };
        s.observe(frame, input, &format!("frame {frame}"), true)?;
        if let Some(m) = &self.gpu_map.gaussians {
            s.resize(m.len as usize);
        }
        if !in_window {
            // Gone from the window: the codebook learnt from it, nothing to supervise.
            s.forget(frame);
            return Ok(());
        }
        // The window's semantic iterations, now that this keyframe supervises them.
        self.optimise_semantics()
    }

    /// Adds a keyframe: prune, insert, optimise, and return the snapshot tracking uses next
    /// (all at once: [`Mapper::begin_keyframe`], every owed iteration, [`Mapper::end_keyframe`]).
    pub fn add_keyframe(&mut self, kf: StoredKeyframe) -> Result<Arc<MapSnapshot>> {
        self.begin_keyframe(kf)?;
        self.optimise_chunk(u32::MAX)?;
        self.end_keyframe()
    }

    /// Iterations the newest keyframe still owes.
    pub fn owed_iterations(&self) -> u32 {
        self.budget.work.as_ref().map_or(0, |w| w.remaining)
    }

    /// The first half of a keyframe: prune, insert its Gaussians and put it in the window, and
    /// return a snapshot tracking can use at once (the new Gaussians come straight from the
    /// keyframe's depth). Its optimisation is owed: `mapping.iterations` (the first keyframe:
    /// `initial_iterations`) plus what the previous keyframe had left, capped at
    /// `initial_iterations` so a mapper that cannot keep up drops the oldest work rather than
    /// falling further behind. Spend it with [`Mapper::optimise_chunk`].
    pub fn begin_keyframe(&mut self, kf: StoredKeyframe) -> Result<Arc<MapSnapshot>> {
        let carried = match self.budget.work.take() {
            Some(w) => {
                self.drop_older_targets(&w);
                w.remaining
            }
            None => 0,
        };
        if self.extent.is_none() {
            self.extent = Some(self.extent_from(&kf));
        }
        if let (Some(s), Some(input)) = (&mut self.semantic, &kf.semantic) {
            s.observe(kf.frame, input, &kf.source.to_string(), true)?;
        }
        let rendered = self.render_at(&kf.pose, true)?;
        let t0 = Instant::now();
        let mut g = self.download()?;
        self.prune_and_densify(&mut g, &kf, rendered.as_ref())?;
        self.stats.timings.add_time("pruning", ms(t0));
        let t0 = Instant::now();
        self.insert(&mut g, &kf, rendered.as_ref())?;
        self.stats.timings.add_time("insertion", ms(t0));
        let frame = kf.frame;
        self.enter_window(kf);
        let previous = self.window.history().iter().rev().nth(1).copied();
        let iterations = match previous {
            None => self.cfg.mapping.initial_iterations,
            Some(p) => self.keyframe_budget(frame - p),
        };
        self.install(&g)?;
        self.plan_work(iterations, carried);
        self.snapshot()
    }

    /// Pruning: occluders in front of the new observation, near-transparent, oversized; then
    /// densification from the statistics of the iterations since the last keyframe (planned
    /// before compaction: the statistics are indexed like `g` before it).
    fn prune_and_densify(
        &mut self,
        g: &mut Gaussians,
        kf: &StoredKeyframe,
        rendered: Option<&RenderOutput>,
    ) -> Result<()> {
        let n_old = g.len();
        let extent = self.extent.unwrap_or(1.0);
        let m = &self.cfg.mapping;
        let mut remove = prune_mask(
            &g.opacity_logits,
            &g.log_scales,
            (m.prune_max_scale * extent) as f32,
            m.prune_opacity as f32,
        );
        if let (Some(depth), Some(r)) = (&kf.depth, rendered) {
            let (gz, obs) = centre_depths(&g.means, &self.intrinsics, &kf.pose, depth);
            let occ = occluder_mask(&gz, &obs, m.occluder_margin as f32);
            for (i, o) in occ.iter().enumerate() {
                remove[i] |= *o && r.touched.get(i).is_some_and(|&c| c > 0);
            }
        }
        let children = self.densify_children(g, &mut remove, kf.frame)?;
        let keep: Vec<bool> = remove.iter().map(|r| !r).collect();
        compact(g, &keep)?;
        self.window.compact(&keep);
        if let Some(s) = self.semantic.as_mut().filter(|s| s.active()) {
            s.compact(&keep);
        }
        self.stats.gaussians_pruned += n_old - g.len();
        if let Some(kids) = children {
            self.stats.gaussians_densified += kids.len();
            crate::perceiver::mapping::densify::append(g, kids)?;
        }
        Ok(())
    }

    /// Insertion where the map is thin, from the keyframe's depth (RGB only: a guess).
    fn insert(
        &mut self,
        g: &mut Gaussians,
        kf: &StoredKeyframe,
        rendered: Option<&RenderOutput>,
    ) -> Result<()> {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let guessed;
        let depth = match &kf.depth {
            Some(d) => d,
            None => {
                guessed = Self::guessed_depth(rendered, w, h);
                &guessed
            }
        };
        let input = InsertInput {
            rgb: &kf.rgb,
            depth,
            intrinsics: &self.intrinsics,
            camera_to_world: &kf.pose,
            rendered: rendered.map(|r| (&r.alpha[..], &r.depth[..])),
            source: &kf.source,
        };
        let seed = self.cfg.seed ^ (kf.frame as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.stats.gaussians_inserted += back_project(&input, &self.cfg.mapping, seed, g)?;
        if g.is_empty() {
            return Err(Error::invalid(
                &kf.source,
                "the first keyframe has no valid depth to start a map from",
            ));
        }
        Ok(())
    }

    /// Stores the keyframe and puts it in the window; what leaves the window drops its
    /// target, pose variable (its pose stays where BA left it) and semantic supervision.
    fn enter_window(&mut self, kf: StoredKeyframe) {
        let keyframe = Keyframe {
            frame: kf.frame,
            stamp: kf.stamp,
            pose: kf.pose,
            touched: kf.touched.clone(),
        };
        self.keyframes.insert(kf.frame, kf);
        for gone in self.window.insert(keyframe) {
            self.gpu_map.targets.remove(&gone.frame);
            self.ba.poses.remove(&gone.frame);
            if let Some(s) = &mut self.semantic {
                s.forget(gone.frame);
            }
        }
    }

    /// The newest keyframe's owed work: `iterations` plus what the previous one left
    /// (`carried`), capped at `initial_iterations`, over the window and random older keyframes.
    fn plan_work(&mut self, iterations: u32, carried: u32) {
        let cap = self.cfg.mapping.initial_iterations.max(iterations);
        let window = self.window.frames();
        let older = self
            .window
            .pick_random_older(self.cfg.mapping.random_older, &mut self.rng);
        let others: Vec<usize> = window[1..].iter().chain(&older).copied().collect();
        self.budget.work = Some(Work {
            newest: window[0],
            others,
            older,
            remaining: iterations.saturating_add(carried).min(cap),
            done: 0,
        });
    }

    /// The random older keyframes' targets go once their work is done.
    fn drop_older_targets(&mut self, w: &Work) {
        for f in &w.older {
            self.gpu_map.targets.remove(f);
        }
    }

    /// Mapping iterations for a keyframe `interval` frames after the previous one:
    /// `mapping.iterations`, or with `schedule.target_fps` what fits in the interval at the
    /// measured cost of an iteration (at least `schedule.min_iterations`).
    fn keyframe_budget(&self, interval: usize) -> u32 {
        let full = self.cfg.mapping.iterations;
        let s = &self.cfg.schedule;
        match self.budget.iteration_ms {
            Some(ms) if s.target_fps > 0.0 && ms > 0.0 => {
                let fits = interval as f64 * 1e3 / s.target_fps / ms;
                (fits.floor().min(f64::from(full)) as u32).max(s.min_iterations.min(full))
            }
            _ => full,
        }
    }

    /// Runs up to `max` of the owed iterations (each its own submission, waited for, so a
    /// tracking submission never queues behind more than one) and returns how many are left.
    pub fn optimise_chunk(&mut self, max: u32) -> Result<u32> {
        let Some(w) = self.budget.work.as_ref() else {
            return Ok(0);
        };
        let n = max.min(w.remaining);
        if n == 0 {
            return Ok(0);
        }
        let start = self.stats.epoch.elapsed().as_secs_f64() * 1e3;
        let (newest, others, done) = (w.newest, w.others.clone(), w.done);
        let loss = self.loss_config();
        let lr = self.learning_rates();
        for i in done as usize..(done + n) as usize {
            let f = if i % 2 == 0 || others.is_empty() {
                newest
            } else {
                others[(i / 2) % others.len()]
            };
            self.step(f, &loss, &lr)?;
            if max != u32::MAX {
                self.gpu.wait();
            }
        }
        self.sync()?;
        self.pull_poses()?;
        self.record_chunk(newest, n, start)?;
        let w = self.budget.work.as_mut().expect("checked above");
        w.done += n;
        w.remaining -= n;
        Ok(w.remaining)
    }

    /// A chunk's GPU times, iteration count, running cost per iteration and timeline span.
    fn record_chunk(&mut self, newest: usize, n: u32, start: f64) -> Result<()> {
        let stats = &mut self.stats;
        if let Some(opt) = &self.gpu_map.opt
            && let Some((f, b)) = opt.renderer.last_gpu_times()?
        {
            stats.timings.add_time("mapping_fwd", f);
            stats.timings.add_time("mapping_bwd", b);
        }
        stats.iterations_done += u64::from(n);
        let per = (stats.epoch.elapsed().as_secs_f64() * 1e3 - start) / f64::from(n);
        self.budget.iteration_ms = Some(match self.budget.iteration_ms {
            Some(m) => 0.8 * m + 0.2 * per,
            None => per,
        });
        stats
            .timeline
            .push(crate::perceiver::files::metrics::TimelineEvent {
                thread: "mapping".into(),
                what: format!("keyframe {newest}: {n} iterations"),
                start_ms: start,
                end_ms: stats.epoch.elapsed().as_secs_f64() * 1e3,
            });
        Ok(())
    }

    /// The second half of a keyframe, once its owed iterations are spent: the window's
    /// touched counts against the optimised map, the semantic phase, and the snapshot.
    pub fn end_keyframe(&mut self) -> Result<Arc<MapSnapshot>> {
        if let Some(w) = self.budget.work.take() {
            self.drop_older_targets(&w);
        }
        self.refresh_touched()?;
        self.optimise_semantics()?;
        self.snapshot()
    }

    /// The semantic phase over the window, geometry frozen (nothing without semantic inputs).
    fn optimise_semantics(&mut self) -> Result<()> {
        let views: Vec<(usize, xgs_raster::Camera)> = self
            .window
            .keyframes()
            .iter()
            .map(|k| (k.frame, self.camera(&k.pose)))
            .collect();
        match (&mut self.semantic, &self.gpu_map.gaussians) {
            (Some(s), Some(map)) if s.active() => s.optimise(map, &views),
            _ => Ok(()),
        }
    }

    /// The map for `map/`: `g` with the logits as its features (channels = L), the codebook
    /// and the supervision counts, when semantics ran (Gaussians inserted after the last
    /// semantic phase get zero logits, so the semantics always cover the whole map).
    pub fn map_data(&self, mut g: Gaussians) -> Result<crate::map::MapData> {
        let state = self.semantic.as_ref().and_then(|s| s.state(g.len()));
        let semantic = state.map(|st| {
            g.channels = st.codewords;
            g.features = st.logits.to_vec();
            st.to_map("semantic-input", None)
        });
        Ok(crate::map::MapData {
            gaussians: g,
            semantic,
        })
    }

    pub fn gpu(&self) -> &GpuContext {
        &self.gpu
    }

    /// The current geometry on the GPU (semantic renders for evaluation).
    pub fn gpu_map(&self) -> Option<&GpuGaussians> {
        self.gpu_map.gaussians.as_ref()
    }

    fn target(&mut self, frame: usize) -> Result<&Target> {
        if !self.gpu_map.targets.contains_key(&frame) {
            let kf = self
                .keyframes
                .get(&frame)
                .ok_or_else(|| Error::Invariant(format!("keyframe {frame} is not stored")))?;
            let (rgb, depth) = kf.target_data();
            let mut t = Target::upload(
                &self.gpu,
                self.intrinsics.width,
                self.intrinsics.height,
                &rgb,
                &depth,
            )?;
            // Unobserved pixels (undistortion's black borders) are no evidence of anything.
            if let Some(m) = kf
                .observed
                .as_ref()
                .filter(|_| self.cfg.mapping.mask_unobserved)
            {
                let w: Vec<f32> = m.iter().map(|&o| f32::from(u8::from(o))).collect();
                t.set_weight(&self.gpu, &w)?;
            }
            self.gpu_map.targets.insert(frame, t);
        }
        Ok(&self.gpu_map.targets[&frame])
    }

    /// End-of-run colour refinement: every keyframe in turn, positions frozen (MonoGS refines
    /// colour only after the run), then a last semantic phase on the refined geometry.
    pub fn refine_colour(&mut self, iterations: u32) -> Result<()> {
        let all: Vec<usize> = self.keyframes.keys().copied().collect();
        if all.is_empty() || iterations == 0 {
            return Ok(());
        }
        let loss = self.loss_config();
        let lr = LearningRates {
            means: None,
            ..self.learning_rates()
        };
        for i in 0..iterations as usize {
            let f = all[i % all.len()];
            self.step(f, &loss, &lr)?;
            if all.len() > 16 {
                self.gpu_map.targets.remove(&f);
            }
        }
        self.sync()?;
        // Refinement moved opacities and scales under the logits: one more semantic phase
        // over the last window fits them to the final geometry.
        self.optimise_semantics()?;
        Ok(())
    }

    fn step(&mut self, frame: usize, loss: &LossRgbdConfig, lr: &LearningRates) -> Result<()> {
        let pose = self.keyframes[&frame].pose;
        let cam = self.camera(&pose);
        self.target(frame)?;
        let refine = lr.means.is_some() && self.refines_pose(frame);
        let (Some(g), Some(opt)) = (&self.gpu_map.gaussians, &mut self.gpu_map.opt) else {
            return Ok(());
        };
        let target = &self.gpu_map.targets[&frame];
        let opts = RenderOptions::default();
        if refine {
            let t = &self.terms;
            let scale = self.cfg.mapping.pose_lr_scale;
            let var = self.ba.poses.entry(frame).or_insert_with(|| {
                PoseVariable::new(
                    &self.gpu,
                    &cam,
                    (t.lr_translation * scale) as f32,
                    t.rotation_ratio as f32,
                )
            });
            opt.step_gaussians_and_pose(g, &cam, &opts, target, loss, lr, var)?;
        } else {
            opt.step_gaussians(g, &cam, &opts, target, loss, lr)?;
        }
        Ok(())
    }

    /// The clones and split children of this keyframe's densification (`None` with
    /// `densify` off or nothing to do); marks split parents in `remove`.
    fn densify_children(
        &self,
        g: &Gaussians,
        remove: &mut [bool],
        frame: usize,
    ) -> Result<Option<Gaussians>> {
        let m = &self.cfg.mapping;
        let Some(opt) = self
            .gpu_map
            .opt
            .as_ref()
            .filter(|o| m.densify && o.len() as usize == g.len())
        else {
            return Ok(None);
        };
        let stats = opt.read_densify_stats()?;
        let params = crate::perceiver::mapping::densify::DensifyParams {
            grad_threshold: m.densify_grad_threshold as f32,
            split_scale: (m.densify_scale_fraction * self.extent.unwrap_or(1.0)) as f32,
            max_gaussians: m.max_gaussians,
        };
        let current = remove.iter().filter(|r| !**r).count();
        let plan = crate::perceiver::mapping::densify::densify_plan(
            &stats,
            &g.log_scales,
            remove,
            current,
            &params,
        )?;
        if plan.growth() == 0 {
            return Ok(None);
        }
        for &i in &plan.split {
            remove[i] = true;
        }
        let seed = self.cfg.seed ^ (frame as u64).wrapping_mul(0xd1b5_4a32_d192_ed03);
        Ok(Some(crate::perceiver::mapping::densify::densify_children(
            g, &plan, seed,
        )?))
    }

    /// Whether window bundle adjustment moves `frame`'s pose: on with `refine_poses`, for the
    /// window's keyframes but the run's first (random older keyframes stay fixed, as in MonoGS).
    fn refines_pose(&self, frame: usize) -> bool {
        self.cfg.mapping.refine_poses
            && self.window.history().first() != Some(&frame)
            && self.window.keyframes().iter().any(|k| k.frame == frame)
    }

    /// Reads the bundle-adjusted poses back into the keyframes and the window (the next
    /// snapshot carries them to tracking and the trajectory).
    fn pull_poses(&mut self) -> Result<()> {
        for (&f, var) in &self.ba.poses {
            let (r, t) = var.read(&self.gpu)?;
            let pose = crate::se3::from_gpu_extrinsics(&r, &t);
            if !crate::se3::pose_finite(&pose) {
                // Caught here, where it is made: no render may ever see it.
                return Err(Error::invalid(
                    Source::Frame(f),
                    "window bundle adjustment made this keyframe's pose non-finite",
                ));
            }
            if let Some(kf) = self.keyframes.get_mut(&f) {
                kf.pose = pose;
            }
            self.window.set_pose(f, pose);
        }
        Ok(())
    }

    fn sync(&mut self) -> Result<()> {
        if let Some(opt) = &mut self.gpu_map.opt {
            opt.sync()?;
        }
        Ok(())
    }

    /// Re-renders the window's keyframes for their touched counts (covisibility and eviction
    /// need them against the current map's indices).
    fn refresh_touched(&mut self) -> Result<()> {
        for (f, pose) in self.window.poses() {
            if let Some(r) = self.render_at(&pose, true)? {
                self.refit_exposure(f, &r);
                self.window.set_touched(f, r.touched);
            }
        }
        Ok(())
    }

    /// With `refine_exposure`: the keyframe's affine exposure re-fitted against the optimised
    /// map (block-coordinate descent on the mapping loss: the map was fitted under the old
    /// exposure, the exposure now under the map), on the pixels the map covers; its target is
    /// re-uploaded on next use. The run's first keyframe keeps its exposure: it fixes the
    /// map's brightness, which the exposures could otherwise trade against it.
    fn refit_exposure(&mut self, frame: usize, r: &RenderOutput) {
        if !self.cfg.mapping.refine_exposure
            || !self.terms.exposure
            || self.window.history().first() == Some(&frame)
        {
            return;
        }
        let Some(kf) = self.keyframes.get_mut(&frame) else {
            return;
        };
        let observed = unit_rgb(&kf.rgb);
        if observed.len() != r.rgb.len() {
            return;
        }
        let fitted =
            Exposure::fit_opaque(&r.rgb, &r.alpha, &observed, 0.95, kf.observed.as_deref());
        if (fitted.a - kf.exposure.a).abs() + (fitted.b - kf.exposure.b).abs() > 1e-4 {
            kf.exposure = fitted;
            self.gpu_map.targets.remove(&frame);
        }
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

fn ms(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}
