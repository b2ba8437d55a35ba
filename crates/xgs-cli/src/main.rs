//! The `xgs` command: a thin shell over xgs-core and xgs-raster. It parses arguments, drives
//! progress output and maps errors to exit codes; it must not hold algorithms of its own.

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
enum Command {}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match cli.command {}
}
