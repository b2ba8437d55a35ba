//! Runs the Perceiver over a TUM RGB-D folder, frame by frame, and writes the map as a standard
//! 3DGS PLY (viewable in any splat viewer).
//!
//! ```text
//! cargo run --release -p xgs-core --example run_tum -- <tum-folder> <map.ply> [max-frames] [config.toml]
//! ```
//!
//! The configuration is `SlamConfig::default()` unless a TOML file (as `xgs config` prints)
//! is given.
//!
//! `xgs run` does the same with outputs, a report and checkpoints ([`xgs_core::perceiver::online::run`]);
//! this is the loop underneath, for embedding the Perceiver in your own program.

use std::path::Path;

use xgs_core::{GpuContext, OpenOptions, Perceiver, SlamConfig};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [seq, out, rest @ ..] = &args[..] else {
        eprintln!("usage: run_tum <tum-folder> <map.ply> [max-frames] [config.toml]");
        std::process::exit(2);
    };
    // xgs-core's errors name the file and the problem; print them as such.
    if let Err(e) = run(seq, out, rest) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run(seq: &str, out: &str, rest: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let max_frames = rest.first().map(|n| n.parse::<usize>()).transpose()?;
    let cfg = match rest.get(1) {
        Some(path) => SlamConfig::read(Path::new(path))?,
        None => SlamConfig::default(),
    };

    // The layout is detected (TUM here, but any supported layout works); images are
    // undistorted when the camera has distortion.
    let opts = OpenOptions {
        max_frames,
        ..OpenOptions::default()
    };
    let seq = xgs_core::open_sequence(Path::new(seq), &opts)?;
    let gpu = GpuContext::new(None)?;
    println!("{} on {}", seq.layout(), gpu.describe());

    let mut perceiver = Perceiver::new(&gpu, seq.intrinsics(), &cfg)?;
    for frame in seq {
        let r = perceiver.process(frame?)?;
        let t = r.pose.translation.vector;
        println!(
            "frame {:4}  t = ({:+.3}, {:+.3}, {:+.3}) m{}{}",
            r.index,
            t.x,
            t.y,
            t.z,
            if r.keyframe { "  keyframe" } else { "" },
            if r.lost { "  LOST" } else { "" },
        );
    }

    // Waits for mapping and runs the final colour refinement.
    let finished = perceiver.finish()?;
    let map = finished.map()?;
    xgs_core::write_ply(Path::new(out), &map)?;
    println!(
        "{} frames, {} keyframes, {} Gaussians -> {out}",
        finished.trajectory.len(),
        finished.keyframes.len(),
        map.gaussians.len()
    );
    Ok(())
}
