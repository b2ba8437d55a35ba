//! Vision-foundation-model priors stored beside any layout, under `<root>/prior/`:
//!
//! - `depth/<stem>.exr` (float32 metres, one channel) or `depth/<stem>.png` (16-bit at
//!   `prior_depth_scale` units per metre, camera.toml, default 5000); EXR wins when both exist;
//! - `confidence/<stem>.exr` (optional, same size, larger = more trusted);
//! - `poses.txt` (optional, TUM format, camera-to-world, possibly up to scale), matched to each
//!   frame by nearest timestamp on the sequence's clock (for Replica/ScanNet: the frame number).
//!
//! `<stem>` is the RGB file's stem. Priors are taken to be predicted from the RGB files as
//! stored, so when the reader undistorts a frame the prior maps go through the same remap
//! (nearest, like depth). In a depth prior, +∞ (sky) becomes 0 = no prediction; NaN or a
//! negative depth is an error.

use std::path::{Path, PathBuf};

use crate::camera::Undistorter;
use crate::depth::DepthImage;
use crate::io::frame::Prior;
use crate::io::images::{read_depth_png, read_exr};
use crate::io::trajectory::Trajectory;
use crate::{Error, Result};

/// Default units per metre of 16-bit PNG depth priors.
pub const DEFAULT_PRIOR_DEPTH_SCALE: f64 = 5000.0;

/// Where a sequence's priors live, opened once per sequence.
#[derive(Clone, Debug)]
pub struct PriorSource {
    dir: PathBuf,
    png_scale: f64,
    poses: Option<Trajectory>,
    max_dt: f64,
}

impl PriorSource {
    /// `None` when `<root>/prior` does not exist. Reads `poses.txt` now (a bad one fails here).
    pub fn open(root: &Path, png_scale: f64, max_dt: f64) -> Result<Option<PriorSource>> {
        let dir = root.join("prior");
        if !dir.is_dir() {
            return Ok(None);
        }
        Self::at(&dir, png_scale, max_dt).map(Some)
    }

    /// Priors in the folder `dir` itself (laid out like `<root>/prior`), which must exist:
    /// it was named on purpose, so its absence is an error naming it, not "no priors".
    pub fn at(dir: &Path, png_scale: f64, max_dt: f64) -> Result<PriorSource> {
        if !dir.is_dir() {
            return Err(Error::missing(dir, "prior folder (OpenOptions::prior_dir)"));
        }
        let dir = dir.to_path_buf();
        let poses_path = dir.join("poses.txt");
        let poses = if poses_path.is_file() {
            Some(Trajectory::read_tum(&poses_path)?)
        } else {
            None
        };
        Ok(PriorSource {
            dir,
            png_scale,
            poses,
            max_dt,
        })
    }

    /// The prior of the frame whose RGB file has `stem`, checked against the RGB size.
    /// `None` when there is nothing for this frame.
    pub fn load(
        &self,
        stem: &str,
        timestamp: f64,
        (width, height): (u32, u32),
        undistorter: Option<&Undistorter>,
    ) -> Result<Option<Prior>> {
        let exr = self.dir.join("depth").join(format!("{stem}.exr"));
        let png = self.dir.join("depth").join(format!("{stem}.png"));
        let depth = if exr.is_file() {
            let (w, h, data) = read_exr(&exr)?;
            let data = clean_depth(data, &exr)?;
            Some((
                exr,
                DepthImage {
                    width: w,
                    height: h,
                    data,
                },
            ))
        } else if png.is_file() {
            let d = read_depth_png(&png, self.png_scale)?;
            Some((png, d))
        } else {
            None
        };
        let conf_path = self.dir.join("confidence").join(format!("{stem}.exr"));
        let confidence = if conf_path.is_file() {
            let (w, h, data) = read_exr(&conf_path)?;
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    &conf_path,
                    format!("non-finite confidence at pixel {i}"),
                ));
            }
            Some((
                conf_path,
                DepthImage {
                    width: w,
                    height: h,
                    data,
                },
            ))
        } else {
            None
        };
        let pose = self.poses.as_ref().and_then(|t| {
            t.nearest(timestamp, self.max_dt)
                .and_then(|i| t.poses.get(i).copied())
        });
        if depth.is_none() && confidence.is_none() && pose.is_none() {
            return Ok(None);
        }
        let fit = |img: Option<(PathBuf, DepthImage)>| -> Result<Option<DepthImage>> {
            let Some((path, img)) = img else {
                return Ok(None);
            };
            if (img.width, img.height) != (width, height) {
                return Err(Error::mismatch(
                    &path,
                    format!(
                        "prior is {}×{}, RGB is {width}×{height}",
                        img.width, img.height
                    ),
                ));
            }
            match undistorter {
                Some(u) => Ok(Some(DepthImage {
                    width,
                    height,
                    data: u.remap_nearest(&img.data, 0.0, &path)?,
                })),
                None => Ok(Some(img)),
            }
        };
        Ok(Some(Prior {
            depth: fit(depth)?,
            confidence: fit(confidence)?,
            pose,
        }))
    }
}

