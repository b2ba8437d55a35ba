//! Reader tests over MCAP files written here with `mcap::Writer` and the test CDR encoder.

use std::collections::{BTreeMap, HashMap};
use std::io::Cursor;

use nalgebra::{Translation3, UnitQuaternion, Vector3};

use super::*;
use crate::io::cdr::encode;

pub(super) const IMAGE: &str = "sensor_msgs/msg/Image";
pub(super) const COMPRESSED: &str = "sensor_msgs/msg/CompressedImage";
pub(super) const INFO: &str = "sensor_msgs/msg/CameraInfo";
pub(super) const POSE: &str = "geometry_msgs/msg/PoseStamped";
pub(super) const TF: &str = "tf2_msgs/msg/TFMessage";
pub(super) const K: [f64; 9] = [50.0, 0.0, 3.5, 0.0, 51.0, 2.5, 0.0, 0.0, 1.0];
pub(super) const W: u32 = 8;
pub(super) const H: u32 = 6;

pub(super) struct Bag {
    w: ::mcap::Writer<Cursor<Vec<u8>>>,
    chans: HashMap<String, u16>,
    seq: u32,
}

impl Bag {
    pub fn new(chunked: bool) -> Bag {
        let opts = ::mcap::WriteOptions::new().use_chunks(chunked);
        Bag {
            w: opts.create(Cursor::new(Vec::new())).unwrap(),
            chans: HashMap::new(),
            seq: 0,
        }
    }
    pub fn msg(&mut self, topic: &str, schema: &str, t: f64, data: &[u8]) {
        let id = match self.chans.get(topic) {
            Some(&id) => id,
            None => {
                let sid = self.w.add_schema(schema, "ros2msg", b"# test").unwrap();
                let id = self
                    .w
                    .add_channel(sid, topic, "cdr", &BTreeMap::new())
                    .unwrap();
                self.chans.insert(topic.to_string(), id);
                id
            }
        };
        self.seq += 1;
        let log_time = (t * 1e9) as u64;
        let header = ::mcap::records::MessageHeader {
            channel_id: id,
            sequence: self.seq,
            log_time,
            publish_time: log_time,
        };
        self.w.write_to_known_channel(&header, data).unwrap();
    }
    pub fn finish(mut self) -> Vec<u8> {
        self.w.finish().unwrap();
        self.w.into_inner().into_inner()
    }
}

/// Deterministic 8-bit pattern, different per frame and channel.
pub(super) fn pattern(i: usize, w: u32, h: u32, ch: u32) -> Vec<u8> {
    (0..h * w * ch)
        .map(|k| (k as usize * 7 + i * 31 + (k / ch) as usize % 5) as u8)
        .collect()
}

pub(super) fn depth_mm(i: usize, w: u32, h: u32) -> Vec<u16> {
    (0..w * h)
        .map(|k| {
            if k % 7 == 3 {
                0
            } else {
                500 + 13 * k as u16 + 100 * i as u16
            }
        })
        .collect()
}

pub(super) fn pose_of(t: f64) -> Pose {
    Pose::from_parts(
        Translation3::new(t, 2.0 * t, -t),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3 * t),
    )
}

pub(super) fn pose_msg(t: f64) -> Vec<u8> {
    let p = pose_of(t);
    let q = p.rotation.quaternion();
    encode::pose_stamped(t, p.translation.vector.into(), [q.i, q.j, q.k, q.w])
}

pub(super) fn info_msg() -> Vec<u8> {
    encode::camera_info(0.0, W, H, "plumb_bob", &[0.1, -0.05, 0.001, 0.002, 0.01], K)
}

use crate::se3::Pose;

pub(super) fn collect(seq: McapSequence) -> Vec<Frame> {
    seq.map(|f| f.unwrap()).collect()
}

/// These tests check the recorded pixels as decoded, so they keep the (small) distortion of
/// [`info_msg`]; `undistort_tests` covers undistortion with the default options.
pub(super) fn opts() -> McapOptions {
    McapOptions {
        undistort: false,
        ..McapOptions::default()
    }
}

/// rgb8 + 16UC1 + CameraInfo + PoseStamped, depth written before colour (out of order),
/// one depth too far in time to associate.
pub(super) fn rgbd_bag(chunked: bool) -> Vec<u8> {
    let mut b = Bag::new(chunked);
    b.msg("/camera/color/camera_info", INFO, 0.0, &info_msg());
    for i in 0..4 {
        let t = 1.0 + i as f64 * 0.1;
        let dt = if i == 2 { 0.05 } else { 0.005 };
        let d: Vec<u8> = depth_mm(i, W, H)
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        b.msg(
            "/camera/depth/image_raw",
            IMAGE,
            t,
            &encode::image(false, t + dt, W, H, "16UC1", W * 2, &d),
        );
        b.msg(
            "/camera/color/image_raw",
            IMAGE,
            t,
            &encode::image(false, t, W, H, "rgb8", W * 3, &pattern(i, W, H, 3)),
        );
    }
    for k in 0..50 {
        let t = 0.95 + k as f64 * 0.01;
        b.msg("/gt", POSE, t, &pose_msg(t));
    }
    b.finish()
}

