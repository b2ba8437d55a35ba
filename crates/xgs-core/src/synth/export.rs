//! The synthetic scene in every layout the readers in `io/` understand, so the Perceiver and
//! the readers can be tested on each from one source of truth.
//!
//! [`write_scene_as`] renders the same frames as [`write_scene`] (same room, path, pixels) and
//! writes them the way each dataset ships them:
//!
//! - TUM: [`write_scene`] itself;
//! - Replica (NICE-SLAM): `results/frame%06d.png` (PNG rather than the usual JPEG so colour stays
//!   exact), `results/depth%06d.png` at 6553.5 units/m, `traj.txt`, `cam_params.json`;
//! - ScanNet (SensReader): `color/N.png`, `depth/N.png` (mm), `pose/N.txt`,
//!   `intrinsic/intrinsic_{color,depth}.txt` (colour at depth size, so nothing is resampled);
//! - generic: `rgb/<stamp>.png`, `depth/<stamp>.png`, `groundtruth.txt`, `camera.toml`; stems are
//!   zero-padded stamps, so name order is time order and the reader recovers the TUM clock;
//! - MCAP: `synth.mcap` with rgb8 colour, 32FC1 depth (metres, unquantised), CameraInfo and
//!   PoseStamped ground truth, header stamps = TUM stamps.
//!
//! Every layout also gets `semantic/` (regions = instance ids, per-frame feature tables) keyed
//! by its RGB stems (for MCAP: `io::mcap::frame_stem`, the colour stamp).
//! Replica and ScanNet have no clock: their timestamps (and the returned trajectory's) are
//! frame numbers.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::Path;

use super::files::{mkdir, png_rgb, png_u16};
use super::room::{View, camera_pose, render};
use super::semantics::Semantics;
use super::{ClassEmbeddings, Room, SceneInfo, SynthConfig, write_scene};
use crate::io::Layout;
use crate::io::cdr::encode;
use crate::io::trajectory::Trajectory;
use crate::io::write_atomic;

use crate::se3::Pose;
use crate::{Error, Result};

/// Depth units per metre written to the generic layout's camera.toml (TUM's precision).
pub const GENERIC_DEPTH_SCALE: f64 = 5000.0;
/// Name of the exported MCAP file inside the output folder.
pub const MCAP_FILE: &str = "synth.mcap";
/// Topic of the exported MCAP's colour images.
pub const RGB_TOPIC: &str = "/camera/color/image_raw";
/// Topic of the exported MCAP's depth images.
pub const DEPTH_TOPIC: &str = "/camera/depth/image_raw";
/// Topic of the exported MCAP's `CameraInfo`.
pub const CAMERA_INFO_TOPIC: &str = "/camera/color/camera_info";
/// Topic of the exported MCAP's ground-truth `PoseStamped`.
pub const POSE_TOPIC: &str = "/camera/pose";

/// Renders the synthetic scene of `cfg` into `dir` (created if needed) in `layout`, with
/// seeded random class embeddings.
pub fn write_scene_as(dir: &Path, cfg: &SynthConfig, layout: Layout) -> Result<SceneInfo> {
    write_scene_as_with(dir, cfg, layout, None)
}

/// [`write_scene_as`] with a user class-embedding table (every scene class must be in it).
pub fn write_scene_as_with(
    dir: &Path,
    cfg: &SynthConfig,
    layout: Layout,
    embeddings: Option<&ClassEmbeddings>,
) -> Result<SceneInfo> {
    match layout {
        Layout::Tum => return write_scene(dir, cfg, embeddings),
        Layout::Synthetic => {
            return Err(Error::invalid(
                dir,
                "'synthetic' is not a file layout; choose tum, replica, scannet, generic or mcap",
            ));
        }
        Layout::Replica | Layout::ScanNet | Layout::Generic | Layout::Mcap => {}
    }
    cfg.validate()?;
    let room = Room::generate(cfg.seed, cfg.ceiling);
    let sem = Semantics::new(&room, cfg, embeddings)?;
    mkdir(dir)?;
    let trajectory = if layout == Layout::Mcap {
        write_mcap(dir, cfg, &room, &sem)?
    } else {
        write_folder(dir, cfg, &room, layout, &sem)?
    };
    Ok(SceneInfo {
        dir: dir.to_path_buf(),
        intrinsics: cfg.intrinsics(),
        frames: cfg.frames,
        trajectory,
        instance_classes: sem.instance_classes,
        classes: sem.classes,
        feature_dim: sem.dim,
    })
}

