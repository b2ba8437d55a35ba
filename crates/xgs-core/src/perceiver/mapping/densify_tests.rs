use super::*;

fn params(max: usize) -> DensifyParams {
    DensifyParams {
        grad_threshold: 2e-4,
        split_scale: 0.01,
        max_gaussians: max,
    }
}

fn map(n: usize) -> Gaussians {
    Gaussians {
        means: (0..n).map(|i| [i as f32, 0.0, 1.0]).collect(),
        quats: vec![[1.0, 0.0, 0.0, 0.0]; n],
        log_scales: (0..n)
            .map(|i| [if i % 2 == 0 { 0.001f32 } else { 0.1 }.ln(); 3])
            .collect(),
        opacity_logits: (0..n).map(|i| i as f32 * 0.1).collect(),
        sh_degree: 1,
        sh: (0..n * 4).map(|k| [k as f32; 3]).collect(),
        channels: 2,
        features: (0..n * 2).map(|k| k as f32).collect(),
    }
}

#[test]
fn plan_clones_small_splits_large_and_skips_the_rest() {
    let g = map(6);
    // Means: 3e-4, 1e-4, 5e-4, 4e-4, (no views), 2e-4 (at the threshold).
    let stats = [
        [6e-4, 2.0],
        [1e-4, 1.0],
        [5e-4, 1.0],
        [8e-4, 2.0],
        [1.0, 0.0],
        [2e-4, 1.0],
    ];
    let removed = [false, false, true, false, false, false];
    let plan = densify_plan(&stats, &g.log_scales, &removed, 5, &params(100)).unwrap();
    // 0 small → clone; 1 below the threshold; 2 pruned; 3 large → split; 4 unseen; 5 large.
    assert_eq!(plan.clone, vec![0]);
    assert_eq!(plan.split, vec![3, 5]);
    assert_eq!(plan.growth(), 3);
}

#[test]
fn the_budget_keeps_the_largest_gradients() {
    let g = map(4);
    let stats = [[3e-4, 1.0], [9e-4, 1.0], [5e-4, 1.0], [7e-4, 1.0]];
    let plan = densify_plan(&stats, &g.log_scales, &[false; 4], 4, &params(6)).unwrap();
    // Room for 2: Gaussians 1 (9e-4) and 3 (7e-4), both large.
    assert!(plan.clone.is_empty());
    assert_eq!(plan.split, vec![1, 3]);
    let full = densify_plan(&stats, &g.log_scales, &[false; 4], 4, &params(4)).unwrap();
    assert_eq!(full.growth(), 0);
    assert!(densify_plan(&stats[..3], &g.log_scales, &[false; 4], 4, &params(9)).is_err());
}

#[test]
fn children_copy_clones_and_sample_split_children_from_the_parent() {
    let g = map(4);
    let plan = DensifyPlan {
        clone: vec![2],
        split: vec![1],
    };
    let kids = densify_children(&g, &plan, 7).unwrap();
    kids.validate().unwrap();
    assert_eq!(kids.len(), 3);
    assert_eq!(kids.means[0], g.means[2]);
    assert_eq!(kids.log_scales[0], g.log_scales[2]);
    assert_eq!(&kids.sh[..4], &g.sh[8..12]);
    assert_eq!(&kids.features[..2], &g.features[4..6]);
    for c in 1..3 {
        assert_eq!(kids.opacity_logits[c], g.opacity_logits[1]);
        assert_eq!(&kids.sh[c * 4..c * 4 + 4], &g.sh[4..8]);
        let shrunk = g.log_scales[1][0] - SPLIT_SHRINK.ln();
        assert!((kids.log_scales[c][0] - shrunk).abs() < 1e-6);
        // Within 5σ of the parent (σ = 0.1 m), and not on it.
        let d: f32 = (0..3)
            .map(|k| (kids.means[c][k] - g.means[1][k]).powi(2))
            .sum::<f32>()
            .sqrt();
        assert!(d > 0.0 && d < 0.5 * 3f32.sqrt(), "child {c} at {d} m");
    }
    assert_ne!(kids.means[1], kids.means[2]);
    assert_eq!(densify_children(&g, &plan, 7).unwrap(), kids, "seeded");

    let mut grown = g.clone();
    append(&mut grown, kids).unwrap();
    grown.validate().unwrap();
    assert_eq!(grown.len(), 7);
    let other = Gaussians {
        channels: 0,
        ..Gaussians::default()
    };
    assert!(append(&mut grown, other).is_err());
}
