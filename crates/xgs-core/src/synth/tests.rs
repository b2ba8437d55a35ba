//! Geometry, path and file tests for synthetic scenes.

use super::room::{camera_pose, render};
use super::*;
use crate::camera::look_at;
use nalgebra::{Point3, Vector3};

fn small() -> SynthConfig {
    SynthConfig {
        frames: 6,
        ..SynthConfig::with_size(48, 36)
    }
}

#[test]
fn floor_depth_matches_the_analytic_plane() {
    let cfg = small();
    let room = Room::generate(cfg.seed, true);
    // Straight down from 1 m, in a corner free of furniture: every pixel sees the floor at
    // z-depth exactly 1 (ray length would be longer off-centre).
    let pose = look_at(
        Point3::new(1.8, -2.2, 1.0),
        Point3::new(1.8, -2.2 + 1e-9, 0.0),
    );
    let view = render(&room, &cfg, &pose);
    for (i, (&z, &id)) in view.depth.iter().zip(&view.instance).enumerate() {
        assert_eq!(id, 0, "pixel {i} is not floor");
        assert!((z - 1.0).abs() < 1e-9, "pixel {i}: depth {z}");
    }
    // Tilted view: each floor pixel back-projects (with its z-depth) onto z = 0.
    let pose = look_at(Point3::new(1.5, -2.0, 1.2), Point3::new(2.0, -2.5, 0.0));
    let view = render(&room, &cfg, &pose);
    let mut floor = 0;
    for m in 0..cfg.height as usize {
        for n in 0..cfg.width as usize {
            let i = m * cfg.width as usize + n;
            if view.instance[i] != 0 {
                continue;
            }
            floor += 1;
            let z = view.depth[i];
            let pc = Vector3::new(
                (n as f64 - cfg.cx) / cfg.fx * z,
                (m as f64 - cfg.cy) / cfg.fy * z,
                z,
            );
            let pw = pose * Point3::from(pc);
            assert!(
                pw.z.abs() < 1e-9,
                "pixel {i}: back-projects to z = {}",
                pw.z
            );
        }
    }
    assert!(floor > 100, "{floor} floor pixels");
}

