//! The decoding pass: a background thread re-reads the file in order, keeps only the raw
//! messages some later frame still needs, and decodes frames a couple ahead of the consumer.
//!
//! Memory is bounded by how far file order strays from stamp order (usually a frame or two),
//! not by the length of the recording.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::SyncSender;

use super::index::{Kind, Messages, Source, Track, mcap_err};
use super::pixels;
use crate::camera::{Intrinsics, Undistorter};
use crate::depth::DepthImage;
use crate::io::cdr;
use crate::io::frame::Frame;
use crate::io::prior::PriorSource;
use crate::io::semantic::SemanticSource;
use crate::se3::Pose;
use crate::{Error, Result};

/// One frame to produce: which messages (by file-order ordinal) make it.
pub(crate) struct Planned {
    pub stamp: f64,
    pub rgb: u64,
    pub depth: Option<u64>,
    pub gt: Option<Pose>,
}

/// Index of the entry of a sorted `(stamp, _)` list nearest to `t`, within `max_dt`.
pub(crate) fn nearest<T>(list: &[(f64, T)], t: f64, max_dt: f64) -> Option<usize> {
    let i = list.partition_point(|(s, _)| *s < t);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| list.get(j).map(|(s, _)| (j, (s - t).abs())))
        .filter(|&(_, d)| d <= max_dt)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(j, _)| j)
}

/// The pose at `t`: interpolated between the two bracketing poses when the nearer is within
/// `max_dt` and they are at most `4·max_dt` apart (a ground-truth rate a bit slower than the
/// camera's), else the nearest within `max_dt`.
pub(crate) fn pose_at(track: &Track, t: f64, max_dt: f64) -> Option<Pose> {
    let i = track.partition_point(|(s, _)| *s < t);
    if let (Some(j), Some(b)) = (i.checked_sub(1), track.get(i))
        && let Some(a) = track.get(j)
    {
        let gap = b.0 - a.0;
        if b.0 == t {
            return Some(b.1);
        }
        if gap > 0.0 && gap <= 4.0 * max_dt && (t - a.0).min(b.0 - t) <= max_dt {
            let s = (t - a.0) / gap;
            if let Some(p) = a.1.try_lerp_slerp(&b.1, s, 1e-9) {
                return Some(p);
            }
        }
    }
    nearest(track, t, max_dt)
        .and_then(|k| track.get(k))
        .map(|(_, p)| *p)
}

pub(crate) struct Worker {
    pub src: Source,
    pub name: PathBuf,
    pub rgb_topic: String,
    pub rgb_kind: Kind,
    pub depth_topic: Option<String>,
    pub depth_kind: Kind,
    /// The camera as recorded, distortion included.
    pub intrinsics: Intrinsics,
    /// Remove the distortion of `intrinsics` from colour and depth.
    pub undistort: bool,
    pub plan: Vec<Planned>,
    pub prior: Option<PriorSource>,
    pub semantic: Option<SemanticSource>,
}

/// Raw messages read ahead of need, by ordinal, with how many frames still want each.
struct Pending {
    reader: Messages,
    next_ordinal: u64,
    wanted: HashMap<u64, u32>,
    held: HashMap<u64, Vec<u8>>,
}

impl Pending {
    fn take(&mut self, name: &Path, ordinal: u64) -> Result<Vec<u8>> {
        while !self.held.contains_key(&ordinal) {
            match self.reader.next() {
                Some(Ok(m)) => {
                    if self.wanted.contains_key(&self.next_ordinal) {
                        self.held.insert(self.next_ordinal, m.data.into_owned());
                    }
                    self.next_ordinal += 1;
                }
                Some(Err(e)) => return Err(mcap_err(name, e)),
                None => {
                    return Err(Error::corrupt(
                        name,
                        format!("message {ordinal} vanished on the second read"),
                    ));
                }
            }
        }
        let left = self.wanted.get_mut(&ordinal).map(|n| {
            *n = n.saturating_sub(1);
            *n
        });
        let data = if left.unwrap_or(0) == 0 {
            self.wanted.remove(&ordinal);
            self.held.remove(&ordinal)
        } else {
            self.held.get(&ordinal).cloned()
        };
        data.ok_or_else(|| Error::corrupt(name, format!("message {ordinal} lost")))
    }
}

