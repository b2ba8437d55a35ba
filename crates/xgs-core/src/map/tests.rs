//! Round trips and bad inputs for the PLY reader/writer and the map folder.

use super::*;
use std::path::PathBuf;
use xgs_raster::Gaussians;

fn gaussians(n: usize, degree: u32, channels: u32) -> Gaussians {
    let k = xgs_raster::sh_coeffs(degree);
    let v = |i: usize, j: usize| ((i * 31 + j * 7) % 97) as f32 * 0.013 - 0.5;
    Gaussians {
        means: (0..n).map(|i| [v(i, 0), v(i, 1), v(i, 2)]).collect(),
        quats: (0..n).map(|i| [1.0, v(i, 3), v(i, 4), v(i, 5)]).collect(),
        log_scales: (0..n).map(|i| [v(i, 6), v(i, 7), v(i, 8)]).collect(),
        opacity_logits: (0..n).map(|i| v(i, 9)).collect(),
        sh_degree: degree,
        sh: (0..n * k).map(|i| [v(i, 10), v(i, 11), v(i, 12)]).collect(),
        channels,
        features: (0..n * channels as usize).map(|i| v(i, 13)).collect(),
    }
}

/// `m` with unit quaternions, computed as the writer does: what reading back must give.
fn unit_quats(m: &MapData) -> MapData {
    let mut want = m.clone();
    for q in &mut want.gaussians.quats {
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        *q = q.map(|v| v / n);
    }
    want
}

fn map(n: usize, degree: u32, channels: u32) -> MapData {
    MapData {
        gaussians: gaussians(n, degree, channels),
        semantic: None,
    }
}

#[test]
fn ply_round_trips_all_degrees_with_and_without_semantics() {
    let dir = tempfile::tempdir().unwrap();
    for degree in 0..=3 {
        for channels in [0, 5] {
            let m = map(7, degree, channels);
            let p = dir.path().join(format!("m{degree}_{channels}.ply"));
            write_ply(&p, &m).unwrap();
            let back = read_ply(&p).unwrap();
            assert_eq!(back, unit_quats(&m), "degree {degree} channels {channels}");
        }
    }
}

#[test]
fn f_rest_is_channel_major_like_3dgs() {
    let m = map(1, 1, 0);
    let compact = PlyOptions { compact: true };
    let bytes = ply::ply_bytes_with(&m, Path::new("m.ply"), &compact).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    let body = &bytes[text.find("end_header\n").unwrap() + 11..];
    let f = |i: usize| f32::from_le_bytes(body[i * 4..i * 4 + 4].try_into().unwrap());
    // x y z nx ny nz f_dc_0..2, then f_rest_0..8: R of coefs 1..3, then G, then B.
    let sh = &m.gaussians.sh;
    assert_eq!(f(9), sh[1][0]);
    assert_eq!(f(10), sh[2][0]);
    assert_eq!(f(12), sh[1][1]);
    assert_eq!(f(17), sh[3][2]);
    assert!(text.contains("property float rot_3\n"));
}

#[test]
fn ascii_doubles_uchar_and_unknown_properties_are_read() {
    let text = "ply\nformat ascii 1.0\ncomment hand made\nelement vertex 2\n\
        property double x\nproperty double y\nproperty double z\nproperty uchar red\n\
        property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\nproperty float opacity\n\
        property float scale_0\nproperty float scale_1\nproperty float scale_2\n\
        property float rot_0\nproperty float rot_1\nproperty float rot_2\nproperty float rot_3\n\
        property float sem_0\nproperty float extra\n\
        element face 1\nproperty list uchar int vertex_indices\nend_header\n\
        1 2 3 255 0.1 0.2 0.3 -1 0 0 0 1 0 0 0 0.5 9\n\
        4 5 6 0 0.4 0.5 0.6 2 -1 -1 -1 0 1 0 0 -0.5 9\n3 0 1 2\n";
    let m = read_ply_from_bytes(text.as_bytes(), Path::new("a.ply")).unwrap();
    let g = &m.gaussians;
    assert_eq!(g.len(), 2);
    assert_eq!(g.means[1], [4.0, 5.0, 6.0]);
    assert_eq!(g.sh[1], [0.4, 0.5, 0.6]);
    assert_eq!(g.opacity_logits, vec![-1.0, 2.0]);
    assert_eq!((g.channels, g.features.clone()), (1, vec![0.5, -0.5]));
    assert!(g.validate().is_ok());
}

