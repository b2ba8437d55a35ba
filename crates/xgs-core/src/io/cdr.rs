//! CDR (XCDR1, as ROS 2 writes it) decoding of the few ROS 2 messages xgs reads from MCAP:
//! `sensor_msgs/msg/{Image, CompressedImage, CameraInfo}`, `geometry_msgs/msg/PoseStamped` and
//! `tf2_msgs/msg/TFMessage`.
//!
//! A ROS 2 CDR message starts with a 4-byte encapsulation header (`00 01` little-endian,
//! `00 00` big-endian, then two option bytes). Every primitive is aligned to its own size
//! (8 for `float64`) counted from the end of that header. Decoders borrow bulk byte arrays from
//! the input and never trust a length field: each is checked against the bytes that remain
//! before anything is allocated, so a corrupt message costs an error, not a huge allocation.

use std::fmt;

/// Why a CDR buffer could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CdrError(pub String);

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CdrError {}

pub type CdrResult<T> = std::result::Result<T, CdrError>;

fn err<T>(msg: impl Into<String>) -> CdrResult<T> {
    Err(CdrError(msg.into()))
}

/// A cursor over one CDR message body.
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Reads the encapsulation header; only plain CDR (XCDR1) is accepted, which is what
    /// ROS 2's default middlewares write.
    pub fn new(data: &'a [u8]) -> CdrResult<Self> {
        let Some((head, body)) = data.split_first_chunk::<4>() else {
            return err(format!(
                "{} bytes, shorter than the 4-byte CDR header",
                data.len()
            ));
        };
        let big_endian = match (head[0], head[1]) {
            (0, 0) => true,
            (0, 1) => false,
            (a, b) => {
                return err(format!(
                    "unsupported CDR encapsulation {a:02x}{b:02x} (want 0000 or 0001)"
                ));
            }
        };
        Ok(CdrReader {
            body,
            pos: 0,
            big_endian,
        })
    }

    pub fn remaining(&self) -> usize {
        self.body.len().saturating_sub(self.pos)
    }

    fn align(&mut self, n: usize) -> CdrResult<()> {
        let pad = (n - self.pos % n) % n;
        self.take(pad).map(|_| ())
    }

    fn take(&mut self, n: usize) -> CdrResult<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.body.len());
        match end {
            Some(end) => {
                let s = &self.body[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => err(format!(
                "needs {n} bytes at offset {}, only {} left",
                self.pos + 4,
                self.remaining()
            )),
        }
    }

    fn fixed<const N: usize>(&mut self) -> CdrResult<[u8; N]> {
        self.align(N)?;
        let mut b: [u8; N] = self
            .take(N)?
            .try_into()
            .map_err(|_| CdrError("internal size".into()))?;
        if self.big_endian != cfg!(target_endian = "big") {
            b.reverse();
        }
        Ok(b)
    }

    pub fn u8(&mut self) -> CdrResult<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> CdrResult<u32> {
        self.fixed::<4>().map(u32::from_ne_bytes)
    }
    pub fn i32(&mut self) -> CdrResult<i32> {
        self.fixed::<4>().map(i32::from_ne_bytes)
    }
    pub fn f64(&mut self) -> CdrResult<f64> {
        self.fixed::<8>().map(f64::from_ne_bytes)
    }

    /// A sequence length, refused when even `elem_size`-byte elements could not fit.
    fn seq_len(&mut self, elem_size: usize, what: &str) -> CdrResult<usize> {
        let n = self.u32()? as usize;
        if n.saturating_mul(elem_size) > self.remaining() {
            return err(format!(
                "{what}: length {n} runs past the end ({} bytes left)",
                self.remaining()
            ));
        }
        Ok(n)
    }

    /// A CDR string: u32 length including the NUL terminator, then the bytes.
    pub fn string(&mut self) -> CdrResult<String> {
        let n = self.seq_len(1, "string")?;
        let bytes = self.take(n)?;
        let bytes = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        Ok(String::from_utf8_lossy(bytes).into_owned())
    }

    /// `sequence<uint8>`, borrowed.
    pub fn bytes(&mut self) -> CdrResult<&'a [u8]> {
        let n = self.seq_len(1, "byte sequence")?;
        self.take(n)
    }

    /// `sequence<float64>`.
    pub fn f64_seq(&mut self) -> CdrResult<Vec<f64>> {
        let n = self.seq_len(8, "float64 sequence")?;
        (0..n).map(|_| self.f64()).collect()
    }

    pub fn f64_array<const N: usize>(&mut self) -> CdrResult<[f64; N]> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    pub sec: i32,
    pub nanosec: u32,
    pub frame_id: String,
}

