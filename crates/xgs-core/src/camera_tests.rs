//! Tests of distortion, its inverse, the remap table and intrinsics validation.

use super::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TUM_FR1: [f64; 5] = [0.2624, -0.9531, -0.0054, 0.0026, 1.1633];

fn fr1() -> Intrinsics {
    Intrinsics {
        fx: 517.306,
        fy: 516.469,
        cx: 318.643,
        cy: 255.314,
        width: 640,
        height: 480,
        distortion: Some(TUM_FR1),
    }
}

#[test]
fn undistort_inverts_distort() {
    let mut rng = StdRng::seed_from_u64(11);
    let k = fr1();
    for _ in 0..2000 {
        // Points over the whole fr1 image (plus a margin), in normalised coordinates.
        let u = rng.random_range(-20.0..660.0);
        let v = rng.random_range(-20.0..500.0);
        let (x, y) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let (xd, yd) = distort(&TUM_FR1, x, y);
        let (xu, yu) = undistort_point(&TUM_FR1, xd, yd).expect("converges inside the image");
        assert!(
            (xu - x).abs() < 1e-10 && (yu - y).abs() < 1e-10,
            "({x},{y}) -> ({xu},{yu})"
        );
    }
    // A generic strong camera too.
    let strong = [-0.3, 0.1, 0.001, -0.002, -0.02];
    for _ in 0..500 {
        let (x, y) = (rng.random_range(-0.6..0.6), rng.random_range(-0.5..0.5));
        let (xd, yd) = distort(&strong, x, y);
        let (xu, yu) = undistort_point(&strong, xd, yd).unwrap();
        assert!((xu - x).abs() + (yu - y).abs() < 1e-10);
    }
    assert_eq!(undistort_point(&TUM_FR1, f64::NAN, 0.0), None);
}

#[test]
fn distortion_jacobian_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(12);
    let h = 1e-6;
    for _ in 0..100 {
        let (x, y) = (rng.random_range(-0.7..0.7), rng.random_range(-0.6..0.6));
        let j = distort_jacobian(&TUM_FR1, x, y);
        let (px, py) = distort(&TUM_FR1, x + h, y);
        let (mx, my) = distort(&TUM_FR1, x - h, y);
        let (qx, qy) = distort(&TUM_FR1, x, y + h);
        let (nx, ny) = distort(&TUM_FR1, x, y - h);
        let fd = [
            [(px - mx) / (2.0 * h), (qx - nx) / (2.0 * h)],
            [(py - my) / (2.0 * h), (qy - ny) / (2.0 * h)],
        ];
        for r in 0..2 {
            for c in 0..2 {
                assert!((j[r][c] - fd[r][c]).abs() < 1e-7, "{j:?} vs {fd:?}");
            }
        }
    }
}

#[test]
fn tum_fr1_distortion_magnitude() {
    // fr1's distortion grows towards the corners; the principal point is a fixed point.
    let k = fr1();
    let und = Undistorter::new(&k, Path::new("fr1")).unwrap();
    let at = |u: usize, v: usize| und.map[v * 640 + u];
    let centre = at(319, 255);
    assert!(
        (centre[0] - 319.0).abs() < 0.5 && (centre[1] - 255.0).abs() < 0.5,
        "{centre:?}"
    );
    // The corner pixel samples its source several pixels away.
    let c = at(0, 0);
    let shift = ((c[0] - 0.0).powi(2) + (c[1] - 0.0).powi(2)).sqrt();
    assert!(shift > 2.0 && shift < 60.0, "corner shift {shift} px");
    // The table agrees with the point-wise inverse: undistorting the source point lands on the
    // output pixel.
    for &(u, v) in &[(0usize, 0usize), (639, 479), (100, 400), (600, 30)] {
        let [sx, sy] = at(u, v);
        let (xd, yd) = ((f64::from(sx) - k.cx) / k.fx, (f64::from(sy) - k.cy) / k.fy);
        let (x, y) = undistort_point(&TUM_FR1, xd, yd).unwrap();
        assert!(
            (x * k.fx + k.cx - u as f64).abs() < 1e-3 && (y * k.fy + k.cy - v as f64).abs() < 1e-3
        );
    }
}

