//! Undistortion of MCAP frames: with plumb_bob distortion in CameraInfo the reader must deliver
//! what `camera::Undistorter` makes of the recorded pixels, and report the pinhole camera.

use std::sync::Arc;

use super::tests::{Bag, IMAGE, INFO, collect, depth_mm, pattern};
use super::*;
use crate::camera::Undistorter;
use crate::depth::DepthImage;
use crate::io::cdr::encode;

const W: u32 = 32;
const H: u32 = 24;
/// Principal point on a pixel centre, so that pixel maps onto itself.
const K: [f64; 9] = [20.0, 0.0, 16.0, 0.0, 20.0, 12.0, 0.0, 0.0, 1.0];
/// Strong pincushion: the corners of the undistorted image sample outside the recorded one.
const D: [f64; 5] = [0.2, 0.05, 0.001, -0.002, 0.0];

fn raw_camera() -> Intrinsics {
    Intrinsics {
        fx: K[0],
        fy: K[4],
        cx: K[2],
        cy: K[5],
        width: W,
        height: H,
        distortion: Some(D),
    }
}

fn distorted_bag() -> Arc<[u8]> {
    let mut b = Bag::new(true);
    b.msg(
        "/cam/camera_info",
        INFO,
        0.0,
        &encode::camera_info(0.0, W, H, "plumb_bob", &D, K),
    );
    for i in 0..2 {
        let t = 1.0 + i as f64 * 0.1;
        let d: Vec<u8> = depth_mm(i, W, H)
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        b.msg(
            "/cam/depth",
            IMAGE,
            t,
            &encode::image(false, t, W, H, "16UC1", W * 2, &d),
        );
        b.msg(
            "/cam/image_raw",
            IMAGE,
            t,
            &encode::image(false, t, W, H, "rgb8", W * 3, &pattern(i, W, H, 3)),
        );
    }
    b.finish().into()
}

fn raw_frames(i: usize) -> (image::RgbImage, DepthImage) {
    let rgb = image::RgbImage::from_raw(W, H, pattern(i, W, H, 3)).unwrap();
    let depth = DepthImage {
        width: W,
        height: H,
        data: depth_mm(i, W, H)
            .iter()
            .map(|&mm| mm as f32 * 1e-3)
            .collect(),
    };
    (rgb, depth)
}

#[test]
fn plumb_bob_frames_are_undistorted_like_the_undistorter() {
    let seq = McapSequence::from_bytes(
        distorted_bag(),
        Path::new("d.mcap"),
        &McapOptions::default(),
    )
    .unwrap();
    assert_eq!(*seq.intrinsics(), raw_camera().pinhole());
    let und = Undistorter::new(&raw_camera(), Path::new("cam")).unwrap();
    let frames = collect(seq);
    assert_eq!(frames.len(), 2);
    for (i, f) in frames.iter().enumerate() {
        let (rgb, depth) = raw_frames(i);
        assert_eq!(f.rgb, und.undistort_rgb(&rgb, Path::new("x")).unwrap());
        assert_ne!(f.rgb, rgb, "frame {i} came through undistorted");
        let d = f.depth.as_ref().unwrap();
        assert_eq!(
            d.data,
            und.undistort_depth(&depth, Path::new("x")).unwrap().data
        );
        assert_ne!(d.data, depth.data);
        // The principal point is a fixed point of the distortion.
        assert_eq!(f.rgb.get_pixel(16, 12), rgb.get_pixel(16, 12));
        assert_eq!(d.get(16, 12), depth.get(16, 12));
        // Pincushion: the corner's source lies outside the image, so it has no pixel.
        assert_ne!(rgb.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(f.rgb.get_pixel(0, 0).0, [0, 0, 0]);
        assert!(depth.get(0, 0) > 0.0);
        assert_eq!(d.get(0, 0), 0.0);
    }
}

#[test]
fn undistort_off_keeps_the_recorded_pixels_and_distortion() {
    let o = McapOptions {
        undistort: false,
        ..McapOptions::default()
    };
    let seq = McapSequence::from_bytes(distorted_bag(), Path::new("d.mcap"), &o).unwrap();
    assert_eq!(*seq.intrinsics(), raw_camera());
    for (i, f) in collect(seq).iter().enumerate() {
        let (rgb, depth) = raw_frames(i);
        assert_eq!(f.rgb, rgb);
        assert_eq!(f.depth.as_ref().unwrap().data, depth.data);
    }
}

#[test]
fn open_sequence_passes_the_undistort_option_to_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.mcap");
    std::fs::write(&path, &*distorted_bag()).unwrap();
    for undistort in [true, false] {
        let o = crate::io::options::OpenOptions {
            undistort,
            ..Default::default()
        };
        let mut seq = crate::io::detect::open_sequence(&path, &o).unwrap();
        assert_eq!(seq.intrinsics().has_distortion(), !undistort);
        let f = seq.next().unwrap().unwrap();
        assert_eq!(f.rgb == raw_frames(0).0, !undistort);
    }
}
