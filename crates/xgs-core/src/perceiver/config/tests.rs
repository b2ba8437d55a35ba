use super::*;
use crate::Error;

#[test]
fn defaults_are_the_papers() {
    let c = SlamConfig::default();
    assert_eq!(c.mode, Mode::Rgbd);
    assert_eq!(c.tracking.iterations, 100);
    assert_eq!(c.tracking.lr_rotation, 0.003);
    assert_eq!(c.tracking.lr_translation, 0.001);
    assert_eq!(c.tracking.convergence, 1e-4);
    assert_eq!((c.tracking.rgb_weight, c.tracking.depth_weight), (0.9, 0.1));
    assert_eq!(c.tracking.alpha_threshold, 0.95);
    assert_eq!(c.tracking.prior_depth_weight, 0.05);
    assert!(c.tracking.exposure);
    assert_eq!(c.keyframes.window, 8);
    // Measured better than MonoGS's 0.9 on the synthetic orbit (see the field's comment).
    assert_eq!(c.keyframes.overlap, 0.95);
    assert_eq!(c.keyframes.translation_factor, 0.08);
    assert_eq!(c.mapping.iterations, 150);
    assert_eq!(c.mapping.initial_iterations, 1050);
    assert!(!c.mapping.refine_poses);
    assert_eq!(c.mapping.semantic_iterations, 50);
    assert_eq!(c.mapping.random_older, 2);
    assert_eq!(c.mapping.position_lr_scale, 0.2);
    assert_eq!(c.mapping.occluder_margin, 0.10);
    assert_eq!(c.mapping.prune_opacity, 0.005);
    // γ = 1.5/L whatever L is (the paper gives none; half again the uniform confidence).
    assert_eq!(c.semantic.min_confidence(), 1.5 / 64.0);
    let mut s = c.semantic.clone();
    s.codewords = 16;
    assert_eq!(s.min_confidence(), 1.5 / 16.0);
    assert!(c.validate().is_ok());
}

#[test]
fn pose_refinement_is_accepted() {
    let mut c = SlamConfig::default();
    c.mapping.refine_poses = true;
    assert!(c.validate().is_ok());
}

#[test]
fn toml_round_trip() {
    let mut c = SlamConfig {
        mode: Mode::RgbPrior,
        ..Default::default()
    };
    c.keyframes.window = 5;
    c.mapping.insert_sampling = Sampling::Random;
    c.tracking.exposure = false;
    let text = c.to_toml_string();
    assert!(
        text.contains("[tracking]") && text.contains("rgb_prior"),
        "{text}"
    );
    assert_eq!(SlamConfig::from_toml_str(&text).unwrap(), c);
    assert_eq!(
        SlamConfig::from_toml_str(&SlamConfig::default().to_toml_string()).unwrap(),
        SlamConfig::default()
    );
}

#[test]
fn partial_toml_keeps_other_defaults() {
    let c = SlamConfig::from_toml_str("mode = \"rgb\"\n[mapping]\niterations = 30\n").unwrap();
    assert_eq!(c.mode, Mode::Rgb);
    assert_eq!(c.mapping.iterations, 30);
    assert_eq!(c.mapping.semantic_iterations, 50);
    assert_eq!(c.tracking, TrackingConfig::default());
}

#[test]
fn hash_tracks_content() {
    let a = SlamConfig::default();
    let mut b = a.clone();
    assert_eq!(a.hash_hex(), b.hash_hex());
    b.mapping.iterations += 1;
    assert_ne!(a.hash_hex(), b.hash_hex());
    assert_eq!(a.hash_hex().len(), 16);
}

fn config_err(text: &str) -> String {
    match SlamConfig::from_toml_str(text) {
        Err(Error::Config(m)) => m,
        other => panic!("expected Error::Config for {text:?}, got {other:?}"),
    }
}

#[test]
fn bad_values_name_the_key() {
    for (text, key) in [
        ("[keyframes]\nwindow = 0", "keyframes.window"),
        ("[keyframes]\nprotected = 9", "keyframes.protected"),
        ("[keyframes]\noverlap = 1.5", "keyframes.overlap"),
        (
            "[keyframes]\ntranslation_factor = 0.0",
            "keyframes.translation_factor",
        ),
        ("[tracking]\nlr_rotation = -0.1", "tracking.lr_rotation"),
        (
            "[tracking]\nlr_translation = nan",
            "tracking.lr_translation",
        ),
        ("[tracking]\nconvergence = inf", "tracking.convergence"),
        ("[tracking]\niterations = 0", "tracking.iterations"),
        (
            "[tracking]\nalpha_threshold = -0.5",
            "tracking.alpha_threshold",
        ),
        (
            "[tracking]\nprior_depth_weight = nan",
            "tracking.prior_depth_weight",
        ),
        (
            "[tracking]\nrgb_weight = 0.0\ndepth_weight = 0.0",
            "tracking.rgb_weight",
        ),
        (
            "[mapping]\nposition_lr_scale = 0.0",
            "mapping.position_lr_scale",
        ),
        (
            "[mapping]\ninsert_downsample = 0",
            "mapping.insert_downsample",
        ),
        ("[mapping]\nthin_alpha = 2.0", "mapping.thin_alpha"),
        (
            "[mapping]\ninsert_depth_error = -1.0",
            "mapping.insert_depth_error",
        ),
        (
            "[mapping]\noccluder_margin = 1.0",
            "mapping.occluder_margin",
        ),
        ("[mapping]\nprune_opacity = nan", "mapping.prune_opacity"),
        (
            "[mapping]\nprune_max_scale = 0.0",
            "mapping.prune_max_scale",
        ),
    ] {
        let m = config_err(text);
        assert!(m.contains(key), "{text:?}: {m}");
    }
}

#[test]
fn unknown_keys_and_bad_types_rejected() {
    for text in [
        "windw = 8",
        "[keyframes]\nwindw = 8",
        "[tracking]\niterations = \"many\"",
        "mode = \"stereo\"",
        "[mapping",
    ] {
        assert!(
            matches!(SlamConfig::from_toml_str(text), Err(Error::Corrupt { .. })),
            "{text:?}"
        );
    }
    let m = SlamConfig::from_toml_str("[keyframes]\nwindw = 8")
        .unwrap_err()
        .to_string();
    assert!(m.contains("windw"), "{m}");
}

#[test]
fn read_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let e = SlamConfig::read(&missing).unwrap_err();
    assert!(matches!(e, Error::Missing { .. }) && e.path() == Some(missing.as_path()));

    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[keyframes]\nwindow = 0\n").unwrap();
    let e = SlamConfig::read(&bad).unwrap_err().to_string();
    assert!(
        e.contains("bad.toml") && e.contains("keyframes.window"),
        "{e}"
    );

    let typo = dir.path().join("typo.toml");
    std::fs::write(&typo, "[mapping]\nitrations = 3\n").unwrap();
    let e = SlamConfig::read(&typo).unwrap_err();
    assert_eq!(e.path(), Some(typo.as_path()));

    let good = dir.path().join("good.toml");
    let mut c = SlamConfig::default();
    c.output.renders = 7;
    std::fs::write(&good, c.to_toml_string()).unwrap();
    assert_eq!(SlamConfig::read(&good).unwrap(), c);
}
