// No kernel: the splat rule, the one copy that rasterize.wgsl, rasterize_backward.wgsl and
// include/semantic_walk.wgsl splice in at `SPLAT_ALPHA` (crates/xgs-raster/src/kernels/
// rasterize.rs, `splat_alpha`), so every rasterizer and backward evaluates it in this one
// operation order and they agree bit for bit on which splats blend. Spliced, not called: the
// call inside the per-entry loop cost the forward 0.3-1 % of its GPU time.
// For the splat with inverse 2D covariance `CONIC` (A, B, C), mean `XY` and opacity `OPACITY`
// at pixel centre `px`: its offset `d`, its Gaussian's exponent `power` = -(A dx^2 + C dy^2)/2
// - B dx dy, `gauss` = exp(power), `raw_alpha` = opacity gauss, and the blend `alpha` =
// min(ALPHA_MAX, raw_alpha), or 0 where the rasterizer skips the splat (power > 0: a
// degenerate conic; or alpha < ALPHA_MIN, 3DGS's 1/255 cut).
            let d = px - {{XY}};
            let power = -0.5 * ({{CONIC}}.x * d.x * d.x + {{CONIC}}.z * d.y * d.y) - {{CONIC}}.y * d.x * d.y;
            let gauss = exp(power);
            let raw_alpha = {{OPACITY}} * gauss;
            let clamped_alpha = min(ALPHA_MAX, raw_alpha);
            let alpha = select(clamped_alpha, 0.0, power > 0.0 || clamped_alpha < ALPHA_MIN);
