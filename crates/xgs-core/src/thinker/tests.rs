//! The Thinker end to end on the GPU (lavapipe in CI) against CPU references: per-Gaussian
//! relevance, relevance images from a reference render, entropy tokens, queries' selections,
//! and the grounding evaluation on a map made from a synthetic scene's ground truth.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::reference::relevance::{RelevanceInput, relevance as relevance_ref};
use xgs_raster::{Camera, Gaussians, GpuContext, RenderOptions};

use super::*;
use crate::map::{MapData, Semantic};

fn gpu() -> GpuContext {
    GpuContext::new(None)
        .unwrap_or_else(|e| panic!("GPU tests need an adapter (lavapipe on CI): {e}"))
}

fn unit(v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

/// Random Gaussians in front of an identity camera, logits favouring a random codeword.
fn random_map(n: usize, l: usize, d: usize, seed: u64) -> MapData {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut g = Gaussians {
        channels: l as u32,
        ..Default::default()
    };
    for _ in 0..n {
        let z = rng.random_range(2.0..4.0f32);
        let mut logits: Vec<f32> = (0..l).map(|_| rng.random_range(-1.0..1.0)).collect();
        logits[rng.random_range(0..l)] += 5.0;
        let s = rng.random_range(-3.0..-1.5f32);
        g.push_rgb(
            [
                rng.random_range(-1.0..1.0) * z * 0.4,
                rng.random_range(-1.0..1.0) * z * 0.3,
                z,
            ],
            [1.0, 0.0, 0.0, 0.0],
            [s, s, s],
            rng.random_range(0.0..3.0),
            [rng.random(), rng.random(), rng.random()],
            &logits,
        );
    }
    let codebook = (0..l * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    semantic_map(g, d, codebook)
}

/// `g` with an `L×d` codebook (L = `g.channels`).
fn semantic_map(g: Gaussians, d: usize, codebook: Vec<f32>) -> MapData {
    MapData {
        gaussians: g,
        semantic: Some(Semantic {
            dim: d,
            encoder: "test".into(),
            codebook,
            ..Default::default()
        }),
    }
}

fn prompt_for(map: &MapData, seed: u64) -> Prompt {
    let s = map.semantic.as_ref().unwrap();
    let d = s.dim;
    let mut rng = StdRng::seed_from_u64(seed);
    // The prompt is codeword 0 (plus noise), so Gaussians favouring it are relevant.
    let pos: Vec<f32> = s.codebook[..d]
        .iter()
        .map(|v| v + rng.random_range(-0.1..0.1))
        .collect();
    let neg: Vec<f32> = (0..4 * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    Prompt::new(&pos, &neg).unwrap()
}

#[test]
fn gaussian_relevance_matches_reference() {
    let map = random_map(500, 10, 48, 1);
    let prompt = prompt_for(&map, 2);
    let gpu = gpu();
    let mut t = Thinker::new(&gpu, &map).unwrap();
    let got = t.relevance(&prompt).unwrap();
    let s = map.semantic.as_ref().unwrap();
    let want = relevance_ref(&RelevanceInput {
        rows: &map.gaussians.features,
        codewords: 10,
        logits: true,
        codebook: &s.codebook,
        dim: s.dim,
        positive: &prompt.positive,
        negatives: &prompt.negatives,
        tau: 10.0,
        eps: f64::from(NORM_EPS),
        min_mass: 0.0,
    });
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!(
            (f64::from(*g) - w).abs() <= 1e-4,
            "Gaussian {i}: {g} vs {w}"
        );
    }
    assert!(want.iter().any(|&r| r > 0.9) && want.iter().any(|&r| r < 0.1));
    // The same prompt again reuses its tables; another prompt must not.
    assert_eq!(t.relevance(&prompt).unwrap(), got);
    let other = prompt_for(&map, 3);
    assert_ne!(t.relevance(&other).unwrap(), got);
    // A prompt of another dimension is refused.
    let bad = Prompt::new(&[1.0; 5], &[1.0; 5]).unwrap();
    assert!(t.relevance(&bad).is_err());
}

#[test]
fn relevance_image_matches_reference_render() {
    let map = random_map(120, 6, 16, 4);
    let prompt = prompt_for(&map, 5);
    let cam = Camera::identity(40, 30, 36.0, 36.0, 20.0, 15.0);
    let gpu = gpu();
    let mut t = Thinker::new(&gpu, &map).unwrap();
    let img = t.relevance_image(&prompt, &cam).unwrap();
    assert_eq!((img.width, img.height), (40, 30));
    let mut g = map.gaussians.clone();
    g.features = codebook_weights(&map).unwrap();
    let r = xgs_raster::reference::render(&g, &cam, &RenderOptions::default());
    let s = map.semantic.as_ref().unwrap();
    let want = relevance_ref(&RelevanceInput {
        rows: &r.features,
        codewords: 6,
        logits: false,
        codebook: &s.codebook,
        dim: s.dim,
        positive: &prompt.positive,
        negatives: &prompt.negatives,
        tau: 10.0,
        eps: f64::from(NORM_EPS),
        min_mass: f64::from(gpu::PIXEL_MIN_MASS),
    });
    let (mut compared, mut hot) = (0, 0);
    for (p, (g, w)) in img.relevance.iter().zip(&want).enumerate() {
        let mass: f32 = r.features[p * 6..(p + 1) * 6].iter().sum();
        if (mass - gpu::PIXEL_MIN_MASS).abs() < 1e-3 {
            continue; // the two renders may fall either side of the cut
        }
        // Tolerance: the renders' weights agree to ~1e-5; dr/dw ≤ τ/4 per unit cosine.
        assert!((f64::from(*g) - w).abs() <= 1e-3, "pixel {p}: {g} vs {w}");
        compared += 1;
        hot += (*w > 0.5) as usize;
    }
    assert!(
        compared > 1000 && hot > 20,
        "compared {compared}, hot {hot}"
    );
    for (a, b) in img.alpha.iter().zip(&r.alpha) {
        assert!((a - b).abs() < 1e-4);
    }
}

#[test]
fn entropy_tokens_are_the_most_ambiguous_gaussians() {
    let mut map = random_map(700, 12, 20, 6);
    // Flatten every 7th Gaussian's logits: these are the ambiguous ones.
    let l = 12;
    for i in (0..700).step_by(7) {
        for v in &mut map.gaussians.features[i * l..(i + 1) * l] {
            *v *= 0.05;
        }
    }
    let gpu = gpu();
    let mut t = Thinker::new(&gpu, &map).unwrap();
    let tok = t.entropy_tokens(50).unwrap();
    assert_eq!(tok.indices.len(), 50);
    assert!(tok.indices.iter().all(|i| i % 7 == 0), "{:?}", tok.indices);
    let h: Vec<f64> = map
        .gaussians
        .features
        .chunks_exact(l)
        .map(entropy_f64)
        .collect();
    let feats = decode_features(&map).unwrap();
    for (k, &i) in tok.indices.iter().enumerate() {
        let i = i as usize;
        assert!((f64::from(tok.entropy[k]) - h[i]).abs() < 1e-5);
        assert_eq!(tok.positions[k], map.gaussians.means[i]);
        for j in 0..20 {
            assert!((tok.features[k * 20 + j] - feats[i * 20 + j]).abs() < 1e-5);
        }
    }
    for w in tok.entropy.windows(2) {
        assert!(w[0] >= w[1]);
    }
    assert!(t.entropy_tokens(0).is_err());
    assert!(t.entropy_tokens(701).is_err());
}

#[test]
fn entropy_tokens_leave_untrained_gaussians_out() {
    // A distilled map holds Gaussians no supervision reached: zero logits (entropy ln L, the
    // maximum) and supervision 0. They must not be the tokens; trained ambiguous ones must.
    let (n, l) = (300, 8);
    let mut map = random_map(n, l, 6, 9);
    let mut sup = vec![2.0f32; n];
    for i in (0..n).step_by(5) {
        map.gaussians.features[i * l..(i + 1) * l].fill(0.0);
        sup[i] = 0.0;
    }
    // Trained but ambiguous: every 5th + 1, flattened logits.
    for i in (1..n).step_by(5) {
        for v in &mut map.gaussians.features[i * l..(i + 1) * l] {
            *v *= 0.05;
        }
    }
    map.semantic.as_mut().unwrap().supervision = Some(sup);
    let gpu = gpu();
    let mut t = Thinker::new(&gpu, &map).unwrap();
    let tok = t.entropy_tokens(40).unwrap();
    assert!(tok.indices.iter().all(|i| i % 5 == 1), "{:?}", tok.indices);
    // Past the supervised ones, the untrained follow, in index order.
    let all = t.entropy_tokens(n).unwrap();
    let tail: Vec<u32> = all.indices[n - n / 5..].to_vec();
    assert_eq!(tail, (0..n as u32).step_by(5).collect::<Vec<_>>());
    // Without supervision counts (an older or hand-made map) the untrained rank first.
    map.semantic.as_mut().unwrap().supervision = None;
    let mut t = Thinker::new(&gpu, &map).unwrap();
    let tok = t.entropy_tokens(40).unwrap();
    assert!(tok.indices.iter().all(|i| i % 5 == 0), "{:?}", tok.indices);
}

#[test]
fn selection_box_and_subset() {
    let mut map = random_map(300, 4, 8, 7);
    map.semantic.as_mut().unwrap().supervision = Some((0..300).map(|i| i as f32).collect());
    let rel: Vec<f32> = (0..300)
        .map(|i| if i % 3 == 0 { 0.9 } else { 0.1 })
        .collect();
    let sel = select::Selection::new(&map.gaussians, &rel, 0.5);
    assert_eq!(sel.count, 100);
    assert!(sel.indices.iter().all(|i| i % 3 == 0));
    let (c, lo, hi) = (
        sel.centroid.unwrap(),
        sel.box_min.unwrap(),
        sel.box_max.unwrap(),
    );
    for k in 0..3 {
        assert!(lo[k] <= c[k] && c[k] <= hi[k]);
    }
    let sub = select::subset(&map, &sel.indices);
    assert_eq!(sub.gaussians.len(), 100);
    sub.gaussians.validate().unwrap();
    assert_eq!(sub.gaussians.means[1], map.gaussians.means[3]);
    assert_eq!(sub.gaussians.features[4..8], map.gaussians.features[12..16]);
    // The subset's supervision counts are its Gaussians' (a map folder of them writes).
    assert_eq!(
        sub.semantic.as_ref().unwrap().supervision.as_ref().unwrap()[1],
        3.0
    );
    crate::map::write_map(&tempfile::tempdir().unwrap().path().join("sub"), &sub).unwrap();
    let none = select::Selection::new(&map.gaussians, &rel, 0.95);
    assert_eq!((none.count, none.centroid), (0, None));
}

#[test]
fn colour_only_map_is_refused() {
    let mut map = random_map(10, 4, 8, 8);
    map.semantic = None;
    assert!(Thinker::new(&gpu(), &map).is_err());
    assert!(decode_features(&map).is_err());
}

/// A map of three kinds of Gaussian: the prompt's (codeword 0 = t⁺), a look-alike's (codeword
/// 1, cos 0.4 with t⁺) and an unrelated class's (codeword 2); the negatives are orthogonal to
/// all three, as random embeddings' are.
fn look_alike_map() -> (MapData, Prompt) {
    let d = 8;
    let axis = |i: usize| -> Vec<f32> { (0..d).map(|k| f32::from(u8::from(k == i))).collect() };
    let mut look = vec![0.0f32; d];
    look[0] = 0.4;
    look[1] = (1.0f32 - 0.16).sqrt();
    let codebook = [axis(0), look, axis(4)].concat();
    let mut rng = StdRng::seed_from_u64(3);
    let mut g = Gaussians {
        channels: 3,
        ..Default::default()
    };
    for i in 0..300 {
        let mut logits = vec![0.0f32; 3];
        logits[i % 3] = 8.0;
        g.push_rgb(
            [
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                3.0,
            ],
            [1.0, 0.0, 0.0, 0.0],
            [-3.0; 3],
            2.0,
            [0.5; 3],
            &logits,
        );
    }
    let prompt = Prompt::new(&axis(0), &[axis(6), axis(7)].concat()).unwrap();
    (semantic_map(g, d, codebook), prompt)
}

#[test]
fn calibrated_threshold_keeps_the_prompt_and_drops_look_alikes() {
    let (map, prompt) = look_alike_map();
    let mut thinker = Thinker::new(&gpu(), &map).unwrap();
    let rel = thinker.relevance(&prompt).unwrap();
    let selected = |delta: f32| -> [usize; 3] {
        let mut n = [0; 3];
        for (i, r) in rel.iter().enumerate() {
            n[i % 3] += usize::from(*r > delta);
        }
        n
    };
    // δ = 0.5 asks only that the prompt beat orthogonal negatives: the look-alike passes, and
    // the unrelated Gaussians sit on the threshold (their softmax tails lean to the prompt).
    let fixed = thinker.threshold(&prompt, Threshold::Fixed(0.5)).unwrap();
    let [own, look, _] = selected(fixed);
    assert_eq!((own, look), (100, 100), "δ = 0.5: {:?}", selected(fixed));
    // Calibrated: midway between the prompt's margin (1) and its rival's, the look-alike (0.4).
    let delta = thinker.threshold(&prompt, Threshold::Calibrated).unwrap();
    let want = 1.0 / (1.0 + (-7.0f32).exp());
    assert!((delta - want).abs() < 1e-4, "δ(p) = {delta}, want {want}");
    assert_eq!(selected(delta), [100, 0, 0], "δ(p) = {delta}");
}

#[test]
fn grounding_on_an_oracle_map() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = crate::synth::SynthConfig {
        frames: 6,
        feature_dim: 64,
        ..crate::synth::SynthConfig::with_size(48, 36)
    };
    crate::synth::write_scene(dir.path(), &cfg, None).unwrap();
    let scene = grounding::Scene::read(dir.path()).unwrap();
    let map = oracle::oracle_map(&scene, &[0, 5], 1, 8.0).unwrap();
    // Negatives near every class (as generic words are in a real text space): the normalised
    // mean of the class embeddings, perturbed.
    let d = 64;
    let mut mean = vec![0.0f32; d];
    for e in scene.embeddings.values() {
        let e = unit(e.clone());
        mean.iter_mut().zip(&e).for_each(|(m, v)| *m += v);
    }
    let mut rng = StdRng::seed_from_u64(9);
    let negatives: Vec<f32> = (0..4)
        .flat_map(|_| {
            unit(
                mean.iter()
                    .map(|m| m + rng.random_range(-0.05..0.05))
                    .collect(),
            )
        })
        .collect();
    let gpu = gpu();
    let report = grounding::evaluate(
        &gpu,
        &map,
        &scene,
        &[1, 2, 3, 4],
        &negatives,
        Threshold::Fixed(0.5),
        grounding::Protocol::Canonical,
    )
    .unwrap();
    assert!(report.classes.len() >= 3, "{report:?}");
    // At 48×36 a one-pixel boundary is a large part of a small object: pixel IoU is bounded
    // by resolution (≈ 0.65 measured); the 3D selection is not.
    assert!(
        report.miou >= 0.55,
        "oracle mIoU {:.3}: {report:#?}",
        report.miou
    );
    for c in report.classes.iter().filter(|c| c.gt_pixels > 1500) {
        assert!(c.iou >= 0.75, "large class {c:?}");
    }
    assert!(
        report.mean_precision >= 0.9 && report.mean_recall >= 0.9,
        "{report:#?}"
    );
    // The scene's own canonical negatives are random vectors, orthogonal to every class: at
    // δ = 0.5 any other class's pixel beats them one time in five, and precision collapses;
    // the calibrated δ(p) sits between each class and its nearest other class.
    let (_, _, scene_negatives) =
        crate::io::npy::read_npy_f32(&dir.path().join("semantic/negatives.npy")).unwrap();
    let at = |threshold| {
        grounding::evaluate(
            &gpu,
            &map,
            &scene,
            &[1, 2, 3, 4],
            &scene_negatives,
            threshold,
            grounding::Protocol::Canonical,
        )
        .unwrap()
    };
    let (fixed, calibrated) = (at(Threshold::Fixed(0.5)), at(Threshold::Calibrated));
    eprintln!(
        "metric: grounding_on_an_oracle_map/random_negatives_miou = {:.3} fixed, {:.3} calibrated",
        fixed.miou, calibrated.miou
    );
    assert!(
        calibrated.miou >= 0.55 && calibrated.mean_precision >= 0.9,
        "{calibrated:#?}"
    );
    assert!(fixed.mean_precision < 0.7, "{fixed:#?}");
    assert!(calibrated.classes.iter().all(|c| c.threshold > 0.5));
    // Negatives equal to the prompt make everything irrelevant: IoU collapses.
    let (class, emb) = scene.embeddings.iter().next().unwrap();
    let same: Vec<f32> = (0..4).flat_map(|_| emb.clone()).collect();
    let r = grounding::evaluate(
        &gpu,
        &map,
        &scene,
        &[1, 2],
        &same,
        Threshold::Fixed(0.5),
        grounding::Protocol::Canonical,
    )
    .unwrap();
    let c = r.classes.iter().find(|c| &c.class == class).unwrap();
    assert!(c.iou < 0.05 && c.selected_gaussians == 0, "{c:?}");
    assert!(
        grounding::evaluate(
            &gpu,
            &map,
            &scene,
            &[],
            &negatives,
            Threshold::Fixed(0.5),
            grounding::Protocol::Canonical
        )
        .is_err()
    );
    assert!(
        grounding::evaluate(
            &gpu,
            &map,
            &scene,
            &[99],
            &negatives,
            Threshold::Fixed(0.5),
            grounding::Protocol::Canonical
        )
        .is_err()
    );
    assert!(grounding::Scene::read(&dir.path().join("nowhere")).is_err());
}