impl Header {
    fn read(r: &mut CdrReader) -> CdrResult<Header> {
        Ok(Header {
            sec: r.i32()?,
            nanosec: r.u32()?,
            frame_id: r.string()?,
        })
    }
    /// The stamp in seconds.
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

/// `sensor_msgs/msg/Image`; `data` borrows from the message.
#[derive(Clone, Debug, PartialEq)]
pub struct RosImage<'a> {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: bool,
    pub step: u32,
    pub data: &'a [u8],
}

/// `sensor_msgs/msg/CompressedImage`; `data` borrows from the message.
#[derive(Clone, Debug, PartialEq)]
pub struct RosCompressedImage<'a> {
    pub header: Header,
    pub format: String,
    pub data: &'a [u8],
}

/// The part of `sensor_msgs/msg/CameraInfo` up to `k` (the rest is not needed).
#[derive(Clone, Debug, PartialEq)]
pub struct RosCameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    /// Row-major 3×3 camera matrix.
    pub k: [f64; 9],
}

/// A pose: translation and a quaternion in ROS order (x, y, z, w).
#[derive(Clone, Debug, PartialEq)]
pub struct RosPose {
    pub header: Header,
    pub translation: [f64; 3],
    pub rotation_xyzw: [f64; 4],
}

/// One `geometry_msgs/msg/TransformStamped` of a `tf2_msgs/msg/TFMessage`.
#[derive(Clone, Debug, PartialEq)]
pub struct RosTransform {
    pub child_frame_id: String,
    pub pose: RosPose,
}

/// Just the header, for indexing any of the stamped messages above.
pub fn decode_header(data: &[u8]) -> CdrResult<Header> {
    Header::read(&mut CdrReader::new(data)?)
}

pub fn decode_image(data: &[u8]) -> CdrResult<RosImage<'_>> {
    let mut r = CdrReader::new(data)?;
    Ok(RosImage {
        header: Header::read(&mut r)?,
        height: r.u32()?,
        width: r.u32()?,
        encoding: r.string()?,
        is_bigendian: r.u8()? != 0,
        step: r.u32()?,
        data: r.bytes()?,
    })
}

pub fn decode_compressed_image(data: &[u8]) -> CdrResult<RosCompressedImage<'_>> {
    let mut r = CdrReader::new(data)?;
    Ok(RosCompressedImage {
        header: Header::read(&mut r)?,
        format: r.string()?,
        data: r.bytes()?,
    })
}

pub fn decode_camera_info(data: &[u8]) -> CdrResult<RosCameraInfo> {
    let mut r = CdrReader::new(data)?;
    Ok(RosCameraInfo {
        header: Header::read(&mut r)?,
        height: r.u32()?,
        width: r.u32()?,
        distortion_model: r.string()?,
        d: r.f64_seq()?,
        k: r.f64_array::<9>()?,
    })
}

fn read_pose_body(r: &mut CdrReader, header: Header) -> CdrResult<RosPose> {
    Ok(RosPose {
        header,
        translation: r.f64_array::<3>()?,
        rotation_xyzw: r.f64_array::<4>()?,
    })
}

pub fn decode_pose_stamped(data: &[u8]) -> CdrResult<RosPose> {
    let mut r = CdrReader::new(data)?;
    let header = Header::read(&mut r)?;
    read_pose_body(&mut r, header)
}

/// Smallest encoding of one TransformStamped (empty strings, 7 doubles), to bound its count.
const MIN_TRANSFORM_BYTES: usize = 4 + 4 + 4 + 4 + 7 * 8;

pub fn decode_tf_message(data: &[u8]) -> CdrResult<Vec<RosTransform>> {
    let mut r = CdrReader::new(data)?;
    let n = r.seq_len(MIN_TRANSFORM_BYTES, "transform sequence")?;
    (0..n)
        .map(|_| {
            let header = Header::read(&mut r)?;
            let child_frame_id = r.string()?;
            Ok(RosTransform {
                child_frame_id,
                pose: read_pose_body(&mut r, header)?,
            })
        })
        .collect()
}

// Not test-only: the synthetic scene exports MCAP sequences with it.
pub(crate) mod encode;

#[cfg(test)]
mod tests {
    use super::encode::CdrWriter;
    use super::*;

