//! Property tests of the SE(3) / SO(3) maps: round trips, Jacobians against central finite
//! differences, and the small-angle branches against high-precision references.

use super::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn rand_vec3(rng: &mut StdRng, scale: f64) -> Vector3<f64> {
    Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    ) * scale
}

/// A rotation vector with angle uniformly in [0, max_angle).
fn rand_rotvec(rng: &mut StdRng, max_angle: f64) -> Vector3<f64> {
    let axis = loop {
        let v = rand_vec3(rng, 1.0);
        if v.norm() > 0.1 {
            break v.normalize();
        }
    };
    axis * rng.random_range(0.0..max_angle)
}

fn rand_tau(rng: &mut StdRng, max_angle: f64) -> Vector6<f64> {
    join(&rand_vec3(rng, 2.0), &rand_rotvec(rng, max_angle))
}

fn pose_dist(a: &Pose, b: &Pose) -> f64 {
    let d = relative(a, b);
    d.translation.vector.norm() + d.rotation.angle()
}

#[test]
fn hat_vee_round_trip_and_cross_product() {
    let mut rng = StdRng::seed_from_u64(1);
    for _ in 0..50 {
        let v = rand_vec3(&mut rng, 3.0);
        let w = rand_vec3(&mut rng, 3.0);
        assert!((vee(&hat(&v)) - v).norm() < 1e-15);
        assert!((hat(&v) * w - v.cross(&w)).norm() < 1e-12);
        let tau = rand_tau(&mut rng, 3.0);
        assert!((se3_vee(&se3_hat(&tau)) - tau).norm() < 1e-15);
    }
}

#[test]
fn exp_log_round_trips() {
    let mut rng = StdRng::seed_from_u64(2);
    for _ in 0..500 {
        // log∘exp = id for |θ| < π.
        let tau = rand_tau(&mut rng, std::f64::consts::PI - 1e-3);
        let back = log(&exp(&tau));
        assert!((back - tau).norm() < 1e-9, "{tau} -> {back}");
        // exp∘log = id on any pose.
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let p = Pose::from_parts(Translation3::from(rand_vec3(&mut rng, 5.0)), q);
        assert!(pose_dist(&exp(&log(&p)), &p) < 1e-9);
        assert!(log(&p).fixed_rows::<3>(3).norm() <= std::f64::consts::PI + 1e-12);
    }
}

#[test]
fn exp_matches_matrix_exponential() {
    // Reference: the power series of the 4×4 twist, independent of the closed forms.
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..50 {
        let tau = rand_tau(&mut rng, 2.5);
        let x = se3_hat(&tau);
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for k in 1..60 {
            term = term * x / k as f64;
            sum += term;
        }
        assert!((exp(&tau).to_homogeneous() - sum).norm() < 1e-10);
    }
}

#[test]
fn small_angle_branches_are_accurate() {
    // At θ just below and above the switch, both branches must agree with the series reference
    // to near machine precision; a naive closed form is off by ~1e-8 relative here.
    for &t in &[1e-12, 1e-9, 1e-6, 0.99e-4, 1.01e-4, 1e-3] {
        let theta = Vector3::new(0.6, -0.8, 0.0) * t;
        let rho = Vector3::new(1.0, 2.0, 3.0);
        let tau = join(&rho, &theta);
        let x = se3_hat(&tau);
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for k in 1..30 {
            term = term * x / k as f64;
            sum += term;
        }
        assert!((exp(&tau).to_homogeneous() - sum).norm() < 1e-13, "t={t}");
        let back = log(&exp(&tau));
        assert!(
            (back.fixed_rows::<3>(3) - theta).norm() < 1e-16 + 1e-12 * t,
            "t={t}"
        );
        assert!((back.fixed_rows::<3>(0) - rho).norm() < 1e-12, "t={t}");
        let jj = so3_left_jacobian(&theta) * so3_left_jacobian_inv(&theta);
        assert!((jj - Matrix3::identity()).norm() < 1e-14, "t={t}");
    }
    assert_eq!(log(&Pose::identity()), Vector6::zeros());
    assert_eq!(exp(&Vector6::zeros()), Pose::identity());
}