fn clean_depth(mut data: Vec<f32>, path: &Path) -> Result<Vec<f32>> {
    for (i, v) in data.iter_mut().enumerate() {
        if v.is_nan() || *v < 0.0 {
            return Err(Error::invalid(
                path,
                format!("depth {v} at pixel {i} (must be ≥ 0 or +inf)"),
            ));
        }
        if v.is_infinite() {
            *v = 0.0;
        }
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::images::test_util::*;

    #[test]
    fn loads_exr_png_confidence_and_poses() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        write_exr(&root.join("prior/depth/a.exr"), 8, 6, |x, y| {
            if x == 0 {
                f32::INFINITY
            } else {
                1.0 + (x + y) as f32
            }
        });
        write_u16(&root.join("prior/depth/b.png"), 8, 6, |x, _| {
            2500 * x as u16
        });
        write_exr(&root.join("prior/confidence/a.exr"), 8, 6, |x, _| {
            x as f32 * 0.1
        });
        std::fs::write(
            root.join("prior/poses.txt"),
            "1.0 1 2 3 0 0 0 1\n2.0 4 5 6 0 0 0 1\n",
        )
        .unwrap();
        let src = PriorSource::open(root, 5000.0, 0.02).unwrap().unwrap();
        let a = src.load("a", 1.01, (8, 6), None).unwrap().unwrap();
        let d = a.depth.unwrap();
        assert_eq!(d.get(0, 0), 0.0, "+inf → no prediction");
        assert_eq!(d.get(3, 2), 6.0);
        assert!((a.confidence.unwrap().get(5, 1) - 0.5).abs() < 1e-6);
        assert_eq!(a.pose.unwrap().translation.vector.x, 1.0);
        let b = src.load("b", 1.5, (8, 6), None).unwrap().unwrap();
        assert_eq!(b.depth.unwrap().get(2, 0), 1.0);
        assert!(b.pose.is_none() && b.confidence.is_none());
        assert!(src.load("c", 9.0, (8, 6), None).unwrap().is_none());
        assert!(
            PriorSource::open(&root.join("prior"), 5000.0, 0.02)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn bad_priors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        write_exr(&root.join("prior/depth/small.exr"), 4, 3, |_, _| 1.0);
        write_exr(&root.join("prior/depth/nan.exr"), 8, 6, |x, _| {
            if x == 3 { f32::NAN } else { 1.0 }
        });
        write_exr(&root.join("prior/depth/neg.exr"), 8, 6, |_, _| -1.0);
        write_garbage(&root.join("prior/depth/junk.exr"));
        write_garbage(&root.join("prior/depth/junk2.png"));
        write_exr(&root.join("prior/depth/ok.exr"), 8, 6, |_, _| 1.0);
        write_exr(&root.join("prior/confidence/ok.exr"), 8, 6, |_, _| f32::NAN);
        let src = PriorSource::open(root, 5000.0, 0.02).unwrap().unwrap();
        type Case = (&'static str, &'static str, fn(&Error) -> bool);
        let cases: [Case; 6] = [
            ("small", "small.exr", |e| {
                matches!(e, Error::Mismatch { .. })
            }),
            ("nan", "nan.exr", |e| matches!(e, Error::Invalid { .. })),
            ("neg", "neg.exr", |e| matches!(e, Error::Invalid { .. })),
            ("junk", "junk.exr", |e| matches!(e, Error::Corrupt { .. })),
            ("junk2", "junk2.png", |e| matches!(e, Error::Corrupt { .. })),
            ("ok", "confidence/ok.exr", |e| {
                matches!(e, Error::Invalid { .. })
            }),
        ];
        for (stem, file, kind) in cases {
            let e = src.load(stem, 0.0, (8, 6), None).unwrap_err();
            assert!(kind(&e), "{stem}: {e}");
            assert!(e.to_string().contains(file), "{stem}: {e}");
        }
        std::fs::write(root.join("prior/poses.txt"), "1.0 1 2\n").unwrap();
        let e = PriorSource::open(root, 5000.0, 0.02).unwrap_err();
        assert!(
            matches!(e, Error::Corrupt { .. }) && e.to_string().contains("poses.txt"),
            "{e}"
        );
    }
}
