//! Reference of `shaders/vq_update.wgsl`: the EMA codebook update with dead-code restarts.

/// A `row_from_codeword` entry for a codeword that must not restart even when dead: no
/// reservoir row is worth it (every one is already served).
pub const NO_RESTART: u32 = u32::MAX;

/// The EMA state of a codebook: cluster sizes `N` (L), feature sums `M` (L×dim) and the
/// codebook `E = M/(N + ε)`.
#[derive(Clone, Debug, PartialEq)]
pub struct VqState {
    /// Feature dimension.
    pub dim: usize,
    /// `N`, per codeword.
    pub ema_count: Vec<f64>,
    /// `M`, row-major.
    pub ema_sum: Vec<f64>,
    /// `E`, row-major.
    pub codebook: Vec<f64>,
}

/// Constants of one update.
#[derive(Clone, Copy, Debug)]
pub struct VqUpdateConfig {
    /// λ (0: the warm start, N = c and M = s).
    pub decay: f64,
    /// ε of `E = M/(N + ε)`.
    pub eps: f64,
    /// δ: a codeword whose new N falls below it restarts from a reservoir feature.
    pub dead_threshold: f64,
}

/// `N ← λN + (1−λ)c`, `M ← λM + (1−λ)s`, `E = M/(N+ε)`; a dead code `l` (new `N_l < δ`, a
/// non-empty reservoir and a row other than [`NO_RESTART`]) gets
/// `M_l ← reservoir[row_from_codeword[l]]`, `N_l ← 1 + ε`.
pub fn vq_update(
    state: &mut VqState,
    counts: &[f64],
    sums: &[f64],
    reservoir: &[f64],
    row_from_codeword: &[u32],
    cfg: &VqUpdateConfig,
) {
    let dim = state.dim;
    let rows = reservoir.len().checked_div(dim).unwrap_or(0);
    for l in 0..state.ema_count.len() {
        let mut n = cfg.decay * state.ema_count[l] + (1.0 - cfg.decay) * counts[l];
        let picked = row_from_codeword.get(l).copied().unwrap_or(0);
        let dead = n < cfg.dead_threshold && rows > 0 && picked != NO_RESTART;
        let row = (picked as usize).min(rows.max(1) - 1);
        if dead {
            n = 1.0 + cfg.eps;
        }
        for d in 0..dim {
            let i = l * dim + d;
            let m = if dead {
                reservoir[row * dim + d]
            } else {
                cfg.decay * state.ema_sum[i] + (1.0 - cfg.decay) * sums[i]
            };
            state.ema_sum[i] = m;
            state.codebook[i] = m / (n + cfg.eps);
        }
        state.ema_count[l] = n;
    }
}
