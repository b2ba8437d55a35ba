//! 4×4 matrices in text (Replica's traj.txt, ScanNet's pose and intrinsic files) and their
//! conversion to rigid poses, with the checks that keep a garbled file from becoming a pose.

use std::path::Path;

use nalgebra::{Matrix3, Matrix4, Translation3, UnitQuaternion};

use crate::se3::Pose;
use crate::{Error, Result};

/// Parses 16 whitespace-separated numbers (row-major); `what` says where, for messages.
/// Non-finite values are kept: ScanNet marks invalid poses with `-inf`.
pub fn parse_matrix4(text: &str, path: &Path, what: &str) -> Result<Matrix4<f64>> {
    let vals: Vec<f64> = text
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|e| Error::corrupt(path, format!("{what}: '{t}': {e}")))
        })
        .collect::<Result<_>>()?;
    if vals.len() != 16 {
        return Err(Error::corrupt(
            path,
            format!(
                "{what}: expected 16 numbers (a 4×4 matrix), found {}",
                vals.len()
            ),
        ));
    }
    Ok(Matrix4::from_row_slice(&vals))
}

/// Reads a whole file as one 4×4 matrix.
pub fn read_matrix4(path: &Path) -> Result<Matrix4<f64>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_matrix4(&text, path, "matrix")
}

/// A homogeneous rigid transform as a pose. The rotation block must be orthonormal with
/// determinant +1 (to 1e-3; text files carry ~6 digits) and the last row `0 0 0 1`.
pub fn pose_from_matrix(m: &Matrix4<f64>, path: &Path, what: &str) -> Result<Pose> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(path, format!("{what}: non-finite value")));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let last = m.row(3);
    let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
    if ortho > 1e-3 || (r.determinant() - 1.0).abs() > 1e-3 {
        return Err(Error::invalid(
            path,
            format!("{what}: rotation block is not a rotation (‖RᵀR − I‖ = {ortho:.2e})"),
        ));
    }
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-6 {
        return Err(Error::invalid(
            path,
            format!("{what}: last row is not 0 0 0 1"),
        ));
    }
    let q = UnitQuaternion::from_matrix(&r);
    Ok(Pose::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        q,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_checks() {
        let p = Path::new("m.txt");
        let m = parse_matrix4("0 -1 0 1\n1 0 0 2\n0 0 1 3\n0 0 0 1\n", p, "x").unwrap();
        let pose = pose_from_matrix(&m, p, "x").unwrap();
        assert!((pose.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert_eq!(
            pose.translation.vector,
            nalgebra::Vector3::new(1.0, 2.0, 3.0)
        );
        assert!((pose.to_homogeneous() - m).norm() < 1e-9);
        for bad in ["1 2 3", "a b c d e f g h i j k l m n o p"] {
            assert!(matches!(
                parse_matrix4(bad, p, "x"),
                Err(Error::Corrupt { .. })
            ));
        }
        let inf = parse_matrix4(&"-inf ".repeat(16), p, "x").unwrap();
        assert!(matches!(
            pose_from_matrix(&inf, p, "x"),
            Err(Error::Invalid { .. })
        ));
        let scaled = Matrix4::identity() * 2.0;
        assert!(matches!(
            pose_from_matrix(&scaled, p, "x"),
            Err(Error::Invalid { .. })
        ));
    }
}
