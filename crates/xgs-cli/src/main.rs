//! The `xgs` command: a thin shell over xgs-core and xgs-raster. It parses arguments, drives
//! progress output and maps errors to exit codes; it must not hold algorithms of its own.

mod cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "xgs",
    version,
    about = "Perceive and think through 3D Gaussian Splatting"
)]
struct Cli {
    /// GPU adapter to use, by name substring (e.g. "llvmpipe"); default: $XGS_ADAPTER, else the
    /// most capable one.
    #[arg(long, global = true)]
    adapter: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List GPU adapters with the features and limits xgs uses.
    Info,
    /// Render a built-in scene to PNGs (a GPU smoke test).
    Render(cmd::render::RenderArgs),
    /// Benchmarks.
    Bench(cmd::bench::BenchArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let adapter = cli.adapter.as_deref();
    let result = match &cli.command {
        Command::Info => cmd::info::run(adapter),
        Command::Render(a) => cmd::render::run(a, adapter),
        Command::Bench(a) => cmd::bench::run(a, adapter),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
