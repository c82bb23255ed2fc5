//! Mitsuba 3's binary grid-volume format (`.vol`), read and written so that
//! scenes can be shared with that renderer.
//!
//! Layout (all little endian), as documented for Mitsuba 3's `gridvolume`:
//!
//! | bytes | content |
//! |---|---|
//! | 0..3 | ASCII `VOL` |
//! | 3 | version, `3` |
//! | 4..8 | `i32` encoding, `1` = float32 |
//! | 8..20 | `i32` x, y, z resolution |
//! | 20..24 | `i32` channel count |
//! | 24..48 | 6 `f32`: bounding box min x, y, z, max x, y, z |
//! | 48.. | `f32` data, `((z * ny + y) * nx + x) * channels + c` (x fastest) |

use crate::math::Vec3;
use std::io::Write;
use std::path::Path;

/// A grid read from a `.vol` file.
#[derive(Clone, Debug, PartialEq)]
pub struct VolGrid {
    /// Resolution (x, y, z).
    pub res: [u32; 3],
    /// Channels per voxel.
    pub channels: u32,
    /// Bounding box minimum (the file's units, normally scene units).
    pub bbox_min: Vec3,
    /// Bounding box maximum.
    pub bbox_max: Vec3,
    /// `res[0] * res[1] * res[2] * channels` values, x fastest, channels innermost.
    pub data: Vec<f32>,
}

const HEADER: usize = 48;

/// Write a `.vol` file (version 3, float32). `data` holds
/// `res[0] * res[1] * res[2] * channels` values, x fastest, channels innermost.
pub fn write_vol(
    path: impl AsRef<Path>,
    res: [u32; 3],
    channels: u32,
    bbox_min: Vec3,
    bbox_max: Vec3,
    data: &[f32],
) -> std::io::Result<()> {
    let buf = encode_vol(res, channels, bbox_min, bbox_max, data)?;
    let mut f = std::fs::File::create(path)?;
    f.write_all(&buf)?;
    f.flush()
}

