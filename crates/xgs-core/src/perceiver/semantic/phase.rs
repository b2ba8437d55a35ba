//! The Perceiver's semantic phase: the EMA codebook, the reservoir of recent features, the
//! per-Gaussian logits between keyframes, and the schedule.
//!
//! Per keyframe (on the mapping thread, off tracking's path): its semantic input arrives with
//! it and updates the codebook at once (the first one warm-starts it); after the geometric
//! iterations, `mapping.semantic_iterations` logit-only iterations run over the keyframe
//! window with geometry frozen: each view is captured once ([`FrozenView`]), each iteration
//! draws a random grid offset, its target rows come from [`TargetPool`] workers queued before
//! the loop, and only the logits move (Adam). Logits live on the host between keyframes so
//! pruning and insertion edit them with the map; new Gaussians start at zero (uniform weights).
//! Neither the logits nor the codebook ever enter tracking or geometry mapping.
//!
//! Each Gaussian also carries a supervision count: the number of keyframe phases whose
//! iterations moved its logits (a Gaussian no supervised sample reached keeps its zero logits,
//! the maximum entropy ln L, and a count of 0). The map stores it (`supervision.npy`) so the
//! Thinker's entropy tokens can leave untrained Gaussians out.
//!
//! [`SemanticState`] is everything a checkpoint needs to continue: logits, supervision counts,
//! the codebook E with its EMA state (N, M) and the reservoir. Its vectors are shared
//! (`Arc`), so every snapshot carries one at no copy; the logits' Adam moments restart with
//! every keyframe's phase (`SemanticField::set_logits`), so between keyframes, where
//! checkpoints are taken, there are none to keep.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::semantic::SampleGrid;

use super::vq_seeding::d2_picks;
use xgs_raster::reference::vq_update::NO_RESTART;
use xgs_raster::semantic::{FrozenView, SemanticField, SemanticLoss, SemanticStep, TargetTable};
use xgs_raster::vq::{GpuVq, VqConfig};
use xgs_raster::{Camera, GpuContext, GpuGaussians, Renderer};

pub use super::targets::{TargetPool, TargetSource};
use crate::io::frame::SemanticInput;
use crate::map::Semantic;
use crate::perceiver::config::semantic::SemanticConfig;
use crate::perceiver::files::metrics::Metrics;
use crate::{Error, Result};

/// The codebook and its EMA state, read back after each update.
#[derive(Clone, Debug, PartialEq)]
pub struct VqHost {
    /// E, `L × D`.
    pub codebook: Vec<f32>,
    /// N, `L`.
    pub counts: Vec<f32>,
    /// M, `L × D`.
    pub sums: Vec<f32>,
}

/// The phase's durable state: what the map stores and what a checkpoint restores.
#[derive(Clone, Debug, PartialEq)]
pub struct SemanticState {
    /// `N × L`, row-major.
    pub logits: Arc<Vec<f32>>,
    /// Per Gaussian: keyframe phases that moved its logits.
    pub supervision: Arc<Vec<f32>>,
    pub codewords: u32,
    pub dim: usize,
    /// E, N and M.
    pub vq: Arc<VqHost>,
    /// `R × D` recent features (dead-code restarts).
    pub reservoir: Arc<Vec<f32>>,
}

impl SemanticState {
    /// The map's semantic section; `negatives` are the input's negative-phrase embeddings.
    pub fn to_map(&self, encoder: &str, negatives: Option<Vec<f32>>) -> Semantic {
        Semantic {
            dim: self.dim,
            encoder: encoder.to_string(),
            codebook: self.vq.codebook.clone(),
            supervision: Some(self.supervision.to_vec()),
            negatives,
        }
    }
}

/// One keyframe the phase can supervise.
struct Supervised {
    source: Arc<TargetSource>,
    table: TargetTable,
}

pub struct SemanticPhase {
    pub(super) gpu: GpuContext,
    pub(super) cfg: SemanticConfig,
    iterations: u32,
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) vq: Option<GpuVq>,
    pub(super) dim: usize,
    reservoir: Arc<Vec<f32>>,
    rng: StdRng,
    pub(super) logits: Arc<Vec<f32>>,
    supervision: Arc<Vec<f32>>,
    vq_host: Option<Arc<VqHost>>,
    keyframes: HashMap<usize, Supervised>,
    pub(super) renderer: Renderer,
    pool: TargetPool,
    pub timings: Metrics,
}

