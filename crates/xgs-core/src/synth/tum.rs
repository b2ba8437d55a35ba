//! The synthetic scene in the TUM RGB-D layout, with its semantic inputs: what `xgs synth`
//! writes by default and the other layouts (`export`) start from.

use std::path::Path;

use super::files::{mkdir, png_rgb, png_u16};
use super::room::{NO_INSTANCE, Room, camera_pose, render};
use super::semantics::Semantics;
use super::{ClassEmbeddings, DEPTH_SCALE, SceneInfo, SynthConfig, depth_to_u16};
use crate::io::npy::write_npy_f32;
use crate::io::trajectory::Trajectory;
use crate::io::write_atomic;
use crate::{Error, Result};

/// Renders the scene and writes it to `dir` (created if needed) in the TUM layout plus the
/// semantic inputs. With `embeddings`, every scene class must be in the table.
pub fn write_scene(
    dir: &Path,
    cfg: &SynthConfig,
    embeddings: Option<&ClassEmbeddings>,
) -> Result<SceneInfo> {
    cfg.validate()?;
    let room = Room::generate(cfg.seed, cfg.ceiling);
    let sem = Semantics::new(&room, cfg, embeddings)?;
    let Semantics {
        instance_classes,
        classes,
        dim,
        table,
        ..
    } = &sem;
    let (instance_classes, classes, dim, table) =
        (instance_classes.clone(), classes.clone(), *dim, table);
    for sub in [
        "rgb",
        "depth",
        "instance",
        "semantic/regions",
        "semantic/features",
    ] {
        mkdir(&dir.join(sub))?;
    }
    let (w, h) = (cfg.width, cfg.height);
    let mut traj = Trajectory::default();
    let mut rgb_list = String::from("# color images\n# file: 'xgs synth'\n# timestamp filename\n");
    let mut depth_list = String::from("# depth maps\n# file: 'xgs synth'\n# timestamp filename\n");
    for i in 0..cfg.frames {
        let stamp = cfg.stamp(i);
        let pose = camera_pose(cfg, i);
        let view = render(&room, cfg, &pose);
        let p = dir.join(format!("rgb/{stamp}.png"));
        write_atomic(&p, &png_rgb(&view, w, h, &p)?)?;
        let p = dir.join(format!("depth/{stamp}.png"));
        let depth: Vec<u16> = view.depth.iter().map(|&z| depth_to_u16(z)).collect();
        write_atomic(&p, &png_u16(depth, w, h, &p)?)?;
        for sub in ["instance", "semantic/regions"] {
            let p = dir.join(format!("{sub}/{stamp}.png"));
            write_atomic(&p, &png_u16(view.instance.clone(), w, h, &p)?)?;
        }
        write_npy_f32(
            &dir.join(format!("semantic/features/{stamp}.npy")),
            table,
            instance_classes.len(),
            dim,
        )?;
        rgb_list.push_str(&format!("{stamp} rgb/{stamp}.png\n"));
        depth_list.push_str(&format!("{stamp} depth/{stamp}.png\n"));
        // Parse back the printed stamp so the trajectory carries exactly the written time.
        traj.stamps
            .push(stamp.parse().unwrap_or(1.0 + i as f64 * cfg.frame_interval));
        traj.poses.push(pose);
    }
    write_atomic(&dir.join("rgb.txt"), rgb_list.as_bytes())?;
    write_atomic(&dir.join("depth.txt"), depth_list.as_bytes())?;
    traj.write_tum(&dir.join("groundtruth.txt"))?;
    let toml = format!(
        "fx = {:?}\nfy = {:?}\ncx = {:?}\ncy = {:?}\nwidth = {}\nheight = {}\ndepth_scale = {:?}\n",
        cfg.fx, cfg.fy, cfg.cx, cfg.cy, w, h, DEPTH_SCALE
    );
    write_atomic(&dir.join("camera.toml"), toml.as_bytes())?;
    let json = serde_json::json!({
        // Index = instance id = region id.
        "instances": instance_classes,
        "classes": classes,
        "background": NO_INSTANCE,
        "feature_dim": dim,
    });
    let path = dir.join("semantic/classes.json");
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::serde(&path, e))?;
    write_atomic(&path, text.as_bytes())?;
    sem.write_meta(dir)?;
    Ok(SceneInfo {
        dir: dir.to_path_buf(),
        intrinsics: cfg.intrinsics(),
        frames: cfg.frames,
        trajectory: traj,
        instance_classes,
        classes,
        feature_dim: dim,
    })
}