#[test]
fn rgbd_with_camera_info_and_pose_from_file() {
    for chunked in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rgbd.mcap");
        std::fs::write(&path, rgbd_bag(chunked)).unwrap();
        let seq = open_mcap(&path, &opts()).unwrap();
        assert_eq!(seq.layout(), Layout::Mcap);
        assert_eq!(seq.len_hint(), Some(4));
        assert_eq!(
            seq.selection().depth.as_deref(),
            Some("/camera/depth/image_raw")
        );
        assert_eq!(seq.selection().pose.as_deref(), Some("/gt"));
        let k = *seq.intrinsics();
        assert_eq!(
            (k.fx, k.fy, k.cx, k.cy, k.width, k.height),
            (50.0, 51.0, 3.5, 2.5, W, H)
        );
        assert_eq!(k.distortion, Some([0.1, -0.05, 0.001, 0.002, 0.01]));
        let frames = collect(seq);
        assert_eq!(frames.len(), 4);
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f.index, i);
            assert_eq!(f.source, path);
            assert!((f.timestamp - (1.0 + i as f64 * 0.1)).abs() < 1e-6);
            assert_eq!(f.rgb.as_raw(), &pattern(i, W, H, 3));
            if i == 2 {
                assert!(f.depth.is_none(), "depth 50 ms away must not associate");
            } else {
                let d = f.depth.as_ref().unwrap();
                let want: Vec<f32> = depth_mm(i, W, H)
                    .iter()
                    .map(|&mm| mm as f32 * 1e-3)
                    .collect();
                assert_eq!(d.data, want);
                assert_eq!(d.get(3, 0), 0.0);
            }
            let gt = f.gt_pose.unwrap();
            let want = pose_of(f.timestamp);
            assert!((gt.translation.vector - want.translation.vector).norm() < 1e-6);
            assert!(gt.rotation.angle_to(&want.rotation) < 1e-6);
        }
    }
}

#[test]
fn colour_and_depth_encodings() {
    let mut b = Bag::new(true);
    b.msg(
        "/info",
        INFO,
        0.0,
        &encode::camera_info(0.0, W, H, "plumb_bob", &[0.0; 5], K),
    );
    let bgr = pattern(0, W, H, 3);
    b.msg(
        "/bgr",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "bgr8", W * 3, &bgr),
    );
    let mono = pattern(1, W, H, 1);
    b.msg(
        "/mono",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "mono8", W, &mono),
    );
    let metres: Vec<f32> = (0..W * H)
        .map(|k| [1.5, f32::NAN, -1.0, 0.25 * k as f32][k as usize % 4])
        .collect();
    let le: Vec<u8> = metres.iter().flat_map(|v| v.to_le_bytes()).collect();
    b.msg(
        "/d32",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "32FC1", W * 4, &le),
    );
    let be: Vec<u8> = depth_mm(0, W, H)
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    b.msg(
        "/d16be",
        IMAGE,
        1.0,
        &encode::image(true, 1.0, W, H, "16UC1", W * 2, &be),
    );
    let bytes: Arc<[u8]> = b.finish().into();
    let open = |rgb: &str, depth: &str| {
        let o = McapOptions {
            rgb_topic: Some(rgb.into()),
            depth_topic: Some(depth.into()),
            ..opts()
        };
        let seq = McapSequence::from_bytes(bytes.clone(), Path::new("enc.mcap"), &o).unwrap();
        assert_eq!(seq.intrinsics().distortion, None);
        collect(seq).remove(0)
    };
    let f = open("/bgr", "/d32");
    for (px, src) in f.rgb.pixels().zip(bgr.chunks(3)) {
        assert_eq!(px.0, [src[2], src[1], src[0]]);
    }
    let want: Vec<f32> = metres
        .iter()
        .map(|&m| if m.is_finite() && m > 0.0 { m } else { 0.0 })
        .collect();
    assert_eq!(f.depth.unwrap().data, want);
    let f = open("/mono", "/d16be");
    for (px, &v) in f.rgb.pixels().zip(&mono) {
        assert_eq!(px.0, [v, v, v]);
    }
    let want: Vec<f32> = depth_mm(0, W, H)
        .iter()
        .map(|&mm| mm as f32 * 1e-3)
        .collect();
    assert_eq!(f.depth.unwrap().data, want);
}