impl SemanticPhase {
    pub fn new(
        gpu: &GpuContext,
        cfg: &SemanticConfig,
        iterations: u32,
        (width, height): (u32, u32),
        seed: u64,
    ) -> SemanticPhase {
        SemanticPhase {
            gpu: gpu.clone(),
            cfg: cfg.clone(),
            iterations,
            width,
            height,
            vq: None,
            dim: 0,
            reservoir: Arc::default(),
            rng: StdRng::seed_from_u64(seed ^ 0x5e4a_471c),
            logits: Arc::default(),
            supervision: Arc::default(),
            vq_host: None,
            keyframes: HashMap::new(),
            renderer: Renderer::new(gpu),
            pool: TargetPool::new(cfg.workers),
            timings: Metrics::default(),
        }
    }

    /// Whether any semantic input has arrived (the phase runs only then).
    pub fn active(&self) -> bool {
        self.vq.is_some()
    }

    pub(super) fn l(&self) -> usize {
        self.cfg.codewords as usize
    }

    /// A keyframe's semantic input: updates the codebook now (with `update_codebook`; off for
    /// keyframes restored from a checkpoint) and keeps the targets.
    pub fn observe(
        &mut self,
        frame: usize,
        input: &SemanticInput,
        what: &str,
        update_codebook: bool,
    ) -> Result<()> {
        let t0 = Instant::now();
        let source = TargetSource::new(input, self.width, self.height);
        let d = source.dim();
        if self.vq.is_some() && d != self.dim {
            return Err(Error::Config(format!(
                "{what}: semantic features have D = {d}, earlier keyframes D = {}",
                self.dim
            )));
        }
        let obs = source.observations(self.cfg.vq_features);
        if obs.is_empty() {
            // All background: nothing to learn from or to supervise.
            return Ok(());
        }
        if !update_codebook && self.vq.is_some() {
            return self.supervise(frame, source);
        }
        self.update_codebook(&obs, d)?;
        self.timings.add_time("semantic_vq_update", ms(t0));
        let t0 = Instant::now();
        self.supervise(frame, source)?;
        self.timings.add_time("semantic_target_upload", ms(t0));
        Ok(())
    }

    /// Uploads a keyframe's targets: it supervises while it is in the window.
    fn supervise(&mut self, frame: usize, source: TargetSource) -> Result<()> {
        let table = TargetTable::upload(&self.gpu, source.table(), source.dim() as u32)?;
        let source = Arc::new(source);
        self.keyframes.insert(frame, Supervised { source, table });
        Ok(())
    }

    /// One EMA update of the codebook with a keyframe's observations (`d` features each),
    /// through the reservoir of recent ones; the first creates the codebook.
    fn update_codebook(&mut self, obs: &[f32], d: usize) -> Result<()> {
        let n_obs = obs.len() / d;
        let l = self.l();
        // The reservoir: a ring of recent observations (a random subset of each batch).
        let cap = self.cfg.reservoir;
        let reservoir = Arc::make_mut(&mut self.reservoir);
        for _ in 0..n_obs.min(cap / 4).max(1) {
            let i = self.rng.random_range(0..n_obs);
            let row = &obs[i * d..(i + 1) * d];
            if reservoir.len() / d.max(1) < cap {
                reservoir.extend_from_slice(row);
            } else {
                let j = self.rng.random_range(0..cap);
                reservoir[j * d..(j + 1) * d].copy_from_slice(row);
            }
        }

        let picks = match (&self.vq, self.vq_host.clone()) {
            (Some(_), Some(h)) => self.restart_rows(&h.codebook, &h.counts, d),
            _ => vec![NO_RESTART; l],
        };
        match &mut self.vq {
            None => {
                let cfg = VqConfig {
                    codewords: self.cfg.codewords,
                    dim: d as u32,
                    temperature: self.cfg.temperature as f32,
                    min_confidence: self.cfg.min_confidence() as f32,
                    decay: self.cfg.decay as f32,
                    eps: 1e-5,
                    dead_threshold: self.cfg.dead_threshold as f32,
                };
                // Warm start: codewords drawn from the first batch (D²; uniform once every
                // feature is served), then its statistics.
                let init: Vec<f32> = d2_picks(obs, d, &[], l, &mut self.rng)
                    .into_iter()
                    .map(|i| i.map_or_else(|| self.rng.random_range(0..n_obs), |i| i as usize))
                    .flat_map(|i| obs[i * d..(i + 1) * d].to_vec())
                    .collect();
                let picks = self.restart_rows(&init, &vec![0.0; l], d);
                let mut vq = GpuVq::new(&self.gpu, cfg, &init)?;
                vq.warm_start(obs, &self.reservoir, &picks)?;
                self.vq = Some(vq);
                self.dim = d;
            }
            Some(vq) => vq.update(obs, &self.reservoir, &picks)?,
        }
        self.gpu.wait_own();
        self.read_vq()
    }