impl Worker {
    pub fn run(self, tx: SyncSender<Result<Frame>>) {
        let reader = match self.src.messages() {
            Ok(r) => r,
            Err(e) => {
                let _ = tx.send(Err(e));
                return;
            }
        };
        let mut wanted: HashMap<u64, u32> = HashMap::new();
        for p in &self.plan {
            for o in std::iter::once(p.rgb).chain(p.depth) {
                *wanted.entry(o).or_default() += 1;
            }
        }
        let mut pending = Pending {
            reader,
            next_ordinal: 0,
            wanted,
            held: HashMap::new(),
        };
        let mut remap = None;
        for (index, p) in self.plan.iter().enumerate() {
            let frame = self
                .frame(&mut pending, index, p)
                .and_then(|f| self.undistorted(f, &mut remap))
                .and_then(|f| self.with_side_inputs(f, remap.as_ref()));
            let failed = frame.is_err();
            if tx.send(frame).is_err() || failed {
                return;
            }
        }
    }

    fn frame(&self, pending: &mut Pending, index: usize, p: &Planned) -> Result<Frame> {
        let name = &self.name;
        let what = |topic: &str, e: String| {
            Error::corrupt(
                name,
                format!("{topic}, frame {index} (t={:.6}): {e}", p.stamp),
            )
        };
        let data = pending.take(name, p.rgb)?;
        let rgb = match self.rgb_kind {
            Kind::Compressed => cdr::decode_compressed_image(&data)
                .map_err(|e| e.0)
                .and_then(|m| pixels::compressed_to_rgb(&m)),
            _ => cdr::decode_image(&data)
                .map_err(|e| e.0)
                .and_then(|m| pixels::raw_to_rgb(&m)),
        }
        .map_err(|e| what(&self.rgb_topic, e))?;
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        if rgb.dimensions() != (w, h) {
            return Err(Error::mismatch(
                name,
                format!(
                    "{} frame {index} is {}x{}, CameraInfo says {w}x{h}",
                    self.rgb_topic,
                    rgb.width(),
                    rgb.height()
                ),
            ));
        }
        let depth = match (p.depth, &self.depth_topic) {
            (Some(o), Some(topic)) => {
                let data = pending.take(name, o)?;
                let d = self.depth(&data).map_err(|e| what(topic, e))?;
                if (d.width, d.height) != (w, h) {
                    return Err(Error::mismatch(
                        name,
                        format!(
                            "{topic} depth for frame {index} is {}x{}, colour is {w}x{h}",
                            d.width, d.height
                        ),
                    ));
                }
                Some(d)
            }
            _ => None,
        };
        Ok(Frame {
            index,
            timestamp: p.stamp,
            rgb,
            depth,
            gt_pose: p.gt,
            prior: None,
            semantic: None,
            source: name.clone(),
            observed: None,
        })
    }

    /// Removes the lens distortion when asked to. The remap table is built at the first frame,
    /// after its size matched CameraInfo: its size then follows pixels that really exist, not
    /// a forged width × height (8 bytes a pixel, up to `MAX_SIDE`² of them).
    fn undistorted(&self, mut f: Frame, remap: &mut Option<Undistorter>) -> Result<Frame> {
        if !self.undistort {
            return Ok(f);
        }
        let u = match remap {
            Some(u) => u,
            None => remap.insert(Undistorter::new(&self.intrinsics, &self.name)?),
        };
        f.rgb = u.undistort_rgb(&f.rgb, &self.name)?;
        f.observed = Some(u.observed());
        if let Some(d) = &f.depth {
            f.depth = Some(u.undistort_depth(d, &self.name)?);
        }
        Ok(f)
    }

    /// Attaches the prior and semantic input of the frame's stem, remapped like its depth.
    fn with_side_inputs(&self, mut f: Frame, remap: Option<&Undistorter>) -> Result<Frame> {
        let stem = super::options::frame_stem(f.timestamp);
        let size = (self.intrinsics.width, self.intrinsics.height);
        if let Some(p) = &self.prior {
            f.prior = p.load(&stem, f.timestamp, size, remap)?;
        }
        if let Some(s) = &self.semantic {
            f.semantic = s.load(&stem, size, remap)?;
        }
        Ok(f)
    }

    fn depth(&self, data: &[u8]) -> std::result::Result<DepthImage, String> {
        match self.depth_kind {
            Kind::Compressed => cdr::decode_compressed_image(data)
                .map_err(|e| e.0)
                .and_then(|m| pixels::compressed_to_depth(&m)),
            _ => cdr::decode_image(data)
                .map_err(|e| e.0)
                .and_then(|m| pixels::raw_to_depth(&m)),
        }
    }
}
