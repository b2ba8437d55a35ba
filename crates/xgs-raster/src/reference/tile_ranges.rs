//! Reference of `tile_ranges`: each tile's `[start, end)` run in a tile-sorted intersection list
//! (`[0, 0]` for a tile with none).

/// Per tile, the run `[start, end)` of `tile_from_isect` (sorted by tile) that holds it.
pub fn tile_ranges(tile_from_isect: &[u32], tiles: usize) -> Vec<[u32; 2]> {
    let mut ranges = vec![[0u32; 2]; tiles];
    for (i, &t) in tile_from_isect.iter().enumerate() {
        let r = &mut ranges[t as usize];
        if i == 0 || tile_from_isect[i - 1] != t {
            r[0] = i as u32;
        }
        r[1] = i as u32 + 1;
    }
    ranges
}