#[test]
fn big_endian_binary_is_read() {
    let names = [
        "x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
    ];
    let mut h = String::from("ply\nformat binary_big_endian 1.0\nelement vertex 1\n");
    for n in names.iter().chain(&["rot_0", "rot_1", "rot_2", "rot_3"]) {
        h.push_str(&format!("property float {n}\n"));
    }
    h.push_str("end_header\n");
    let mut b = h.into_bytes();
    for i in 0..14 {
        b.extend_from_slice(&(i as f32).to_be_bytes());
    }
    let m = read_ply_from_bytes(&b, Path::new("be.ply")).unwrap();
    assert_eq!(m.gaussians.means[0], [0.0, 1.0, 2.0]);
    assert_eq!(m.gaussians.quats[0], [10.0, 11.0, 12.0, 13.0]);
}

#[test]
fn bad_plys_are_errors_naming_the_file() {
    let good = ply::ply_bytes(&map(3, 1, 2), Path::new("g.ply")).unwrap();
    let text = String::from_utf8_lossy(&good).into_owned();
    let header_end = text.find("end_header\n").unwrap() + 11;
    let mut cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty", vec![]),
        (
            "garbage",
            b"\x00\x01garbage bytes that are not a ply".to_vec(),
        ),
        ("truncated body", good[..good.len() - 5].to_vec()),
        ("header only", good[..header_end].to_vec()),
        ("truncated header", good[..40].to_vec()),
        (
            "lying count",
            text.replacen("element vertex 3", "element vertex 4000000000000", 1)
                .into_bytes(),
        ),
        (
            "overflowing count",
            text.replacen("element vertex 3", "element vertex 18446744073709551615", 1)
                .into_bytes(),
        ),
        (
            "negative count",
            text.replacen("element vertex 3", "element vertex -3", 1)
                .into_bytes(),
        ),
        (
            "unknown format",
            text.replacen("binary_little_endian", "binary_middle_endian", 1)
                .into_bytes(),
        ),
        (
            "missing property",
            text.replacen("property float opacity\n", "", 1)
                .into_bytes(),
        ),
        (
            "bad type",
            text.replacen("property float x\n", "property quad x\n", 1)
                .into_bytes(),
        ),
        (
            "odd f_rest",
            text.replacen("property float f_rest_8\n", "", 1)
                .into_bytes(),
        ),
        (
            "no vertex",
            text.replacen("element vertex 3", "element point 3", 1)
                .into_bytes(),
        ),
        (
            "ascii short row",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1 2\n"
                .to_vec(),
        ),
    ];
    // A lying header must not make the reader allocate for the promised size.
    let mut huge = text
        .replacen("element vertex 3", "element vertex 100000000000", 1)
        .into_bytes();
    huge.truncate(huge.len() - 10);
    cases.push(("huge ascii", huge));
    let ascii =
        "ply\nformat ascii 1.0\nelement vertex 999999999999\nproperty float x\nend_header\n1\n";
    cases.push(("huge ascii count", ascii.as_bytes().to_vec()));
    for (what, bytes) in cases {
        let e = read_ply_from_bytes(&bytes, Path::new("bad.ply")).expect_err(what);
        assert!(e.to_string().starts_with("bad.ply"), "{what}: {e}");
    }
    let dir = tempfile::tempdir().unwrap();
    let e = read_ply(&dir.path().join("none.ply")).unwrap_err();
    assert!(matches!(e, Error::Missing { .. }), "{e}");
    // Writing inconsistent Gaussians is refused rather than producing a broken file.
    let mut m = map(3, 0, 0);
    m.gaussians.quats.pop();
    assert!(write_ply(&dir.path().join("x.ply"), &m).is_err());
    assert!(!dir.path().join("x.ply").exists());
}