#[test]
fn remap_synthetic_image() {
    // A smooth image (a linear ramp in source pixel coordinates) is reproduced by bilinear
    // sampling at the table's coordinates; depth is sampled at the nearest source pixel.
    let k = Intrinsics {
        width: 64,
        height: 48,
        fx: 50.0,
        fy: 50.0,
        cx: 31.5,
        cy: 23.5,
        distortion: Some([-0.2, 0.05, 0.001, 0.0, 0.0]),
    };
    let und = Undistorter::new(&k, Path::new("cam")).unwrap();
    let img =
        image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([(x * 3) as u8, (y * 4) as u8, 7]));
    let out = und.undistort_rgb(&img, Path::new("a.png")).unwrap();
    let depth = DepthImage {
        width: 64,
        height: 48,
        data: (0..64 * 48)
            .map(|i| (i % 64) as f32 + 1000.0 * (i / 64) as f32)
            .collect(),
    };
    let dout = und.undistort_depth(&depth, Path::new("d.png")).unwrap();
    let mut inside = 0;
    for v in 0..48u32 {
        for u in 0..64u32 {
            let [sx, sy] = und.map[(v * 64 + u) as usize];
            let p = out.get_pixel(u, v);
            let d = dout.get(u, v);
            if sx >= 0.0 && sy >= 0.0 && sx <= 63.0 && sy <= 47.0 {
                inside += 1;
                assert!(
                    (f32::from(p[0]) - 3.0 * sx).abs() <= 0.51,
                    "{u},{v}: {} vs {}",
                    p[0],
                    3.0 * sx
                );
                assert!((f32::from(p[1]) - 4.0 * sy).abs() <= 0.51);
                assert_eq!(p[2], 7);
                // Nearest: exactly one of the source values, never a blend.
                assert_eq!(d, sx.round() + 1000.0 * sy.round());
            } else if sx < -0.5 || sy < -0.5 || sx > 63.5 || sy > 47.5 {
                assert_eq!(*p, image::Rgb([0, 0, 0]));
                assert_eq!(d, 0.0);
            }
        }
    }
    assert!(inside > 64 * 48 / 2);
    // Barrel distortion (k1 < 0): undistorted corners sample inside the source, so nothing is
    // lost there; pincushion (k1 > 0) the other way: corners sample outside and are black.
    assert!(und.map[0][0] > 0.0 && und.map[0][1] > 0.0);
    assert_ne!(*out.get_pixel(0, 0), image::Rgb([0, 0, 0]));
    let pin = Undistorter::new(
        &Intrinsics {
            distortion: Some([0.3, 0.0, 0.0, 0.0, 0.0]),
            ..k
        },
        Path::new("c"),
    )
    .unwrap();
    let pout = pin.undistort_rgb(&img, Path::new("a.png")).unwrap();
    assert_eq!(*pout.get_pixel(0, 0), image::Rgb([0, 0, 0]));
    assert_ne!(*pout.get_pixel(32, 24), image::Rgb([0, 0, 0]));
    // The observed mask says exactly which pixels have a source: the rest are black.
    let seen = pin.observed();
    assert_eq!(seen.len(), 64 * 48);
    assert!(!seen[0] && seen[24 * 64 + 32]);
    let (mut black, mut unseen) = (0, 0);
    for (i, p) in pout.pixels().enumerate() {
        if !seen[i] {
            unseen += 1;
            assert_eq!(*p, image::Rgb([0, 0, 0]), "pixel {i}");
        }
        black += usize::from(*p == image::Rgb([0, 0, 0]));
    }
    assert!(
        unseen > 0 && unseen == black,
        "{unseen} unseen, {black} black"
    );
    assert!(
        und.observed().iter().all(|&o| o),
        "barrel: every pixel has a source"
    );

    let wrong = image::RgbImage::new(10, 10);
    let e = und.undistort_rgb(&wrong, Path::new("w.png")).unwrap_err();
    assert!(
        matches!(e, Error::Mismatch { .. }) && e.to_string().contains("w.png"),
        "{e}"
    );
}

