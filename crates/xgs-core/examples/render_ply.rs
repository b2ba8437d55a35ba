//! Renders a 3DGS PLY (as written by 3DGS, gsplat or `xgs run`) to a PNG.
//!
//! ```text
//! cargo run -p xgs-core --example render_ply -- map.ply out.png [width height]
//! ```
//!
//! The camera looks down +z (OpenCV axes) at the Gaussians' centroid from far enough back that
//! the bulk of them fits the view; a PLY has no cameras of its own, and this is the framing that
//! needs no arguments. The render goes through `xgs_raster::render`, the rasterizer's front door.

use std::path::PathBuf;
use std::process::ExitCode;

use xgs_raster::{Camera, GpuContext, GpuGaussians, RenderOptions, Renderer};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("render_ply: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: render_ply <map.ply> <out.png> [width height]";
    let (ply, png, width, height) = match args.as_slice() {
        [ply, png] => (ply, png, 640, 480),
        [ply, png, w, h] => (ply, png, w.parse()?, h.parse()?),
        _ => return Err(usage.into()),
    };
    if width == 0 || height == 0 {
        return Err(format!("image size {width}×{height}: both must be positive").into());
    }
    let map = xgs_core::map::read_ply(&PathBuf::from(ply))?;
    let g = map.gaussians;
    if g.is_empty() {
        return Err(format!("{ply}: no Gaussians").into());
    }
    let camera = framing(&g.means, width, height);

    let gpu = GpuContext::new(None)?;
    eprintln!("adapter: {}", gpu.describe());
    let gaussians = GpuGaussians::upload(&gpu, &g)?;
    let mut renderer = Renderer::new(&gpu);
    let rendered = xgs_raster::render(
        &mut renderer,
        &gaussians,
        &camera,
        &RenderOptions::default(),
    )?;
    let out = rendered.into_output();

    let to8 = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let image = image::RgbImage::from_fn(out.width, out.height, |x, y| {
        image::Rgb(out.rgb[(y * out.width + x) as usize].map(to8))
    });
    image.save(png).map_err(|e| format!("{png}: {e}"))?;
    eprintln!(
        "{png}: {}×{} from {} Gaussians",
        out.width,
        out.height,
        g.len()
    );
    Ok(())
}

/// A camera with the world's axes (R = I) placed behind the centroid of `means` on −z, at the
/// distance where the 90th-percentile spread around the centroid fills about 80% of the
/// narrower image side.
fn framing(means: &[[f32; 3]], width: u32, height: u32) -> Camera {
    let finite: Vec<[f32; 3]> = means
        .iter()
        .copied()
        .filter(|m| m.iter().all(|v| v.is_finite()))
        .collect();
    let n = finite.len().max(1) as f32;
    let mut c = [0.0f32; 3];
    for m in &finite {
        for (ck, mk) in c.iter_mut().zip(m) {
            *ck += mk / n;
        }
    }
    // A percentile, not the maximum: stray far-away Gaussians would shrink the subject to a dot.
    let mut spread: Vec<f32> = finite
        .iter()
        .map(|m| (m[0] - c[0]).abs().max((m[1] - c[1]).abs()))
        .collect();
    spread.sort_by(f32::total_cmp);
    let r = spread
        .get(spread.len() * 9 / 10)
        .copied()
        .unwrap_or(1.0)
        .max(1e-3);
    let f = 0.9 * width as f32;
    let half = 0.5 * width.min(height) as f32;
    let distance = f * r / (0.8 * half);
    let eye = [c[0], c[1], c[2] - distance];
    let mut camera = Camera::identity(width, height, f, f, width as f32 / 2.0, height as f32 / 2.0);
    camera.translation = [-eye[0], -eye[1], -eye[2]];
    camera.near = (distance * 1e-3).max(1e-4);
    camera.far = distance * 1e3;
    camera
}
