//! The once-per-keyframe edits of the map's host copy: pruning (occluders in front of the new
//! observation, near-transparent and oversized Gaussians), densification from the optimiser's
//! statistics, and insertion where the map is thin. The rules are CPU functions in `insert`
//! and `densify`; what they need from the mapper (its extent, the optimiser's statistics, the
//! window and semantic state to compact alike) is gathered here, so the rules stay testable
//! without a GPU.

use xgs_raster::{Gaussians, RenderOutput};

use super::insert::{InsertInput, back_project, centre_depths, compact, occluder_mask, prune_mask};
use super::mapper::{Mapper, RGB_ONLY_INITIAL_DEPTH, StoredKeyframe};
use crate::depth::DepthImage;
use crate::{Error, Result};

impl Mapper {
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

    /// Pruning: occluders in front of the new observation, near-transparent, oversized; then
    /// densification from the statistics of the iterations since the last keyframe (planned
    /// before compaction: the statistics are indexed like `g` before it).
    pub(super) fn prune_and_densify(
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
            super::densify::append(g, kids)?;
        }
        Ok(())
    }

    /// Insertion where the map is thin, from the keyframe's depth (RGB only: a guess).
    pub(super) fn insert(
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
        let params = super::densify::DensifyParams {
            grad_threshold: m.densify_grad_threshold as f32,
            split_scale: (m.densify_scale_fraction * self.extent.unwrap_or(1.0)) as f32,
            max_gaussians: m.max_gaussians,
        };
        let current = remove.iter().filter(|r| !**r).count();
        let plan = super::densify::densify_plan(&stats, &g.log_scales, remove, current, &params)?;
        if plan.growth() == 0 {
            return Ok(None);
        }
        for &i in &plan.split {
            remove[i] = true;
        }
        let seed = self.cfg.seed ^ (frame as u64).wrapping_mul(0xd1b5_4a32_d192_ed03);
        Ok(Some(super::densify::densify_children(g, &plan, seed)?))
    }
}
