//! Reference of `densify_stats`, in f64: per Gaussian not culled by the last render, add
//! `‖(∂L/∂x · W/2, ∂L/∂y · H/2)‖` (its screen-space mean gradient in NDC units, as 3DGS
//! accumulates it) and one view to `(sum, views)`.

/// Adds one render's statistics into `stats` (`(Σ‖g‖, views)` per Gaussian). `visible[i]`:
/// the render did not cull Gaussian `i`; `v_xy[i]`: its pixel-space mean gradient;
/// `half_size`: half the render's (width, height).
pub fn densify_stats(
    stats: &mut [[f64; 2]],
    visible: &[bool],
    v_xy: &[[f64; 2]],
    half_size: [f64; 2],
) {
    for ((s, &vis), g) in stats.iter_mut().zip(visible).zip(v_xy) {
        if vis {
            s[0] += (g[0] * half_size[0]).hypot(g[1] * half_size[1]);
            s[1] += 1.0;
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn culled_gaussians_add_nothing_and_views_count() {
        let mut s = vec![[0.0; 2]; 3];
        let vis = [true, false, true];
        let g = [[3.0, 0.0], [1.0, 1.0], [0.0, 0.0]];
        super::densify_stats(&mut s, &vis, &g, [2.0, 1.0]);
        super::densify_stats(&mut s, &vis, &g, [2.0, 1.0]);
        assert_eq!(s, vec![[12.0, 2.0], [0.0, 0.0], [0.0, 2.0]]);
    }
}