    /// The reservoir row each codeword restarts from if the update finds it dead: D² draws
    /// against `codebook` (where it serves the recent features worst), handed out from the
    /// smallest EMA count up (the codewords likeliest to die); [`NO_RESTART`] once every
    /// reservoir row is served.
    fn restart_rows(&mut self, codebook: &[f32], counts: &[f32], d: usize) -> Vec<u32> {
        let l = counts.len();
        let mut order: Vec<usize> = (0..l).collect();
        order.sort_by(|&a, &b| counts[a].total_cmp(&counts[b]));
        let drawn = d2_picks(&self.reservoir, d, codebook, l, &mut self.rng);
        let mut rows = vec![NO_RESTART; l];
        for (&code, row) in order.iter().zip(drawn) {
            rows[code] = row.unwrap_or(NO_RESTART);
        }
        rows
    }

    /// Keeps the logits (and supervision counts) of the Gaussians `keep` says survive a prune.
    pub fn compact(&mut self, keep: &[bool]) {
        let l = self.l();
        let (z, sup) = self.state_parts(keep.len());
        self.logits = Arc::new(
            keep.iter()
                .enumerate()
                .filter(|(_, k)| **k)
                .flat_map(|(i, _)| z[i * l..(i + 1) * l].iter().copied())
                .collect(),
        );
        self.supervision = Arc::new(
            keep.iter()
                .zip(sup)
                .filter(|(k, _)| **k)
                .map(|(_, s)| s)
                .collect(),
        );
    }

    /// Logits and supervision of `n` Gaussians (new ones: zeros).
    fn state_parts(&self, n: usize) -> (Vec<f32>, Vec<f32>) {
        let l = self.l();
        let mut z = self.logits.to_vec();
        z.resize(n * l, 0.0);
        let mut s = self.supervision.to_vec();
        s.resize(n, 0.0);
        (z, s)
    }

    /// Matches the map's length: Gaussians appended by insertion get neutral logits.
    pub fn resize(&mut self, n: usize) {
        let l = self.l();
        if self.logits.len() != n * l {
            Arc::make_mut(&mut self.logits).resize(n * l, 0.0);
        }
        if self.supervision.len() != n {
            Arc::make_mut(&mut self.supervision).resize(n, 0.0);
        }
    }

    /// Reads E, N and M back (after every codebook update; snapshots share the copy).
    fn read_vq(&mut self) -> Result<()> {
        if let Some(vq) = &self.vq {
            self.vq_host = Some(Arc::new(VqHost {
                codebook: vq.read_codebook()?,
                counts: vq.read_counts()?,
                sums: vq.read_sums()?,
            }));
        }
        Ok(())
    }

    /// Forgets a keyframe that left the window for good.
    pub fn forget(&mut self, frame: usize) {
        self.keyframes.remove(&frame);
    }

    /// The logit-only iterations over `views` (frame, camera), geometry `map` frozen.
    pub fn optimise(&mut self, map: &GpuGaussians, views: &[(usize, Camera)]) -> Result<()> {
        if self.vq.is_none() {
            return Ok(());
        }
        // Every Gaussian has logits and a count, whether or not this phase runs.
        self.resize(map.len as usize);
        let views: Vec<&(usize, Camera)> = views
            .iter()
            .filter(|(f, _)| self.keyframes.contains_key(f))
            .collect();
        if views.is_empty() || self.iterations == 0 {
            return Ok(());
        }
        let t_phase = Instant::now();
        let plan = self.plan(views.len());
        let Some(vq) = &self.vq else { return Ok(()) };
        let tickets: Vec<u64> = plan
            .iter()
            .map(|(v, grid)| {
                let src = Arc::clone(&self.keyframes[&views[*v].0].source);
                self.pool.submit(src, *grid)
            })
            .collect();
        let t0 = Instant::now();
        let frozen: Vec<FrozenView> = views
            .iter()
            .map(|(_, cam)| FrozenView::capture(&mut self.renderer, map, cam))
            .collect::<std::result::Result<_, _>>()?;
        self.timings.add_time("semantic_view_capture", ms(t0));
        let mut field = SemanticField::new(&self.gpu, map.len, self.cfg.codewords)?;
        field.set_logits(&self.logits)?;
        let loss = SemanticLoss {
            lambda_cos: self.cfg.cos_weight as f32,
            lambda_l1: self.cfg.l1_weight as f32,
        };
        let wait0 = self.pool.wait_time;
        let build0 = self.pool.build_time;
        for (i, ((v, grid), ticket)) in plan.iter().zip(tickets).enumerate() {
            let rows = self
                .pool
                .take(ticket)
                .ok_or_else(|| Error::Thread("semantic target workers".into()))?;
            let sup = &self.keyframes[&views[*v].0];
            field.step(&SemanticStep {
                view: &frozen[*v],
                codebook: &vq.codebook,
                table: &sup.table,
                rows: &rows,
                grid: *grid,
                loss,
                lr: self.cfg.lr as f32,
            })?;
            // GPU times of a sample of iterations (each read is a sync).
            if i % 10 == 0
                && let Some((f, b, a)) = field.last_gpu_times()?
            {
                self.timings.add_time("semantic_fwd", f);
                self.timings.add_time("semantic_bwd", b);
                self.timings.add_time("semantic_adam", a);
            }
        }
        let after = field.read_logits()?;
        self.count_supervision(&after);
        self.logits = Arc::new(after);
        let secs = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        self.timings
            .add_time("semantic_target_build", secs(self.pool.build_time - build0));
        self.timings
            .add_time("semantic_optimiser_wait", secs(self.pool.wait_time - wait0));
        self.timings.add_time("semantic_phase", ms(t_phase));
        Ok(())
    }