#[test]
fn padded_step_is_skipped() {
    let step = W * 3 + 5;
    let rgb = pattern(0, W, H, 3);
    let mut padded = Vec::new();
    for row in rgb.chunks(W as usize * 3) {
        padded.extend_from_slice(row);
        padded.extend_from_slice(&[0xEE; 5]);
    }
    let dstep = W * 2 + 6;
    let mut dpad = Vec::new();
    for row in depth_mm(0, W, H).chunks(W as usize) {
        dpad.extend(row.iter().flat_map(|v| v.to_le_bytes()));
        dpad.extend_from_slice(&[0xEE; 6]);
    }
    let mut b = Bag::new(false);
    b.msg("/info", INFO, 0.0, &info_msg());
    b.msg(
        "/rgb",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "rgb8", step, &padded),
    );
    b.msg(
        "/depth",
        IMAGE,
        1.0,
        &encode::image(false, 1.0, W, H, "16UC1", dstep, &dpad),
    );
    let f = collect(McapSequence::from_bytes(b.finish(), Path::new("p.mcap"), &opts()).unwrap())
        .remove(0);
    assert_eq!(f.rgb.as_raw(), &rgb);
    let want: Vec<f32> = depth_mm(0, W, H)
        .iter()
        .map(|&mm| mm as f32 * 1e-3)
        .collect();
    assert_eq!(f.depth.unwrap().data, want);
}

pub(super) fn encode_with(img: image::DynamicImage, fmt: image::ImageFormat) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, fmt).unwrap();
    out.into_inner()
}

#[test]
fn compressed_png_and_jpeg() {
    let rgb = image::RgbImage::from_raw(W, H, pattern(3, W, H, 3)).unwrap();
    let png = encode_with(rgb.clone().into(), image::ImageFormat::Png);
    let jpeg = encode_with(rgb.clone().into(), image::ImageFormat::Jpeg);
    let mm = depth_mm(1, W, H);
    let depth = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(W, H, mm.clone()).unwrap();
    let dpng = encode_with(depth.into(), image::ImageFormat::Png);
    let mut b = Bag::new(true);
    b.msg("/info", INFO, 0.0, &info_msg());
    b.msg(
        "/png/compressed",
        COMPRESSED,
        1.0,
        &encode::compressed_image(1.0, "png", &png),
    );
    b.msg(
        "/jpeg/compressed",
        COMPRESSED,
        1.0,
        &encode::compressed_image(1.0, "rgb8; jpeg compressed bgr8", &jpeg),
    );
    // A bare "png" format: the 16-bit grey header alone marks it as depth.
    b.msg(
        "/depth/compressed",
        COMPRESSED,
        1.0,
        &encode::compressed_image(1.0, "png", &dpng),
    );
    let bytes: Arc<[u8]> = b.finish().into();
    let open = |rgb: &str| {
        let o = McapOptions {
            rgb_topic: Some(rgb.into()),
            ..opts()
        };
        collect(McapSequence::from_bytes(bytes.clone(), Path::new("c.mcap"), &o).unwrap()).remove(0)
    };
    let f = open("/png/compressed");
    assert_eq!(f.rgb, rgb);
    let want: Vec<f32> = mm.iter().map(|&v| v as f32 * 1e-3).collect();
    assert_eq!(f.depth.unwrap().data, want);
    let f = open("/jpeg/compressed");
    assert_eq!(f.rgb, image::load_from_memory(&jpeg).unwrap().to_rgb8());
    // The two colour topics are ambiguous without the option.
    let e = McapSequence::from_bytes(bytes.clone(), Path::new("c.mcap"), &opts())
        .err()
        .unwrap();
    assert!(matches!(e, Error::Invalid { .. }), "{e}");
}

#[test]
fn ambiguous_image_topics_list_both_and_option_selects() {
    let mut b = Bag::new(true);
    b.msg("/info", INFO, 0.0, &info_msg());
    for (i, topic) in ["/left/image", "/right/image"].iter().enumerate() {
        b.msg(
            topic,
            IMAGE,
            1.0,
            &encode::image(false, 1.0, W, H, "rgb8", W * 3, &pattern(i, W, H, 3)),
        );
    }
    let bytes: Arc<[u8]> = b.finish().into();
    let e = McapSequence::from_bytes(bytes.clone(), Path::new("amb.mcap"), &opts())
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(matches!(e, Error::Invalid { .. }));
    assert!(
        msg.starts_with("amb.mcap") && msg.contains("/left/image") && msg.contains("/right/image"),
        "{msg}"
    );
    assert!(msg.contains("rgb_topic"), "{msg}");
    let o = McapOptions {
        rgb_topic: Some("/right/image".into()),
        ..opts()
    };
    let f = collect(McapSequence::from_bytes(bytes.clone(), Path::new("amb.mcap"), &o).unwrap());
    assert_eq!(f[0].rgb.as_raw(), &pattern(1, W, H, 3));
    let o = McapOptions {
        rgb_topic: Some("/nope".into()),
        ..opts()
    };
    let e = McapSequence::from_bytes(bytes, Path::new("amb.mcap"), &o)
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("/nope") && e.to_string().contains("/left/image"),
        "{e}"
    );
}

