//! SE(3) / SO(3) on nalgebra's `Isometry3<f64>`.
//!
//! Quaternion convention inside xgs-core: nalgebra's `UnitQuaternion` (Hamilton, active
//! rotation). Files differ (TUM: `qx qy qz qw`; the GPU: `w x y z`); convert at the boundary.
//! Tangent vectors are `τ = (ρ, θ)`: translation part first.
//!
//! Perturbations are left-multiplied (`exp(δ)·T`), so the Jacobians here are left Jacobians.
//! Every closed form has a Taylor branch near θ = 0, where the closed forms lose all precision.

pub use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};

use nalgebra::Quaternion;

/// A rigid transform in metres; xgs's poses are camera-to-world unless a name says otherwise.
pub type Pose = Isometry3<f64>;

/// Below this angle (radians) the Taylor branches are used; their truncation error there is
/// far below f64 rounding of the closed forms.
const SMALL_ANGLE: f64 = 1e-4;

/// Every component of `p` is finite: a pose a diverged optimiser returned is not.
pub fn pose_finite(p: &Pose) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
}

/// The skew matrix `[v]×` with `[v]× w = v × w`.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Inverse of [`hat`]; reads the skew part, so a slightly non-skew input is projected.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5
}

/// SO(3) exponential of a rotation vector.
pub fn so3_exp(theta: &Vector3<f64>) -> UnitQuaternion<f64> {
    let t2 = theta.norm_squared();
    let t = t2.sqrt();
    // sin(t/2)/t, with its series for small t (nalgebra's from_scaled_axis snaps tiny angles
    // to the identity, which loses first-order accuracy).
    let (w, s) = if t < SMALL_ANGLE {
        (1.0 - t2 / 8.0, 0.5 - t2 / 48.0)
    } else {
        ((t * 0.5).cos(), (t * 0.5).sin() / t)
    };
    UnitQuaternion::new_normalize(Quaternion::new(w, s * theta.x, s * theta.y, s * theta.z))
}

/// SO(3) logarithm: the rotation vector with angle in [0, π].
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let mut w = q.w;
    let mut v = q.imag();
    // q and -q are the same rotation; w ≥ 0 picks the angle ≤ π.
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let n = v.norm();
    if n < SMALL_ANGLE {
        // 2·atan(n/w)/n ≈ (2/w)(1 − n²/(3w²)), w ≈ 1 here.
        v * (2.0 / w) * (1.0 - n * n / (3.0 * w * w))
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

/// Left Jacobian of SO(3): `exp(θ + δ) ≈ exp(J_l(θ)·δ)·exp(θ)`.
pub fn so3_left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let k = hat(theta);
    let (a, b) = if t2.sqrt() < SMALL_ANGLE {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        // 1 − cos t = 2 sin²(t/2) avoids the cancellation of the textbook form.
        let h = (0.5 * t).sin();
        (2.0 * h * h / t2, (t - t.sin()) / (t2 * t))
    };
    Matrix3::identity() + k * a + k * k * b
}

/// Inverse of [`so3_left_jacobian`] (closed form; singular only at |θ| = 2π).
pub fn so3_left_jacobian_inv(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let k = hat(theta);
    let c = if t2.sqrt() < SMALL_ANGLE {
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// The V matrix of SE(3): `exp(ρ, θ)` has translation `V(θ)·ρ`. It equals SO(3)'s left Jacobian.
pub fn se3_v(theta: &Vector3<f64>) -> Matrix3<f64> {
    so3_left_jacobian(theta)
}

fn split(tau: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(tau[0], tau[1], tau[2]),
        Vector3::new(tau[3], tau[4], tau[5]),
    )
}

fn join(rho: &Vector3<f64>, theta: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(rho.x, rho.y, rho.z, theta.x, theta.y, theta.z)
}

/// SE(3) exponential of `τ = (ρ, θ)`.
pub fn exp(tau: &Vector6<f64>) -> Pose {
    let (rho, theta) = split(tau);
    Pose::from_parts(Translation3::from(se3_v(&theta) * rho), so3_exp(&theta))
}

/// SE(3) logarithm, `τ = (ρ, θ)` with |θ| ≤ π.
pub fn log(pose: &Pose) -> Vector6<f64> {
    let theta = so3_log(&pose.rotation);
    let rho = so3_left_jacobian_inv(&theta) * pose.translation.vector;
    join(&rho, &theta)
}

/// The 4×4 twist matrix of `τ`.
pub fn se3_hat(tau: &Vector6<f64>) -> Matrix4<f64> {
    let (rho, theta) = split(tau);
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&hat(&theta));
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&rho);
    m
}

