//! `map.ply` as other tools read it: the Inria 3DGS loader's property names, order and count
//! (SH degree 3: 45 `f_rest_*`), unit quaternions, and Python's `plyfile` (installed by
//! `scripts/setup.sh --test`; without it the test fails rather than skips).

use std::path::Path;
use std::process::Command;

use xgs_raster::Gaussians;

use super::{MapData, PlyOptions, read_map, read_ply, write_map, write_ply, write_ply_with};

/// Degree-0 Gaussians with unnormalised quaternions, as mapping leaves them.
fn degree0(n: usize) -> Gaussians {
    let mut g = Gaussians::default();
    for i in 0..n {
        let f = i as f32;
        g.means.push([f * 0.1, -f * 0.2, 1.0 + f]);
        g.quats.push([0.51 + 0.1 * f, 0.2, -0.3 * f, 0.1]);
        g.log_scales.push([-3.0, -2.5, -2.0 - 0.1 * f]);
        g.opacity_logits.push(0.3 * f - 1.0);
        g.sh.push([0.1 * f, 0.2, -0.3]);
    }
    g
}

/// The Inria `GaussianModel.construct_list_of_attributes()` for SH degree 3.
fn inria_names() -> Vec<String> {
    let mut v: Vec<String> = ["x", "y", "z", "nx", "ny", "nz"].map(String::from).to_vec();
    v.extend((0..3).map(|i| format!("f_dc_{i}")));
    v.extend((0..45).map(|i| format!("f_rest_{i}")));
    v.push("opacity".into());
    v.extend((0..3).map(|i| format!("scale_{i}")));
    v.extend((0..4).map(|i| format!("rot_{i}")));
    v
}

fn header_names(path: &Path) -> Vec<String> {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(10).position(|w| w == b"end_header").unwrap();
    String::from_utf8_lossy(&bytes[..end])
        .lines()
        .filter_map(|l| l.strip_prefix("property float "))
        .map(String::from)
        .collect()
}

fn map(g: Gaussians) -> MapData {
    MapData {
        gaussians: g,
        semantic: None,
    }
}

#[test]
fn degree0_is_padded_to_the_inria_layout_and_reads_back_at_degree_0() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("map.ply");
    let g = degree0(5);
    write_ply(&path, &map(g.clone())).unwrap();
    assert_eq!(header_names(&path), inria_names());
    let back = read_ply(&path).unwrap().gaussians;
    assert_eq!(back.sh_degree, 0);
    assert_eq!(back.sh, g.sh);
    assert_eq!(back.means, g.means);
    for (q, orig) in back.quats.iter().zip(&g.quats) {
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-6, "|q| = {n}");
        let on = orig.iter().map(|v| v * v).sum::<f32>().sqrt();
        for (a, b) in q.iter().zip(orig) {
            assert!((a - b / on).abs() < 1e-6);
        }
    }

    // The compact form keeps only degree 0's properties.
    let compact = tmp.path().join("compact.ply");
    write_ply_with(&compact, &map(g.clone()), &PlyOptions { compact: true }).unwrap();
    let names = header_names(&compact);
    assert_eq!(names.len(), 17);
    assert!(!names.iter().any(|n| n.starts_with("f_rest")));
    assert_eq!(read_ply(&compact).unwrap().gaussians.sh, g.sh);

    // A map folder round-trips and states its coordinate convention.
    let dir = tmp.path().join("map");
    write_map(&dir, &map(g)).unwrap();
    assert_eq!(read_map(&dir).unwrap().gaussians.sh_degree, 0);
    let manifest = std::fs::read_to_string(dir.join("map.json")).unwrap();
    assert!(
        manifest.contains("camera-to-world")
            && manifest.contains("OpenCV")
            && manifest.contains("metres"),
        "{manifest}"
    );
}

#[test]
fn plyfile_loads_the_map_as_the_inria_loader_does() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("map.ply");
    write_ply(&path, &map(degree0(7))).unwrap();
    // What gaussian-splatting's GaussianModel.load_ply does, with its assertion on the count.
    let script = r#"
import sys
import numpy as np
from plyfile import PlyData
ply = PlyData.read(sys.argv[1])
v = ply.elements[0]
assert v.name == "vertex", v.name
names = [p.name for p in v.properties]
rest = [n for n in names if n.startswith("f_rest_")]
rest = sorted(rest, key=lambda n: int(n.split("_")[-1]))
assert len(rest) == 3 * (3 + 1) ** 2 - 3, len(rest)
xyz = np.stack([np.asarray(v[a]) for a in "xyz"], axis=1)
rot = np.stack([np.asarray(v["rot_%d" % i]) for i in range(4)], axis=1)
norms = np.linalg.norm(rot, axis=1)
assert np.allclose(norms, 1.0, atol=1e-6), norms
opacity = np.asarray(v["opacity"])
scale = np.stack([np.asarray(v["scale_%d" % i]) for i in range(3)], axis=1)
print(len(v.data), " ".join(names))
"#;
    let out = Command::new("python3")
        .args(["-c", script, &path.to_string_lossy()])
        .output()
        .expect("python3 runs (scripts/setup.sh --test installs it)");
    assert!(
        out.status.success(),
        "plyfile could not load map.ply (install with scripts/setup.sh --test): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let (n, names) = stdout.trim().split_once(' ').unwrap();
    assert_eq!(n, "7");
    assert_eq!(names.split(' ').collect::<Vec<_>>(), inria_names());
}