    /// The phase's iterations over `views` views: (view, sample grid) each, the newest every
    /// other iteration and the rest in turn (as geometric mapping), random grid offsets.
    fn plan(&mut self, views: usize) -> Vec<(usize, SampleGrid)> {
        let s = self.cfg.stride;
        (0..self.iterations as usize)
            .map(|i| {
                let v = if i % 2 == 0 || views == 1 {
                    0
                } else {
                    1 + (i / 2) % (views - 1)
                };
                let offset = [self.rng.random_range(0..s), self.rng.random_range(0..s)];
                (v, SampleGrid { stride: s, offset })
            })
            .collect()
    }

    /// Counts a supervision for every Gaussian whose logits the phase moved.
    fn count_supervision(&mut self, after: &[f32]) {
        let l = self.l();
        let sup = Arc::make_mut(&mut self.supervision);
        for (i, (a, b)) in after
            .chunks_exact(l)
            .zip(self.logits.chunks_exact(l))
            .enumerate()
        {
            if a != b {
                sup[i] += 1.0;
            }
        }
    }

    /// The durable state (map, checkpoints) with logits and supervision of `n` Gaussians (the
    /// map's length: Gaussians inserted since the last phase get zeros); `None` before any
    /// semantic input arrived.
    pub fn state(&self, n: usize) -> Option<SemanticState> {
        self.vq.as_ref()?;
        let l = self.l();
        let (logits, supervision) = if self.logits.len() == n * l && self.supervision.len() == n {
            (Arc::clone(&self.logits), Arc::clone(&self.supervision))
        } else {
            let (z, s) = self.state_parts(n);
            (Arc::new(z), Arc::new(s))
        };
        Some(SemanticState {
            logits,
            supervision,
            codewords: self.cfg.codewords,
            dim: self.dim,
            vq: Arc::clone(self.vq_host.as_ref()?),
            reservoir: Arc::clone(&self.reservoir),
        })
    }

    /// Renders the decoded features of `map` from `cam` at stride `stride` (compact, `P × D`).
    /// For several views use [`SemanticPhase::feature_renders`], which uploads the logits once.
    pub fn render(
        &mut self,
        map: &GpuGaussians,
        cam: &Camera,
        stride: u32,
    ) -> Result<Option<(u32, u32, Vec<f32>)>> {
        match self.feature_renders(map)? {
            Some(mut r) => r.render(cam, stride).map(Some),
            None => Ok(None),
        }
    }

