//! Topic choice for the MCAP reader: the named topic (checked to be of the right kind), else the
//! only candidate by schema and image role, else an error listing the candidates and naming the
//! option to set.

use std::collections::BTreeMap;
use std::path::Path;

use super::index::{Kind, TopicIndex, Track};
use super::options::McapOptions;
use super::pixels::ImageRole;
use crate::{Error, Result};

/// Topic choice over the index; every refusal lists what was there.
pub(super) struct Selector<'a> {
    pub name: &'a Path,
    pub topics: &'a BTreeMap<String, TopicIndex>,
}

fn list(ts: &[&TopicIndex]) -> String {
    if ts.is_empty() {
        return "none".into();
    }
    ts.iter()
        .map(|t| format!("{} ({}, {} msgs)", t.topic, t.schema, t.count))
        .collect::<Vec<_>>()
        .join(", ")
}

impl<'a> Selector<'a> {
    fn all(&self) -> Vec<&'a TopicIndex> {
        self.topics.values().collect()
    }
    fn filter(&self, f: impl Fn(&TopicIndex) -> bool) -> Vec<&'a TopicIndex> {
        self.topics.values().filter(|t| f(t)).collect()
    }

    /// The named topic (checked with `ok`), else the only candidate, else an error.
    fn pick(
        &self,
        what: &str,
        option: &str,
        explicit: Option<&str>,
        ok: impl Fn(&TopicIndex) -> bool,
        candidates: Vec<&'a TopicIndex>,
    ) -> Result<Option<&'a TopicIndex>> {
        if let Some(want) = explicit {
            return match self.topics.get(want) {
                Some(t) if ok(t) => Ok(Some(t)),
                Some(t) => Err(Error::invalid(
                    self.name,
                    format!("topic {want} ({}) is not a {what} topic", t.schema),
                )),
                None => Err(Error::invalid(
                    self.name,
                    format!(
                        "{what} topic {want} not in the file; {what} topics: {}",
                        list(&self.filter(ok))
                    ),
                )),
            };
        }
        match candidates.as_slice() {
            [] => Ok(None),
            [one] => Ok(Some(one)),
            many => Err(Error::invalid(
                self.name,
                format!(
                    "several {what} topics: {}; choose one with {option}",
                    list(many)
                ),
            )),
        }
    }

    pub(super) fn rgb(&self, o: &McapOptions) -> Result<&'a TopicIndex> {
        let colour = self.filter(|t| t.kind.is_image() && t.role == Some(ImageRole::Color));
        self.pick("colour image", "rgb_topic (--rgb-topic)", o.rgb_topic.as_deref(), |t| t.kind.is_image(), colour)?
            .ok_or_else(|| {
                Error::invalid(
                    self.name,
                    format!(
                        "no colour image topic (sensor_msgs/msg/Image or CompressedImage, CDR); topics: {}",
                        list(&self.all())
                    ),
                )
            })
    }

    pub(super) fn depth(&self, o: &McapOptions) -> Result<Option<&'a TopicIndex>> {
        let depth = self.filter(|t| t.kind.is_image() && t.role == Some(ImageRole::Depth));
        self.pick(
            "depth image",
            "depth_topic (--depth-topic)",
            o.depth_topic.as_deref(),
            |t| t.kind.is_image(),
            depth,
        )
    }

    pub(super) fn camera_info(&self, o: &McapOptions, rgb_topic: &str) -> Result<&'a TopicIndex> {
        let is_info = |t: &TopicIndex| t.kind == Kind::CameraInfo;
        let mut cands = self.filter(is_info);
        // ROS convention: `<ns>/camera_info` sits beside `<ns>/image_raw[/compressed]`.
        let beside: Vec<_> = cands
            .iter()
            .copied()
            .filter(|t| {
                t.topic
                    .rsplit_once('/')
                    .is_some_and(|(ns, _)| rgb_topic.starts_with(&format!("{ns}/")))
            })
            .collect();
        if beside.len() == 1 {
            cands = beside;
        }
        self.pick(
            "CameraInfo",
            "camera_info_topic (--camera-info-topic)",
            o.camera_info_topic.as_deref(),
            is_info,
            cands,
        )?
        .ok_or_else(|| {
            Error::invalid(
                self.name,
                format!(
                    "no sensor_msgs/msg/CameraInfo topic, so no intrinsics; topics: {}",
                    list(&self.all())
                ),
            )
        })
    }

    /// The ground-truth topic, the TF child frame used, and the pose track.
    #[allow(clippy::type_complexity)]
    pub(super) fn ground_truth(
        &self,
        o: &McapOptions,
    ) -> Result<(Option<&'a TopicIndex>, Option<String>, Option<&'a Track>)> {
        let is_gt = |t: &TopicIndex| matches!(t.kind, Kind::PoseStamped | Kind::Tf);
        let cands = match &o.tf_child_frame {
            Some(c) => self.filter(|t| t.kind == Kind::Tf && t.tf.contains_key(c)),
            None => self.filter(|t| t.kind == Kind::PoseStamped),
        };
        let Some(t) = self.pick(
            "pose",
            "pose_topic (--pose-topic)",
            o.pose_topic.as_deref(),
            is_gt,
            cands,
        )?
        else {
            if let Some(c) = &o.tf_child_frame {
                return Err(Error::invalid(
                    self.name,
                    format!(
                        "no TF topic has child frame '{c}'; TF topics: {}",
                        list(&self.filter(|t| t.kind == Kind::Tf))
                    ),
                ));
            }
            return Ok((None, None, None));
        };
        if t.kind == Kind::PoseStamped {
            return Ok((Some(t), None, Some(&t.poses)));
        }
        let frames = || t.tf.keys().cloned().collect::<Vec<_>>().join(", ");
        let child = match (&o.tf_child_frame, t.tf.len()) {
            (Some(c), _) => c.clone(),
            (None, 1) => t.tf.keys().next().cloned().unwrap_or_default(),
            (None, _) => {
                return Err(Error::invalid(
                    self.name,
                    format!(
                        "TF topic {} has child frames [{}]; choose the camera with tf_child_frame (--tf-child-frame)",
                        t.topic,
                        frames()
                    ),
                ));
            }
        };
        match t.tf.get(&child) {
            Some(track) => Ok((Some(t), Some(child), Some(track))),
            None => Err(Error::invalid(
                self.name,
                format!(
                    "TF topic {} has no child frame '{child}' (it has [{}])",
                    t.topic,
                    frames()
                ),
            )),
        }
    }
}
