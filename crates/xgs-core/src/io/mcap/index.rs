//! The index pass over an MCAP file: one streaming read that records, per topic, the schema,
//! message count, image stamps with their file-order ordinals (pixels are not kept), and the
//! small messages in full (poses, TF, the first CameraInfo).

use std::collections::BTreeMap;
use std::io::{BufReader, Cursor, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ::mcap::sans_io::LinearReaderOptions;
use nalgebra::{Quaternion, Translation3, UnitQuaternion};

use super::guard::GuardedReader;
use super::pixels::{ImageRole, compressed_role, raw_role};
use crate::io::cdr::{self, CdrError, Header, RosCameraInfo, RosPose};
use crate::se3::Pose;
use crate::{Error, Result};

/// Where the MCAP bytes come from; each pass opens its own reader.
#[derive(Clone)]
pub(crate) enum Source {
    File(PathBuf),
    Bytes(Arc<[u8]>),
}

pub(crate) type Messages = GuardedReader;

impl Source {
    pub fn messages(&self) -> Result<Messages> {
        let (read, len): (Box<dyn Read + Send>, u64) = match self {
            Source::File(p) => {
                let f = std::fs::File::open(p).map_err(|e| Error::io(p, e))?;
                let len = f.metadata().map_err(|e| Error::io(p, e))?.len();
                (Box::new(BufReader::new(f)), len)
            }
            Source::Bytes(b) => (Box::new(Cursor::new(b.clone())), b.len() as u64),
        };
        // A record can only be larger than the file when it sits compressed in a chunk; the
        // bound stops a corrupt length field from allocating gigabytes.
        let limit = usize::try_from(len.saturating_mul(16))
            .unwrap_or(usize::MAX)
            .clamp(1 << 20, 1 << 30);
        let opts = LinearReaderOptions::default().with_record_length_limit(limit);
        Ok(GuardedReader::new(read, opts))
    }
}

pub(crate) fn mcap_err(name: &Path, e: String) -> Error {
    Error::corrupt(name, format!("MCAP: {e}"))
}

/// The message types xgs understands (CDR-encoded only).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Image,
    Compressed,
    CameraInfo,
    PoseStamped,
    Tf,
    Other,
}

impl Kind {
    fn of(schema: &str, encoding: &str) -> Kind {
        if encoding != "cdr" {
            return Kind::Other;
        }
        match schema.replace("/msg/", "/").as_str() {
            "sensor_msgs/Image" => Kind::Image,
            "sensor_msgs/CompressedImage" => Kind::Compressed,
            "sensor_msgs/CameraInfo" => Kind::CameraInfo,
            "geometry_msgs/PoseStamped" => Kind::PoseStamped,
            "tf2_msgs/TFMessage" => Kind::Tf,
            _ => Kind::Other,
        }
    }
    pub fn is_image(self) -> bool {
        matches!(self, Kind::Image | Kind::Compressed)
    }
}

/// A timestamped pose track, sorted by time.
pub(crate) type Track = Vec<(f64, Pose)>;

pub(crate) struct TopicIndex {
    pub topic: String,
    pub schema: String,
    pub kind: Kind,
    pub count: u64,
    /// Colour or depth, from the first decodable image message.
    pub role: Option<ImageRole>,
    /// (stamp, file-order ordinal of the message), sorted by stamp.
    pub images: Vec<(f64, u64)>,
    pub poses: Track,
    /// TF transforms by child frame.
    pub tf: BTreeMap<String, Track>,
    pub camera_info: Option<RosCameraInfo>,
    /// The first message that failed to decode; fatal only if the topic is used.
    pub error: Option<String>,
}

impl TopicIndex {
    fn new(ch: &::mcap::Channel) -> Self {
        let schema = ch
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        TopicIndex {
            topic: ch.topic.clone(),
            kind: Kind::of(&schema, &ch.message_encoding),
            schema,
            count: 0,
            role: None,
            images: Vec::new(),
            poses: Vec::new(),
            tf: BTreeMap::new(),
            camera_info: None,
            error: None,
        }
    }

