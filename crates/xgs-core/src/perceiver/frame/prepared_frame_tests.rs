use super::exposure::Exposure;
use super::prepared_frame::*;
use crate::depth::DepthImage;
use crate::io::Frame;
use crate::perceiver::config::Mode;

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
        observed: None,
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
fn a_downscaled_block_is_observed_only_whole_and_a_wrong_mask_is_refused() {
    // 4×2 → 2×1: block 0 has one unobserved pixel (its average took in black), block 1 none.
    let mut f = frame(4, 2, None);
    f.observed = Some(vec![true, false, true, true, true, true, true, true].into());
    let d = downscale(f, 2);
    assert_eq!(d.observed.as_deref(), Some(&[false, true][..]));
    let mut bad = frame(4, 2, None);
    bad.observed = Some(vec![true; 3].into());
    let e = PreparedFrame::new(bad, 4, 2, Mode::Rgb)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("f.png") && e.contains("3 entries"), "{e}");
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
    // Bad depth values make the frame unusable (the Perceiver marks it lost), not an error,
    // and none of them is left for the GPU.
    let mut d = vec![1.0; 8];
    (d[1], d[2], d[3]) = (f32::NAN, f32::INFINITY, -1.0);
    let p = PreparedFrame::new(frame(4, 2, Some(d)), 4, 2, Mode::Rgbd).unwrap();
    let why = p.unusable.as_deref().expect("unusable");
    assert!(why.contains("f.png") && why.contains("NaN"), "{why}");
    let kept = &p.depth.as_ref().unwrap().data;
    assert_eq!(kept, &[1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]);
    let ok = PreparedFrame::new(frame(4, 2, Some(vec![1.0; 8])), 4, 2, Mode::Rgbd).unwrap();
    assert!(ok.unusable.is_none());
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

/// Every reader layout: a frame after the first whose depth, prior depth or region map has the
/// wrong size is refused on that frame, also when frames are downscaled (a block-median of a
/// wrong-size image is a wrong-size image, which nothing downstream checked before).
#[test]
fn wrong_size_arrays_after_the_first_frame_are_refused_in_every_layout() {
    use crate::io::frame::{Prior, SemanticInput};
    use crate::io::{Layout, OpenOptions, open_sequence};
    use crate::synth::{SynthConfig, write_scene_as};
    let half = |d: &DepthImage| DepthImage {
        width: d.width / 2,
        height: d.height / 2,
        data: vec![1.0; (d.width / 2 * d.height / 2) as usize],
    };
    for layout in [
        Layout::Tum,
        Layout::Replica,
        Layout::ScanNet,
        Layout::Generic,
        Layout::Mcap,
    ] {
        let dir = tempfile::tempdir().unwrap();
        let cfg = SynthConfig {
            frames: 2,
            ..SynthConfig::with_size(16, 12)
        };
        write_scene_as(dir.path(), &cfg, layout).unwrap();
        let seq_path = match layout {
            Layout::Mcap => dir.path().join("synth.mcap"),
            _ => dir.path().to_path_buf(),
        };
        let opts = OpenOptions {
            load_semantics: true,
            ..OpenOptions::default()
        };
        let frames: Vec<Frame> = open_sequence(&seq_path, &opts)
            .unwrap()
            .map(|f| f.unwrap())
            .collect();
        assert_eq!(frames.len(), 2, "{layout}");
        for f in [1, 2] {
            let ok = downscale(frames[0].clone(), f);
            PreparedFrame::new(ok, 16 / f, 12 / f, Mode::Rgbd).unwrap();
            let mut sensor = frames[1].clone();
            sensor.depth = sensor.depth.as_ref().map(half);
            let mut prior = frames[1].clone();
            prior.prior = Some(Prior {
                depth: prior.depth.as_ref().map(half),
                confidence: None,
                pose: None,
            });
            let mut regions = frames[1].clone();
            regions.semantic = Some(SemanticInput::Regions {
                width: 8,
                height: 6,
                region_ids: vec![0; 48],
                dim: 1,
                features: vec![1.0],
            });
            for (what, frame, mode) in [
                ("sensor depth", sensor, Mode::Rgbd),
                ("prior depth", prior, Mode::RgbPrior),
                ("region map", regions, Mode::Rgbd),
            ] {
                let src = frame.source.display().to_string();
                let e = PreparedFrame::new(downscale(frame, f), 16 / f, 12 / f, mode)
                    .err()
                    .unwrap_or_else(|| panic!("{layout}, downscale {f}: {what} accepted"));
                assert!(
                    matches!(e, crate::Error::Mismatch { .. }) && e.to_string().contains(&src),
                    "{layout}, downscale {f}, {what}: {e}"
                );
            }
        }
    }
}
