//! SE(3) / SO(3) on nalgebra's `Isometry3<f64>`.
//!
//! Quaternion convention inside xgs-core: nalgebra's `UnitQuaternion` (Hamilton, active
//! rotation). Files differ (TUM: `qx qy qz qw`; the GPU: `w x y z`); convert at the boundary.
//! Tangent vectors are `τ = (ρ, θ)`: translation part first.

pub use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};

pub type Pose = Isometry3<f64>;
