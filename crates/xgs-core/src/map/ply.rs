//! The standard 3DGS PLY (as written by the reference implementation and read by every viewer):
//! one `vertex` element with `x y z nx ny nz f_dc_0..2 f_rest_* opacity scale_0..2 rot_0..3`,
//! plus xgs's semantic logits `sem_0..sem_{L-1}`.
//!
//! By default the file always carries the 45 `f_rest_*` of SH degree 3, zeros beyond the map's
//! own degree: the Inria loader (degree 3 by default) and SIBR read fixed degree-3 records and
//! reject anything shorter. A `comment xgs sh_degree N` line records the map's real degree, so
//! xgs reads the padded file back at degree N; [`PlyOptions::compact`] writes only the
//! coefficients the map has. Quaternions are normalised on export (viewers do not all
//! normalise), in the Inria order `rot_0..3` = (w, x, y, z).
//!
//! 3DGS stores `f_rest` channel-major (all R coefficients 1..K, then G, then B) while
//! [`Gaussians::sh`] is coefficient-major RGB triples; the conversion happens here. Reading is
//! lenient in what it accepts (ASCII or binary of either endianness, any scalar property type,
//! unknown properties and elements after `vertex` ignored) and strict about what it trusts: the
//! header's vertex count is checked against the bytes present before anything is allocated.

use std::path::Path;

use xgs_raster::Gaussians;

use super::MapData;
use crate::io::write_atomic;
use crate::{Error, Result};

/// How to write a PLY.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlyOptions {
    /// Only the map's own SH coefficients (no zero padding to degree 3).
    pub compact: bool,
}

/// The header comment that records the map's SH degree under zero padding.
const DEGREE_COMMENT: &str = "xgs sh_degree";

/// Longest header we accept; real ones are a few KiB even with 64 semantic channels.
const MAX_HEADER: usize = 1 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    Le,
    Be,
}

#[derive(Clone, Copy, Debug)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn parse(s: &str) -> Option<Ty> {
        Some(match s {
            "char" | "int8" => Ty::I8,
            "uchar" | "uint8" => Ty::U8,
            "short" | "int16" => Ty::I16,
            "ushort" | "uint16" => Ty::U16,
            "int" | "int32" => Ty::I32,
            "uint" | "uint32" => Ty::U32,
            "float" | "float32" => Ty::F32,
            "double" | "float64" => Ty::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }
    fn decode(self, b: &[u8], be: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if be {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Ty::I8 => b[0] as i8 as f64,
            Ty::U8 => b[0] as f64,
            Ty::I16 => num!(i16, 2),
            Ty::U16 => num!(u16, 2),
            Ty::I32 => num!(i32, 4),
            Ty::U32 => num!(u32, 4),
            Ty::F32 => num!(f32, 4),
            Ty::F64 => num!(f64, 8),
        }
    }
}

struct Element {
    name: String,
    count: usize,
    /// Scalar properties `(name, type)`; `None` when the element has a list property (we can
    /// only skip such elements when they come after `vertex`).
    props: Option<Vec<(String, Ty)>>,
}

struct Header {
    format: Format,
    /// From `comment xgs sh_degree N`.
    sh_degree: Option<u32>,
    elements: Vec<Element>,
    body_start: usize,
}

