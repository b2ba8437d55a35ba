//! What an alignment is asked (weights, gates, the schedule) and what it answers.

/// Weights, gates and the schedule of one alignment.
#[derive(Clone, Debug, PartialEq)]
pub struct OdometryConfig {
    /// Steps per pyramid level, coarsest first; its length is the level count wanted (fewer
    /// when the image is too small: levels are dropped from the coarse end).
    pub iterations: Vec<u32>,
    /// σ of the photometric residual (intensity in [0, 1]).
    pub photometric_sigma: f32,
    /// σ of the point-to-plane residual (metres).
    pub geometric_sigma: f32,
    /// Weight of the photometric term (0: off).
    pub photometric_weight: f32,
    /// Weight of the point-to-plane term (0: off — no observed depth).
    pub geometric_weight: f32,
    /// Huber threshold in σ.
    pub huber_k: f32,
    /// Point pairs farther apart than this (metres) are not associated.
    pub max_point_distance: f32,
    /// Reference pixels need rendered alpha above this.
    pub alpha_threshold: f32,
    /// Points nearer than this (metres) are ignored.
    pub min_depth: f32,
    /// A step with ‖ρ‖ + ‖θ‖ below this ends its level.
    pub convergence: f32,
    /// Levenberg–Marquardt damping at each level's first step.
    pub lambda_init: f32,
    /// Downsampling merges depths within this fraction of a block's nearest.
    pub depth_merge: f32,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        OdometryConfig {
            iterations: vec![10, 8, 6, 4],
            photometric_sigma: 0.03,
            geometric_sigma: 0.01,
            photometric_weight: 1.0,
            geometric_weight: 1.0,
            huber_k: 1.345,
            max_point_distance: 0.1,
            alpha_threshold: 0.95,
            min_depth: 0.05,
            convergence: 5e-5,
            lambda_init: 1e-4,
            depth_merge: 0.05,
        }
    }
}

/// What one alignment found.
#[derive(Clone, Debug, PartialEq)]
pub struct OdometryResult {
    /// `T_cr`: reference camera → current camera, row-major.
    pub current_from_reference: [[f64; 4]; 4],
    /// Mean robust cost of the accepted pose at the finest level.
    pub mean_cost: f32,
    /// Residuals at that evaluation.
    pub residuals: u32,
    /// At that evaluation, the reference pixels that landed in front of the camera.
    pub candidates: u32,
    /// The fraction of `candidates` whose main residual was an inlier
    /// ([`ODOMETRY_INLIERS`](crate::kernels::layout::ODOMETRY_INLIERS)); 0 without candidates.
    pub inlier_ratio: f32,
    /// System evaluations over all levels (converged levels skip theirs).
    pub steps: u32,
    /// Steps Levenberg–Marquardt rejected (cost went up).
    pub rejected: u32,
    /// Solves that failed (system not positive definite).
    pub failed: u32,
    /// The finest level converged before its last step.
    pub converged: bool,
    /// Over the finest level's last photometric pairs: Σ rendered, Σ observed, Σ rendered²,
    /// Σ rendered·observed intensity, count — the affine exposure's least squares.
    pub exposure_sums: [f64; 5],
    /// `(intensity, depth)` of the reference pyramid's coarsest level, row-major.
    pub coarse_reference: Vec<[f32; 2]>,
    /// Its size.
    pub coarse_size: (u32, u32),
    /// The extra buffers' bytes copied back with the result, in the order given (see
    /// [`Odometry::align`](super::Odometry::align)).
    pub extra: Vec<Vec<u8>>,
}
