//! Reader tests for bad input: missing topics, truncated files, corrupt records and
//! messages, forged sizes. Each must be a typed error naming the file, never a panic.

use std::path::Path;

use super::tests::*;
use super::*;
use crate::io::cdr::encode;

#[test]
fn no_image_topic_or_no_camera_info_is_invalid() {
    let mut b = Bag::new(true);
    b.msg("/info", INFO, 0.0, &info_msg());
    b.msg("/gt", POSE, 1.0, &pose_msg(1.0));
    let e = McapSequence::from_bytes(b.finish(), Path::new("noimg.mcap"), &opts())
        .err()
        .unwrap();
    assert!(matches!(e, Error::Invalid { .. }));
    assert!(
        e.to_string().starts_with("noimg.mcap") && e.to_string().contains("no colour image"),
        "{e}"
    );
    let mut b = Bag::new(true);
    b.msg(
        "/rgb",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "rgb8", W * 3, &pattern(0, W, H, 3)),
    );
    let e = McapSequence::from_bytes(b.finish(), Path::new("noinfo.mcap"), &opts())
        .err()
        .unwrap();
    assert!(e.to_string().contains("CameraInfo"), "{e}");
}

#[test]
fn truncated_file_is_corrupt_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    for chunked in [true, false] {
        let full = rgbd_bag(chunked);
        let step = (full.len() / 40).max(1);
        for cut in (0..full.len() - 1).step_by(step) {
            let path = dir.path().join("cut.mcap");
            std::fs::write(&path, &full[..cut]).unwrap();
            let e = open_mcap(&path, &opts())
                .err()
                .unwrap_or_else(|| panic!("cut at {cut} opened"));
            assert!(matches!(e, Error::Corrupt { .. }), "cut {cut}: {e}");
            assert_eq!(e.path(), Some(path.as_path()));
        }
    }
    let e = open_mcap(&dir.path().join("absent.mcap"), &opts())
        .err()
        .unwrap();
    assert!(matches!(e, Error::Missing { .. }), "{e}");
}

#[test]
fn corrupt_messages_are_errors() {
    let good = encode::image(false, 1.0, W, H, "rgb8", W * 3, &pattern(0, W, H, 3));
    // A later message with a string length past its end: caught by the index pass.
    let mut bad_cdr = encode::image(false, 1.1, W, H, "rgb8", W * 3, &pattern(1, W, H, 3));
    bad_cdr[32..36].copy_from_slice(&10_000u32.to_le_bytes());
    bad_cdr.truncate(40);
    // Decodable CDR whose pixel data is shorter than height·step: caught when decoding.
    let short = encode::image(false, 1.1, W, H, "rgb8", W * 3, &pattern(1, W, H, 3)[..50]);
    for (second, at_open) in [(bad_cdr, true), (short, false)] {
        let mut b = Bag::new(true);
        b.msg("/info", INFO, 0.0, &info_msg());
        b.msg("/rgb", IMAGE, 1.0, &good);
        b.msg("/rgb", IMAGE, 1.1, &second);
        let r = McapSequence::from_bytes(b.finish(), Path::new("bad.mcap"), &opts());
        let e = if at_open {
            r.err().unwrap()
        } else {
            let mut seq = r.unwrap();
            assert!(seq.next().unwrap().is_ok());
            let e = seq.next().unwrap().unwrap_err();
            assert!(seq.next().is_none());
            e
        };
        assert!(matches!(e, Error::Corrupt { .. }), "{e}");
        assert!(
            e.to_string().starts_with("bad.mcap") && e.to_string().contains("/rgb"),
            "{e}"
        );
    }
}

#[test]
fn size_mismatch_with_camera_info() {
    let mut b = Bag::new(true);
    b.msg(
        "/info",
        INFO,
        0.0,
        &encode::camera_info(0.0, W + 1, H, "plumb_bob", &[], K),
    );
    b.msg(
        "/rgb",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "rgb8", W * 3, &pattern(0, W, H, 3)),
    );
    let mut seq = McapSequence::from_bytes(b.finish(), Path::new("m.mcap"), &opts()).unwrap();
    assert!(matches!(seq.next().unwrap(), Err(Error::Mismatch { .. })));
}

#[test]
fn bad_max_dt_is_a_config_error() {
    let o = McapOptions {
        max_dt: f64::NAN,
        ..opts()
    };
    assert!(matches!(
        McapSequence::from_bytes(rgbd_bag(true), Path::new("x.mcap"), &o),
        Err(Error::Config(_))
    ));
}

#[test]
fn forged_image_sizes_are_errors_without_allocation() {
    use crate::io::cdr::{Header, RosCompressedImage, RosImage};
    let data = [0u8; 64];
    let raw = |w, h, step, enc: &str| RosImage {
        header: Header::default(),
        height: h,
        width: w,
        encoding: enc.into(),
        is_bigendian: false,
        step,
        data: &data,
    };
    for (w, h, step) in [
        (u32::MAX, u32::MAX, u32::MAX),
        (16000, 16000, 48000),
        (4, 4, 2),
        (0, 4, 12),
    ] {
        assert!(
            pixels::raw_to_rgb(&raw(w, h, step, "rgb8")).is_err(),
            "{w}x{h} step {step}"
        );
        assert!(
            pixels::raw_to_depth(&raw(w, h, step, "16UC1")).is_err(),
            "{w}x{h} step {step}"
        );
    }
    assert!(
        pixels::raw_to_rgb(&raw(2, 2, 6, "yuv422"))
            .unwrap_err()
            .contains("yuv422")
    );
    // A forged PNG header claiming 16384x16384 RGB (768 MiB): refused, not decoded.
    let mut png = encode_with(image::RgbImage::new(1, 1).into(), image::ImageFormat::Png);
    png[16..20].copy_from_slice(&16384u32.to_be_bytes());
    png[20..24].copy_from_slice(&16384u32.to_be_bytes());
    let c = RosCompressedImage {
        header: Header::default(),
        format: "png".into(),
        data: &png,
    };
    assert!(pixels::compressed_to_rgb(&c).is_err());
}

/// Regression (fuzz `mcap_reader`, oom-2f497127): a schema name length of 0x9f9f9f9f in a
/// small file made the mcap crate reserve 2.6 GiB; the guard now refuses it before parsing.
#[test]
fn forged_string_length_in_a_record_is_corrupt() {
    for chunked in [false, true] {
        let mut bytes = rgbd_bag(chunked);
        let name = b"sensor_msgs/msg/CameraInfo";
        let at = bytes.windows(name.len()).position(|w| w == name).unwrap();
        bytes[at - 4..at].copy_from_slice(&0x9f9f_9f9fu32.to_le_bytes());
        let e = McapSequence::from_bytes(bytes, Path::new("forged.mcap"), &opts())
            .err()
            .unwrap();
        assert!(matches!(e, Error::Corrupt { .. }), "{e}");
        if !chunked {
            assert!(e.to_string().contains("length field past its end"), "{e}");
        }
    }
}
