//! `xgs render`: renders a built-in scene of random Gaussians and writes RGB, depth and alpha
//! PNGs — a smoke test of the GPU pipeline on any machine.

use std::path::PathBuf;

use xgs_raster::random::random_gaussians;
use xgs_raster::{Camera, GpuContext, GpuGaussians, RenderOptions, Renderer};

#[derive(clap::Args)]
pub struct RenderArgs {
    /// Output folder (created if needed): rgb.png, depth.png, alpha.png.
    #[arg(long, value_name = "DIR", default_value = "xgs-render")]
    pub out: PathBuf,
    /// Number of random Gaussians in the scene.
    #[arg(long, default_value_t = 20_000)]
    pub gaussians: usize,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320, value_parser = super::values::at_least_1::<u32>)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 240, value_parser = super::values::at_least_1::<u32>)]
    pub height: u32,
    /// Grid stride (1 = every pixel).
    #[arg(long, default_value_t = 1, value_parser = super::values::at_least_1::<u32>)]
    pub stride: u32,
    #[command(flatten)]
    pub gpu: super::GpuArgs,
}

pub fn run(a: &RenderArgs) -> anyhow::Result<()> {
    let adapter = a.gpu.adapter();
    let gpu = GpuContext::new(adapter)?;
    eprintln!("adapter: {}", gpu.describe());
    let f = a.width as f32 * 0.85;
    let cam = Camera::identity(
        a.width,
        a.height,
        f,
        f,
        a.width as f32 / 2.0,
        a.height as f32 / 2.0,
    );
    let host = random_gaussians(a.gaussians, 0, -3.0, &cam, 1);
    let g = GpuGaussians::upload(&gpu, &host)?;
    let mut r = Renderer::new(&gpu);
    let out = r.render(&g, &cam, &RenderOptions::grid(a.stride, 0, 0))?;
    std::fs::create_dir_all(&a.out).map_err(|e| anyhow::anyhow!("{}: {e}", a.out.display()))?;
    let (w, h) = (out.width, out.height);
    let to8 = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let rgb = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb(out.rgb[(y * w + x) as usize].map(to8))
    });
    let dmax = out.depth.iter().cloned().fold(1e-6f32, f32::max);
    let depth = image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([to8(out.depth[(y * w + x) as usize] / dmax)])
    });
    let alpha = image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([to8(out.alpha[(y * w + x) as usize])])
    });
    for (name, save) in [
        (
            "rgb.png",
            Box::new(|p: &std::path::Path| rgb.save(p))
                as Box<dyn Fn(&std::path::Path) -> image::ImageResult<()>>,
        ),
        ("depth.png", Box::new(|p: &std::path::Path| depth.save(p))),
        ("alpha.png", Box::new(|p: &std::path::Path| alpha.save(p))),
    ] {
        // Write beside, then rename: a reader never sees half an image.
        let final_path = a.out.join(name);
        let tmp = a.out.join(format!(".{name}.tmp.png"));
        save(&tmp).map_err(|e| anyhow::anyhow!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &final_path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", final_path.display()))?;
    }
    crate::outln!(
        "rendered {} Gaussians at {w}x{h} ({} intersections) into {}",
        a.gaussians,
        r.last_stats().intersections,
        a.out.display()
    )?;
    Ok(())
}
