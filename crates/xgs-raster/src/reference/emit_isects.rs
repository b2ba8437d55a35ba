//! Reference of `emit_isects`: one (tile, Gaussian) pair per output tile each Gaussian's
//! rectangle covers, Gaussians in depth order, tiles row-major inside a rectangle.

/// `rects[g]` = inclusive tile rectangle `(x0, y0, x1, y1)` of Gaussian `g` (empty when
/// `x0 > x1` or `y0 > y1`); `gaussian_from_sorted` = the depth order. Returns
/// `(tile_from_isect, gaussian_from_isect)`.
pub fn emit_isects(
    rects: &[[u32; 4]],
    gaussian_from_sorted: &[u32],
    tiles_x: u32,
) -> (Vec<u32>, Vec<u32>) {
    let mut tiles = Vec::new();
    let mut gaussians = Vec::new();
    for &g in gaussian_from_sorted {
        let [x0, y0, x1, y1] = rects[g as usize];
        if x0 > x1 || y0 > y1 {
            continue;
        }
        for ty in y0..=y1 {
            for tx in x0..=x1 {
                tiles.push(ty * tiles_x + tx);
                gaussians.push(g);
            }
        }
    }
    (tiles, gaussians)
}