/// Inverse of [`se3_hat`].
pub fn se3_vee(m: &Matrix4<f64>) -> Vector6<f64> {
    let theta = vee(&m.fixed_view::<3, 3>(0, 0).into_owned());
    let rho = m.fixed_view::<3, 1>(0, 3).into_owned();
    join(&rho, &theta)
}

/// Adjoint for `τ = (ρ, θ)`: `T·exp(τ)·T⁻¹ = exp(Ad_T·τ)`, `Ad = [[R, [t]×R], [0, R]]`.
pub fn adjoint(pose: &Pose) -> Matrix6<f64> {
    let r = pose.rotation.to_rotation_matrix().into_inner();
    let tr = hat(&pose.translation.vector) * r;
    let mut ad = Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(0, 3).copy_from(&tr);
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    ad
}

/// `a · b` (apply `b` first). Spelled out so call sites read as group operations.
pub fn compose(a: &Pose, b: &Pose) -> Pose {
    a * b
}

/// The pose of `b` relative to `a`: `a⁻¹ · b`.
pub fn relative(a: &Pose, b: &Pose) -> Pose {
    a.inverse() * b
}

/// `exp(δ) · pose` — a left perturbation, the convention of the Jacobians here.
pub fn retract(pose: &Pose, delta: &Vector6<f64>) -> Pose {
    exp(delta) * pose
}

/// Translation (metres) and rotation (degrees) between two camera-to-world poses.
pub fn distance(a: &Pose, b: &Pose) -> (f64, f64) {
    let d = a.inverse() * b;
    (d.translation.vector.norm(), d.rotation.angle().to_degrees())
}

/// Geodesic interpolation on SE(3): `a · exp(t · log(a⁻¹ b))`, so `t = 0` gives `a`, `t = 1`
/// gives `b`. The translation follows the screw motion (not a straight line) — the constant
/// body-velocity path, which is what a rigid camera moving smoothly traces.
pub fn interpolate(a: &Pose, b: &Pose, t: f64) -> Pose {
    a * exp(&(log(&relative(a, b)) * t))
}

/// A camera-to-world pose as the GPU camera's world-to-camera rotation (row-major) and
/// translation: the `rotation`/`translation` fields of `xgs_raster::Camera`.
pub fn to_gpu_extrinsics(camera_to_world: &Pose) -> ([[f32; 3]; 3], [f32; 3]) {
    let w2c = camera_to_world.inverse();
    let r = w2c.rotation.to_rotation_matrix().into_inner();
    let mut rot = [[0f32; 3]; 3];
    for (i, row) in rot.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = r[(i, j)] as f32;
        }
    }
    let t = w2c.translation.vector;
    (rot, [t.x as f32, t.y as f32, t.z as f32])
}

/// Inverse of [`to_gpu_extrinsics`]: the camera-to-world pose of a GPU camera. The rotation is
/// re-orthonormalised (f32 rows are not exactly orthonormal).
pub fn from_gpu_extrinsics(rotation: &[[f32; 3]; 3], translation: &[f32; 3]) -> Pose {
    let r = Matrix3::from_fn(|i, j| f64::from(rotation[i][j]));
    let q = UnitQuaternion::from_matrix(&r);
    let t = Vector3::new(
        f64::from(translation[0]),
        f64::from(translation[1]),
        f64::from(translation[2]),
    );
    Pose::from_parts(Translation3::from(t), q).inverse()
}

#[cfg(test)]
#[path = "se3_tests.rs"]
mod tests;
