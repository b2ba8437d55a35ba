//! One module per subcommand.

pub mod bench;
pub mod info;
pub mod render;

use std::path::Path;

use xgs_raster::{Camera, Gaussians};

/// Writes `g` as a 3DGS PLY and the camera beside it as `<path>.json` (gsplat_bench's format).
pub fn save_scene(path: &Path, g: &Gaussians, cam: &Camera) -> anyhow::Result<()> {
    let _ = (path, g, cam);
    anyhow::bail!("--save-scene: PLY writing is wired in with xgs-core's map module")
}
