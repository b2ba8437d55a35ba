//! Priors and semantic inputs beside an MCAP recording: keyed by `frame_stem`, undistorted like
//! depth, kept in step with stride, and missing folders named.

use super::tests::{Bag, IMAGE, INFO, collect, depth_mm, pattern};
use super::*;
use crate::camera::Undistorter;
use crate::io::cdr::encode;
use crate::io::frame::SemanticInput;
use crate::io::images::test_util::{write_exr, write_u16};
use crate::io::npy::write_npy_f32;

const W: u32 = 32;
const H: u32 = 24;
const K: [f64; 9] = [20.0, 0.0, 16.0, 0.0, 20.0, 12.0, 0.0, 0.0, 1.0];
/// Strong enough that the undistorted corners sample outside the recorded image.
const D: [f64; 5] = [0.2, 0.05, 0.001, -0.002, 0.0];

fn stamp(i: usize) -> f64 {
    1.0 + i as f64 * 0.1
}

fn bag(frames: usize) -> Vec<u8> {
    let mut b = Bag::new(true);
    let info = encode::camera_info(0.0, W, H, "plumb_bob", &D, K);
    b.msg("/cam/camera_info", INFO, 0.0, &info);
    for i in 0..frames {
        let t = stamp(i);
        let d: Vec<u8> = depth_mm(i, W, H)
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let depth = encode::image(false, t, W, H, "16UC1", W * 2, &d);
        b.msg("/cam/depth", IMAGE, t, &depth);
        let rgb = encode::image(false, t, W, H, "rgb8", W * 3, &pattern(i, W, H, 3));
        b.msg("/cam/image_raw", IMAGE, t, &rgb);
    }
    b.finish()
}

fn regions(x: u32) -> u16 {
    (x % 3) as u16
}

#[test]
fn priors_and_regions_follow_stems_stride_and_undistortion() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.mcap");
    std::fs::write(&path, bag(4)).unwrap();
    let (pdir, sdir) = (dir.path().join("p"), dir.path().join("s"));
    std::fs::create_dir_all(sdir.join("features")).unwrap();
    let mut poses = String::new();
    for i in 0..4 {
        let stem = frame_stem(stamp(i));
        // Twice the recorded depth: the delivered prior must be twice the delivered depth.
        let mm = depth_mm(i, W, H);
        write_exr(
            &pdir.join(format!("depth/{stem}.exr")),
            W as usize,
            H as usize,
            |x, y| 2e-3 * mm[y * W as usize + x] as f32,
        );
        write_u16(&sdir.join(format!("regions/{stem}.png")), W, H, |x, _| {
            regions(x)
        });
        write_npy_f32(&sdir.join(format!("features/{stem}.npy")), &[0.5; 6], 3, 2).unwrap();
        poses.push_str(&format!("{} {i} 0 0 0 0 0 1\n", stamp(i)));
    }
    std::fs::write(pdir.join("poses.txt"), poses).unwrap();
    let raw = Intrinsics {
        fx: K[0],
        fy: K[4],
        cx: K[2],
        cy: K[5],
        width: W,
        height: H,
        distortion: Some(D),
    };
    let u = Undistorter::new(&raw, &path).unwrap();
    let ids: Vec<u16> = (0..W * H).map(|k| regions(k % W)).collect();
    let remapped = u
        .remap_nearest(&ids, SemanticInput::BACKGROUND, &path)
        .unwrap();
    assert_ne!(
        remapped, ids,
        "the distortion must move pixels for this test to mean anything"
    );
    for undistort in [false, true] {
        let opts = McapOptions {
            prior_dir: Some(pdir.clone()),
            semantic_dir: Some(sdir.clone()),
            undistort,
            stride: 2,
            ..McapOptions::default()
        };
        let frames = collect(open_mcap(&path, &opts).unwrap());
        assert_eq!(frames.len(), 2);
        for (f, i) in frames.iter().zip([0usize, 2]) {
            let prior = f.prior.as_ref().unwrap();
            assert_eq!(
                prior.pose.unwrap().translation.vector.x,
                i as f64,
                "frame {i}"
            );
            let d = f.depth.as_ref().unwrap();
            let twice: Vec<f32> = d.data.iter().map(|v| 2.0 * v).collect();
            assert_eq!(
                prior.depth.as_ref().unwrap().data,
                twice,
                "undistort {undistort}"
            );
            let Some(SemanticInput::Regions { region_ids, .. }) = &f.semantic else {
                panic!("regions attached");
            };
            let want = if undistort { &remapped } else { &ids };
            assert_eq!(region_ids, want, "undistort {undistort}, frame {i}");
        }
    }
    let missing = dir.path().join("gone");
    for opts in [
        McapOptions {
            prior_dir: Some(missing.clone()),
            ..McapOptions::default()
        },
        McapOptions {
            semantic_dir: Some(missing.clone()),
            ..McapOptions::default()
        },
    ] {
        let e = open_mcap(&path, &opts).err().unwrap();
        assert!(
            matches!(e, Error::Missing { .. }) && e.to_string().contains("gone"),
            "{e}"
        );
    }
}