/// The timestamp `write_scene` gives frame `i` (as printed, parsed back).
fn tum_stamp(cfg: &SynthConfig, i: usize) -> f64 {
    cfg.stamp(i)
        .parse()
        .unwrap_or(1.0 + i as f64 * cfg.frame_interval)
}

/// Depth in metres → 16-bit units at `scale` per metre (0 stays 0 = invalid; saturates).
pub fn depth_units(z: f64, scale: f64) -> u16 {
    if z > 0.0 {
        (z * scale).round().clamp(1.0, 65535.0) as u16
    } else {
        0
    }
}

/// Row-major 4×4 camera-to-world matrix, full precision (`{:?}` round-trips an f64).
fn matrix_rows(p: &Pose) -> [String; 4] {
    let m = p.to_homogeneous();
    [0, 1, 2, 3].map(|r| {
        (0..4)
            .map(|c| format!("{:?}", m[(r, c)]))
            .collect::<Vec<_>>()
            .join(" ")
    })
}

fn intrinsic_matrix(cfg: &SynthConfig) -> String {
    format!(
        "{:?} 0 {:?} 0\n0 {:?} {:?} 0\n0 0 1 0\n0 0 0 1\n",
        cfg.fx, cfg.cx, cfg.fy, cfg.cy
    )
}

/// Replica, ScanNet and generic: one RGB and one depth PNG per frame plus the layout's pose and
/// camera files. Returns the ground truth on the layout's clock.
fn write_folder(
    dir: &Path,
    cfg: &SynthConfig,
    room: &Room,
    layout: Layout,
    sem: &Semantics,
) -> Result<Trajectory> {
    let subs: &[&str] = match layout {
        Layout::Replica => &["results"],
        Layout::ScanNet => &["color", "depth", "pose", "intrinsic"],
        _ => &["rgb", "depth"],
    };
    for sub in subs
        .iter()
        .chain(&["semantic/regions", "semantic/features"])
    {
        mkdir(&dir.join(sub))?;
    }
    // Fixed-width generic stems: "10.5" would sort before "2.0".
    let int_digits = cfg
        .stamp(cfg.frames.saturating_sub(1))
        .find('.')
        .unwrap_or(1);
    let mut traj = Trajectory::default();
    let mut replica_traj = String::new();
    for i in 0..cfg.frames {
        let pose = camera_pose(cfg, i);
        let view = render(room, cfg, &pose);
        let frame = FolderFrame::new(cfg, layout, i, int_digits);
        frame.write_images(dir, cfg, &view)?;
        sem.write_frame(dir, &frame.stem, &view, cfg)?;
        match layout {
            Layout::Replica => {
                replica_traj.push_str(&matrix_rows(&pose).join(" "));
                replica_traj.push('\n');
            }
            Layout::ScanNet => {
                let text = matrix_rows(&pose).join("\n") + "\n";
                write_atomic(&dir.join(format!("pose/{i}.txt")), text.as_bytes())?;
            }
            _ => {}
        }
        traj.stamps.push(frame.t);
        traj.poses.push(pose);
    }
    sem.write_classes(dir)?;
    write_folder_camera(dir, cfg, layout, &traj, &replica_traj)?;
    Ok(traj)
}

/// Where a folder layout puts one frame and when it says the frame was taken.
struct FolderFrame {
    /// The RGB file's stem, which keys the frame's semantic inputs.
    stem: String,
    /// The colour PNG, relative to the folder.
    rgb: String,
    /// The depth PNG, relative to the folder.
    depth: String,
    /// Depth units per metre.
    depth_scale: f64,
    /// Timestamp on the layout's clock.
    t: f64,
}

