//! Every shader in shaders/ parses and validates with naga, behind the shared preamble and
//! prelude (and, for the templated kernels — rasterizer, semantic rasterizer and decode — at
//! several widths). `prelude.wgsl` itself is no kernel: it validates as part of each; nor are
//! the parts in `shaders/include/` (not read here), which validate inside the kernels that splice
//! them in.

fn validate(name: &str, source: &str) {
    let full = xgs_raster::kernels::compose(source);
    let module = naga::front::wgsl::parse_str(&full)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&full)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {e:?}"));
}

#[test]
fn all_shaders_validate() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shaders");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
            continue;
        }
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if name == "prelude" {
            continue;
        }
        if name == "rasterize" {
            use xgs_raster::kernels::rasterize::{Staging, source};
            for fv in [0, 1, 16] {
                for tile in [4, 8, 16] {
                    for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
                        validate(&name, &source(fv, tile, staging));
                    }
                }
            }
        } else if name == "rasterize_backward" {
            use xgs_raster::kernels::rasterize::Staging;
            use xgs_raster::kernels::rasterize_backward::{Accumulation, source};
            for fv in [0, 3] {
                for (subgroups, float_atomics) in
                    [(true, true), (false, true), (true, false), (false, false)]
                {
                    for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
                        validate(
                            &name,
                            &source(
                                fv,
                                16,
                                Accumulation {
                                    subgroups,
                                    float_atomics,
                                },
                                staging,
                            ),
                        );
                    }
                }
            }
        } else if name == "semantic_rasterize" || name == "semantic_decode" {
            use xgs_raster::kernels::rasterize::Staging;
            use xgs_raster::kernels::{semantic_decode, semantic_rasterize};
            for wv in [1, 16] {
                for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
                    let src = if name == "semantic_decode" {
                        semantic_decode::source(wv, staging)
                    } else {
                        semantic_rasterize::source(wv)
                    };
                    validate(&name, &src);
                }
            }
        } else if name == "vq_assign" {
            use xgs_raster::kernels::rasterize::Staging;
            for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
                validate(&name, &xgs_raster::kernels::vq_assign::source(staging));
            }
        } else if name == "semantic_rasterize_backward" {
            for wv in [1, 16] {
                for float_atomics in [true, false] {
                    validate(
                        &name,
                        &xgs_raster::kernels::semantic_rasterize_backward::source(
                            wv,
                            float_atomics,
                        ),
                    );
                }
            }
        } else if name == "odometry_system" {
            validate(&name, &xgs_raster::kernels::odometry_system::source());
        } else if name == "odometry_solve" {
            validate(&name, &xgs_raster::kernels::odometry_solve::source());
        } else {
            validate(&name, &std::fs::read_to_string(&path).unwrap());
        }
        seen += 1;
    }
    assert!(seen >= 6, "expected the kernels in {}", dir.display());
}

/// The helpers kernels share are composed in once, and the constants they read come from Rust.
#[test]
fn prelude_is_composed_into_every_kernel() {
    let full = xgs_raster::kernels::compose("@compute @workgroup_size(1) fn main() {}");
    assert_eq!(full.matches("fn workgroup_tree_sum(").count(), 1);
    assert_eq!(full.matches("fn rotation_from_quat(").count(), 1);
    let size = xgs_raster::kernels::WORKGROUP_SIZE;
    assert!(full.contains(&format!("const WORKGROUP_SIZE: u32 = {size}u;")));
    for f in [
        "loss_rgbd",
        "loss_features",
        "reduce_sum",
        "project",
        "project_backward",
    ] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../shaders")
            .join(format!("{f}.wgsl"));
        let src = std::fs::read_to_string(path).unwrap();
        assert!(
            src.contains("workgroup_tree_sum(") || src.contains("rotation_from_quat("),
            "{f} uses the shared helper"
        );
        assert!(!src.contains("@workgroup_size(256)"), "{f}: size from Rust");
    }
}
