//! One module per subcommand; each parses its own arguments and calls into xgs-core or
//! xgs-raster.

pub mod bench;
pub mod bench_semantic;
pub mod bench_thinker;
pub mod bench_tracker;
pub mod eval;
pub mod eval_grounding;
pub mod info;
pub mod progress;
pub mod query;
pub mod render;
pub mod run;
pub mod synth;
pub mod values;
pub mod view;
pub mod view_live;

use std::path::Path;

/// The flag of every command that opens a GPU.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct GpuArgs {
    /// GPU adapter to use, by name substring (e.g. "llvmpipe" for Mesa's CPU Vulkan); default:
    /// $XGS_ADAPTER, else the most capable one (`xgs info` lists them).
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

impl GpuArgs {
    pub fn adapter(&self) -> Option<&str> {
        self.adapter.as_deref()
    }
}

use xgs_core::map::{MapData, write_ply};
use xgs_raster::{Camera, Gaussians};

/// Writes `g` as a standard 3DGS PLY and the camera beside it as `<path>.json`, in the format
/// `gsplat_bench.py --camera` reads: world-to-camera `viewmat` (row-major 4×4), `K`, size.
pub fn save_scene(path: &Path, g: &Gaussians, cam: &Camera) -> anyhow::Result<()> {
    write_ply(
        path,
        &MapData {
            gaussians: g.clone(),
            semantic: None,
        },
    )?;
    let r = &cam.rotation;
    let t = &cam.translation;
    let json = serde_json::json!({
        "viewmat": [
            [r[0][0], r[0][1], r[0][2], t[0]],
            [r[1][0], r[1][1], r[1][2], t[1]],
            [r[2][0], r[2][1], r[2][2], t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ],
        "K": [[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]],
        "width": cam.width,
        "height": cam.height,
    });
    let cam_path = path.with_extension("json");
    xgs_core::io::write_atomic(&cam_path, serde_json::to_string_pretty(&json)?.as_bytes())?;
    Ok(())
}
