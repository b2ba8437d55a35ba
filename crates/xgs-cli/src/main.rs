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
    /// Online SLAM over a sequence (default: the built-in synthetic scene).
    Run(cmd::run::RunArgs),
    /// Print the default SLAM configuration (TOML, for `xgs run --config`).
    Config(cmd::run::ConfigArgs),
    /// List GPU adapters with the features and limits xgs uses.
    Info,
    /// Render a built-in scene to PNGs (a GPU smoke test).
    Render(cmd::render::RenderArgs),
    /// Benchmarks.
    Bench(cmd::bench::BenchArgs),
    /// Render a procedural room with ground truth (TUM layout + semantic inputs).
    Synth(cmd::synth::SynthArgs),
    /// Evaluate results against ground truth.
    Eval(cmd::eval::EvalArgs),
    /// Ground a text prompt in a semantic map (prompt embedding from the map's encoder).
    Query(cmd::query::QueryArgs),
}

fn main() -> std::process::ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and --version go to stdout with success; usage errors are errors like any other.
            let code = if e.use_stderr() { 1 } else { 0 };
            let _ = e.print();
            return std::process::ExitCode::from(code);
        }
    };
    let adapter = cli.adapter.as_deref();
    let result = match &cli.command {
        Command::Run(a) => cmd::run::run(a, adapter),
        Command::Config(a) => cmd::run::config(a),
        Command::Info => cmd::info::run(adapter),
        Command::Render(a) => cmd::render::run(a, adapter),
        Command::Bench(a) => cmd::bench::run(a, adapter),
        Command::Synth(a) => cmd::synth::run(a),
        Command::Eval(a) => cmd::eval::run(a, adapter),
        Command::Query(a) => cmd::query::run(a, adapter),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
