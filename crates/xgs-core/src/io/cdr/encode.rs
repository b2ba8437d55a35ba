//! CDR encoder, the mirror of [`super::CdrReader`], so tests can write the ROS 2 messages the
//! reader must decode (with the same XCDR1 alignment, either byte order) and the synthetic
//! scene can be exported as an MCAP recording.

pub(crate) struct CdrWriter {
    buf: Vec<u8>,
    big_endian: bool,
}

impl CdrWriter {
    pub fn new(big_endian: bool) -> Self {
        CdrWriter {
            buf: vec![0, if big_endian { 0 } else { 1 }, 0, 0],
            big_endian,
        }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    fn put<const N: usize>(&mut self, le: [u8; N], be: [u8; N]) {
        self.align(N);
        self.buf
            .extend_from_slice(if self.big_endian { &be } else { &le });
    }
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.put(v.to_le_bytes(), v.to_be_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.put(v.to_le_bytes(), v.to_be_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.put(v.to_le_bytes(), v.to_be_bytes());
    }
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }

    pub fn header(&mut self, stamp: f64, frame: &str) {
        let sec = stamp.floor();
        self.i32(sec as i32);
        self.u32(((stamp - sec) * 1e9).round() as u32);
        self.string(frame);
    }
}

/// `sensor_msgs/msg/Image`.
pub fn image(
    be: bool,
    stamp: f64,
    w: u32,
    h: u32,
    encoding: &str,
    step: u32,
    data: &[u8],
) -> Vec<u8> {
    let mut c = CdrWriter::new(be);
    c.header(stamp, "camera");
    c.u32(h);
    c.u32(w);
    c.string(encoding);
    c.u8(be as u8);
    c.u32(step);
    c.bytes(data);
    c.finish()
}

/// `sensor_msgs/msg/CompressedImage`.
#[cfg(test)]
pub fn compressed_image(stamp: f64, format: &str, data: &[u8]) -> Vec<u8> {
    let mut c = CdrWriter::new(false);
    c.header(stamp, "camera");
    c.string(format);
    c.bytes(data);
    c.finish()
}

/// A full `sensor_msgs/msg/CameraInfo` (fields after `k` included, as a real publisher
/// writes them).
pub fn camera_info(stamp: f64, w: u32, h: u32, model: &str, d: &[f64], k: [f64; 9]) -> Vec<u8> {
    let mut c = CdrWriter::new(false);
    c.header(stamp, "camera");
    c.u32(h);
    c.u32(w);
    c.string(model);
    c.f64_seq(d);
    for v in k
        .iter()
        .chain(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
        .chain(&[0.0; 12])
    {
        c.f64(*v);
    }
    for _ in 0..6 {
        c.u32(0);
    }
    c.u8(0);
    c.finish()
}

/// `geometry_msgs/msg/PoseStamped`; `q` is (x, y, z, w).
pub fn pose_stamped(stamp: f64, t: [f64; 3], q: [f64; 4]) -> Vec<u8> {
    let mut c = CdrWriter::new(false);
    c.header(stamp, "world");
    for v in t.iter().chain(&q) {
        c.f64(*v);
    }
    c.finish()
}

/// `tf2_msgs/msg/TFMessage` with one transform per `(child, t, q)`.
#[cfg(test)]
pub fn tf_message(stamp: f64, transforms: &[(&str, [f64; 3], [f64; 4])]) -> Vec<u8> {
    let mut c = CdrWriter::new(false);
    c.u32(transforms.len() as u32);
    for (child, t, q) in transforms {
        c.header(stamp, "world");
        c.string(child);
        for v in t.iter().chain(q) {
            c.f64(*v);
        }
    }
    c.finish()
}
