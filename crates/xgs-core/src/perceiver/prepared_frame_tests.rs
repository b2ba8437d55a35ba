use super::prepared_frame::*;
use crate::depth::DepthImage;
use crate::io::Frame;
use crate::slam::Mode;

fn frame(w: u32, h: u32, depth: Option<Vec<f32>>) -> Frame {
    Frame {
        index: 0,
        timestamp: 1.0,
        rgb: image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 10) as u8, (y * 10) as u8, 7])),
        depth: depth.map(|data| DepthImage {
            width: w,
            height: h,
            data,
        }),
        gt_pose: None,
        prior: None,
        semantic: None,
        source: "f.png".into(),
    }
}

#[test]
fn downscale_averages_colour_and_takes_the_median_valid_depth() {
    // 4×2 → 2×1; block 0 has depths {1, 2, 0, 9}: median of the valid {1, 2, 9} is 2.
    let f = frame(4, 2, Some(vec![1.0, 2.0, 5.0, 5.0, 0.0, 9.0, 0.0, 0.0]));
    let d = downscale(f, 2);
    assert_eq!((d.rgb.width(), d.rgb.height()), (2, 1));
    // Red of block 0 averages x = 0, 1 → (0 + 10) / 2 = 5; green averages y = 0, 1 → 5.
    assert_eq!(d.rgb.get_pixel(0, 0).0, [5, 5, 7]);
    assert_eq!(d.rgb.get_pixel(1, 0).0, [25, 5, 7]);
    let depth = d.depth.unwrap();
    assert_eq!(depth.data, vec![2.0, 5.0]);
    // A block without a valid depth stays invalid.
    let d = downscale(frame(2, 2, Some(vec![0.0; 4])), 2);
    assert_eq!(d.depth.unwrap().data, vec![0.0]);
}

#[test]
fn exposure_fit_recovers_an_affine_change_and_falls_back_to_identity() {
    let rendered: Vec<[f32; 3]> = (0..100)
        .map(|i| [i as f32 / 100.0, 0.5, 1.0 - i as f32 / 200.0])
        .collect();
    let observed: Vec<[f32; 3]> = rendered.iter().map(|c| c.map(|v| 1.2 * v + 0.05)).collect();
    let mask = vec![true; 100];
    let e = Exposure::fit(&rendered, &observed, &mask, 10);
    assert!(
        (e.a - 1.2).abs() < 1e-4 && (e.b - 0.05).abs() < 1e-4,
        "{e:?}"
    );
    // Correcting the observation gives the render back.
    let c = e.correct(observed[40]);
    assert!((0..3).all(|k| (c[k] - rendered[40][k]).abs() < 1e-4));
    // Too few masked pixels: identity.
    let few: Vec<bool> = (0..100).map(|i| i < 5).collect();
    assert_eq!(
        Exposure::fit(&rendered, &observed, &few, 10),
        Exposure::default()
    );
}

#[test]
fn prepared_frame_checks_size_and_the_modes_depth() {
    let f = frame(4, 2, None);
    let e = PreparedFrame::new(f, 4, 2, Mode::Rgbd)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("f.png") && e.contains("depth"), "{e}");
    let e = PreparedFrame::new(frame(4, 2, None), 8, 2, Mode::Rgb)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("4×2") && e.contains("8×2"), "{e}");
    let nan = frame(4, 2, Some(vec![f32::NAN; 8]));
    assert!(PreparedFrame::new(nan, 4, 2, Mode::Rgbd).is_err());
    let e = PreparedFrame::new(frame(4, 2, None), 4, 2, Mode::RgbPrior)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("prior"), "{e}");
    // RGB-only: no geometry depth, and the target's depth channel is the constant 1 the
    // tracking loss's alpha mask needs.
    let p = PreparedFrame::new(frame(4, 2, None), 4, 2, Mode::Rgb).unwrap();
    assert!(p.depth.is_none());
    let (rgb, depth) = p.target_data(&Exposure::default());
    assert_eq!(rgb.len(), 8);
    assert!(depth.iter().all(|&d| d == 1.0));
}
