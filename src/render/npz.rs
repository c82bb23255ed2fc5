//! NumPy `.npz` files: a zip archive of `.npy` arrays (NumPy's "NEP 1" array
//! format, version 1.0: the magic `\x93NUMPY`, a little-endian header length,
//! a Python-literal header dict padded to 64 bytes, then the raw C-order
//! data). Entries are Stored (not compressed) with the fixed zip timestamp
//! 1980-01-01 00:00, so the same arrays always give the same bytes.
//!
//! Only what [`super::part`] needs: little-endian `u8`, `u32`, `i64` and `f64`
//! arrays, and raw (non-`.npy`) entries, which `numpy.load` returns as bytes.

use std::io::{Read, Seek, Write};

use std::mem::ManuallyDrop;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipArchive, ZipWriter};

/// An element type of an array.
pub trait Element: Copy {
    /// NumPy `descr`, e.g. `<i8`.
    const DESCR: &'static str;
    /// Size in bytes.
    const SIZE: usize;
    /// Appends the little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
    /// From `SIZE` little-endian bytes.
    fn get(bytes: &[u8]) -> Self;
}

macro_rules! element {
    ($t:ty, $descr:expr) => {
        impl Element for $t {
            const DESCR: &'static str = $descr;
            const SIZE: usize = std::mem::size_of::<$t>();
            #[inline]
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            #[inline]
            fn get(bytes: &[u8]) -> Self {
                let mut b = [0u8; std::mem::size_of::<$t>()];
                b.copy_from_slice(bytes);
                <$t>::from_le_bytes(b)
            }
        }
    };
}

element!(u8, "|u1");
element!(u32, "<u4");
element!(i64, "<i8");
element!(f64, "<f8");

/// The `.npy` version 1.0 header for an array of `T` of shape `shape`.
fn header<T: Element>(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape_text}, }}",
        T::DESCR
    );
    // magic (6) + version (2) + length (2) + dict + '\n', padded to 64.
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Writes an `.npz` archive entry by entry.
///
/// The zip writer is never dropped unfinished: its `Drop` finalises the
/// archive and, when that fails (a full disk), prints its own `Debug` line to
/// stderr, glued before voltrace's error (hostile round 8). An archive left
/// unfinished by an error is abandoned instead (the caller removes the file;
/// the writer's small bookkeeping is leaked, on that error path only).
pub struct NpzWriter<W: Write + Seek> {
    zip: ManuallyDrop<ZipWriter<W>>,
}

fn zip_err(e: zip::result::ZipError) -> std::io::Error {
    std::io::Error::other(e)
}

impl<W: Write + Seek> NpzWriter<W> {
    /// A new archive written to `w`.
    pub fn new(w: W) -> Self {
        Self {
            zip: ManuallyDrop::new(ZipWriter::new(w)),
        }
    }

    fn start(&mut self, name: &str, size: u64) -> std::io::Result<()> {
        let options = SimpleFileOptions::DEFAULT
            .compression_method(CompressionMethod::Stored)
            .large_file(size >= u32::MAX as u64);
        self.zip.start_file(name, options).map_err(zip_err)
    }

    /// A raw entry (e.g. `meta.json`).
    pub fn bytes(&mut self, name: &str, data: &[u8]) -> std::io::Result<()> {
        self.start(name, data.len() as u64)?;
        self.zip.write_all(data)
    }

    /// The array `name.npy` of shape `shape`, its `product(shape)` elements
    /// produced in C order by `fill`, which is called with a buffer to
    /// append to (flushed to the archive whenever it grows past 1 MiB).
    pub fn array<T: Element>(
        &mut self,
        name: &str,
        shape: &[usize],
        mut fill: impl FnMut(&mut dyn FnMut(T)),
    ) -> std::io::Result<()> {
        let count: usize = shape.iter().product();
        let head = header::<T>(shape);
        self.start(
            &format!("{name}.npy"),
            head.len() as u64 + (count * T::SIZE) as u64,
        )?;
        self.zip.write_all(&head)?;
        let mut buf = Vec::with_capacity(1 << 20);
        let mut written = 0usize;
        let mut result = Ok(());
        {
            let zip = &mut self.zip;
            let mut push = |x: T| {
                x.put(&mut buf);
                written += 1;
                if buf.len() >= 1 << 20 {
                    if result.is_ok() {
                        result = zip.write_all(&buf);
                    }
                    buf.clear();
                }
            };
            fill(&mut push);
        }
        result?;
        self.zip.write_all(&buf)?;
        if written != count {
            return Err(std::io::Error::other(format!(
                "array {name}: {written} elements written, shape {shape:?} needs {count}"
            )));
        }
        Ok(())
    }

    /// Finishes the archive (writes the central directory).
    pub fn finish(self) -> std::io::Result<W> {
        ManuallyDrop::into_inner(self.zip).finish().map_err(zip_err)
    }
}

/// Reads entries of an `.npz` archive.
pub struct NpzReader<R: Read + Seek> {
    zip: ZipArchive<R>,
}

impl<R: Read + Seek> NpzReader<R> {
    /// Opens an archive.
    pub fn new(r: R) -> Result<Self, String> {
        ZipArchive::new(r)
            .map(|zip| Self { zip })
            .map_err(|e| format!("not a valid .npz (zip) file: {e}"))
    }