    fn header(w: &mut CdrWriter, sec: i32, nsec: u32, frame: &str) {
        w.i32(sec);
        w.u32(nsec);
        w.string(frame);
    }

    #[test]
    fn image_round_trip_both_endians() {
        for be in [false, true] {
            let mut w = CdrWriter::new(be);
            header(&mut w, 12, 500_000_000, "cam");
            w.u32(2);
            w.u32(3);
            w.string("rgb8");
            w.u8(be as u8);
            w.u32(9);
            w.bytes(&[7u8; 18]);
            let buf = w.finish();
            let img = decode_image(&buf).unwrap();
            assert_eq!(img.header.frame_id, "cam");
            assert!((img.header.seconds() - 12.5).abs() < 1e-9);
            assert_eq!((img.height, img.width, img.step), (2, 3, 9));
            assert_eq!(img.encoding, "rgb8");
            assert_eq!(img.is_bigendian, be);
            assert_eq!(img.data, &[7u8; 18][..]);
        }
    }

    #[test]
    fn camera_info_aligns_doubles_to_eight() {
        // frame id "ab" makes the offset before `d` not a multiple of 8, so a decoder that
        // skipped the alignment would read garbage for k.
        for be in [false, true] {
            let mut w = CdrWriter::new(be);
            header(&mut w, 1, 2, "ab");
            w.u32(480);
            w.u32(640);
            w.string("plumb_bob");
            w.f64_seq(&[0.1, -0.2, 0.001, 0.002, 0.03]);
            let k = [525.0, 0.0, 319.5, 0.0, 526.0, 239.5, 0.0, 0.0, 1.0];
            for v in k {
                w.f64(v);
            }
            let ci = decode_camera_info(&w.finish()).unwrap();
            assert_eq!(ci.k, k);
            assert_eq!(ci.d, vec![0.1, -0.2, 0.001, 0.002, 0.03]);
            assert_eq!((ci.width, ci.height), (640, 480));
        }
    }

    #[test]
    fn tf_message_round_trip() {
        let mut w = CdrWriter::new(false);
        w.u32(2);
        for (i, child) in ["base", "camera"].iter().enumerate() {
            header(&mut w, i as i32, 0, "world");
            w.string(child);
            for v in [1.0, 2.0, 3.0 + i as f64, 0.0, 0.0, 0.0, 1.0] {
                w.f64(v);
            }
        }
        let tf = decode_tf_message(&w.finish()).unwrap();
        assert_eq!(tf.len(), 2);
        assert_eq!(tf[1].child_frame_id, "camera");
        assert_eq!(tf[1].pose.translation, [1.0, 2.0, 4.0]);
        assert_eq!(tf[1].pose.header.sec, 1);
    }

    #[test]
    fn corrupt_buffers_are_errors() {
        assert!(decode_image(&[]).is_err());
        assert!(decode_image(&[0, 1]).is_err());
        assert!(
            decode_image(&[1, 1, 0, 0, 0, 0, 0, 0])
                .unwrap_err()
                .0
                .contains("encapsulation")
        );
        // Short buffer: a header cut in the middle of the frame id.
        let mut w = CdrWriter::new(false);
        header(&mut w, 1, 2, "camera_frame");
        let full = w.finish();
        assert!(decode_header(&full).is_ok());
        for cut in 0..full.len() {
            assert!(decode_header(&full[..cut]).is_err(), "cut at {cut}");
        }
        // String length past the end.
        let mut w = CdrWriter::new(false);
        w.i32(0);
        w.u32(0);
        w.u32(1000);
        let e = decode_header(&w.finish()).unwrap_err();
        assert!(e.0.contains("string"), "{e}");
        // Huge sequence lengths are refused before any allocation.
        let mut w = CdrWriter::new(false);
        w.u32(u32::MAX);
        assert!(
            decode_tf_message(&w.finish())
                .unwrap_err()
                .0
                .contains("transform sequence")
        );
        let mut w = CdrWriter::new(false);
        header(&mut w, 0, 0, "");
        w.u32(1);
        w.u32(1);
        w.string("plumb_bob");
        w.u32(u32::MAX);
        assert!(
            decode_camera_info(&w.finish())
                .unwrap_err()
                .0
                .contains("float64 sequence")
        );
        let mut w = CdrWriter::new(true);
        header(&mut w, 0, 0, "");
        w.string("png");
        w.u32(u32::MAX);
        assert!(
            decode_compressed_image(&w.finish())
                .unwrap_err()
                .0
                .contains("byte sequence")
        );
    }
}