fn parse_header(bytes: &[u8], path: &Path) -> Result<Header> {
    let corrupt = |d: String| Error::corrupt(path, d);
    if !bytes.starts_with(b"ply\n") && !bytes.starts_with(b"ply\r\n") {
        return Err(corrupt("not a PLY file (no 'ply' magic)".into()));
    }
    let window = &bytes[..bytes.len().min(MAX_HEADER)];
    let end = window
        .windows(11)
        .position(|w| w == b"end_header\n" || w == b"end_header\r")
        .ok_or_else(|| corrupt("no end_header line (truncated or not a PLY)".into()))?;
    let mut body_start = end + "end_header\n".len();
    if bytes.get(end + 10) == Some(&b'\r') && bytes.get(end + 11) == Some(&b'\n') {
        body_start += 1;
    }
    let text =
        std::str::from_utf8(&bytes[..end]).map_err(|_| corrupt("header is not text".into()))?;
    let mut format = None;
    let mut sh_degree = None;
    let mut elements: Vec<Element> = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let toks: Vec<&str> = line.split_whitespace().collect();
        let at = |d: &str| corrupt(format!("header line {}: {d}", i + 1));
        match toks.as_slice() {
            ["comment", "xgs", "sh_degree", n] => sh_degree = n.parse::<u32>().ok(),
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Le,
                    "binary_big_endian" => Format::Be,
                    other => return Err(at(&format!("unknown format '{other}'"))),
                })
            }
            ["element", name, count] => {
                let count = count
                    .parse::<usize>()
                    .map_err(|_| at(&format!("bad element count '{count}'")))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Some(Vec::new()),
                });
            }
            ["property", "list", ..] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| at("property before any element"))?;
                e.props = None;
            }
            ["property", ty, name] => {
                let ty =
                    Ty::parse(ty).ok_or_else(|| at(&format!("unknown property type '{ty}'")))?;
                let e = elements
                    .last_mut()
                    .ok_or_else(|| at("property before any element"))?;
                if let Some(p) = e.props.as_mut() {
                    if p.iter().any(|(n, _)| n == name) {
                        return Err(at(&format!("duplicate property '{name}'")));
                    }
                    p.push((name.to_string(), ty));
                }
            }
            _ => return Err(at(&format!("cannot parse '{line}'"))),
        }
    }
    let format = format.ok_or_else(|| corrupt("header has no format line".into()))?;
    Ok(Header {
        format,
        sh_degree,
        elements,
        body_start,
    })
}

/// Column indices of the properties we use, resolved by name once.
struct Columns {
    pos: [usize; 3],
    dc: [usize; 3],
    rest: Vec<usize>,
    opacity: usize,
    scale: [usize; 3],
    rot: [usize; 4],
    sem: Vec<usize>,
}

fn resolve(props: &[(String, Ty)], path: &Path) -> Result<Columns> {
    let find = |n: &str| props.iter().position(|(p, _)| p == n);
    let need = |n: &str| {
        find(n).ok_or_else(|| Error::corrupt(path, format!("vertex has no property '{n}'")))
    };
    let series = |prefix: &str| -> Vec<usize> {
        let mut v = Vec::new();
        while let Some(i) = find(&format!("{prefix}{}", v.len())) {
            v.push(i);
        }
        v
    };
    let count_prefixed = |prefix: &str| props.iter().filter(|(p, _)| p.starts_with(prefix)).count();
    let rest = series("f_rest_");
    let sem = series("sem_");
    if rest.len() != count_prefixed("f_rest_") || sem.len() != count_prefixed("sem_") {
        return Err(Error::corrupt(
            path,
            "f_rest_* / sem_* properties are not numbered 0, 1, 2, …",
        ));
    }
    if ![0, 9, 24, 45].contains(&rest.len()) {
        return Err(Error::corrupt(
            path,
            format!(
                "{} f_rest properties: expected 0, 9, 24 or 45 (SH degree 0..3)",
                rest.len()
            ),
        ));
    }
    Ok(Columns {
        pos: [need("x")?, need("y")?, need("z")?],
        dc: [need("f_dc_0")?, need("f_dc_1")?, need("f_dc_2")?],
        rest,
        opacity: need("opacity")?,
        scale: [need("scale_0")?, need("scale_1")?, need("scale_2")?],
        rot: [
            need("rot_0")?,
            need("rot_1")?,
            need("rot_2")?,
            need("rot_3")?,
        ],
        sem,
    })
}