fn semantic_map() -> MapData {
    let mut m = map(9, 2, DEFAULT_CODEWORDS as u32);
    let dim = 16;
    m.semantic = Some(Semantic {
        dim,
        encoder: "synthetic-random".into(),
        codebook: (0..DEFAULT_CODEWORDS * dim)
            .map(|i| (i as f32 * 0.37).sin())
            .collect(),
        ..Default::default()
    });
    m
}

#[test]
fn map_folder_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let m = semantic_map();
    write_map(dir.path(), &m).unwrap();
    for f in [PLY_NAME, MANIFEST_NAME, CODEBOOK_NAME] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    assert_eq!(read_map(dir.path()).unwrap(), unit_quats(&m));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(MANIFEST_NAME)).unwrap())
            .unwrap();
    assert_eq!(json["format_version"], 1);
    assert_eq!(json["num_gaussians"], 9);
    assert_eq!(json["semantic"]["codewords"], 64);
    assert_eq!(json["semantic"]["dim"], 16);
    // Without semantics: no codebook, and it still round-trips.
    let plain = map(4, 3, 0);
    let d2 = dir.path().join("plain");
    write_map(&d2, &plain).unwrap();
    assert!(!d2.join(CODEBOOK_NAME).exists());
    assert_eq!(read_map(&d2).unwrap(), unit_quats(&plain));
}

#[test]
fn supervision_and_negatives_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = semantic_map();
    let s = m.semantic.as_mut().unwrap();
    s.supervision = Some((0..9).map(|i| (i % 3) as f32).collect());
    s.negatives = Some((0..4 * 16).map(|i| i as f32 * 0.01).collect());
    write_map(dir.path(), &m).unwrap();
    for f in [SUPERVISION_NAME, NEGATIVES_NAME] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    assert_eq!(read_map(dir.path()).unwrap(), unit_quats(&m));
    // Wrong sizes are refused before anything is written.
    let bad = dir.path().join("bad");
    m.semantic.as_mut().unwrap().negatives = Some(vec![0.5; 15]);
    let e = write_map(&bad, &m).unwrap_err();
    assert!(e.to_string().contains(NEGATIVES_NAME), "{e}");
    assert!(!bad.join(MANIFEST_NAME).exists());
}

fn edit_manifest(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = dir.join(MANIFEST_NAME);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn bad_map_folders_are_errors() {
    let root = tempfile::tempdir().unwrap();
    let fresh = |name: &str| -> PathBuf {
        let d = root.path().join(name);
        write_map(&d, &semantic_map()).unwrap();
        d
    };
    let d = fresh("version");
    edit_manifest(&d, |v| v["format_version"] = 2.into());
    let e = read_map(&d).unwrap_err();
    assert!(
        matches!(e, Error::Invalid { .. }) && e.to_string().contains("map.json"),
        "{e}"
    );

    let d = fresh("count");
    edit_manifest(&d, |v| v["num_gaussians"] = 10.into());
    assert!(matches!(read_map(&d).unwrap_err(), Error::Mismatch { .. }));

    let d = fresh("dims");
    edit_manifest(&d, |v| v["semantic"]["dim"] = 8.into());
    assert!(
        read_map(&d)
            .unwrap_err()
            .to_string()
            .contains("codebook.npy")
    );

    let d = fresh("escape");
    edit_manifest(&d, |v| v["ply"] = "../elsewhere.ply".into());
    assert!(matches!(read_map(&d).unwrap_err(), Error::Invalid { .. }));

    let d = fresh("npy");
    std::fs::write(d.join(CODEBOOK_NAME), b"\x93NUMPY garbage").unwrap();
    assert!(
        read_map(&d)
            .unwrap_err()
            .to_string()
            .contains("codebook.npy")
    );

    let d = fresh("json");
    std::fs::write(d.join(MANIFEST_NAME), b"{not json").unwrap();
    assert!(matches!(read_map(&d).unwrap_err(), Error::Corrupt { .. }));

    let e = read_map(&root.path().join("nothing")).unwrap_err();
    assert!(matches!(e, Error::Missing { .. }));

    // A codebook of the wrong size is refused before anything is written.
    let mut m = semantic_map();
    if let Some(s) = m.semantic.as_mut() {
        s.codebook.pop();
    }
    let d = root.path().join("refused");
    assert!(write_map(&d, &m).is_err());
    assert!(!d.join(MANIFEST_NAME).exists());
}

/// Seeded mutations of valid files (byte flips, truncations, digit insertions in the header)
/// must give a map or an error, never a panic or a runaway allocation.
#[test]
fn mutated_plys_never_panic() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let binary = ply::ply_bytes(&map(4, 1, 3), Path::new("m.ply")).unwrap();
    let ascii = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
        property float z\nproperty float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\n\
        property float opacity\nproperty float scale_0\nproperty float scale_1\nproperty float scale_2\n\
        property float rot_0\nproperty float rot_1\nproperty float rot_2\nproperty float rot_3\nend_header\n\
        1 2 3 0 0 0 1 0 0 0 1 0 0 0\n4 5 6 0 0 0 1 0 0 0 1 0 0 0\n"
        .to_vec();
    assert!(read_ply_from_bytes(&ascii, Path::new("a.ply")).is_ok());
    let mut ok = 0;
    for i in 0..3000 {
        let mut b = if i % 2 == 0 {
            binary.clone()
        } else {
            ascii.clone()
        };
        let header_len = b
            .windows(10)
            .position(|w| w == b"end_header")
            .unwrap_or(b.len());
        for _ in 0..rng.random_range(1..4) {
            match rng.random_range(0..4) {
                0 => {
                    let j = rng.random_range(0..b.len());
                    b[j] = rng.random();
                }
                1 => b.truncate(rng.random_range(0..b.len())),
                2 => {
                    let j = rng.random_range(0..header_len.min(b.len()).max(1));
                    b.insert(j.min(b.len()), b"0123456789"[rng.random_range(0..10)]);
                }
                _ => {
                    let j = rng.random_range(0..header_len.min(b.len()).max(1));
                    if j < b.len() {
                        b.remove(j);
                    }
                }
            }
            if b.is_empty() {
                break;
            }
        }
        if read_ply_from_bytes(&b, Path::new("f.ply")).is_ok() {
            ok += 1;
        }
    }
    // Body mutations of the binary file still decode, so some inputs must succeed.
    assert!(ok > 0);
}