/// The bytes of a `.vol` file (see [`write_vol`]).
pub fn encode_vol(
    res: [u32; 3],
    channels: u32,
    bbox_min: Vec3,
    bbox_max: Vec3,
    data: &[f32],
) -> std::io::Result<Vec<u8>> {
    let n = res.iter().map(|&r| r as usize).product::<usize>() * channels as usize;
    if data.len() != n
        || res
            .iter()
            .chain([&channels])
            .any(|&r| r == 0 || r > i32::MAX as u32)
    {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{} values for resolution {res:?} x {channels} channels (expected {n})",
                data.len()
            ),
        ));
    }
    let mut buf = Vec::with_capacity(HEADER + 4 * n);
    buf.extend_from_slice(b"VOL");
    buf.push(3);
    buf.extend_from_slice(&1i32.to_le_bytes());
    for r in res {
        buf.extend_from_slice(&(r as i32).to_le_bytes());
    }
    buf.extend_from_slice(&(channels as i32).to_le_bytes());
    for v in [
        bbox_min.x, bbox_min.y, bbox_min.z, bbox_max.x, bbox_max.y, bbox_max.z,
    ] {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    for v in data {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    Ok(buf)
}

/// Largest number of values (voxels times channels) a `.vol` file may hold:
/// 2^28, 1 GiB of `f32` (see `scene::limits`). A larger header is refused
/// before any data is read.
pub const MAX_VALUES: u64 = 1 << 28;

/// What the 48-byte header says.
struct Header {
    res: [u32; 3],
    channels: u32,
    bbox_min: Vec3,
    bbox_max: Vec3,
    /// Number of `f32` values that follow.
    values: usize,
}

/// Read a `.vol` file. Errors name the file and the problem (OS error, bad
/// magic, unsupported version or encoding, bad or too large resolution,
/// truncated data). The header is checked before the data is read, so a
/// huge or lying header costs nothing.
pub fn read_vol(path: impl AsRef<Path>) -> Result<VolGrid, String> {
    use std::io::Read;
    let path = path.as_ref();
    let fail = |e: String| format!("{}: {e}", path.display());
    let mut file =
        std::fs::File::open(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut head = Vec::with_capacity(HEADER);
    (&mut file)
        .take(HEADER as u64)
        .read_to_end(&mut head)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let header = parse_header(&head).map_err(fail)?;
    // One byte more than the header says, to notice trailing data.
    let mut data = Vec::with_capacity(4 * header.values + 1);
    (&mut file)
        .take(4 * header.values as u64 + 1)
        .read_to_end(&mut data)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    head.extend_from_slice(&data);
    drop(data);
    let expected = HEADER + 4 * header.values;
    if head.len() > expected {
        // The whole file's size for the message (the read stopped early).
        let size = file
            .metadata()
            .map_or(0, |m| m.len())
            .max(head.len() as u64);
        return Err(fail(trailing_data(size, expected, &header)));
    }
    finish(&head, header).map_err(fail)
}

/// Parse the bytes of a `.vol` file (see [`read_vol`]).
pub fn parse_vol(bytes: &[u8]) -> Result<VolGrid, String> {
    let header = parse_header(bytes)?;
    finish(bytes, header)
}

fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    if bytes.len() < 4 || &bytes[0..3] != b"VOL" {
        return Err("not a Mitsuba .vol grid (bad magic, expected \"VOL\")".into());
    }
    if bytes[3] != 3 {
        return Err(format!(
            "unsupported .vol version {} (only 3 is supported)",
            bytes[3]
        ));
    }
    if bytes.len() < HEADER {
        return Err(format!(
            "truncated header ({} bytes, expected {HEADER})",
            bytes.len()
        ));
    }
    let i32_at =
        |o: usize| i32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let f32_at =
        |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let encoding = i32_at(4);
    if encoding != 1 {
        return Err(format!(
            "unsupported encoding {encoding} (only 1 = float32 is supported)"
        ));
    }
    let dims = [i32_at(8), i32_at(12), i32_at(16), i32_at(20)];
    if dims.iter().any(|&d| d <= 0) {
        return Err(format!(
            "invalid resolution/channels {:?} (must be > 0)",
            dims
        ));
    }
    // At most (2^31)^4 = 2^124: exact in u128.
    let n: u128 = dims.iter().map(|&d| d as u128).product();
    if n > MAX_VALUES as u128 {
        return Err(format!(
            "resolution {}x{}x{} with {} channel(s) is {n} values; at most {MAX_VALUES} \
             (1 GiB of float32) are supported",
            dims[0], dims[1], dims[2], dims[3]
        ));
    }
    Ok(Header {
        res: [dims[0] as u32, dims[1] as u32, dims[2] as u32],
        channels: dims[3] as u32,
        bbox_min: Vec3::new(f32_at(24), f32_at(28), f32_at(32)),
        bbox_max: Vec3::new(f32_at(36), f32_at(40), f32_at(44)),
        values: n as usize,
    })
}

/// The grid of `bytes` (header included) once its header is read.
fn finish(bytes: &[u8], h: Header) -> Result<VolGrid, String> {
    let expected = HEADER + 4 * h.values;
    if bytes.len() < expected {
        return Err(format!(
            "truncated data: {} bytes, expected {expected} for resolution {}x{}x{} with {} channel(s)",
            bytes.len(),
            h.res[0],
            h.res[1],
            h.res[2],
            h.channels
        ));
    }
    if bytes.len() > expected {
        return Err(trailing_data(bytes.len() as u64, expected, &h));
    }
    let data = bytes[HEADER..expected]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(VolGrid {
        res: h.res,
        channels: h.channels,
        bbox_min: h.bbox_min,
        bbox_max: h.bbox_max,
        data,
    })
}

/// The message for a file longer than its header says (hostile round 14c
/// F11: a wrong resolution whose product happens to fit, or garbage after
/// the grid, was read without a word).
fn trailing_data(size: u64, expected: usize, h: &Header) -> String {
    format!(
        "trailing data: {size} bytes, expected {expected} for resolution {}x{}x{} with {} \
         channel(s) (is the header's resolution right?)",
        h.res[0], h.res[1], h.res[2], h.channels
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_bytes_are_as_documented() {
        let b = encode_vol([2, 1, 1], 1, Vec3::ZERO, Vec3::ONE, &[1.5, 2.5]).unwrap();
        assert_eq!(&b[0..4], b"VOL\x03");
        assert_eq!(b.len(), 48 + 8);
        assert_eq!(i32::from_le_bytes(b[8..12].try_into().unwrap()), 2);
        assert_eq!(f32::from_le_bytes(b[48..52].try_into().unwrap()), 1.5);
        let g = parse_vol(&b).unwrap();
        assert_eq!(g.data, vec![1.5, 2.5]);
        assert!(encode_vol([2, 1, 1], 1, Vec3::ZERO, Vec3::ONE, &[1.0]).is_err());
    }

    #[test]
    fn parse_errors_name_the_problem() {
        assert!(parse_vol(b"XYZ\x03").unwrap_err().contains("bad magic"));
        assert!(parse_vol(b"VOL\x02").unwrap_err().contains("version 2"));
        let mut h = b"VOL\x03".to_vec();
        h.extend_from_slice(&2i32.to_le_bytes());
        h.resize(48, 0);
        assert!(parse_vol(&h).unwrap_err().contains("encoding 2"));
        let mut h = b"VOL\x03".to_vec();
        h.extend_from_slice(&1i32.to_le_bytes());
        for d in [2i32, 2, 2, 1] {
            h.extend_from_slice(&d.to_le_bytes());
        }
        h.resize(48 + 4 * 7, 0);
        assert!(parse_vol(&h).unwrap_err().contains("truncated data"));
        // More data than the header says (hostile round 14c F11).
        h.resize(48 + 4 * 8, 0);
        assert!(parse_vol(&h).is_ok());
        h.resize(48 + 4 * 8 + 7, 0);
        let e = parse_vol(&h).unwrap_err();
        assert!(e.contains("trailing data: 87 bytes, expected 80"), "{e}");
        // A header claiming 2^31 x 2^31 x 2^31 voxels is refused before any read.
        for o in [8, 12, 16] {
            h[o..o + 4].copy_from_slice(&i32::MAX.to_le_bytes());
        }
        let e = parse_vol(&h).unwrap_err();
        assert!(e.contains("268435456"), "{e}");
    }
}
