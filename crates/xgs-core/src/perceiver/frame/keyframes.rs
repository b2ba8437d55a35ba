//! The keyframe policy, MonoGS-style, as pure functions over what the rasterizer reports: the
//! per-Gaussian touched counts of a render (`RenderOutput::touched`) and camera poses.
//!
//! A Gaussian is *visible* in a frame when its touched count is > 0. Covisibility of two frames
//! is over the Gaussians visible in both. Touched arrays of different lengths are allowed: the
//! map grows between renders (insertion appends), so a missing tail means "not visible".
//! Poses are camera-to-world ([`Pose`]), so the distance between two frames is the distance
//! between their centres (MonoGS's `‖(T_i T_j⁻¹).t‖` for world-to-camera poses).

use rand::Rng;
use rand::seq::index::sample;

use crate::perceiver::config::KeyframeConfig;
use crate::se3::Pose;

/// `(intersection, union)` of the Gaussians touched (> 0) in `a` and in `b`.
pub fn covisibility(a: &[u32], b: &[u32]) -> (usize, usize) {
    let n = a.len().max(b.len());
    let (mut inter, mut union) = (0, 0);
    for i in 0..n {
        let va = a.get(i).is_some_and(|&c| c > 0);
        let vb = b.get(i).is_some_and(|&c| c > 0);
        inter += (va && vb) as usize;
        union += (va || vb) as usize;
    }
    (inter, union)
}

/// Intersection over union of the visible sets; 0 when nothing is visible in either.
pub fn overlap_iou(a: &[u32], b: &[u32]) -> f64 {
    let (i, u) = covisibility(a, b);
    if u == 0 { 0.0 } else { i as f64 / u as f64 }
}

/// Intersection over the smaller visible set (MonoGS's eviction ratio): a keyframe that sees
/// a subset of the current view scores 1 even when the current view sees much more.
pub fn overlap_min(a: &[u32], b: &[u32]) -> f64 {
    let (i, _) = covisibility(a, b);
    let na = a.iter().filter(|&&c| c > 0).count();
    let nb = b.iter().filter(|&&c| c > 0).count();
    let d = na.min(nb);
    if d == 0 { 0.0 } else { i as f64 / d as f64 }
}

/// MonoGS `get_median_depth`: the median of the rendered depth over pixels with depth > 0
/// and rendered alpha > `min_alpha` (MonoGS: 0.95), `None` when no pixel qualifies. `depth` and
/// `alpha` are `RenderOutput::depth` / `::alpha` of the same render.
pub fn median_depth(depth: &[f32], alpha: &[f32], min_alpha: f32) -> Option<f64> {
    let mut v: Vec<f32> = depth
        .iter()
        .zip(alpha)
        .filter(|&(&d, &a)| d.is_finite() && d > 0.0 && a > min_alpha)
        .map(|(&d, _)| d)
        .collect();
    if v.is_empty() {
        return None;
    }
    let mid = (v.len() - 1) / 2;
    // The lower median, as torch.median returns.
    let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m as f64)
}

/// MonoGS `is_keyframe`: a keyframe when the camera moved more than `translation_factor` ×
/// median depth from the last keyframe, or when covisibility (IoU) dropped below `overlap`
/// and it moved at least `min_translation_factor` × median depth.
pub fn should_add_keyframe(
    last_kf_pose: &Pose,
    pose: &Pose,
    median_depth: f64,
    overlap_ratio: f64,
    cfg: &KeyframeConfig,
) -> bool {
    let dist = (pose.translation.vector - last_kf_pose.translation.vector).norm();
    // A non-finite or non-positive median depth (empty render) leaves only the overlap test.
    let depth = if median_depth.is_finite() && median_depth > 0.0 {
        median_depth
    } else {
        0.0
    };
    let far = depth > 0.0 && dist > cfg.translation_factor * depth;
    let moved = dist > cfg.min_translation_factor * depth;
    far || (overlap_ratio < cfg.overlap && moved)
}

/// One keyframe of the window.
#[derive(Clone, Debug, PartialEq)]
pub struct Keyframe {
    /// Index of the frame in the sequence.
    pub frame: usize,
    /// Timestamp (seconds).
    pub stamp: f64,
    /// Camera-to-world.
    pub pose: Pose,
    /// Per-Gaussian touched counts of its latest render.
    pub touched: Vec<u32>,
}

/// The sliding window of keyframes, newest first, plus the frame indices of every keyframe
/// ever inserted (for the random older keyframes mapping also optimises).
#[derive(Clone, Debug, PartialEq)]
pub struct KeyframeWindow {
    capacity: usize,
    protected: usize,
    cutoff: f64,
    entries: Vec<Keyframe>,
    history: Vec<usize>,
}

impl KeyframeWindow {
    /// An empty window with `cfg.window` slots (at least 1).
    pub fn new(cfg: &KeyframeConfig) -> Self {
        KeyframeWindow {
            capacity: cfg.window.max(1),
            protected: cfg.protected.max(1),
            cutoff: cfg.cutoff,
            entries: Vec::new(),
            history: Vec::new(),
        }
    }

    /// Window size N_win.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Keyframes in the window.
    pub fn len(&self) -> usize {
        self.entries.len()
    }
    /// No keyframe yet.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
    /// Window keyframes, newest first.
    pub fn keyframes(&self) -> &[Keyframe] {
        &self.entries
    }
    /// The most recent keyframe.
    pub fn newest(&self) -> Option<&Keyframe> {
        self.entries.first()
    }
    /// `(frame, camera-to-world)` of the window's keyframes, newest first.
    pub fn poses(&self) -> Vec<(usize, Pose)> {
        self.entries.iter().map(|k| (k.frame, k.pose)).collect()
    }
    /// Frame indices of the window, newest first.
    pub fn frames(&self) -> Vec<usize> {
        self.entries.iter().map(|k| k.frame).collect()
    }
    /// Frame indices of every keyframe ever inserted, in insertion order.
    pub fn history(&self) -> &[usize] {
        &self.history
    }