#[test]
fn no_distortion_is_identity() {
    let k = Intrinsics {
        distortion: None,
        ..fr1()
    };
    let und = Undistorter::new(&k, Path::new("cam")).unwrap();
    let img = image::RgbImage::from_fn(640, 480, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
    });
    assert_eq!(und.undistort_rgb(&img, Path::new("a")).unwrap(), img);
    assert!(!k.has_distortion() && fr1().has_distortion());
}

#[test]
fn intrinsics_validation() {
    assert!(fr1().validate(Path::new("cam.toml")).is_ok());
    let cases = [
        Intrinsics { fx: 0.0, ..fr1() },
        Intrinsics { fy: -1.0, ..fr1() },
        Intrinsics {
            fx: f64::NAN,
            ..fr1()
        },
        Intrinsics {
            fy: f64::INFINITY,
            ..fr1()
        },
        Intrinsics {
            cx: f64::NAN,
            ..fr1()
        },
        Intrinsics {
            cy: f64::NEG_INFINITY,
            ..fr1()
        },
        Intrinsics { width: 0, ..fr1() },
        Intrinsics { height: 0, ..fr1() },
        Intrinsics {
            width: MAX_SIDE + 1,
            ..fr1()
        },
        Intrinsics {
            distortion: Some([0.0, f64::NAN, 0.0, 0.0, 0.0]),
            ..fr1()
        },
    ];
    for k in cases {
        let e = k.validate(Path::new("cam.toml")).unwrap_err();
        assert!(matches!(e, Error::Invalid { .. }), "{e}");
        assert!(e.to_string().starts_with("cam.toml"), "{e}");
        assert!(Undistorter::new(&k, Path::new("cam.toml")).is_err());
    }
}

#[test]
fn scaling_keeps_pixel_centres_aligned() {
    // Halving: source pixels 0 and 1 merge into target pixel 0, centred at source 0.5.
    let k = Intrinsics {
        fx: 100.0,
        fy: 100.0,
        cx: 0.5,
        cy: 0.5,
        width: 4,
        height: 4,
        distortion: None,
    };
    let s = k.scaled_to(2, 2);
    assert_eq!((s.fx, s.cx, s.width), (50.0, 0.0, 2));
}

#[test]
fn downscale_must_divide_the_images() {
    let k = Intrinsics {
        fx: 80.0,
        fy: 80.0,
        cx: 47.5,
        cy: 35.5,
        width: 96,
        height: 72,
        distortion: None,
    };
    let half = k.downscaled(2, Path::new("seq")).unwrap();
    assert_eq!((half.width, half.height), (48, 36));
    assert_eq!(half, k.scaled_to(48, 36));
    assert_eq!(k.downscaled(1, Path::new("seq")).unwrap(), k);
    let e = k.downscaled(7, Path::new("seq")).unwrap_err();
    assert!(e.to_string().contains("downscale = 7") && e.to_string().contains("seq"));
}

#[test]
fn gpu_camera_moves_the_principal_point_half_a_pixel() {
    let k = Intrinsics {
        fx: 500.0,
        fy: 501.0,
        cx: 320.0,
        cy: 240.0,
        width: 640,
        height: 480,
        distortion: None,
    };
    let cam = to_gpu_camera(&Pose::identity(), &k, 0.01, 100.0);
    assert_eq!(
        cam.rotation,
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    );
    assert_eq!((cam.fy, cam.width, cam.far), (501.0, 640, 100.0));
    // Integer pixel centres (OpenCV) become the rasterizer's n + 0.5.
    assert_eq!((cam.cx, cam.cy), (320.5, 240.5));
}
