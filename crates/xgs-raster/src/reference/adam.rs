//! Reference of the Adam kernel (3DGS's settings: β1 0.9, β2 0.999, ε 1e-15, bias-corrected),
//! on f32 parameter groups with a learning rate each and a frozen flag.
//!
//! The arithmetic is done in f64 and rounded once per stored value, so the GPU's f32 result
//! should agree to a few ulps.

use super::losses::SizeError;
pub use crate::kernels::adam::{AdamConfig, bias_corrections};

/// One parameter group: its values, their gradient, Adam's moments, and how to step it.
#[derive(Debug)]
pub struct AdamGroup<'a> {
    /// Values, stepped in place.
    pub params: &'a mut [f32],
    /// Their gradient.
    pub grads: &'a [f32],
    /// First moment, updated in place.
    pub m: &'a mut [f32],
    /// Second moment, updated in place.
    pub v: &'a mut [f32],
    /// Learning rate.
    pub lr: f32,
    /// A frozen group is left as it is: parameters and moments.
    pub frozen: bool,
}

/// One Adam step `t` (1-based, shared by all groups) over every group.
///
/// `m ← β1 m + (1−β1) g`, `v ← β2 v + (1−β2) g²`,
/// `p ← p − lr · (m / (1−β1ᵗ)) / (sqrt(v / (1−β2ᵗ)) + ε)`.
pub fn adam_step(groups: &mut [AdamGroup<'_>], t: u32, cfg: &AdamConfig) -> Result<(), SizeError> {
    for gr in groups.iter() {
        let n = gr.params.len();
        check_len("Adam grads", gr.grads.len(), n)?;
        check_len("Adam m", gr.m.len(), n)?;
        check_len("Adam v", gr.v.len(), n)?;
    }
    let (bc1, bc2) = bias_corrections(t, cfg);
    for gr in groups.iter_mut().filter(|g| !g.frozen) {
        let lr = f64::from(gr.lr);
        for (((p, &g), m), v) in gr
            .params
            .iter_mut()
            .zip(gr.grads)
            .zip(gr.m.iter_mut())
            .zip(gr.v.iter_mut())
        {
            let g = f64::from(g);
            let m1 = cfg.beta1 * f64::from(*m) + (1.0 - cfg.beta1) * g;
            let v1 = cfg.beta2 * f64::from(*v) + (1.0 - cfg.beta2) * g * g;
            let step = lr * (m1 / bc1) / ((v1 / bc2).sqrt() + cfg.eps);
            *p = (f64::from(*p) - step) as f32;
            *m = m1 as f32;
            *v = v1 as f32;
        }
    }
    Ok(())
}

fn check_len(what: &'static str, got: usize, want: usize) -> Result<(), SizeError> {
    if got == want {
        Ok(())
    } else {
        Err(SizeError { what, got, want })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    /// Minimises `Σ a_k (p_k − c_k)²` with two groups (different learning rates) and checks
    /// the optimum is reached; a frozen third group must not move.
    #[test]
    fn minimises_a_quadratic_and_respects_frozen() {
        let mut rng = StdRng::seed_from_u64(7);
        let n = 8;
        let a: Vec<f32> = (0..2 * n).map(|_| rng.random_range(0.5..3.0)).collect();
        let c: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut p: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut frozen_p: Vec<f32> = vec![1.5; 4];
        let frozen_before = frozen_p.clone();
        let mut m = vec![0.0; 2 * n];
        let mut v = vec![0.0; 2 * n];
        let (mut fm, mut fv) = (vec![0.0; 4], vec![0.0; 4]);
        let fg = vec![1.0; 4];
        let loss = |p: &[f32]| -> f32 { (0..2 * n).map(|k| a[k] * (p[k] - c[k]).powi(2)).sum() };
        let start = loss(&p);
        for t in 1..=3000 {
            let g: Vec<f32> = (0..2 * n).map(|k| 2.0 * a[k] * (p[k] - c[k])).collect();
            let lr_decay = 0.999f32.powi(t);
            let (p1, p2) = p.split_at_mut(n);
            let (m1, m2) = m.split_at_mut(n);
            let (v1, v2) = v.split_at_mut(n);
            let mut groups = [
                AdamGroup {
                    params: p1,
                    grads: &g[..n],
                    m: m1,
                    v: v1,
                    lr: 0.05 * lr_decay,
                    frozen: false,
                },
                AdamGroup {
                    params: p2,
                    grads: &g[n..],
                    m: m2,
                    v: v2,
                    lr: 0.02 * lr_decay,
                    frozen: false,
                },
                AdamGroup {
                    params: &mut frozen_p,
                    grads: &fg,
                    m: &mut fm,
                    v: &mut fv,
                    lr: 0.1,
                    frozen: true,
                },
            ];
            adam_step(&mut groups, t as u32, &AdamConfig::default()).unwrap();
        }
        let end = loss(&p);
        assert!(end < 1e-6 * start.max(1.0), "loss {start} -> {end}");
        for k in 0..2 * n {
            assert!((p[k] - c[k]).abs() < 1e-3, "p[{k}] = {} vs {}", p[k], c[k]);
        }
        assert_eq!(frozen_p, frozen_before);
        assert!(fm.iter().chain(&fv).all(|&x| x == 0.0));
    }

    /// The first step of bias-corrected Adam moves each parameter by `lr·sign(g)` (to ε).
    #[test]
    fn first_step_is_lr_times_sign() {
        let mut p = vec![0.0f32, 1.0, -1.0];
        let g = vec![3.0f32, -0.25, 1e-3];
        let (mut m, mut v) = (vec![0.0; 3], vec![0.0; 3]);
        let mut groups = [AdamGroup {
            params: &mut p,
            grads: &g,
            m: &mut m,
            v: &mut v,
            lr: 0.01,
            frozen: false,
        }];
        adam_step(&mut groups, 1, &AdamConfig::default()).unwrap();
        let want = [-0.01f32, 1.01, -1.01];
        for k in 0..3 {
            assert!(
                (p[k] - want[k]).abs() < 1e-6,
                "{k}: {} vs {}",
                p[k],
                want[k]
            );
        }
    }

    #[test]
    fn size_mismatch_is_an_error() {
        let mut p = vec![0.0f32; 3];
        let g = vec![0.0f32; 2];
        let (mut m, mut v) = (vec![0.0; 3], vec![0.0; 3]);
        let mut groups = [AdamGroup {
            params: &mut p,
            grads: &g,
            m: &mut m,
            v: &mut v,
            lr: 0.01,
            frozen: false,
        }];
        let e = adam_step(&mut groups, 1, &AdamConfig::default()).unwrap_err();
        assert_eq!(
            e,
            SizeError {
                what: "Adam grads",
                got: 2,
                want: 3
            }
        );
    }
}
