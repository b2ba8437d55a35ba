//! Map fidelity levers that pay by default, each against its levers-off run on a CI-sized
//! synthetic scene. Undistorted frames have black borders the camera never observed: the
//! loader marks them in `Frame::observed`; fitting them anyway pulls the map's edges towards
//! black, which the non-keyframes (scored over the pixels they observe) show.

mod common;

use std::sync::Arc;

use common::*;
use xgs_core::Result;
use xgs_core::camera::Intrinsics;
use xgs_core::io::{Frame, Layout, Sequence, open_sequence};
use xgs_core::perceiver::config::Mode;
use xgs_core::perceiver::files::checkpoint::RunSource;
use xgs_core::perceiver::online::run::{RunOptions, run};

const FRAMES: usize = 12;
/// Unobserved border, in pixels on every side (a strong lens's share of a small image).
const BORDER: u32 = 4;

/// A sequence whose frames have a black, unobserved border, as undistortion leaves them.
struct Bordered {
    inner: Box<dyn Sequence>,
    observed: Arc<[bool]>,
}

impl Iterator for Bordered {
    type Item = Result<Frame>;
    fn next(&mut self) -> Option<Result<Frame>> {
        self.inner.next().map(|f| {
            let mut f = f?;
            let w = f.rgb.width();
            for (i, p) in f.rgb.pixels_mut().enumerate() {
                if !self.observed[i] {
                    *p = image::Rgb([0, 0, 0]);
                    if let Some(d) = &mut f.depth {
                        d.data[i] = 0.0;
                    }
                }
            }
            debug_assert_eq!(self.observed.len(), (w * f.rgb.height()) as usize);
            f.observed = Some(self.observed.clone());
            Ok(f)
        })
    }
}

impl Sequence for Bordered {
    fn intrinsics(&self) -> &Intrinsics {
        self.inner.intrinsics()
    }
    fn layout(&self) -> Layout {
        self.inner.layout()
    }
    fn len_hint(&self) -> Option<usize> {
        self.inner.len_hint()
    }
}

#[test]
fn masking_unobserved_pixels_lifts_novel_views() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let synth = small_scene();
    let seq = write_layout(&tmp.path().join("seq"), &synth, Layout::Tum);
    let open = open_opts(FRAMES);
    let (w, h) = (synth.width, synth.height);
    let observed: Arc<[bool]> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            x >= BORDER && y >= BORDER && x + BORDER < w && y + BORDER < h
        })
        .collect();
    let mut scores = Vec::new();
    for mask in [true, false] {
        let mut cfg = fast_config(Mode::Rgbd);
        cfg.mapping.mask_unobserved = mask;
        let s = Bordered {
            inner: open_sequence(&seq, &open).unwrap(),
            observed: observed.clone(),
        };
        let opts = RunOptions {
            source: RunSource::new(&seq, &open),
            ..run_opts(&tmp.path().join(format!("out-{mask}")))
        };
        let m = run(&gpu, Box::new(s), &cfg, &opts, &mut |_| {}).unwrap();
        let nkf = m.nonkeyframe_psnr.expect("non-keyframe PSNR");
        eprintln!(
            "mask_unobserved {mask}: non-keyframe PSNR {nkf:.2} dB (all pixels {:?}), keyframe {:?}, ATE {:?} m",
            m.nonkeyframe_psnr_all_pixels, m.psnr, m.ate_rmse_m
        );
        // The metric leaves the black borders out: over every pixel, a map that did not fit
        // them black scores lower.
        let all = m.nonkeyframe_psnr_all_pixels.expect("all-pixel PSNR");
        metric(&format!("mask_{mask}/nonkeyframe_psnr_db"), nkf);
        metric(&format!("mask_{mask}/all_pixels_psnr_db"), all);
        assert!(
            !mask || all < nkf,
            "all pixels {all:.2} dB, observed {nkf:.2} dB"
        );
        scores.push(nkf);
    }
    assert!(
        scores[0] > scores[1] + MARGIN_DB,
        "masked {:.2} dB, fitted {:.2} dB",
        scores[0],
        scores[1]
    );
}

/// Asserted gain of masking over fitting the borders (measured on lavapipe: 15.02 vs 14.34 dB).
const MARGIN_DB: f64 = 0.4;
