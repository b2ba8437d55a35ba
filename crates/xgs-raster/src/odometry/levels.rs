//! The image pyramid's levels: how many an image has, and where each lies in the pyramid
//! buffers.

/// The coarsest level keeps at least this many pixels on its shorter side.
pub const MIN_LEVEL_SIDE: u32 = 16;

#[derive(Clone, Copy, Debug)]
pub(super) struct Level {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) offset: u32,
}

/// Pyramid levels for `width × height` when `wanted` are asked for.
pub fn level_count(width: u32, height: u32, wanted: usize) -> usize {
    let mut n = 1;
    while n < wanted && (width.min(height) >> n) >= MIN_LEVEL_SIDE {
        n += 1;
    }
    n
}