#[test]
fn tf_ground_truth_by_child_frame_and_interpolation() {
    let mut b = Bag::new(true);
    b.msg("/info", INFO, 0.0, &info_msg());
    b.msg(
        "/rgb",
        IMAGE,
        1.015,
        &encode::image(false, 1.015, W, H, "rgb8", W * 3, &pattern(0, W, H, 3)),
    );
    for t in [0.98, 1.01, 1.04] {
        let p = pose_of(t);
        let q = p.rotation.quaternion();
        let cam = (p.translation.vector.into(), [q.i, q.j, q.k, q.w]);
        let tf = encode::tf_message(
            t,
            &[
                ("base_link", [9.0, 9.0, 9.0], [0.0, 0.0, 0.0, 1.0]),
                ("camera", cam.0, cam.1),
            ],
        );
        b.msg("/tf", TF, t, &tf);
    }
    let bytes: Arc<[u8]> = b.finish().into();
    // Without a flag, TF is not used as ground truth.
    let f =
        collect(McapSequence::from_bytes(bytes.clone(), Path::new("tf.mcap"), &opts()).unwrap());
    assert!(f[0].gt_pose.is_none());
    let o = McapOptions {
        pose_topic: Some("/tf".into()),
        ..opts()
    };
    let e = McapSequence::from_bytes(bytes.clone(), Path::new("tf.mcap"), &o)
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("base_link") && e.to_string().contains("tf_child_frame"),
        "{e}"
    );
    let o = McapOptions {
        tf_child_frame: Some("camera".into()),
        ..opts()
    };
    let f = collect(McapSequence::from_bytes(bytes.clone(), Path::new("tf.mcap"), &o).unwrap());
    let gt = f[0].gt_pose.unwrap();
    let (a, bb) = (pose_of(1.01), pose_of(1.04));
    let want = a.lerp_slerp(&bb, (1.015 - 1.01) / 0.03);
    assert!((gt.translation.vector - want.translation.vector).norm() < 1e-9);
    assert!(gt.rotation.angle_to(&want.rotation) < 1e-9);
    // Interpolated, not the nearest pose.
    assert!((gt.translation.vector - a.translation.vector).norm() > 1e-3);
    let o = McapOptions {
        tf_child_frame: Some("gripper".into()),
        ..opts()
    };
    assert!(McapSequence::from_bytes(bytes, Path::new("tf.mcap"), &o).is_err());
}

#[test]
fn list_topics_counts_messages() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("l.mcap");
    std::fs::write(&path, rgbd_bag(true)).unwrap();
    let topics = list_topics(&path).unwrap();
    let find = |t: &str| {
        topics
            .iter()
            .find(|x| x.0 == t)
            .map(|x| (x.1.as_str(), x.2))
    };
    assert_eq!(find("/camera/color/image_raw"), Some((IMAGE, 4)));
    assert_eq!(find("/gt"), Some((POSE, 50)));
    assert_eq!(topics.len(), 4);
    std::fs::write(&path, b"not an mcap").unwrap();
    assert!(matches!(list_topics(&path), Err(Error::Corrupt { .. })));
}

/// Not a check: writes seed inputs for the fuzz targets when `XGS_FUZZ_SEEDS` names a folder
/// (see fuzz/README.md).
#[test]
#[ignore]
fn write_fuzz_seeds() {
    let Ok(dir) = std::env::var("XGS_FUZZ_SEEDS") else {
        return;
    };
    let dir = Path::new(&dir);
    for sub in ["mcap_reader", "cdr_image"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    std::fs::write(dir.join("mcap_reader/rgbd_chunked.mcap"), rgbd_bag(true)).unwrap();
    std::fs::write(dir.join("mcap_reader/rgbd_plain.mcap"), rgbd_bag(false)).unwrap();
    let img = encode::image(false, 1.0, 4, 2, "rgb8", 12, &pattern(0, 4, 2, 3));
    std::fs::write(dir.join("cdr_image/image"), img).unwrap();
    std::fs::write(dir.join("cdr_image/info"), info_msg()).unwrap();
    let png = encode_with(
        image::RgbImage::from_raw(4, 2, pattern(0, 4, 2, 3))
            .unwrap()
            .into(),
        image::ImageFormat::Png,
    );
    std::fs::write(
        dir.join("cdr_image/compressed"),
        encode::compressed_image(1.0, "png", &png),
    )
    .unwrap();
}