    fn add(
        &mut self,
        data: &[u8],
        log_time: u64,
        ordinal: u64,
    ) -> std::result::Result<(), CdrError> {
        // Some recorders leave header stamps at zero; the log time is the best stand-in.
        let stamp = |h: &Header| {
            if h.is_zero() {
                log_time as f64 * 1e-9
            } else {
                h.seconds()
            }
        };
        match self.kind {
            Kind::Image => {
                let img = cdr::decode_image(data)?;
                self.role.get_or_insert_with(|| raw_role(&img.encoding));
                self.images.push((stamp(&img.header), ordinal));
            }
            Kind::Compressed => {
                let img = cdr::decode_compressed_image(data)?;
                self.role
                    .get_or_insert_with(|| compressed_role(&img.format, img.data));
                self.images.push((stamp(&img.header), ordinal));
            }
            Kind::CameraInfo => {
                if self.camera_info.is_none() {
                    self.camera_info = Some(cdr::decode_camera_info(data)?);
                }
            }
            Kind::PoseStamped => {
                let p = cdr::decode_pose_stamped(data)?;
                self.poses.push((stamp(&p.header), to_pose(&p)?));
            }
            Kind::Tf => {
                for t in cdr::decode_tf_message(data)? {
                    let entry = (stamp(&t.pose.header), to_pose(&t.pose)?);
                    self.tf.entry(t.child_frame_id).or_default().push(entry);
                }
            }
            Kind::Other => {}
        }
        Ok(())
    }
}

fn to_pose(p: &RosPose) -> std::result::Result<Pose, CdrError> {
    let [x, y, z] = p.translation;
    let [qx, qy, qz, qw] = p.rotation_xyzw;
    let q = Quaternion::new(qw, qx, qy, qz);
    if ![x, y, z, qx, qy, qz, qw].iter().all(|v| v.is_finite())
        || !q.norm().is_finite()
        || q.norm() <= 1e-6
    {
        return Err(CdrError(
            "pose with non-finite values or a zero quaternion".into(),
        ));
    }
    Ok(Pose::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_quaternion(q),
    ))
}

fn by_time<T>(v: &mut [(f64, T)]) {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
}

/// Reads the whole file once. Errors in the MCAP container are fatal; undecodable messages
/// are noted on their topic.
pub(crate) fn build(src: &Source, name: &Path) -> Result<BTreeMap<String, TopicIndex>> {
    let mut topics: BTreeMap<String, TopicIndex> = BTreeMap::new();
    for (ordinal, msg) in src.messages()?.enumerate() {
        let msg = msg.map_err(|e| mcap_err(name, e))?;
        let t = topics
            .entry(msg.channel.topic.clone())
            .or_insert_with(|| TopicIndex::new(&msg.channel));
        t.count += 1;
        if let Err(e) = t.add(&msg.data, msg.log_time, ordinal as u64)
            && t.error.is_none()
        {
            t.error = Some(format!("message {}: {e}", t.count));
        }
    }
    for t in topics.values_mut() {
        by_time(&mut t.images);
        by_time(&mut t.poses);
        t.tf.values_mut().for_each(|tr| by_time(tr));
    }
    Ok(topics)
}

/// Topic, schema and message count of every topic with messages.
pub(crate) fn counts(src: &Source, name: &Path) -> Result<Vec<(String, String, u64)>> {
    let mut out: BTreeMap<String, (String, u64)> = BTreeMap::new();
    for msg in src.messages()? {
        let msg = msg.map_err(|e| mcap_err(name, e))?;
        let schema = msg
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        out.entry(msg.channel.topic.clone())
            .or_insert((schema, 0))
            .1 += 1;
    }
    Ok(out.into_iter().map(|(t, (s, n))| (t, s, n)).collect())
}