#[test]
fn ray_caster_hits_spheres_and_boxes_where_expected() {
    let room = Room::generate(3, true);
    for obj in &room.objects {
        // Just above the object's top, straight down: the first hit is the object itself
        // (from higher up, the globe standing on the table would hide the table).
        let top = match obj.shape {
            room::Shape::Sphere { center, radius } => center + Vector3::new(0.0, 0.0, radius),
            room::Shape::Cuboid { min, max } => {
                Point3::new((min.x + max.x) / 2.0, (min.y + max.y) / 2.0, max.z)
            }
            room::Shape::Cylinder { base, height, .. } => base + Vector3::new(0.0, 0.0, height),
            room::Shape::Plane { .. } => continue,
        };
        // A floor-to-ceiling column is seen from the side instead.
        let (o, d) = if top.z < room.height - 1e-2 {
            (
                Point3::new(top.x, top.y, top.z + 1e-3),
                Vector3::new(0.0, 0.0, -1.0),
            )
        } else {
            (
                Point3::new(top.x + 0.5, top.y, 1.0),
                Vector3::new(-1.0, 0.0, 0.0),
            )
        };
        let hit = room.cast(&o, &d).expect("a hit");
        assert_eq!(
            room.objects[hit.object].instance, obj.instance,
            "{}",
            obj.class
        );
        assert!((hit.normal.norm() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn the_sweep_rotates_fast_and_smoothly_on_a_short_path() {
    let cfg = SynthConfig {
        frames: 30,
        motion: super::Motion::Sweep,
        ..SynthConfig::default()
    };
    let poses: Vec<_> = (0..cfg.frames).map(|i| camera_pose(&cfg, i)).collect();
    let angles: Vec<f64> = poses
        .windows(2)
        .map(|w| {
            (w[0].rotation.inverse() * w[1].rotation)
                .angle()
                .to_degrees()
        })
        .collect();
    let peak = angles.iter().copied().fold(0.0, f64::max);
    let mean = angles.iter().sum::<f64>() / angles.len() as f64;
    // Handheld-pan rates at 30 FPS: several degrees per frame at the peak, never a jump.
    assert!(peak > 2.5 && peak < 6.0, "peak {peak}° per frame");
    assert!(mean > 1.2, "mean {mean}° per frame");
    let arc = SynthConfig {
        frames: 30,
        ..SynthConfig::default()
    };
    let arc_mean = (0..29)
        .map(|i| {
            (camera_pose(&arc, i).rotation.inverse() * camera_pose(&arc, i + 1).rotation)
                .angle()
                .to_degrees()
        })
        .sum::<f64>()
        / 29.0;
    assert!(
        mean > 1.5 * arc_mean,
        "sweep {mean}° vs arc {arc_mean}° per frame"
    );
    // A tenth of the arc (0.31 m in a second): the rotation, not the translation, is what
    // tracking must follow.
    let travel = (poses[29].translation.vector - poses[0].translation.vector).norm();
    assert!(travel < 0.35, "travel {travel} m");
    for w in angles.windows(2) {
        assert!(
            (w[1] - w[0]).abs() < 1.5,
            "rotation rate jumps {} → {}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn camera_path_is_smooth() {
    let cfg = SynthConfig::default();
    let poses: Vec<_> = (0..cfg.frames).map(|i| camera_pose(&cfg, i)).collect();
    let steps: Vec<f64> = poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .collect();
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    assert!(mean > 0.01 && mean < 0.1, "mean step {mean}");
    for s in &steps {
        assert!((s - mean).abs() < 0.2 * mean, "step {s} vs mean {mean}");
    }
    for w in poses.windows(2) {
        let angle = (w[0].rotation.inverse() * w[1].rotation)
            .angle()
            .to_degrees();
        assert!(angle < 5.0 && angle > 0.01, "rotation step {angle}°");
    }
    // Second differences are much smaller than the steps: no jerks.
    for w in poses.windows(3) {
        let (a, b, c) = (
            w[0].translation.vector,
            w[1].translation.vector,
            w[2].translation.vector,
        );
        assert!((a - 2.0 * b + c).norm() < 0.1 * mean);
    }
}

#[test]
fn scene_files_are_written_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = small();
    let t0 = std::time::Instant::now();
    let info = write_scene(dir.path(), &cfg, None).unwrap();
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    let d = dir.path();
    assert_eq!(info.frames, 6);
    for f in [
        "rgb.txt",
        "depth.txt",
        "groundtruth.txt",
        "camera.toml",
        "semantic/classes.json",
    ] {
        assert!(d.join(f).is_file(), "{f}");
    }
    let toml = std::fs::read_to_string(d.join("camera.toml")).unwrap();
    let want = format!(
        "fx = {:?}\nfy = {:?}\ncx = 23.5\ncy = 17.5\nwidth = 48\nheight = 36\ndepth_scale = 5000.0\n",
        cfg.fx, cfg.fy
    );
    assert_eq!(toml, want);
    let gt = Trajectory::read_tum(&d.join("groundtruth.txt")).unwrap();
    assert_eq!(gt.stamps, vec![1.0, 1.033, 1.066, 1.099, 1.132, 1.165]);
    let rgb_txt = std::fs::read_to_string(d.join("rgb.txt")).unwrap();
    assert!(rgb_txt.contains("1.033000 rgb/1.033000.png\n"), "{rgb_txt}");

    let room = Room::generate(cfg.seed, cfg.ceiling);
    let view = render(&room, &cfg, &camera_pose(&cfg, 2));
    let ids = image::open(d.join("instance/1.066000.png"))
        .unwrap()
        .into_luma16();
    assert_eq!(ids.as_raw(), &view.instance);
    let regions = image::open(d.join("semantic/regions/1.066000.png"))
        .unwrap()
        .into_luma16();
    assert_eq!(regions.as_raw(), &view.instance);
    let depth = image::open(d.join("depth/1.066000.png"))
        .unwrap()
        .into_luma16();
    let want: Vec<u16> = view.depth.iter().map(|&z| depth_to_u16(z)).collect();
    assert_eq!(depth.as_raw(), &want);
    assert!(
        want.iter().all(|&v| v > 0),
        "a closed room has depth everywhere"
    );
    let rgb = image::open(d.join("rgb/1.066000.png")).unwrap().into_rgb8();
    assert_eq!((rgb.width(), rgb.height()), (48, 36));
    // Several objects are in view, with texture (many distinct colours).
    let mut seen: Vec<u16> = view.instance.clone();
    seen.sort();
    seen.dedup();
    assert!(seen.len() >= 5, "instances in view: {seen:?}");
    let mut colours: Vec<[u8; 3]> = rgb.pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 100);

    let (rows, dim, table) =
        crate::io::npy::read_npy_f32(&d.join("semantic/features/1.066000.npy")).unwrap();
    assert_eq!((rows, dim), (info.instance_classes.len(), 16));
    // Rows of instances with the same class are equal; rows are unit vectors.
    let walls: Vec<usize> = (0..rows)
        .filter(|&r| info.instance_classes[r] == "wall")
        .collect();
    assert_eq!(walls.len(), 4);
    assert_eq!(
        table[walls[0] * dim..(walls[0] + 1) * dim],
        table[walls[3] * dim..(walls[3] + 1) * dim]
    );
    let norm: f32 = table[..dim].iter().map(|v| v * v).sum::<f32>().sqrt();
    assert!((norm - 1.0).abs() < 1e-5);
    let classes: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("semantic/classes.json")).unwrap())
            .unwrap();
    assert_eq!(classes["instances"][0], "floor");
    assert!(
        classes["classes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c == "ball")
    );
}

#[test]
fn user_embeddings_are_used_and_validated() {
    let dir = tempfile::tempdir().unwrap();
    let classes = Room::generate(0, true)
        .objects
        .iter()
        .map(|o| o.class.clone())
        .collect::<Vec<_>>();
    let mut table = serde_json::Map::new();
    for (i, c) in classes.iter().enumerate() {
        table.insert(c.clone(), serde_json::json!([i as f32, 1.0, 2.0]));
    }
    let good = dir.path().join("emb.json");
    std::fs::write(&good, serde_json::to_string(&table).unwrap()).unwrap();
    let emb = ClassEmbeddings::read(&good).unwrap();
    let info = write_scene(&dir.path().join("s"), &small(), Some(&emb)).unwrap();
    assert_eq!(info.feature_dim, 3);
    let (_, _, t) =
        crate::io::npy::read_npy_f32(&dir.path().join("s/semantic/features/1.000000.npy")).unwrap();
    assert_eq!(&t[3..6], emb.get(&info.instance_classes[1]).unwrap());

    let bad = dir.path().join("bad.json");
    let mut missing = table.clone();
    missing.remove("ball");
    std::fs::write(&bad, serde_json::to_string(&missing).unwrap()).unwrap();
    let e = write_scene(
        &dir.path().join("m"),
        &small(),
        Some(&ClassEmbeddings::read(&bad).unwrap()),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("bad.json") && e.to_string().contains("ball"),
        "{e}"
    );
    assert!(
        !dir.path().join("m/rgb.txt").exists(),
        "nothing written before validation"
    );
    for text in [
        r#"{"floor": [1, NaN]}"#,
        r#"{"floor": [1, 2], "wall": [1]}"#,
        r#"{"floor": [1e39]}"#,
        r#"{}"#,
        r#"{"floor": []}"#,
        r#"["not", "a", "table"]"#,
        "",
    ] {
        std::fs::write(&bad, text).unwrap();
        let e = ClassEmbeddings::read(&bad).expect_err(text);
        assert!(e.to_string().contains("bad.json"), "{text}: {e}");
    }
    let e = ClassEmbeddings::read(&dir.path().join("absent.json")).unwrap_err();
    assert!(matches!(e, Error::Missing { .. }));
}

#[test]
fn bad_configs_and_determinism() {
    let dir = tempfile::tempdir().unwrap();
    for cfg in [
        SynthConfig {
            frames: 0,
            ..small()
        },
        SynthConfig {
            width: 0,
            ..small()
        },
        SynthConfig {
            fx: f64::NAN,
            ..small()
        },
        SynthConfig {
            arc_radius: 10.0,
            ..small()
        },
    ] {
        assert!(matches!(
            write_scene(dir.path(), &cfg, None),
            Err(Error::Config(_))
        ));
    }
    let cfg = small();
    let pose = camera_pose(&cfg, 1);
    let a = render(&Room::generate(5, true), &cfg, &pose);
    assert_eq!(a, render(&Room::generate(5, true), &cfg, &pose));
    assert_ne!(a.rgb, render(&Room::generate(6, true), &cfg, &pose).rgb);
}

#[test]
fn without_a_ceiling_the_sky_is_background() {
    let cfg = SynthConfig {
        ceiling: false,
        ..small()
    };
    let room = Room::generate(cfg.seed, false);
    assert!(room.objects.iter().all(|o| o.class != "ceiling"));
    let up = look_at(
        Point3::new(0.0, -2.0, 1.0),
        Point3::new(0.0, -2.0 + 1e-9, 3.0),
    );
    let view = render(&room, &cfg, &up);
    let centre = (cfg.height as usize / 2) * cfg.width as usize + cfg.width as usize / 2;
    assert_eq!(view.instance[centre], NO_INSTANCE);
    assert_eq!(view.depth[centre], 0.0);
    assert_eq!(depth_to_u16(view.depth[centre]), 0);
}