    /// A raw entry.
    pub fn bytes(&mut self, name: &str) -> Result<Vec<u8>, String> {
        let mut f = self
            .zip
            .by_name(name)
            .map_err(|e| format!("entry {name}: {e}"))?;
        let mut out = Vec::new();
        f.read_to_end(&mut out)
            .map_err(|e| format!("entry {name}: {e}"))?;
        Ok(out)
    }

    /// Reads the array `name.npy`, which must have element type `T` and shape
    /// `shape` (C order), calling `each(index, value)` for every element in
    /// order.
    pub fn array<T: Element>(
        &mut self,
        name: &str,
        shape: &[usize],
        mut each: impl FnMut(usize, T),
    ) -> Result<(), String> {
        let entry = format!("{name}.npy");
        let fail = |m: String| format!("array {entry}: {m}");
        let mut f = self.zip.by_name(&entry).map_err(|e| fail(e.to_string()))?;
        let mut pre = [0u8; 10];
        f.read_exact(&mut pre).map_err(|e| fail(e.to_string()))?;
        if &pre[..6] != b"\x93NUMPY" {
            return Err(fail("not an .npy array".into()));
        }
        let (major, len) = match pre[6] {
            1 => (1, u16::from_le_bytes([pre[8], pre[9]]) as usize),
            2 | 3 => {
                let mut more = [0u8; 2];
                f.read_exact(&mut more).map_err(|e| fail(e.to_string()))?;
                (
                    pre[6],
                    u32::from_le_bytes([pre[8], pre[9], more[0], more[1]]) as usize,
                )
            }
            v => return Err(fail(format!("unsupported .npy version {v}"))),
        };
        let _ = major;
        let mut dict = vec![0u8; len];
        f.read_exact(&mut dict).map_err(|e| fail(e.to_string()))?;
        let dict = String::from_utf8_lossy(&dict);
        let expected = header::<T>(shape);
        // Compare the dict contents, ignoring the padding.
        let want = String::from_utf8_lossy(&expected[10..]);
        if dict.trim_end() != want.trim_end() {
            return Err(fail(format!(
                "expected header {} but found {}",
                want.trim_end(),
                dict.trim_end()
            )));
        }
        let count: usize = shape.iter().product();
        let mut buf = vec![0u8; (1 << 20) / T::SIZE * T::SIZE];
        let mut i = 0;
        while i < count {
            let n = ((count - i) * T::SIZE).min(buf.len());
            f.read_exact(&mut buf[..n])
                .map_err(|e| fail(format!("truncated data: {e}")))?;
            for chunk in buf[..n].chunks_exact(T::SIZE) {
                each(i, T::get(chunk));
                i += 1;
            }
        }
        // The zip reader checks an entry's stored CRC-32 only when a read
        // finds its end, which reading exactly the array's bytes never does:
        // one flipped bit in a part on a flaky file system merged into a
        // wrong pixel without a word (hostile round 10). This last read
        // makes the check.
        match f.read(&mut [0u8; 1]) {
            Ok(0) => Ok(()),
            Ok(_) => Err(fail("data beyond the array's shape".into())),
            Err(e) => Err(fail(format!(
                "{e}: the file is damaged (its contents do not match the checksum stored with \
                 them)"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn headers_are_padded_to_64_bytes() {
        let h = header::<f64>(&[240, 320, 3]);
        assert_eq!(h.len() % 64, 0);
        assert!(h.ends_with(b"\n"));
        let text = String::from_utf8_lossy(&h[10..]);
        assert!(
            text.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (240, 320, 3), }")
        );
        let one = header::<u8>(&[5]);
        assert!(String::from_utf8_lossy(&one).contains("'shape': (5,)"));
    }

    #[test]
    fn arrays_round_trip_and_bytes_are_reproducible() {
        let write = || {
            let mut w = NpzWriter::new(Cursor::new(Vec::new()));
            w.bytes("meta.json", b"{\"a\": 1}").unwrap();
            w.array::<i64>("x", &[2, 3], |push| {
                for v in [-1i64, 2, i64::MAX, i64::MIN, 0, 7] {
                    push(v)
                }
            })
            .unwrap();
            w.finish().unwrap().into_inner()
        };
        let a = write();
        assert_eq!(a, write());
        let mut r = NpzReader::new(Cursor::new(a)).unwrap();
        assert_eq!(r.bytes("meta.json").unwrap(), b"{\"a\": 1}");
        let mut got = Vec::new();
        r.array::<i64>("x", &[2, 3], |_, v| got.push(v)).unwrap();
        assert_eq!(got, vec![-1, 2, i64::MAX, i64::MIN, 0, 7]);
        assert!(r.array::<i64>("x", &[3, 2], |_, _| {}).is_err());
        assert!(r.array::<f64>("x", &[2, 3], |_, _| {}).is_err());
        assert!(r.array::<i64>("y", &[2, 3], |_, _| {}).is_err());
    }

    #[test]
    fn a_wrong_element_count_is_an_error() {
        let mut w = NpzWriter::new(Cursor::new(Vec::new()));
        assert!(w.array::<u8>("x", &[4], |push| push(1)).is_err());
    }
}
