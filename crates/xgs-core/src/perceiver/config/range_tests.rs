//! Every knob's range: a table of bad values, each rejected with an error naming its key; and
//! the `xgs config` comments cover every key.

use super::doc::doc;
use super::slam::SlamConfig;

#[test]
fn bad_values_are_rejected_naming_the_key() {
    let bad: &[(&str, &str, &str)] = &[
        ("tracking", "iterations", "0"),
        ("tracking", "iterations", "1000000"),
        ("tracking", "lr_rotation", "0.0"),
        ("tracking", "lr_rotation", "-0.1"),
        ("tracking", "lr_rotation", "5.0"),
        ("tracking", "lr_translation", "nan"),
        ("tracking", "convergence", "0.0"),
        ("tracking", "rgb_weight", "2.0"),
        ("tracking", "rgb_weight", "-0.5"),
        ("tracking", "depth_weight", "1.5"),
        ("tracking", "alpha_threshold", "1.1"),
        ("tracking", "prior_depth_weight", "-1.0"),
        ("tracking", "prior_depth_weight", "3.0"),
        ("tracking", "gn_levels", "0"),
        ("tracking", "gn_levels", "7"),
        ("tracking", "gn_iterations", "0"),
        ("tracking", "gn_passes", "0"),
        ("tracking", "gn_passes", "9"),
        ("tracking", "gn_convergence", "0.0"),
        ("tracking", "photometric_sigma", "0.0"),
        ("tracking", "geometric_sigma", "-1.0"),
        ("tracking", "max_point_distance", "100.0"),
        ("tracking", "refine_iterations", "20000"),
        ("schedule", "max_lag", "200000"),
        ("schedule", "initial_lag", "200000"),
        ("schedule", "target_fps", "-1.0"),
        ("schedule", "target_fps", "nan"),
        ("schedule", "min_iterations", "0"),
        ("tracking", "stride", "0"),
        ("tracking", "stride", "9"),
        ("keyframes", "window", "0"),
        ("keyframes", "window", "1000"),
        ("keyframes", "overlap", "1.5"),
        ("keyframes", "cutoff", "-0.1"),
        ("keyframes", "translation_factor", "0.0"),
        ("keyframes", "translation_factor", "100.0"),
        ("keyframes", "min_translation_factor", "0.5"),
        ("keyframes", "min_interval", "5000"),
        ("keyframes", "protected", "0"),
        ("keyframes", "protected", "9"),
        ("mapping", "iterations", "0"),
        ("mapping", "initial_iterations", "0"),
        ("mapping", "semantic_iterations", "1000000"),
        ("mapping", "semantic_iterations", "0"),
        ("mapping", "random_older", "100"),
        ("mapping", "position_lr_scale", "0.0"),
        ("mapping", "position_lr_scale", "50.0"),
        ("mapping", "insert_downsample", "0"),
        ("mapping", "insert_downsample", "17"),
        ("mapping", "thin_alpha", "2.0"),
        ("mapping", "insert_depth_error", "0.0"),
        ("mapping", "occluder_margin", "1.0"),
        ("mapping", "prune_opacity", "1.0"),
        ("mapping", "prune_max_scale", "0.0"),
        ("mapping", "isotropic_weight", "-1.0"),
        ("mapping", "isotropic_weight", "1e6"),
        ("mapping", "pose_lr_scale", "0.0"),
        ("mapping", "densify_grad_threshold", "0.0"),
        ("mapping", "densify_scale_fraction", "2.0"),
        ("mapping", "max_gaussians", "0"),
        ("output", "renders", "5000"),
        ("", "downscale", "0"),
        ("", "downscale", "17"),
        // One bound for distillation and the Thinker (xgs_raster::semantic::MAX_CODEWORDS).
        ("semantic", "codewords", "129"),
        ("semantic", "codewords", "0"),
        ("semantic", "min_confidence_factor", "65.0"),
        ("semantic", "min_confidence_factor", "-0.5"),
    ];
    for (section, key, value) in bad {
        let text = if section.is_empty() {
            format!("{key} = {value}\n")
        } else {
            format!("[{section}]\n{key} = {value}\n")
        };
        let full = if section.is_empty() {
            key.to_string()
        } else {
            format!("{section}.{key}")
        };
        match SlamConfig::from_toml_str(&text) {
            Ok(_) => panic!("{full} = {value} accepted"),
            Err(e) => assert!(
                e.to_string().contains(&full),
                "{full} = {value}: the error does not name the key: {e}"
            ),
        }
    }
}

#[test]
fn the_defaults_and_edge_values_pass() {
    SlamConfig::default().validate().unwrap();
    for text in [
        "[tracking]\nrgb_weight = 1.0\ndepth_weight = 0.0\n",
        "[tracking]\nstride = 8\n",
        "[tracking]\nmethod = \"adam\"\n",
        "[tracking]\ngn_levels = 1\nrefine_iterations = 0\n",
        "[schedule]\nmax_lag = 0\ntarget_fps = 30.0\nmin_iterations = 1\n",
        "[schedule]\nmax_lag = 100000\ninitial_lag = 100000\ntrack_during_insertion = true\n",
        "[keyframes]\nwindow = 1\nprotected = 1\n",
        "[mapping]\noccluder_margin = 0.0\nprune_opacity = 0.0\n",
        "color_refinement_iterations = 0\ndownscale = 16\n",
        "[semantic]\ncodewords = 128\n",
        "[mapping]\nsemantic_iterations = 0\n[semantic]\nenabled = false\n",
    ] {
        SlamConfig::from_toml_str(text).unwrap_or_else(|e| panic!("{text}: {e}"));
    }
}

#[test]
fn every_key_has_a_comment_and_the_commented_toml_parses_back() {
    let text = SlamConfig::default().to_commented_toml();
    let mut section = String::new();
    let mut keys = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        if let Some(name) = line.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            section = format!("{name}.");
        } else if let Some((key, _)) = line.split_once(" = ") {
            let full = format!("{section}{key}");
            assert!(doc(&full).is_some(), "{full} has no comment in KEY_DOCS");
            keys += 1;
        }
    }
    assert!(keys >= 30, "only {keys} keys found");
    assert_eq!(
        SlamConfig::from_toml_str(&text).unwrap(),
        SlamConfig::default()
    );
}