#[test]
fn npy_tables_are_validated() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.npy");
    write_npy_f32(&p, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 2, 3).unwrap();
    assert_eq!(
        read_npy_f32(&p).unwrap(),
        (2, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    );
    assert!(write_npy_f32(&p, &[1.0], 2, 3).is_err());
    let bytes = std::fs::read(&p).unwrap();
    // Truncated data, a 1-D array, a float64 array: errors naming the file.
    std::fs::write(&p, &bytes[..bytes.len() - 4]).unwrap();
    assert!(read_npy_f32(&p).unwrap_err().to_string().contains("t.npy"));
    let text = String::from_utf8_lossy(&bytes).into_owned();
    std::fs::write(&p, text.replacen("(2, 3)", "(6,)   ", 1)).unwrap();
    assert!(read_npy_f32(&p).unwrap_err().to_string().contains("t.npy"));
    std::fs::write(&p, text.replacen("<f4", "<f8", 1)).unwrap();
    assert!(read_npy_f32(&p).unwrap_err().to_string().contains("t.npy"));
    std::fs::write(&p, text.replacen("(2, 3)", "(99999999999, 99999)", 1)).unwrap();
    assert!(read_npy_f32(&p).is_err());
}

/// Not a check: writes seed PLY files for the `ply_reader` fuzz target when `XGS_FUZZ_SEEDS`
/// names a folder (see fuzz/README.md). Small, so they fit libFuzzer's 4 KiB default max_len.
#[test]
#[ignore]
fn write_fuzz_seeds() {
    let Ok(dir) = std::env::var("XGS_FUZZ_SEEDS") else {
        return;
    };
    let dir = Path::new(&dir).join("ply_reader");
    std::fs::create_dir_all(&dir).unwrap();
    for (n, degree, channels) in [(2, 0, 0), (1, 1, 3), (1, 3, 0)] {
        let bytes = ply::ply_bytes(&map(n, degree, channels), Path::new("seed.ply")).unwrap();
        std::fs::write(dir.join(format!("n{n}_sh{degree}_c{channels}.ply")), bytes).unwrap();
    }
}
