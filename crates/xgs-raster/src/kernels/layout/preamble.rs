//! The WGSL preamble every kernel is compiled behind, generated from the structs and constants
//! beside this file, and the test that naga reads it as Rust lays it out.

use super::odometry::{
    ODOMETRY_CANDIDATES, ODOMETRY_COST, ODOMETRY_COUNT, ODOMETRY_EXPOSURE, ODOMETRY_G,
    ODOMETRY_INLIER_SIGMAS, ODOMETRY_INLIERS, ODOMETRY_SYSTEM_LEN, ODOMETRY_UNOBSERVED,
    ODOMETRY_WORKGROUP_SIZE, OdometryParams, OdometryState,
};
use super::optim::{AdamParams, DensifyStatsParams, IsotropicParams, LossParams, ReduceParams};
use super::render::{
    ALPHA_MAX, ALPHA_MIN, CameraPose, RenderParams, SortParams, Splat, T_MIN, WORKGROUP_SIZE,
};
use super::semantic::{
    EntropyParams, MAX_CODEWORDS, RELEVANCE_WORKGROUP_SIZE, ROW_WORKGROUP_SIZE, RelevanceParams,
    SAMPLE_TILE, SemanticParams, VqParams,
};

/// `x` as a WGSL float literal: Rust's shortest round-trip digits, with a point so WGSL reads
/// a float, so the shader's f32 is the same f32 as `x`.
fn wgsl_f32(x: f32) -> String {
    let s = format!("{x}");
    if s.contains('.') || s.contains('e') || !x.is_finite() {
        s
    } else {
        format!("{s}.0")
    }
}

/// The WGSL preamble every kernel is compiled behind: the shared structs and constants.
pub fn wgsl_preamble() -> String {
    let mut s =
        String::from("// Generated from crates/xgs-raster/src/kernels/layout/; do not edit.\n");
    s.push_str(&RenderParams::wgsl());
    s.push_str(&CameraPose::wgsl());
    s.push_str(&Splat::wgsl());
    s.push_str(&SortParams::wgsl());
    s.push_str(&LossParams::wgsl());
    s.push_str(&ReduceParams::wgsl());
    s.push_str(&AdamParams::wgsl());
    s.push_str(&RelevanceParams::wgsl());
    s.push_str(&EntropyParams::wgsl());
    s.push_str(&IsotropicParams::wgsl());
    s.push_str(&DensifyStatsParams::wgsl());
    s.push_str(&VqParams::wgsl());
    s.push_str(&SemanticParams::wgsl());
    s.push_str(&OdometryParams::wgsl());
    s.push_str(&OdometryState::wgsl());
    for (name, value) in [
        ("ALPHA_MIN", ALPHA_MIN),
        ("ALPHA_MAX", ALPHA_MAX),
        ("T_MIN", T_MIN),
        ("ODOMETRY_UNOBSERVED", ODOMETRY_UNOBSERVED),
        ("ODOMETRY_INLIER_SIGMAS", ODOMETRY_INLIER_SIGMAS),
    ] {
        s.push_str(&format!(
            "const {name}: f32 = {};\n",
            wgsl_f32(value as f32)
        ));
    }
    for (name, value) in [
        ("WORKGROUP_SIZE", WORKGROUP_SIZE),
        ("ROW_WORKGROUP_SIZE", ROW_WORKGROUP_SIZE),
        ("RELEVANCE_WORKGROUP_SIZE", RELEVANCE_WORKGROUP_SIZE),
        ("SAMPLE_TILE", SAMPLE_TILE),
        ("MAX_CODEWORDS", MAX_CODEWORDS as u32),
        ("ODOMETRY_WORKGROUP_SIZE", ODOMETRY_WORKGROUP_SIZE),
        ("ODOMETRY_SYSTEM_LEN", ODOMETRY_SYSTEM_LEN),
        (
            "ODOMETRY_SCRATCH_LEN",
            ODOMETRY_WORKGROUP_SIZE * ODOMETRY_SYSTEM_LEN,
        ),
        ("ODOMETRY_G", ODOMETRY_G),
        ("ODOMETRY_COST", ODOMETRY_COST),
        ("ODOMETRY_COUNT", ODOMETRY_COUNT),
        ("ODOMETRY_EXPOSURE", ODOMETRY_EXPOSURE),
        ("ODOMETRY_INLIERS", ODOMETRY_INLIERS),
        ("ODOMETRY_CANDIDATES", ODOMETRY_CANDIDATES),
    ] {
        s.push_str(&format!("const {name}: u32 = {value}u;\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::super::odometry::ODOMETRY_SYSTEM_VEC4S;
    use super::*;

    #[test]
    fn constants_reach_wgsl_exactly() {
        let pre = wgsl_preamble();
        assert!(pre.contains("const ALPHA_MIN: f32 = 0.003921569;"), "{pre}");
        assert!(pre.contains("const ALPHA_MAX: f32 = 0.99;"));
        assert!(pre.contains("const T_MIN: f32 = 0.0001;"));
        assert!(pre.contains("const WORKGROUP_SIZE: u32 = 256u;"));
        assert_eq!(wgsl_f32(1.0), "1.0");
        for x in [ALPHA_MIN, ALPHA_MAX, T_MIN] {
            assert_eq!(wgsl_f32(x as f32).parse::<f32>().unwrap(), x as f32);
        }
    }

    fn check<T>(name: &str, rust: Vec<(&'static str, usize)>) {
        let module = naga::front::wgsl::parse_str(&wgsl_preamble()).expect("preamble parses");
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} not in preamble"));
        let naga::TypeInner::Struct { members, span } = &ty.inner else {
            panic!("{name} is not a struct")
        };
        assert_eq!(
            *span as usize,
            core::mem::size_of::<T>(),
            "{name}: size differs"
        );
        assert_eq!(members.len(), rust.len(), "{name}: member count differs");
        for (m, (field, offset)) in members.iter().zip(rust) {
            assert_eq!(m.name.as_deref(), Some(field));
            assert_eq!(
                m.offset as usize, offset,
                "{name}.{field}: WGSL offset {} vs Rust {offset}",
                m.offset
            );
        }
    }

    #[test]
    fn layouts_agree() {
        check::<RenderParams>("RenderParams", RenderParams::rust_offsets());
        check::<CameraPose>("CameraPose", CameraPose::rust_offsets());
        check::<Splat>("Splat", Splat::rust_offsets());
        check::<SortParams>("SortParams", SortParams::rust_offsets());
        check::<LossParams>("LossParams", LossParams::rust_offsets());
        check::<ReduceParams>("ReduceParams", ReduceParams::rust_offsets());
        check::<AdamParams>("AdamParams", AdamParams::rust_offsets());
        check::<RelevanceParams>("RelevanceParams", RelevanceParams::rust_offsets());
        check::<EntropyParams>("EntropyParams", EntropyParams::rust_offsets());
        check::<IsotropicParams>("IsotropicParams", IsotropicParams::rust_offsets());
        check::<DensifyStatsParams>("DensifyStatsParams", DensifyStatsParams::rust_offsets());
        check::<VqParams>("VqParams", VqParams::rust_offsets());
        check::<SemanticParams>("SemanticParams", SemanticParams::rust_offsets());
        check::<OdometryParams>("OdometryParams", OdometryParams::rust_offsets());
        check::<OdometryState>("OdometryState", OdometryState::rust_offsets());
        assert_eq!(ODOMETRY_SYSTEM_VEC4S as u32 * 4, ODOMETRY_SYSTEM_LEN);
    }
}
