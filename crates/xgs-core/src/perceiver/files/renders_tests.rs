use super::*;

const W: u32 = 10;
const H: u32 = 10;

fn gt() -> image::RgbImage {
    image::RgbImage::from_fn(W, H, |x, y| image::Rgb([x as u8 * 20, y as u8 * 20, 7]))
}

/// Surface depths 1..=100 m (pixel i has depth i+1), alpha 0.5, so expected depth = z/2; pixel
/// 0 is empty (alpha 0), pixel 1 has a NaN depth.
fn inputs() -> (Vec<[f32; 3]>, Vec<f32>, Vec<f32>) {
    let n = (W * H) as usize;
    let rgb: Vec<[f32; 3]> = (0..n).map(|i| [i as f32 / 99.0, 0.5, 2.0]).collect();
    let mut alpha = vec![0.5f32; n];
    let mut depth: Vec<f32> = (0..n).map(|i| 0.5 * (i + 1) as f32).collect();
    alpha[0] = 0.0;
    depth[1] = f32::NAN;
    (rgb, depth, alpha)
}

#[test]
fn three_panels_with_known_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("renders/kf_0003.png");
    let (rgb, depth, alpha) = inputs();
    write_keyframe_render(&path, &gt(), &rgb, &depth, &alpha).unwrap();
    let img = image::open(&path).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (3 * W, H));
    // Ground-truth panel: copied.
    assert_eq!(img.get_pixel(3, 4).0, [60, 80, 7]);
    // Render panel: pixel (9, 9) = index 99 → [1.0, 0.5, 2.0 clamped].
    assert_eq!(img.get_pixel(W + 9, 9).0, [255, 128, 255]);
    assert_eq!(img.get_pixel(W, 0).0, [0, 128, 255]);
    // Depth panel: empty and NaN pixels are black.
    assert_eq!(img.get_pixel(2 * W, 0).0, [0, 0, 0]);
    assert_eq!(img.get_pixel(2 * W + 1, 0).0, [0, 0, 0]);
    // 98 valid depths 3..=100: the 2nd percentile is near 5, the 98th near 98, so the nearest
    // pixel (depth 3) takes the bottom colour and the farthest (100) the top one.
    let (lo, hi) = depth_range(&surface_depth(&depth, &alpha)).unwrap();
    assert!(
        (4.0..=6.0).contains(&lo) && (97.0..=99.0).contains(&hi),
        "{lo} {hi}"
    );
    assert_eq!(img.get_pixel(2 * W + 2, 0).0, turbo(0.0));
    assert_eq!(img.get_pixel(2 * W + 9, 9).0, turbo(1.0));
    // A middle pixel: depth 51 at index 50 → its place in the range.
    let mid = img.get_pixel(2 * W, 5).0;
    assert_eq!(mid, turbo((51.0 - lo) / (hi - lo)));
    assert_ne!(mid, turbo(0.0));
    assert_ne!(mid, turbo(1.0));
}

#[test]
fn turbo_ends_are_dark_blue_and_dark_red() {
    let dark = |c: [u8; 3]| c.iter().map(|&v| v as u32).sum::<u32>() < 150;
    assert!(dark(turbo(0.0)), "turbo(0) = {:?}", turbo(0.0));
    let [r0, g0, b0] = turbo(0.1);
    assert!(b0 > r0 && b0 > g0, "turbo(0.1) = {:?}", turbo(0.1));
    let [r1, g1, b1] = turbo(1.0);
    assert!(r1 > 3 * g1.max(b1), "turbo(1) = {:?}", turbo(1.0));
    let [_, g_mid, _] = turbo(0.5);
    assert!(g_mid > 200, "turbo(0.5) is bright green-yellow");
    assert_eq!(turbo(f32::NAN), turbo(0.0));
    assert_eq!(turbo(7.0), turbo(1.0));
}

#[test]
fn a_flat_depth_uses_the_middle_colour_and_no_depth_is_black() {
    let n = (W * H) as usize;
    let rgb = vec![[0.0f32; 3]; n];
    let flat = keyframe_panels(
        Path::new("x.png"),
        &gt(),
        &rgb,
        &vec![2.0; n],
        &vec![1.0; n],
    )
    .unwrap();
    assert_eq!(flat.get_pixel(2 * W + 4, 4).0, turbo(0.5));
    let empty = keyframe_panels(
        Path::new("x.png"),
        &gt(),
        &rgb,
        &vec![0.0; n],
        &vec![0.0; n],
    )
    .unwrap();
    assert!((0..W).all(|x| empty.get_pixel(2 * W + x, 3).0 == [0, 0, 0]));
}

#[test]
fn bad_sizes_name_the_path_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kf.png");
    let (rgb, depth, alpha) = inputs();
    let short = &depth[..depth.len() - 1];
    type Case<'a> = (&'a [[f32; 3]], &'a [f32], &'a [f32]);
    let cases: [Case; 3] = [
        (&rgb[1..], &depth, &alpha),
        (&rgb, short, &alpha),
        (&rgb, &depth, &alpha[..5]),
    ];
    for (r, d, a) in cases {
        let e = write_keyframe_render(&path, &gt(), r, d, a).unwrap_err();
        assert!(matches!(e, Error::Mismatch { .. }), "{e}");
        assert!(e.to_string().contains("kf.png"), "{e}");
    }
    let e = write_keyframe_render(&path, &image::RgbImage::new(0, 4), &[], &[], &[]).unwrap_err();
    assert!(matches!(e, Error::Invalid { .. }) && e.to_string().contains("kf.png"));
    assert!(!path.exists());
}

#[test]
fn heldout_panels_show_the_error_and_black_out_unobserved_pixels() {
    let g = gt();
    let n = (W * H) as usize;
    // The render equals the ground truth except pixel 5 (off by 51/255 in red) and pixel 6
    // (off by 1 everywhere, but unobserved).
    let mut rgb: Vec<[f32; 3]> = g
        .pixels()
        .map(|p| p.0.map(|c| f32::from(c) / 255.0))
        .collect();
    rgb[5][0] += 51.0 / 255.0;
    rgb[6] = [1.0; 3];
    let mut seen = vec![true; n];
    seen[6] = false;
    let img = heldout_panels(Path::new("h.png"), &g, &rgb, Some(&seen)).unwrap();
    assert_eq!(img.dimensions(), (3 * W, H));
    assert_eq!(img.get_pixel(3, 4).0, g.get_pixel(3, 4).0);
    assert_eq!(img.get_pixel(W + 6, 0).0, [255, 255, 255]);
    assert_eq!(img.get_pixel(2 * W, 0).0, turbo(0.0), "no error");
    assert_eq!(
        img.get_pixel(2 * W + 5, 0).0,
        turbo(51.0 / 255.0 / 3.0 * ERROR_GAIN)
    );
    assert_eq!(img.get_pixel(2 * W + 6, 0).0, [0, 0, 0], "unobserved");
    let e = heldout_panels(Path::new("h.png"), &g, &rgb[1..], None).unwrap_err();
    assert!(e.to_string().contains("h.png"), "{e}");
}