/// Reads a 3DGS PLY already in memory; `path` only names the source in errors.
pub fn read_ply_from_bytes(bytes: &[u8], path: &Path) -> Result<MapData> {
    let header = parse_header(bytes, path)?;
    let vi = header
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| Error::corrupt(path, "no 'vertex' element"))?;
    let vertex = &header.elements[vi];
    let props = vertex
        .props
        .as_ref()
        .ok_or_else(|| Error::corrupt(path, "list property in 'vertex' is not supported"))?;
    let cols = resolve(props, path)?;
    let n = vertex.count;
    let body = &bytes[header.body_start..];
    let rows = match header.format {
        Format::Ascii => read_ascii_rows(body, &header.elements[..vi], props.len(), n, path)?,
        Format::Le | Format::Be => {
            let mut skip = 0usize;
            for e in &header.elements[..vi] {
                let p = e.props.as_ref().ok_or_else(|| {
                    Error::corrupt(
                        path,
                        format!("element '{}' before 'vertex' has a list property", e.name),
                    )
                })?;
                let row: usize = p.iter().map(|(_, t)| t.size()).sum();
                skip = row
                    .checked_mul(e.count)
                    .and_then(|s| s.checked_add(skip))
                    .ok_or_else(|| {
                        Error::mismatch(
                            path,
                            format!("element '{}' is larger than any file", e.name),
                        )
                    })?;
            }
            read_binary_rows(body, skip, props, n, header.format == Format::Be, path)?
        }
    };
    let mut map = build(rows, props.len(), n, &cols, path)?;
    if let Some(d) = header.sh_degree {
        truncate_sh(&mut map.gaussians, d, path)?;
    }
    Ok(map)
}

/// Drops the zero padding beyond degree `d` that [`ply_bytes`] wrote.
fn truncate_sh(g: &mut Gaussians, d: u32, path: &Path) -> Result<()> {
    if d >= g.sh_degree {
        return Ok(());
    }
    let (from, to) = (g.sh_coeffs(), ((d + 1) * (d + 1)) as usize);
    if g.sh
        .chunks(from)
        .any(|c| c[to..].iter().flatten().any(|&v| v != 0.0))
    {
        return Err(Error::corrupt(
            path,
            format!("'comment {DEGREE_COMMENT} {d}' but higher SH coefficients are not zero"),
        ));
    }
    g.sh = g.sh.chunks(from).flat_map(|c| c[..to].to_vec()).collect();
    g.sh_degree = d;
    Ok(())
}

fn read_binary_rows(
    body: &[u8],
    skip: usize,
    props: &[(String, Ty)],
    n: usize,
    be: bool,
    path: &Path,
) -> Result<Vec<f64>> {
    let row: usize = props.iter().map(|(_, t)| t.size()).sum();
    let need = row.checked_mul(n).and_then(|b| b.checked_add(skip));
    let Some(need) = need.filter(|&b| b <= body.len()) else {
        return Err(Error::mismatch(
            path,
            format!(
                "header promises {n} vertices of {row} bytes, but the body has only {} bytes",
                body.len()
            ),
        ));
    };
    let data = &body[skip..need];
    let mut out = Vec::with_capacity(n * props.len());
    for r in 0..n {
        let mut off = r * row;
        for (_, t) in props {
            out.push(t.decode(&data[off..off + t.size()], be));
            off += t.size();
        }
    }
    Ok(out)
}

fn read_ascii_rows(
    body: &[u8],
    before: &[Element],
    nprops: usize,
    n: usize,
    path: &Path,
) -> Result<Vec<f64>> {
    let text =
        std::str::from_utf8(body).map_err(|_| Error::corrupt(path, "ASCII body is not text"))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    for e in before {
        for _ in 0..e.count {
            lines.next().ok_or_else(|| {
                Error::mismatch(path, format!("element '{}' is truncated", e.name))
            })?;
        }
    }
    // Grown as lines arrive, never sized from the header's count.
    let mut out = Vec::new();
    for r in 0..n {
        let line = lines.next().ok_or_else(|| {
            Error::mismatch(
                path,
                format!("header promises {n} vertices, the file has {r}"),
            )
        })?;
        let before = out.len();
        for tok in line.split_whitespace() {
            let v = tok.parse::<f64>().map_err(|_| {
                Error::corrupt(path, format!("vertex {r}: '{tok}' is not a number"))
            })?;
            out.push(v);
        }
        if out.len() - before != nprops {
            return Err(Error::mismatch(
                path,
                format!(
                    "vertex {r}: {} values, header declares {nprops}",
                    out.len() - before
                ),
            ));
        }
    }
    Ok(out)
}

