//! A keyframe's two halves: the first edits the map, enters the window and plans the
//! optimisation the keyframe owes, so tracking gets a snapshot before any of it runs; the
//! second, once the owed iterations are spent, refreshes what the window learnt from the
//! optimised map (touched counts, exposures) and publishes the final snapshot. The budget is
//! planned here, at insertion, because it depends on the interval since the previous keyframe
//! and on what that one left undone.

use std::sync::Arc;
use std::time::Instant;

use xgs_raster::RenderOutput;

use super::mapper::{Mapper, StoredKeyframe, Work};
use super::snapshot::MapSnapshot;
use crate::Result;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::keyframes::Keyframe;
use crate::perceiver::frame::prepared_frame::unit_rgb;

impl Mapper {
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
    /// `mapping.iterations`, or beside tracking with `schedule.target_fps` what fits in the
    /// interval at the measured cost of an iteration (at least `schedule.min_iterations`).
    fn keyframe_budget(&self, interval: usize) -> u32 {
        let full = self.cfg.mapping.iterations;
        let s = &self.cfg.schedule;
        match self.budget.iteration_ms {
            Some(ms) if self.budget.beside_tracking && s.target_fps > 0.0 && ms > 0.0 => {
                let fits = interval as f64 * 1e3 / s.target_fps / ms;
                (fits.floor().min(f64::from(full)) as u32).max(s.min_iterations.min(full))
            }
            _ => full,
        }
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
}

fn ms(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}