    /// Whether frame `frame` at `pose`, with touched counts `touched`, becomes a keyframe. The
    /// first frame always does; then at least `min_interval` frames must have passed; while
    /// the window is not full, low covisibility alone decides (MonoGS fills the window fast),
    /// after that [`should_add_keyframe`].
    pub fn should_add(
        &self,
        frame: usize,
        pose: &Pose,
        median_depth: f64,
        touched: &[u32],
        cfg: &KeyframeConfig,
    ) -> bool {
        let Some(last) = self.newest() else {
            return true;
        };
        if frame < last.frame.saturating_add(cfg.min_interval) || frame <= last.frame {
            return false;
        }
        let iou = overlap_iou(touched, &last.touched);
        if self.len() < self.capacity {
            return iou < cfg.overlap;
        }
        should_add_keyframe(&last.pose, pose, median_depth, iou, cfg)
    }

    /// Inserts `kf` as the newest keyframe and evicts, returning what left the window. Among
    /// the unprotected keyframes, the one with the lowest overlap (intersection over the
    /// smaller set) with `kf`, if ≤ `cutoff`, goes first; then, while over capacity, the one
    /// with the highest MonoGS distance score `√d(i, new) · Σ_j 1 / d(i, j)` — far from the
    /// current view and crowded by the others.
    pub fn insert(&mut self, kf: Keyframe) -> Vec<Keyframe> {
        self.history.push(kf.frame);
        self.entries.insert(0, kf);
        let mut evicted = Vec::new();
        let start = self.protected.min(self.entries.len());
        let new_touched = &self.entries[0].touched;
        let mut worst: Option<(usize, f64)> = None;
        for (i, k) in self.entries.iter().enumerate().skip(start) {
            let r = overlap_min(new_touched, &k.touched);
            // `<=` on ties keeps the later (older) keyframe, as MonoGS removes its oldest.
            if r <= self.cutoff && worst.is_none_or(|(_, w)| r <= w) {
                worst = Some((i, r));
            }
        }
        if let Some((i, _)) = worst {
            evicted.push(self.entries.remove(i));
        }
        while self.entries.len() > self.capacity {
            let start = self.protected.min(self.entries.len() - 1);
            let c0 = self.entries[0].pose.translation.vector;
            let centre = |k: &Keyframe| k.pose.translation.vector;
            let mut best: Option<(usize, f64)> = None;
            for (i, ki) in self.entries.iter().enumerate().skip(start) {
                let ci = centre(ki);
                let crowd: f64 = (self.entries.iter().enumerate().skip(start))
                    .filter(|&(j, _)| j != i)
                    .map(|(_, kj)| 1.0 / ((ci - centre(kj)).norm() + 1e-6))
                    .sum();
                let score = (ci - c0).norm().sqrt() * crowd;
                if best.is_none_or(|(_, b)| score > b) {
                    best = Some((i, score));
                }
            }
            // With start ≤ len − 1 the loop ran at least once.
            let i = best.map_or(self.entries.len() - 1, |(i, _)| i);
            evicted.push(self.entries.remove(i));
        }
        evicted
    }

    /// Replaces the touched counts of keyframe `frame` (after a mapping render). Returns false
    /// when `frame` is not in the window.
    pub fn set_touched(&mut self, frame: usize, touched: Vec<u32>) -> bool {
        match self.entries.iter_mut().find(|k| k.frame == frame) {
            Some(k) => {
                k.touched = touched;
                true
            }
            None => false,
        }
    }

    /// Updates the pose of keyframe `frame` (joint pose refinement). False when absent.
    pub fn set_pose(&mut self, frame: usize, pose: Pose) -> bool {
        match self.entries.iter_mut().find(|k| k.frame == frame) {
            Some(k) => {
                k.pose = pose;
                true
            }
            None => false,
        }
    }

    /// Follows a map compaction (`insert::compact` with the same `keep`): drops the counts of
    /// removed Gaussians so indices keep pointing at the same Gaussians.
    pub fn compact(&mut self, keep: &[bool]) {
        for k in &mut self.entries {
            let old = std::mem::take(&mut k.touched);
            k.touched = old
                .into_iter()
                .zip(keep.iter().chain(std::iter::repeat(&true)))
                .filter_map(|(c, &kp)| kp.then_some(c))
                .collect();
        }
    }

    /// Up to `k` distinct frame indices of past keyframes no longer in the window, chosen
    /// uniformly at random, for mapping to optimise alongside the window.
    pub fn pick_random_older<R: Rng + ?Sized>(&self, k: usize, rng: &mut R) -> Vec<usize> {
        let in_window = self.frames();
        let mut older: Vec<usize> = self
            .history
            .iter()
            .copied()
            .filter(|f| !in_window.contains(f))
            .collect();
        older.sort_unstable();
        older.dedup();
        let k = k.min(older.len());
        sample(rng, older.len(), k)
            .into_iter()
            .map(|i| older[i])
            .collect()
    }

    /// Rebuilds a window from a checkpoint: `entries` newest first, `history` in insertion
    /// order. Entries beyond the capacity are dropped.
    pub fn restore(cfg: &KeyframeConfig, mut entries: Vec<Keyframe>, history: Vec<usize>) -> Self {
        let mut w = KeyframeWindow::new(cfg);
        entries.truncate(w.capacity);
        w.entries = entries;
        w.history = history;
        w
    }
}