impl FolderFrame {
    /// Frame `i` in `layout`; generic stems get `int_digits` digits before the point.
    fn new(cfg: &SynthConfig, layout: Layout, i: usize, int_digits: usize) -> FolderFrame {
        let (stem, rgb, depth, depth_scale, t) = match layout {
            Layout::Replica => {
                let n = format!("{i:06}");
                let (rgb, depth) = (
                    format!("results/frame{n}.png"),
                    format!("results/depth{n}.png"),
                );
                (
                    format!("frame{n}"),
                    rgb,
                    depth,
                    crate::io::replica::DEPTH_SCALE,
                    i as f64,
                )
            }
            Layout::ScanNet => {
                let (rgb, depth) = (format!("color/{i}.png"), format!("depth/{i}.png"));
                (
                    i.to_string(),
                    rgb,
                    depth,
                    crate::io::scannet::DEPTH_SCALE,
                    i as f64,
                )
            }
            _ => {
                let tum_t = tum_stamp(cfg, i);
                let stem = format!("{:0width$.6}", tum_t, width = int_digits + 7);
                let (rgb, depth) = (format!("rgb/{stem}.png"), format!("depth/{stem}.png"));
                (stem, rgb, depth, GENERIC_DEPTH_SCALE, tum_t)
            }
        };
        FolderFrame {
            stem,
            rgb,
            depth,
            depth_scale,
            t,
        }
    }

    fn write_images(&self, dir: &Path, cfg: &SynthConfig, view: &View) -> Result<()> {
        let (w, h) = (cfg.width, cfg.height);
        let p = dir.join(&self.rgb);
        write_atomic(&p, &png_rgb(view, w, h, &p)?)?;
        let p = dir.join(&self.depth);
        let units: Vec<u16> = view
            .depth
            .iter()
            .map(|&z| depth_units(z, self.depth_scale))
            .collect();
        write_atomic(&p, &png_u16(units, w, h, &p)?)
    }
}

/// The layout's files written once all frames are: Replica's `traj.txt` (`replica_traj`) and
/// `cam_params.json`, ScanNet's intrinsics, generic's `groundtruth.txt` (`traj`) and
/// `camera.toml`.
fn write_folder_camera(
    dir: &Path,
    cfg: &SynthConfig,
    layout: Layout,
    traj: &Trajectory,
    replica_traj: &str,
) -> Result<()> {
    let (w, h) = (cfg.width, cfg.height);
    match layout {
        Layout::Replica => {
            write_atomic(&dir.join("traj.txt"), replica_traj.as_bytes())?;
            let json = serde_json::json!({"camera": {
                "w": w, "h": h, "fx": cfg.fx, "fy": cfg.fy, "cx": cfg.cx, "cy": cfg.cy,
                "scale": crate::io::replica::DEPTH_SCALE,
            }});
            let path = dir.join("cam_params.json");
            let text = serde_json::to_string_pretty(&json).map_err(|e| Error::serde(&path, e))?;
            write_atomic(&path, text.as_bytes())?;
        }
        Layout::ScanNet => {
            for name in ["intrinsic_color.txt", "intrinsic_depth.txt"] {
                write_atomic(
                    &dir.join("intrinsic").join(name),
                    intrinsic_matrix(cfg).as_bytes(),
                )?;
            }
        }
        _ => {
            traj.write_tum(&dir.join("groundtruth.txt"))?;
            let toml = format!(
                "# xgs synth, generic layout\nfx = {:?}\nfy = {:?}\ncx = {:?}\ncy = {:?}\n\
                 width = {w}\nheight = {h}\ndepth_scale = {:?}\n",
                cfg.fx, cfg.fy, cfg.cx, cfg.cy, GENERIC_DEPTH_SCALE
            );
            write_atomic(&dir.join("camera.toml"), toml.as_bytes())?;
        }
    }
    Ok(())
}

/// `t` as a ROS header stamp and back, so the trajectory holds exactly what the reader decodes.
fn header_stamp(t: f64) -> f64 {
    let sec = t.floor();
    sec + ((t - sec) * 1e9).round() * 1e-9
}

