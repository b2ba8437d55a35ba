//! The `xgs` command: a thin shell over xgs-core and xgs-raster. It parses arguments, drives
//! progress output and maps errors to exit codes; it must not hold algorithms of its own.
//!
//! Exit codes: 0 success (also when stdout is a pipe closed early, as `xgs … | head`), 1 a
//! failure, 2 a usage error (clap's convention), 130 a run stopped by Ctrl-C (after writing
//! its checkpoint and partial outputs).

mod cmd;
mod out;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "xgs",
    version,
    about = "Perceive and think through 3D Gaussian Splatting"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Online SLAM over a sequence (default: the built-in synthetic scene).
    Run(cmd::run::RunArgs),
    /// Print the default SLAM configuration, every knob with its meaning and unit (TOML, for
    /// `xgs run --config`).
    Config(cmd::run::ConfigArgs),
    /// List GPU adapters with the features and limits xgs uses.
    Info(cmd::GpuArgs),
    /// Render a built-in scene to PNGs (a GPU smoke test).
    Render(cmd::render::RenderArgs),
    /// Benchmarks (print the adapter, sizes, timings and ratios).
    Bench(cmd::bench::BenchArgs),
    /// Render a procedural room with ground truth (TUM layout + semantic inputs).
    Synth(cmd::synth::SynthArgs),
    /// Evaluate results against ground truth.
    Eval(cmd::eval::EvalArgs),
    /// Ground a text prompt in a semantic map (prompt embedding from the map's encoder).
    Query(cmd::query::QueryArgs),
    /// Serve the splat viewer for a run folder, a map folder or a 3DGS PLY (prints the URL).
    View(cmd::view::ViewArgs),
}

fn main() -> std::process::ExitCode {
    // Mesa's implicit device-select Vulkan layer probes Wayland/X11 and prints
    // "error: XDG_RUNTIME_DIR is invalid or not set" on machines without a display. xgs picks
    // its adapter itself, so the layer has nothing to do: turn it off unless the user set it.
    // Safe here: no other thread exists yet.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and --version go to stdout with success; usage errors exit 2.
            let _ = e.print();
            return std::process::ExitCode::from(e.exit_code().clamp(0, 255) as u8);
        }
    };
    let result = match &cli.command {
        Command::Run(a) => cmd::run::run(a),
        Command::Config(a) => cmd::run::config(a),
        Command::Info(a) => cmd::info::run(a.adapter()),
        Command::Render(a) => cmd::render::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Synth(a) => cmd::synth::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Query(a) => cmd::query::run(a, a.gpu.adapter()),
        Command::View(a) => cmd::view::run(a),
    }
    .and_then(|()| out::flush());
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if out::is_broken_pipe(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<cmd::run::Interrupted>() {
            Some(i) => {
                eprintln!("{i}");
                std::process::ExitCode::from(130)
            }
            None => {
                eprintln!("error: {e:#}");
                std::process::ExitCode::FAILURE
            }
        },
    }
}