    /// Restores a checkpoint's state: logits, supervision, the codebook with its EMA counts N
    /// and sums M (kept, so the next update continues the average instead of overwriting it)
    /// and the reservoir. Keyframes to supervise again come next, through
    /// [`SemanticPhase::observe`] without a codebook update.
    pub fn restore(&mut self, state: &SemanticState) -> Result<()> {
        if state.codewords != self.cfg.codewords {
            return Err(Error::Config(format!(
                "the checkpoint's map has {} codewords, semantic.codewords = {}",
                state.codewords, self.cfg.codewords
            )));
        }
        let cfg = VqConfig {
            codewords: state.codewords,
            dim: state.dim as u32,
            temperature: self.cfg.temperature as f32,
            min_confidence: self.cfg.min_confidence() as f32,
            decay: self.cfg.decay as f32,
            eps: 1e-5,
            dead_threshold: self.cfg.dead_threshold as f32,
        };
        let mut vq = GpuVq::new(&self.gpu, cfg, &state.vq.codebook)?;
        vq.set_state(&state.vq.counts, &state.vq.sums)?;
        self.vq = Some(vq);
        self.vq_host = Some(Arc::clone(&state.vq));
        self.dim = state.dim;
        self.logits = Arc::clone(&state.logits);
        self.supervision = Arc::clone(&state.supervision);
        self.reservoir = Arc::clone(&state.reservoir);
        Ok(())
    }
}

fn ms(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    //! The phase on the GPU (lavapipe in CI): supervision counts, a window without targets,
    //! Gaussians inserted after the last phase, and a restore that keeps the EMA state.

    use super::*;
    use xgs_raster::Gaussians;

    /// 40 Gaussians in front of an identity camera (left half at x < 0, right half x > 0).
    fn scene(gpu: &GpuContext) -> (GpuGaussians, Camera) {
        let mut g = Gaussians::default();
        for i in 0..40 {
            let x = (i % 8) as f32 * 0.25 - 0.875;
            let y = (i / 8) as f32 * 0.2 - 0.4;
            g.push_rgb(
                [x, y, 2.0],
                [1.0, 0.0, 0.0, 0.0],
                [-2.5; 3],
                2.0,
                [0.5; 3],
                &[],
            );
        }
        let cam = Camera::identity(32, 24, 20.0, 20.0, 16.0, 12.0);
        (GpuGaussians::upload(gpu, &g).unwrap(), cam)
    }

    /// Left half region 0, right half region 1, D = 4.
    fn input() -> SemanticInput {
        SemanticInput::Regions {
            width: 32,
            height: 24,
            region_ids: (0..32 * 24).map(|p| u16::from(p % 32 >= 16)).collect(),
            dim: 4,
            features: vec![1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        }
    }

    fn phase(gpu: &GpuContext) -> SemanticPhase {
        let cfg = SemanticConfig {
            codewords: 8,
            workers: 1,
            ..SemanticConfig::default()
        };
        SemanticPhase::new(gpu, &cfg, 10, (32, 24), 1)
    }

    #[test]
    fn state_covers_the_map_and_restore_keeps_the_ema() {
        let gpu = GpuContext::new(None)
            .unwrap_or_else(|e| panic!("GPU tests need an adapter (lavapipe on CI): {e}"));
        let (map, cam) = scene(&gpu);
        let mut p = phase(&gpu);
        assert!(p.state(40).is_none(), "state before any semantic input");
        p.observe(0, &input(), "kf 0", true).unwrap();
        p.optimise(&map, &[(0, cam)]).unwrap();
        let st = p.state(40).unwrap();
        assert_eq!(st.logits.len(), 40 * 8);
        // Every Gaussian the view sees was supervised once; none twice.
        assert!(st.supervision.iter().all(|&s| s == 0.0 || s == 1.0));
        assert!(st.supervision.iter().filter(|&&s| s == 1.0).count() >= 30);
        // A window without targets (frame 7 was never observed) after 5 Gaussians were
        // inserted: nothing is optimised, and the state still covers all 45 with zeros.
        p.optimise(&map, &[(7, cam)]).unwrap();
        let st2 = p.state(45).unwrap();
        assert_eq!((st2.logits.len(), st2.supervision.len()), (45 * 8, 45));
        assert_eq!(st2.logits[..40 * 8], st.logits[..]);
        assert!(st2.logits[40 * 8..].iter().all(|&z| z == 0.0));
        assert!(st2.supervision[40..].iter().all(|&s| s == 0.0));
        // Restored into a fresh phase: the same EMA counts (not a restart's N = 1), logits
        // and reservoir; the next update continues the average.
        let mut q = phase(&gpu);
        q.restore(&st).unwrap();
        let vq = q.vq.as_ref().unwrap();
        let counts = vq.read_counts().unwrap();
        for (a, b) in counts.iter().zip(&st.vq.counts) {
            assert!(
                (a - b).abs() <= 1e-6 * b.abs().max(1.0),
                "{counts:?} vs {:?}",
                st.vq.counts
            );
        }
        assert!(counts.iter().any(|&n| (n - 1.0).abs() > 0.1), "{counts:?}");
        assert_eq!(q.state(40).unwrap(), st);
    }
}