/// The MCAP recording, written to a temporary name and renamed when complete (too large to
/// hold in memory for `write_atomic`).
fn write_mcap(dir: &Path, cfg: &SynthConfig, room: &Room, sem: &Semantics) -> Result<Trajectory> {
    for sub in ["semantic/regions", "semantic/features"] {
        mkdir(&dir.join(sub))?;
    }
    let path = dir.join(MCAP_FILE);
    let tmp = dir.join(format!(".{MCAP_FILE}.tmp{}", std::process::id()));
    let result = write_mcap_to(&tmp, &path, cfg, room, sem).and_then(|traj| {
        std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))?;
        Ok(traj)
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_mcap_to(
    tmp: &Path,
    path: &Path,
    cfg: &SynthConfig,
    room: &Room,
    sem: &Semantics,
) -> Result<Trajectory> {
    let (w, h) = (cfg.width, cfg.height);
    let dir = path.parent().unwrap_or(Path::new("."));
    let file = std::fs::File::create(tmp).map_err(|e| Error::io(tmp, e))?;
    let err = |e: ::mcap::McapError| Error::invalid(path, format!("MCAP writing: {e}"));
    let mut out = ::mcap::WriteOptions::new()
        .create(BufWriter::new(file))
        .map_err(err)?;
    let mut channels = BTreeMap::new();
    for (topic, schema) in [
        (CAMERA_INFO_TOPIC, "sensor_msgs/msg/CameraInfo"),
        (RGB_TOPIC, "sensor_msgs/msg/Image"),
        (DEPTH_TOPIC, "sensor_msgs/msg/Image"),
        (POSE_TOPIC, "geometry_msgs/msg/PoseStamped"),
    ] {
        let sid = out
            .add_schema(schema, "ros2msg", b"# standard ROS 2 message")
            .map_err(err)?;
        let cid = out
            .add_channel(sid, topic, "cdr", &BTreeMap::new())
            .map_err(err)?;
        channels.insert(topic, cid);
    }
    let mut seq = 0u32;
    let mut put = |topic: &str, t: f64, data: &[u8]| -> Result<()> {
        seq += 1;
        let log_time = (t * 1e9).round() as u64;
        let header = ::mcap::records::MessageHeader {
            channel_id: channels.get(topic).copied().unwrap_or_default(),
            sequence: seq,
            log_time,
            publish_time: log_time,
        };
        out.write_to_known_channel(&header, data).map_err(err)
    };
    let k = [cfg.fx, 0.0, cfg.cx, 0.0, cfg.fy, cfg.cy, 0.0, 0.0, 1.0];
    let first = header_stamp(tum_stamp(cfg, 0));
    put(
        CAMERA_INFO_TOPIC,
        first,
        &encode::camera_info(first, w, h, "plumb_bob", &[0.0; 5], k),
    )?;
    let mut traj = Trajectory::default();
    for i in 0..cfg.frames {
        let t = header_stamp(tum_stamp(cfg, i));
        let pose = camera_pose(cfg, i);
        let view = render(room, cfg, &pose);
        let rgb: Vec<u8> = view
            .rgb
            .iter()
            .flat_map(|p| p.map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8))
            .collect();
        put(
            RGB_TOPIC,
            t,
            &encode::image(false, t, w, h, "rgb8", w * 3, &rgb),
        )?;
        let depth: Vec<u8> = view
            .depth
            .iter()
            .flat_map(|&z| (z as f32).to_le_bytes())
            .collect();
        put(
            DEPTH_TOPIC,
            t,
            &encode::image(false, t, w, h, "32FC1", w * 4, &depth),
        )?;
        let q = pose.rotation.quaternion();
        put(
            POSE_TOPIC,
            t,
            &encode::pose_stamped(t, pose.translation.vector.into(), [q.i, q.j, q.k, q.w]),
        )?;
        sem.write_frame(dir, &crate::io::mcap::frame_stem(t), &view, cfg)?;
        traj.stamps.push(t);
        traj.poses.push(pose);
    }
    sem.write_classes(dir)?;
    out.finish().map_err(err)?;
    let mut inner = out.into_inner();
    inner.flush().map_err(|e| Error::io(tmp, e))?;
    inner.get_ref().sync_all().map_err(|e| Error::io(tmp, e))?;
    Ok(traj)
}

#[cfg(test)]
#[path = "export_tests.rs"]
mod tests;
