//! Uses xgs from outside its workspace: a few Gaussians written to a 3DGS PLY with xgs-core,
//! read back, rendered with xgs-raster's front door, differentiated, and saved as a PNG (the
//! path is the first argument). Exits non-zero, with the reason, when any step misbehaves.

use std::path::PathBuf;
use std::process::ExitCode;

use xgs_core::{GpuContext, MapData};
use xgs_raster::{Camera, Gaussians, OutputGrads, RenderOptions, Renderer};

fn main() -> ExitCode {
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("consumer.png"));
    match run(&out) {
        Ok(()) => {
            println!("xgs-consumer: wrote {}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("xgs-consumer: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(out: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let mut g = Gaussians::default();
    for (x, rgb) in [(-0.4, [1.0, 0.1, 0.1]), (0.0, [0.1, 1.0, 0.1]), (0.4, [0.1, 0.1, 1.0])] {
        g.push_rgb([x, 0.0, 2.0], [1.0, 0.0, 0.0, 0.0], [-2.3; 3], 3.0, rgb, &[]);
    }
    let dir = std::env::temp_dir().join(format!("xgs-consumer-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let ply = dir.join("three.ply");
    xgs_core::write_ply(&ply, &MapData { gaussians: g, semantic: None })?;
    let map = xgs_core::read_ply(&ply)?;
    std::fs::remove_dir_all(&dir)?;
    if map.gaussians.len() != 3 {
        return Err(format!("read {} Gaussians back, wrote 3", map.gaussians.len()).into());
    }

    let gpu = GpuContext::new(None)?;
    let mut renderer = Renderer::new(&gpu);
    let gaussians = xgs_raster::GpuGaussians::upload(&gpu, &map.gaussians)?;
    let (w, h) = (64, 48);
    let camera = Camera::identity(w, h, 60.0, 60.0, 32.0, 24.0);
    let rendered = xgs_raster::render(&mut renderer, &gaussians, &camera, &RenderOptions::default())?;
    let img = rendered.output();
    let centre = (h / 2 * w + w / 2) as usize;
    if img.alpha[centre] < 0.5 || img.rgb[centre][1] < img.rgb[centre][0] {
        return Err(format!("centre pixel {:?} (alpha {}) is not the green Gaussian", img.rgb[centre], img.alpha[centre]).into());
    }
    let bytes: Vec<u8> = img
        .rgb
        .iter()
        .flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
        .collect();
    image::save_buffer(out, &bytes, w, h, image::ExtendedColorType::Rgb8)?;

    // d(Σ green)/d(opacity) of the green Gaussian is positive: the backward reaches the map.
    let px = (w * h) as usize;
    let grads = OutputGrads { rgb: vec![[0.0, 1.0, 0.0]; px], ..Default::default() };
    let d = rendered.backward(&grads)?;
    if d.opacity_logits[1] <= 0.0 {
        return Err(format!("d(green)/d(opacity) = {} (expected > 0)", d.opacity_logits[1]).into());
    }
    Ok(())
}