fn build(rows: Vec<f64>, nprops: usize, n: usize, c: &Columns, path: &Path) -> Result<MapData> {
    let k = c.rest.len() / 3 + 1;
    let degree = match k {
        1 => 0,
        4 => 1,
        9 => 2,
        _ => 3,
    };
    let mut g = Gaussians {
        sh_degree: degree,
        channels: c.sem.len() as u32,
        ..Default::default()
    };
    for i in 0..n {
        let row = &rows[i * nprops..(i + 1) * nprops];
        let f = |j: usize| row[j] as f32;
        if row.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                path,
                format!("vertex {i}: non-finite value"),
            ));
        }
        g.means.push(c.pos.map(f));
        g.quats.push(c.rot.map(f));
        g.log_scales.push(c.scale.map(f));
        g.opacity_logits.push(f(c.opacity));
        g.sh.push(c.dc.map(f));
        for coef in 1..k {
            g.sh.push(std::array::from_fn(|ch| f(c.rest[ch * (k - 1) + coef - 1])));
        }
        g.features.extend(c.sem.iter().map(|&j| f(j)));
    }
    Ok(MapData {
        gaussians: g,
        semantic: None,
    })
}

/// Reads a 3DGS PLY file.
pub fn read_ply(path: &Path) -> Result<MapData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read_ply_from_bytes(&bytes, path)
}

/// The binary PLY bytes of a map (3DGS property order, then `sem_*`), padded to SH degree 3.
pub fn ply_bytes(map: &MapData, path: &Path) -> Result<Vec<u8>> {
    ply_bytes_with(map, path, &PlyOptions::default())
}

/// The binary PLY bytes of a map (3DGS property order, then `sem_*`).
pub fn ply_bytes_with(map: &MapData, path: &Path, opts: &PlyOptions) -> Result<Vec<u8>> {
    let g = &map.gaussians;
    g.validate()
        .map_err(|e| Error::invalid(path, format!("cannot write map: {e}")))?;
    let k = g.sh_coeffs();
    // Coefficients per channel in the file: the map's, or degree 3's 16 with zeros.
    let kf = if opts.compact { k } else { k.max(16) };
    let mut h = String::from("ply\nformat binary_little_endian 1.0\ncomment written by xgs\n");
    if kf != k {
        h.push_str(&format!("comment {DEGREE_COMMENT} {}\n", g.sh_degree));
    }
    h.push_str(&format!("element vertex {}\n", g.len()));
    let mut names: Vec<String> = [
        "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    names.extend((0..3 * (kf - 1)).map(|i| format!("f_rest_{i}")));
    names.push("opacity".into());
    names.extend((0..3).map(|i| format!("scale_{i}")));
    names.extend((0..4).map(|i| format!("rot_{i}")));
    names.extend((0..g.channels).map(|i| format!("sem_{i}")));
    for n in &names {
        h.push_str(&format!("property float {n}\n"));
    }
    h.push_str("end_header\n");
    let mut out = h.into_bytes();
    out.reserve(g.len() * names.len() * 4);
    let ch = g.channels as usize;
    for i in 0..g.len() {
        let sh = &g.sh[i * k..(i + 1) * k];
        let mut vals: Vec<f32> = Vec::with_capacity(names.len());
        vals.extend_from_slice(&g.means[i]);
        vals.extend_from_slice(&[0.0; 3]);
        vals.extend_from_slice(&sh[0]);
        for c in 0..3 {
            vals.extend(sh[1..].iter().map(|s| s[c]));
            vals.extend(std::iter::repeat_n(0.0, kf - k));
        }
        vals.push(g.opacity_logits[i]);
        vals.extend_from_slice(&g.log_scales[i]);
        let q = g.quats[i];
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        vals.extend(q.map(|v| if n > 0.0 { v / n } else { v }));
        vals.extend_from_slice(&g.features[i * ch..(i + 1) * ch]);
        for v in vals {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Writes a 3DGS PLY atomically (padded to SH degree 3).
pub fn write_ply(path: &Path, map: &MapData) -> Result<()> {
    write_ply_with(path, map, &PlyOptions::default())
}

/// Writes a 3DGS PLY atomically.
pub fn write_ply_with(path: &Path, map: &MapData, opts: &PlyOptions) -> Result<()> {
    write_atomic(path, &ply_bytes_with(map, path, opts)?)
}
