//! `xgs eval traj`: trajectory error against ground truth, printed the way evo prints it.

use std::path::PathBuf;

use xgs_core::eval::traj::{Alignment, DEFAULT_MAX_DIFF, Stats, TrajEval, evaluate_files};

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub what: EvalCommand,
}

#[derive(clap::Subcommand, Debug)]
pub enum EvalCommand {
    /// ATE (APE translation part) and RPE of an estimated TUM trajectory against ground truth.
    Traj(TrajArgs),
    /// Text-grounding mIoU and 3D precision/recall on a synthetic scene.
    Grounding(crate::cmd::eval_grounding::GroundingArgs),
}

#[derive(clap::Args, Debug)]
pub struct TrajArgs {
    /// Ground-truth trajectory (TUM format).
    pub gt: PathBuf,
    /// Estimated trajectory (TUM format).
    pub est: PathBuf,
    /// Alignment before measuring: se3 (RGB-D, evo -a), sim3 (monocular, evo -as) or none.
    #[arg(long, default_value = "se3", value_parser = parse_alignment)]
    pub align: Alignment,
    /// Largest timestamp difference (s) for two poses to be associated.
    #[arg(long, default_value_t = DEFAULT_MAX_DIFF, value_parser = super::values::non_negative)]
    pub max_diff: f64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

fn parse_alignment(s: &str) -> Result<Alignment, String> {
    s.parse()
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    match &args.what {
        EvalCommand::Traj(a) => traj(a),
        EvalCommand::Grounding(a) => crate::cmd::eval_grounding::run(a, a.gpu.adapter()),
    }
}

fn align_name(a: Alignment) -> &'static str {
    match a {
        Alignment::None => "none",
        Alignment::Se3 => "se3",
        Alignment::Sim3 => "sim3",
    }
}

fn table(title: &str, subtitle: &str, s: &Stats) -> String {
    let mut out = format!("{title}\n{subtitle}\n\n");
    for (name, v) in [
        ("max", s.max),
        ("mean", s.mean),
        ("median", s.median),
        ("min", s.min),
        ("rmse", s.rmse),
        ("sse", s.sse),
        ("std", s.std),
    ] {
        out.push_str(&format!("{name:>10}\t{v:.6}\n"));
    }
    out
}

fn traj(a: &TrajArgs) -> anyhow::Result<()> {
    let r: TrajEval = evaluate_files(&a.gt, &a.est, a.align, a.max_diff)?;
    if a.json {
        let v = serde_json::json!({
            "gt": a.gt,
            "est": a.est,
            "alignment": align_name(a.align),
            "max_diff": a.max_diff,
            "matched": r.matched,
            "scale": r.transform.scale,
            "ate": r.ate,
            "rpe_trans": r.rpe_trans,
            "rpe_rot_deg": r.rpe_rot_deg,
        });
        crate::outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    let with = match a.align {
        Alignment::None => "(not aligned)".to_string(),
        Alignment::Se3 => "(with SE(3) Umeyama alignment)".to_string(),
        Alignment::Sim3 => format!(
            "(with Sim(3) Umeyama alignment, scale {:.6})",
            r.transform.scale
        ),
    };
    crate::outln!(
        "{} associated poses (max. time difference {} s)\n",
        r.matched,
        a.max_diff
    )?;
    crate::out!(
        "{}",
        table("APE w.r.t. translation part (m)", &with, &r.ate)
    )?;
    if let (Some(t), Some(rot)) = (&r.rpe_trans, &r.rpe_rot_deg) {
        let sub = format!("for delta = 1 (frames) using consecutive pairs\n{with}");
        crate::outln!()?;
        crate::out!("{}", table("RPE w.r.t. translation part (m)", &sub, t))?;
        crate::outln!()?;
        crate::out!(
            "{}",
            table("RPE w.r.t. rotation angle in degrees (deg)", &sub, rot)
        )?;
    }
    Ok(())
}
