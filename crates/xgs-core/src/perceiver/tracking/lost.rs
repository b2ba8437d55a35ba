//! Whether a pass's pose can be trusted. Two kinds of test, run at different times: the hard
//! ones (a non-finite pose or loss, too little of the map in view) judge every pass, since
//! no later pass can start from such a pose; the divergence test (a loss or inlier ratio far
//! from the recent frames') judges a frame once, on the pass it ends with, because an early
//! pass linearised far from the truth ends on a higher cost than the frames before it. The
//! frame's method and Adam's refinement after Gauss–Newton keep separate histories: their
//! losses are on different scales.

use std::collections::VecDeque;

use super::tracker::{Candidate, History, RECENT, Tracked, Tracker};
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::mapping::snapshot::MapSnapshot;
use crate::se3::{Pose, pose_finite};

/// A frame whose final loss exceeds this many times the median of recent frames' is lost.
const DIVERGENCE_FACTOR: f32 = 4.0;
/// A frame that sees fewer than this fraction of the Gaussians the newest keyframe saw is lost.
const MIN_VISIBLE_FRACTION: f64 = 0.15;
/// A Gauss–Newton frame keeping fewer inliers than this fraction of the recent frames' median
/// is lost: a robust cost judges only the pairs the alignment kept, and a frame of another
/// place keeps few (measured at 48×36: 0.34–0.43 tracked, 0.0 for another scene's frames).
const INLIER_DROP: f32 = 0.3;

impl Tracker {
    /// A pass's result as [`Tracked`]: lost (back to `init`, identity exposure) when its pose
    /// or loss is not finite or it sees too little of the map. The divergence test is
    /// [`Tracker::judge`]'s, once per frame.
    pub(super) fn conclude(&mut self, c: Candidate, init: &Pose, map: &MapSnapshot) -> Tracked {
        let visible = c.touched.iter().filter(|&&n| n > 0).count();
        let lost_reason = self.hard_lost_reason(&c.pose, c.loss, visible, map);
        let t = Tracked {
            pose: c.pose,
            iterations: c.iterations,
            converged: c.converged,
            lost: false,
            lost_reason: String::new(),
            loss: c.loss,
            inlier_ratio: c.inlier_ratio,
            touched: c.touched,
            visible,
            median_depth: c.median_depth,
            exposure: c.exposure,
            fwd_ms: c.gpu_ms.0,
            bwd_ms: c.gpu_ms.1,
        };
        if lost_reason.is_empty() {
            t
        } else {
            mark_lost(t, init, lost_reason)
        }
    }

    /// The divergence test of a frame's final pass: lost (back to `init`) when its loss is
    /// far above the recent frames' in `history`; else its loss joins `history`.
    pub(super) fn judge(&mut self, t: Tracked, init: &Pose, history: History) -> Tracked {
        if t.lost {
            return t;
        }
        let recent = self.history(history);
        if let Some(m) = median(recent)
            && recent.len() >= 4
            && t.loss > DIVERGENCE_FACTOR * m
        {
            let why = format!("loss {:.4} vs recent median {m:.4}", t.loss);
            return mark_lost(t, init, why);
        }
        if let (Some(r), Some(m)) = (t.inlier_ratio, median(&self.recent_inliers))
            && self.recent_inliers.len() >= 4
            && r < INLIER_DROP * m
        {
            let why = format!("inliers {r:.3} of the pixels vs recent median {m:.3}");
            return mark_lost(t, init, why);
        }
        self.remember_loss(t.loss, history);
        if let Some(r) = t.inlier_ratio {
            self.recent_inliers.push_back(r);
            if self.recent_inliers.len() > RECENT {
                self.recent_inliers.pop_front();
            }
        }
        t
    }

    /// Why a pass's result cannot be a pose (empty when it can).
    fn hard_lost_reason(
        &self,
        pose: &Pose,
        last_loss: f32,
        visible: usize,
        map: &MapSnapshot,
    ) -> String {
        let kf_visible = map.newest().touched.iter().filter(|&&c| c > 0).count();
        if !pose_finite(pose) || !last_loss.is_finite() {
            "non-finite pose or loss".into()
        } else if (visible as f64) < MIN_VISIBLE_FRACTION * kf_visible as f64 {
            format!("sees {visible} Gaussians, the newest keyframe {kf_visible}")
        } else {
            String::new()
        }
    }

    fn history(&self, h: History) -> &VecDeque<f32> {
        match h {
            History::Main => &self.recent_losses,
            History::Refine => &self.refine_losses,
        }
    }

    fn remember_loss(&mut self, loss: f32, h: History) {
        let recent = match h {
            History::Main => &mut self.recent_losses,
            History::Refine => &mut self.refine_losses,
        };
        recent.push_back(loss);
        if recent.len() > RECENT {
            recent.pop_front();
        }
    }
}

/// `t` as a lost frame: back at `init`, identity exposure, `why` its reason.
fn mark_lost(t: Tracked, init: &Pose, why: String) -> Tracked {
    Tracked {
        pose: *init,
        lost: true,
        lost_reason: why,
        exposure: Exposure::default(),
        ..t
    }
}

fn median(v: &VecDeque<f32>) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mut s: Vec<f32> = v.iter().copied().collect();
    s.sort_by(f32::total_cmp);
    Some(s[(s.len() - 1) / 2])
}