#[test]
fn left_jacobian_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(4);
    let h = 1e-6;
    for i in 0..100 {
        // Include tiny angles so the Taylor branch is checked too.
        let theta = if i % 10 == 0 {
            rand_rotvec(&mut rng, 1e-5)
        } else {
            rand_rotvec(&mut rng, 3.0)
        };
        let base_inv = so3_exp(&theta).inverse();
        let mut fd = Matrix3::zeros();
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let plus = so3_log(&(so3_exp(&(theta + e)) * base_inv));
            let minus = so3_log(&(so3_exp(&(theta - e)) * base_inv));
            fd.set_column(k, &((plus - minus) / (2.0 * h)));
        }
        let j = so3_left_jacobian(&theta);
        assert!((j - fd).norm() < 1e-7, "θ={theta}: {j} vs {fd}");
        let jinv = so3_left_jacobian_inv(&theta);
        assert!((jinv * j - Matrix3::identity()).norm() < 1e-10);
    }
}

#[test]
fn v_matrix_matches_finite_difference_of_translation() {
    // d/dρ of exp(ρ, θ).translation is V(θ), exactly linear, so a difference quotient is exact.
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..20 {
        let theta = rand_rotvec(&mut rng, 3.0);
        let mut fd = Matrix3::zeros();
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            fd.set_column(k, &exp(&join(&e, &theta)).translation.vector);
        }
        assert!((se3_v(&theta) - fd).norm() < 1e-12);
    }
}

#[test]
fn adjoint_conjugates_twists() {
    let mut rng = StdRng::seed_from_u64(6);
    for _ in 0..50 {
        let t = exp(&rand_tau(&mut rng, 3.0));
        let tau = rand_tau(&mut rng, 1.0);
        let lhs = t * exp(&tau) * t.inverse();
        let rhs = exp(&(adjoint(&t) * tau));
        assert!(pose_dist(&lhs, &rhs) < 1e-9);
    }
}

#[test]
fn interpolate_is_geodesic() {
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..50 {
        let a = exp(&rand_tau(&mut rng, 3.0));
        let b = exp(&rand_tau(&mut rng, 3.0));
        assert!(pose_dist(&interpolate(&a, &b, 0.0), &a) < 1e-12);
        assert!(pose_dist(&interpolate(&a, &b, 1.0), &b) < 1e-9);
        // The midpoint is equidistant (in the tangent norm) from both ends.
        let m = interpolate(&a, &b, 0.5);
        let d1 = log(&relative(&a, &m)).norm();
        let d2 = log(&relative(&m, &b)).norm();
        assert!((d1 - d2).abs() < 1e-9);
        assert!((d1 - 0.5 * log(&relative(&a, &b)).norm()).abs() < 1e-9);
    }
}

#[test]
fn gpu_extrinsics_map_world_points_into_camera() {
    let mut rng = StdRng::seed_from_u64(8);
    for _ in 0..20 {
        let c2w = exp(&rand_tau(&mut rng, 3.0));
        let (r, t) = to_gpu_extrinsics(&c2w);
        let p_cam = Vector3::new(0.3, -0.2, 2.0);
        let p_world = c2w * nalgebra::Point3::from(p_cam);
        for (i, row) in r.iter().enumerate() {
            let got: f64 =
                (0..3).map(|j| f64::from(row[j]) * p_world[j]).sum::<f64>() + f64::from(t[i]);
            assert!((got - p_cam[i]).abs() < 1e-5);
        }
        let back = from_gpu_extrinsics(&r, &t);
        assert!(pose_dist(&back, &c2w) < 1e-5);
    }
}
