//! Evaluates an estimated trajectory against a reference, as `evo_ape tum ref.txt est.txt -a`
//! and `evo_rpe` do: both files in the TUM format (`stamp tx ty tz qx qy qz qw`), poses
//! associated by timestamp, the estimate aligned (SE(3) by default), then ATE and RPE.
//!
//! ```text
//! cargo run -p xgs-core --example eval_trajectory -- <reference.txt> <estimate.txt> [se3|sim3|none]
//! ```

use xgs_core::eval::traj::DEFAULT_MAX_DIFF;
use xgs_core::{Alignment, evaluate_files};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [reference, estimate, rest @ ..] = &args[..] else {
        eprintln!("usage: eval_trajectory <reference.txt> <estimate.txt> [se3|sim3|none]");
        std::process::exit(2);
    };
    // xgs-core's errors name the file and the problem; print them as such.
    if let Err(e) = run(reference, estimate, rest) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run(reference: &str, estimate: &str, rest: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let alignment: Alignment = match rest.first() {
        Some(a) => a.parse()?,
        None => Alignment::Se3,
    };

    let e = evaluate_files(
        reference.as_ref(),
        estimate.as_ref(),
        alignment,
        DEFAULT_MAX_DIFF,
    )?;
    println!("{} associated poses, alignment {alignment:?}", e.matched);
    if alignment == Alignment::Sim3 {
        println!("scale {:.4}", e.transform.scale);
    }
    let a = &e.ate;
    println!(
        "ATE  rmse {:.4} m  mean {:.4}  median {:.4}  max {:.4}",
        a.rmse, a.mean, a.median, a.max
    );
    if let (Some(t), Some(r)) = (&e.rpe_trans, &e.rpe_rot_deg) {
        println!(
            "RPE  rmse {:.4} m  {:.3} deg (consecutive poses)",
            t.rmse, r.rmse
        );
    }
    Ok(())
}
