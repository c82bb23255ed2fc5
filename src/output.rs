//! Image files: the OpenEXR render output (mean, variance of the mean, sample
//! counts, metadata) and an 8-bit sRGB PNG preview. The layout is documented
//! in `docs/OUTPUT.md` and is stable.
//!
//! Every file is written atomically: the bytes are written to a temporary
//! file `.<name>.tmp-<pid>` in the destination directory, flushed to disk,
//! then renamed over the destination. A failed write never destroys or
//! truncates an existing image and removes its temporary file.
//!
//! The format of a render's output is chosen by the extension of its path
//! ([`OutputPlan`]), and its folder is checked before rendering
//! ([`check_output_dir`]), so that a bad `--out` fails at once, not after
//! the render.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Cursor, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use exr::prelude as x;
use x::{
    AttributeValue, Encoding, Layer, LayerAttributes, ReadChannels, ReadLayers, Text, WritableImage,
};

use crate::error::Error;
use crate::film::Image;

/// Channel names of the EXR output, in the order documented in `docs/OUTPUT.md`.
pub mod channels {
    /// Mean radiance, red.
    pub const R: &str = "R";
    /// Mean radiance, green.
    pub const G: &str = "G";
    /// Mean radiance, blue.
    pub const B: &str = "B";
    /// Variance of the pixel mean, red.
    pub const VARIANCE_R: &str = "variance.R";
    /// Variance of the pixel mean, green.
    pub const VARIANCE_G: &str = "variance.G";
    /// Variance of the pixel mean, blue.
    pub const VARIANCE_B: &str = "variance.B";
    /// Number of finite samples (as f32, exact up to 2^24).
    pub const SAMPLES: &str = "samples";
    /// Number of dropped non-finite samples (as f32, exact up to 2^24).
    pub const NONFINITE: &str = "nonfinite";
}

/// Header attribute names (all of EXR type `string`).
pub mod attributes {
    /// Master seed, decimal `u64`.
    pub const SEED: &str = "voltrace.seed";
    /// Samples per pixel requested, decimal.
    pub const SPP: &str = "voltrace.spp";
    /// Wall-clock rendering time, seconds, decimal.
    pub const RENDER_TIME: &str = "voltrace.render_time_s";
    /// Wall-clock scene setup time (loading, BVH build), seconds, decimal.
    pub const SETUP_TIME: &str = "voltrace.setup_time_s";
    /// voltrace version that wrote the file.
    pub const VERSION: &str = "voltrace.version";
    /// Samples per pixel in the file: the minimum over pixels' tiles (less
    /// than `spp` after a time limit or an interruption).
    pub const SPP_REACHED: &str = "voltrace.spp_reached";
    /// The maximum over tiles (differs from the minimum only after an
    /// interruption inside a pass).
    pub const SPP_REACHED_MAX: &str = "voltrace.spp_reached_max";
    /// `complete`, `time_limit` or `interrupted`.
    pub const STATUS: &str = "voltrace.status";
    /// The time limit, seconds, or `none`.
    pub const TIME_LIMIT: &str = "voltrace.time_limit_s";
    /// Sample indices `A..B` of the render's range.
    pub const SAMPLE_RANGE: &str = "voltrace.sample_range";
    /// The crop window `x0,y0,x1,y1` in image pixels.
    pub const CROP: &str = "voltrace.crop";
    /// The full image's size `width,height`.
    pub const IMAGE_SIZE: &str = "voltrace.image_size";
    /// Pixels whose mean or variance overflowed `f32` (written as infinity).
    pub const F32_OVERFLOW: &str = "voltrace.f32_overflow_pixels";
    /// Total dropped non-finite samples.
    pub const NONFINITE_SAMPLES: &str = "voltrace.nonfinite_samples";
    /// Hash of the built scene (`render::identity`).
    pub const SCENE_HASH: &str = "voltrace.scene_hash";
    /// Build id (`render::identity`).
    pub const BUILD: &str = "voltrace.build";
    /// Every setting that changes the image, in one line (the `Debug` form of
    /// the render settings with `spp`, `seed` and `time_limit_s` cleared,
    /// `render::identity`): distance sampling, MIS, march steps, roulette,
    /// jitter and the rest, which the named attributes do not all cover.
    pub const SETTINGS: &str = "voltrace.settings";
    /// BLAKE3 of the settings lines (`render::identity`).
    pub const SETTINGS_HASH: &str = "voltrace.settings_hash";
    /// The ray marcher's estimate of its own quadrature error
    /// (`integrator::raymarch_error`), on complete whole-image raymarch renders.
    pub const RAYMARCH_ERROR: &str = "voltrace.raymarch_error";
    /// Prefix of the free-form extras: `voltrace.<key>`.
    pub const PREFIX: &str = "voltrace.";
    /// The standard EXR `software` attribute (`voltrace <version>`).
    pub const SOFTWARE: &str = "software";
}

/// What a render records about itself in the EXR header.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderMetadata {
    /// Master seed of the render.
    pub seed: u64,
    /// Samples per pixel requested.
    pub spp: u32,
    /// Rendering wall-clock time, seconds; NaN leaves the attribute out
    /// (`--no-timings`, or unknown as for a merged render).
    pub render_time_s: f64,
    /// Setup wall-clock time (scene load, BVH build), seconds; NaN leaves
    /// the attribute out.
    pub setup_time_s: f64,
    /// voltrace version, e.g. `env!("CARGO_PKG_VERSION")`.
    pub version: String,
    /// Further `(key, value)` pairs (integrator, estimators, scene file, ...),
    /// written as `voltrace.<key>` text attributes. Keys must be non-empty and
    /// must not collide with the fixed attributes.
    pub extra: Vec<(String, String)>,
}

impl RenderMetadata {
    /// All attributes as `(name, value)`, in a fixed order: the five fixed
    /// ones (a NaN time left out), then the extras in their given order.
    pub fn attributes(&self) -> Vec<(String, String)> {
        let mut v = vec![
            (attributes::SEED.to_string(), self.seed.to_string()),
            (attributes::SPP.to_string(), self.spp.to_string()),
        ];
        for (k, t) in [
            (attributes::RENDER_TIME, self.render_time_s),
            (attributes::SETUP_TIME, self.setup_time_s),
        ] {
            if !t.is_nan() {
                v.push((k.to_string(), t.to_string()));
            }
        }
        v.push((attributes::VERSION.to_string(), self.version.clone()));
        v.extend(
            self.extra
                .iter()
                .map(|(k, val)| (format!("{}{k}", attributes::PREFIX), val.clone())),
        );
        v
    }
}

/// The PNG preview path next to an EXR: same directory and stem, extension
/// `.png` (`out/render.exr` -> `out/render.png`).
pub fn preview_path(exr: &Path) -> PathBuf {
    exr.with_extension("png")
}

/// EXR text is Latin-1: characters outside it are replaced by `?`.
fn text(s: &str) -> Text {
    let latin1: String = s
        .chars()
        .map(|c| if (c as u32) < 256 { c } else { '?' })
        .collect();
    Text::new_or_none(&latin1).unwrap_or_else(|| Text::from("?"))
}

fn file_error(path: &Path, message: impl Into<String>) -> Error {
    Error::File {
        file: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes `bytes` to `path` atomically (see the module docs).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically with `fill`, which writes the contents to a
/// buffered temporary file in the same folder (see the module docs).
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), Error> {
    stage_with(path, fill)?.commit()
}

/// A file written in full to its temporary name and flushed to disk
/// ([`stage_with`]), not yet renamed over its destination: [`Staged::commit`]
/// renames it; dropped uncommitted, the temporary file is removed. Staging
/// every file of an output before committing any lets a failed write (a
/// full disk, a size limit) leave all of them as they were (hostile round
/// 14a F2: the new preview replaced the old one before the EXR's write
/// failed).
#[must_use = "a staged file is removed unless committed"]
pub struct Staged {
    tmp: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl Staged {
    /// Renames the temporary file over the destination (the file a
    /// symbolic link at the output path points to: [`stage_with`]).
    pub fn commit(mut self) -> Result<(), Error> {
        self.committed = true;
        let mut live = live_temporaries();
        let renamed = std::fs::rename(&self.tmp, &self.path);
        if renamed.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        live.retain(|t| *t != self.tmp);
        renamed.map_err(|source| Error::Io {
            path: self.path.clone(),
            source,
        })
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            remove_temporary(&self.tmp);
        }
    }
}

/// The temporary files of staged writes that exist now: each is added when
/// it is created and taken out when it is renamed or removed, all under this
/// lock, so that [`abandon_staged_writes`] sees every one (hostile round 14a
/// F4: a second SIGINT during the checkpoint's write ended the process at
/// once and left `.NAME.tmp-PID`, 25 files and 65 MB in 61 runs).
static LIVE_TEMPORARIES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn live_temporaries() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    // The list stays valid whatever a panicking holder was doing.
    LIVE_TEMPORARIES
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn remove_temporary(tmp: &Path) {
    let mut live = live_temporaries();
    let _ = std::fs::remove_file(tmp);
    live.retain(|t| t != tmp);
}

/// Ends the process with `status` after removing the temporary file of
/// every staged write in flight, for a signal that must end the process
/// (`app::signals`). The lock on the list is held to the end, so no write
/// creates or renames a file meanwhile: every destination is either its old
/// file or its complete new one, and no temporary file is left.
pub fn abandon_staged_writes(status: i32) -> ! {
    let live = live_temporaries();
    for t in live.iter() {
        let _ = std::fs::remove_file(t);
    }
    std::process::exit(status)
}

/// The file that writing `path` replaces: `path` itself, or, if it is a
/// symbolic link, the file at the end of its chain of links (relative links
/// resolved against their own folder), as any program that opens the path
/// for writing does: the link stays (hostile round 14a F6: the render
/// replaced a link `out.exr` by a regular file). A dangling link's target
/// is created if its folder exists; a chain of more than 40 links is an
/// error.
pub fn write_target(path: &Path) -> Result<PathBuf, Error> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p).map_err(|source| Error::Io {
                    path: p.clone(),
                    source,
                })?;
                p = parent_dir(&p).join(link);
            }
            _ => return Ok(p),
        }
    }
    Err(file_error(
        path,
        "more than 40 symbolic links in a chain (a loop?)",
    ))
}

/// Writes the contents of `path` with `fill` to the temporary file
/// `.<name>.tmp-<pid>` in its folder and flushes it to disk; the result is
/// renamed into place by [`Staged::commit`]. If `path` is a symbolic link,
/// the file it points to is written ([`write_target`]): the temporary file
/// is made in the target's folder and renamed over the target.
pub fn stage_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<Staged, Error> {
    let target = write_target(path)?;
    let name = target
        .file_name()
        .ok_or_else(|| file_error(path, "not a file path"))?;
    let dir = parent_dir(&target);
    if !dir.is_dir() {
        let via = if target != path {
            format!(" (the symbolic link points to {})", target.display())
        } else {
            String::new()
        };
        return Err(file_error(
            path,
            format!("output directory {} does not exist{via}", dir.display()),
        ));
    }
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        // Readable too: a writer may read back what it wrote (the EXR
        // header, to sort its attributes). Created under the lock of the
        // list of temporaries, so that a signal's exit removes it.
        let file = {
            let mut live = live_temporaries();
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(true)
                .open(&tmp)?;
            live.push(tmp.clone());
            file
        };
        let mut f = BufWriter::with_capacity(1 << 20, file);
        fill(&mut f)?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()
    })();
    match result {
        Ok(()) => Ok(Staged {
            tmp,
            path: target,
            committed: false,
        }),
        Err(source) => {
            remove_temporary(&tmp);
            Err(Error::Io {
                path: path.to_path_buf(),
                source,
            })
        }
    }
}

/// The folder a file path lives in (`.` for a bare name).
pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks, without creating anything, that `path` could be written: its
/// folder exists, is a folder and is writable by this process (`access(2)`
/// with `W_OK | X_OK` on Unix, which also reports read-only file systems;
/// elsewhere the read-only flag), and `path` is not itself a folder.
/// `what` names the file in the message (e.g. `--out`).
pub fn check_output_dir(path: &Path, what: &str) -> Result<(), Error> {
    let fail = |m: String| file_error(path, format!("{what}: {m}"));
    if path.file_name().is_none() {
        return Err(fail("not a file path".into()));
    }
    if path.is_dir() {
        return Err(fail("is a folder".into()));
    }
    // A symbolic link is written through: its target's folder is the one
    // that must exist and be writable.
    let target = write_target(path)?;
    let via = if target != path {
        format!(" (the symbolic link points to {})", target.display())
    } else {
        String::new()
    };
    let dir = parent_dir(&target);
    match std::fs::metadata(&dir) {
        Err(_) => {
            return Err(fail(format!(
                "output folder {} does not exist{via}",
                dir.display()
            )));
        }
        Ok(m) if !m.is_dir() => {
            return Err(fail(format!("{} is not a folder", dir.display())));
        }
        Ok(_) => {}
    }
    if !dir_writable(&dir) {
        return Err(fail(format!(
            "output folder {} is not writable{via}",
            dir.display()
        )));
    }
    check_replaceable(path).map_err(fail)
}

/// An existing file at an `.exr` or `.png` output path must be an image of
/// that format (or empty) to be replaced: a scene file named `scene.exr`,
/// or a mesh given as the output, is refused (hostile round 14a F3: the
/// default output overwrote a scene named `scene.exr`, `--out
/// meshes/cube.png` the scene's own OBJ). Part files and checkpoints have
/// their own guard (by header).
fn check_replaceable(path: &Path) -> Result<(), String> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let (magic, format): (&[u8], &str) = match ext.as_deref() {
        Some("exr") => (&[0x76, 0x2f, 0x31, 0x01], "an OpenEXR image"),
        Some("png") => (b"\x89PNG\r\n\x1a\n", "a PNG image"),
        _ => return Ok(()),
    };
    if !path.is_file() {
        return Ok(());
    }
    let mut head = Vec::with_capacity(magic.len());
    let read = File::open(path).and_then(|f| f.take(magic.len() as u64).read_to_end(&mut head));
    match read {
        Ok(0) => Ok(()),
        Ok(_) if head == magic => Ok(()),
        _ => Err(format!(
            "the file exists and is not {format}: refusing to overwrite it (name another file)"
        )),
    }
}

#[cfg(unix)]
fn dir_writable(dir: &Path) -> bool {
    use rustix::fs::{Access, access};
    access(dir, Access::WRITE_OK | Access::EXEC_OK).is_ok()
}

#[cfg(not(unix))]
fn dir_writable(dir: &Path) -> bool {
    std::fs::metadata(dir).is_ok_and(|m| !m.permissions().readonly())
}

/// What a render's output path asks for, by its extension (case-insensitive).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// `.exr`: the EXR (statistics) plus an sRGB PNG preview at `preview`
    /// (the same path with extension `.png`).
    Exr {
        /// The preview's path.
        preview: PathBuf,
    },
    /// `.png`: only the 8-bit sRGB preview (no statistics).
    Png,
    /// `.npz`: a part file (`render::part`): the exact statistics, to be
    /// merged or resumed.
    Part,
}

/// A checked output path and its kind.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutputPlan {
    /// The main file.
    pub path: PathBuf,
    /// What is written.
    pub kind: OutputKind,
}

impl OutputPlan {
    /// Chooses the format by extension: `.exr`, `.png` or `.npz`; any other
    /// (or none) is an error naming the path. Never two files at one path.
    pub fn new(path: &Path) -> Result<Self, Error> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let kind = match ext.as_deref() {
            Some("exr") => OutputKind::Exr {
                preview: preview_path(path),
            },
            Some("png") => OutputKind::Png,
            Some("npz") => OutputKind::Part,
            _ => {
                return Err(file_error(
                    path,
                    "--out: unknown output format: use .exr (statistics, with a .png \
                     preview beside it), .png (the preview only) or .npz (a part file to \
                     merge or resume)",
                ));
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            kind,
        })
    }

    /// Every file this plan writes.
    pub fn files(&self) -> Vec<PathBuf> {
        match &self.kind {
            OutputKind::Exr { preview } => vec![self.path.clone(), preview.clone()],
            _ => vec![self.path.clone()],
        }
    }

    /// The same plan for the image so far of an interrupted run:
    /// `NAME.partial.EXT` (and `NAME.partial.png` for an EXR), which cannot
    /// be mistaken for the finished render.
    pub fn partial(&self) -> Self {
        let stem = self
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let ext = self
            .path
            .extension()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let path = self.path.with_file_name(format!("{stem}.partial.{ext}"));
        let kind = match self.kind {
            OutputKind::Exr { .. } => OutputKind::Exr {
                preview: preview_path(&path),
            },
            ref k => k.clone(),
        };
        Self { path, kind }
    }
}

/// Encodes the image as EXR bytes (see [`write_exr`]; the same bytes).
pub fn encode_exr(image: &Image, meta: &RenderMetadata) -> Result<Vec<u8>, String> {
    check_exr_input(image, meta)?;
    let mut buf = Cursor::new(Vec::new());
    write_exr_unsorted(image, meta, &mut buf)
        .and_then(|(start, end)| sort_header_attributes_in(&mut buf, start, end))
        .map_err(|e| format!("EXR encoding failed: {e}"))?;
    Ok(buf.into_inner())
}

/// Refuses what [`write_exr_unsorted`] cannot write: an inconsistent or empty
/// image, or metadata extras that are empty, duplicated, reserved or too
/// long.
fn check_exr_input(image: &Image, meta: &RenderMetadata) -> Result<(), String> {
    image.check()?;
    if image.is_empty() {
        return Err(format!(
            "image {}x{} has no pixels",
            image.width, image.height
        ));
    }
    let fixed = [
        attributes::SEED,
        attributes::SPP,
        attributes::RENDER_TIME,
        attributes::SETUP_TIME,
        attributes::VERSION,
    ];
    let mut seen = std::collections::HashSet::new();
    for (k, _) in &meta.extra {
        let full = format!("{}{k}", attributes::PREFIX);
        if k.is_empty() || fixed.contains(&full.as_str()) || !seen.insert(k.clone()) {
            return Err(format!(
                "metadata extra key '{k}' is empty, duplicated or reserved"
            ));
        }
        if full.len() > 255 {
            return Err(format!("metadata extra key '{k}' is longer than 246 bytes"));
        }
    }
    Ok(())
}

/// Writes a checked image ([`check_exr_input`]) as EXR at `w`'s position,
/// its header's attributes in the exr crate's order (put in name order
/// afterwards by [`sort_header_attributes_in`]); returns where it starts and
/// ends.
///
/// The exr crate pulls the pixels block by block from a closure over the
/// image, so nothing of the image's size is allocated here (an earlier
/// version copied the eight channels out first, 32 bytes per pixel, and
/// encoded into memory, another 10-30): written to a file, the EXR costs
/// the blocks in flight.
fn write_exr_unsorted<W: Write + Seek>(
    image: &Image,
    meta: &RenderMetadata,
    w: &mut W,
) -> std::io::Result<(u64, u64)> {
    let size = (image.width as usize, image.height as usize);
    let width = image.width as usize;
    let pixels = x::SpecificChannels::build()
        .with_channel(channels::R)
        .with_channel(channels::G)
        .with_channel(channels::B)
        .with_channel(channels::VARIANCE_R)
        .with_channel(channels::VARIANCE_G)
        .with_channel(channels::VARIANCE_B)
        .with_channel(channels::SAMPLES)
        .with_channel(channels::NONFINITE)
        .with_pixel_fn(|p: x::Vec2<usize>| {
            let i = p.y() * width + p.x();
            let (m, v) = (image.mean[i], image.variance[i]);
            (
                m[0],
                m[1],
                m[2],
                v[0],
                v[1],
                v[2],
                image.samples[i] as f32,
                image.nonfinite[i] as f32,
            )
        });
    let mut attrs = LayerAttributes {
        software_name: Some(text(&format!("voltrace {}", meta.version))),
        ..LayerAttributes::default()
    };
    for (k, v) in meta.attributes() {
        attrs.other.insert(text(&k), AttributeValue::Text(text(&v)));
    }
    // Tiles of 64x64 pixels, ZIP compressed, written in increasing order:
    // with the exr crate's default (unspecified order) its parallel
    // compressor writes blocks as they finish, and the file's bytes change
    // from run to run.
    let encoding = Encoding {
        compression: x::Compression::ZIP16,
        line_order: x::LineOrder::Increasing,
        ..Encoding::FAST_LOSSLESS
    };
    let layer = Layer::new(size, attrs, encoding, pixels);
    let start = w.stream_position()?;
    x::Image::from_layer(layer)
        .write()
        .to_buffered(&mut *w)
        .map_err(|e| match e {
            x::Error::Io(e) => e,
            e => std::io::Error::other(e.to_string()),
        })?;
    let end = w.stream_position()?;
    Ok((start, end))
}

/// [`sort_header_attributes`] on the EXR file written at `start..end` of
/// `w`, leaving `w` at `end`.
fn sort_header_attributes_in<W: Read + Write + Seek>(
    w: &mut W,
    start: u64,
    end: u64,
) -> std::io::Result<()> {
    // The header is a few kilobytes; read more only if it is longer.
    let mut len = (64 << 10).min(end - start);
    loop {
        let mut head = vec![0u8; len as usize];
        w.seek(SeekFrom::Start(start))?;
        w.read_exact(&mut head)?;
        match sort_header_attributes(&mut head) {
            Ok(()) => {
                w.seek(SeekFrom::Start(start))?;
                w.write_all(&head)?;
                w.seek(SeekFrom::Start(end))?;
                return Ok(());
            }
            Err(_) if len < end - start => len = (2 * len).min(end - start),
            Err(m) => return Err(std::io::Error::other(m)),
        }
    }
}

/// Puts the attributes of a single-part EXR header in name order, in place.
///
/// The exr crate keeps custom attributes in a `HashMap`, so it writes them in
/// an order that changes from run to run. Reordering the attribute records
/// keeps the header's length, so the offset table and the pixel data after it
/// stay valid; the result is a byte-for-byte reproducible file. Layout (OpenEXR
/// file layout document): magic (4 bytes), version (4 bytes), then attributes
/// `name\0 type\0 size:i32 value[size]` until a lone `\0`.
fn sort_header_attributes(bytes: &mut [u8]) -> Result<(), String> {
    const MULTIPART: u32 = 0x1000;
    let bad = || "EXR encoding produced a malformed header".to_string();
    if bytes.len() < 8 {
        return Err(bad());
    }
    let version = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if version & MULTIPART != 0 {
        return Ok(());
    }
    let cstr_end = |from: usize| bytes[from..].iter().position(|&b| b == 0).map(|i| from + i);
    let mut records: Vec<(Vec<u8>, Vec<u8>)> = Vec::new();
    let mut pos = 8;
    loop {
        let name_end = cstr_end(pos).ok_or_else(bad)?;
        if name_end == pos {
            break;
        }
        let type_end = cstr_end(name_end + 1).ok_or_else(bad)?;
        let size_at = type_end + 1;
        let size_bytes: [u8; 4] = bytes
            .get(size_at..size_at + 4)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(bad)?;
        let size = i32::from_le_bytes(size_bytes);
        let end = size_at + 4 + usize::try_from(size).map_err(|_| bad())?;
        if end > bytes.len() {
            return Err(bad());
        }
        records.push((bytes[pos..name_end].to_vec(), bytes[pos..end].to_vec()));
        pos = end;
    }
    records.sort();
    let mut at = 8;
    for (_, rec) in &records {
        bytes[at..at + rec.len()].copy_from_slice(rec);
        at += rec.len();
    }
    debug_assert_eq!(at, pos);
    Ok(())
}

/// Writes the render output EXR: channels `R`, `G`, `B` (mean radiance),
/// `variance.R/G/B` (variance of the pixel mean), `samples` and `nonfinite`
/// (counts as f32), all 32-bit float, ZIP compressed (lossless); header
/// attributes from `meta` (see [`attributes`]). Atomic: on any error an
/// existing file at `path` is left untouched.
pub fn write_exr(path: &Path, image: &Image, meta: &RenderMetadata) -> Result<(), Error> {
    stage_exr(path, image, meta)?.commit()
}

/// [`write_exr`] up to the rename ([`Staged`]).
pub fn stage_exr(path: &Path, image: &Image, meta: &RenderMetadata) -> Result<Staged, Error> {
    check_exr_input(image, meta).map_err(|m| file_error(path, m))?;
    stage_with(path, |w| {
        let (start, end) = write_exr_unsorted(image, meta, w)?;
        w.flush()?;
        sort_header_attributes_in(w.get_mut(), start, end)
    })
}

/// Whether a header (as [`read_exr`] returns it) is a `raymarch` render's:
/// deterministic, its `variance` layer the spread of its sub-pixel values
/// rather than noise of its mean.
pub fn is_ray_marched(attrs: &[(String, String)]) -> bool {
    attrs
        .iter()
        .any(|(k, v)| k == "voltrace.integrator" && v == "raymarch")
}

/// Reads an EXR written by [`write_exr`], or any scan-line or tiled EXR whose
/// first layer has `R`, `G` and `B` channels (any sample type; other channels
/// ignored). Channels that are absent read as zeros (`variance.*`, `samples`,
/// `nonfinite`). Returns the image and the header's text attributes plus
/// `software` (sorted by name).
pub fn read_exr(path: &Path) -> Result<(Image, Vec<(String, String)>), Error> {
    check_exr_size(path)?;
    let exr_image = x::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| match e {
            x::Error::Io(source) => Error::Io {
                path: path.to_path_buf(),
                source,
            },
            e => file_error(path, format!("invalid EXR file: {e}")),
        })?;
    let layer = &exr_image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let n = w * h;
    let find = |name: &str| -> Option<Vec<f32>> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.eq(name))
            .map(|c| c.sample_data.values_as_f32().collect())
    };
    let need = |name: &str| {
        find(name).ok_or_else(|| file_error(path, format!("EXR has no '{name}' channel")))
    };
    let (r, g, b) = (need(channels::R)?, need(channels::G)?, need(channels::B)?);
    // A variance layer is all three channels or none: a missing one read
    // as 0 made the pixel's error bar that of the other two (hostile round
    // 15 F08: "uses both variance layers" without variance.G).
    let variance = [
        channels::VARIANCE_R,
        channels::VARIANCE_G,
        channels::VARIANCE_B,
    ];
    let has = |name: &str| layer.channel_data.list.iter().any(|c| c.name.eq(name));
    if variance.iter().any(|c| has(c))
        && let Some(missing) = variance.iter().find(|c| !has(c))
    {
        return Err(file_error(
            path,
            format!("EXR has a variance layer without its '{missing}' channel"),
        ));
    }
    let zeros = || vec![0.0f32; n];
    let vr = find(channels::VARIANCE_R).unwrap_or_else(zeros);
    let vg = find(channels::VARIANCE_G).unwrap_or_else(zeros);
    let vb = find(channels::VARIANCE_B).unwrap_or_else(zeros);
    // A variance is >= 0 (+inf where a render's values overflowed f32); a
    // negative or NaN one would pass into z-scores and error bars as a
    // number (it read as a tighter or NaN error bar before).
    for (name, v) in [
        (channels::VARIANCE_R, &vr),
        (channels::VARIANCE_G, &vg),
        (channels::VARIANCE_B, &vb),
    ] {
        if let Some(i) = v.iter().position(|x| x.is_nan() || *x < 0.0) {
            return Err(file_error(
                path,
                format!(
                    "channel '{name}' at pixel ({}, {}) is {}: a variance must be >= 0",
                    i % w,
                    i / w,
                    v[i]
                ),
            ));
        }
    }
    // Counts are whole numbers >= 0 (`as u32` would turn -3 or NaN into 0
    // and 2.5 into 2 without a word).
    let count = |name: &str| -> Result<Vec<u32>, Error> {
        let Some(v) = find(name) else {
            return Ok(vec![0; n]);
        };
        match v
            .iter()
            .position(|x| !(*x >= 0.0 && x.fract() == 0.0 && *x <= u32::MAX as f32))
        {
            Some(i) => Err(file_error(
                path,
                format!(
                    "channel '{name}' at pixel ({}, {}) is {}: a count must be a whole number \
                     >= 0",
                    i % w,
                    i / w,
                    v[i]
                ),
            )),
            None => Ok(v.into_iter().map(|x| x as u32).collect()),
        }
    };
    let image = Image {
        width: w as u32,
        height: h as u32,
        mean: (0..n).map(|i| [r[i], g[i], b[i]]).collect(),
        variance: (0..n).map(|i| [vr[i], vg[i], vb[i]]).collect(),
        samples: count(channels::SAMPLES)?,
        nonfinite: count(channels::NONFINITE)?,
    };
    image.check().map_err(|m| file_error(path, m))?;
    let mut attrs = BTreeMap::new();
    let all = exr_image
        .attributes
        .other
        .iter()
        .chain(layer.attributes.other.iter());
    for (k, v) in all {
        if let AttributeValue::Text(t) = v {
            attrs.insert(k.to_string(), t.to_string());
        }
    }
    if let Some(s) = &layer.attributes.software_name {
        attrs.insert(attributes::SOFTWARE.to_string(), s.to_string());
    }
    Ok((image, attrs.into_iter().collect()))
}

/// Refuses an EXR whose header asks for more pixels than a render can have
/// ([`crate::scene::limits::MAX_PIXELS`]) before its pixels are read: the
/// exr crate allocates the whole image up front, so a damaged header of a
/// 33 MB file claiming 131072 x 131072 pixels aborted the process on a
/// 64 GiB allocation.
fn check_exr_size(path: &Path) -> Result<(), Error> {
    let max = crate::scene::limits::MAX_PIXELS;
    let meta = x::MetaData::read_from_file(path, false).map_err(|e| match e {
        x::Error::Io(source) => Error::Io {
            path: path.to_path_buf(),
            source,
        },
        e => file_error(path, format!("invalid EXR file: {e}")),
    })?;
    for h in meta.headers.iter() {
        let pixels = h.layer_size.0 as u64 * h.layer_size.1 as u64;
        let channels = h.channels.list.len() as u64;
        if pixels > max || pixels.saturating_mul(channels) > 16 * max {
            return Err(file_error(
                path,
                format!(
                    "the EXR header asks for {} x {} pixels with {channels} channels; at most \
                     {max} pixels and 16 channels are read",
                    h.layer_size.0, h.layer_size.1
                ),
            ));
        }
    }
    Ok(())
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
#[inline]
pub fn srgb_encode(linear: f32) -> f32 {
    if linear <= 0.003_130_8 {
        12.92 * linear
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

/// One linear value to an 8-bit sRGB code: scaled by `scale`, clamped to
/// [0, 1] (NaN -> 0, +Inf -> 255), encoded, rounded.
#[inline]
pub fn to_srgb8(linear: f32, scale: f32) -> u8 {
    let v = linear * scale;
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    (srgb_encode(v) * 255.0 + 0.5) as u8
}

/// Encodes `rgb`, 8-bit RGB rows of `width` x `height` pixels, as a PNG
/// (the phase and study plots).
pub fn encode_rgb8_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let fail = |e: png::EncodingError| format!("PNG encoding failed: {e}");
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(fail)?;
        w.write_image_data(rgb).map_err(fail)?;
        w.finish().map_err(fail)?;
    }
    Ok(out)
}

/// Encodes the mean as an 8-bit sRGB PNG (see [`write_png_preview`]).
pub fn encode_png(image: &Image, exposure: f32) -> Result<Vec<u8>, String> {
    image.check()?;
    if image.is_empty() {
        return Err(format!(
            "image {}x{} has no pixels",
            image.width, image.height
        ));
    }
    if !exposure.is_finite() {
        return Err(format!("exposure = {exposure}: must be finite"));
    }
    let scale = exposure.exp2();
    let data: Vec<u8> = image
        .mean
        .iter()
        .flat_map(|p| p.map(|c| to_srgb8(c, scale)))
        .collect();
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, image.width, image.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut w = enc
            .write_header()
            .map_err(|e| format!("PNG encoding failed: {e}"))?;
        w.write_image_data(&data)
            .map_err(|e| format!("PNG encoding failed: {e}"))?;
        w.finish()
            .map_err(|e| format!("PNG encoding failed: {e}"))?;
    }
    Ok(out)
}

/// Writes an 8-bit sRGB PNG preview of the mean radiance: each linear value
/// is multiplied by `2^exposure` (exposure in stops), clamped to [0, 1]
/// (NaN -> black), sRGB encoded and rounded. Atomic like [`write_exr`].
pub fn write_png_preview(path: &Path, image: &Image, exposure: f32) -> Result<(), Error> {
    stage_png_preview(path, image, exposure)?.commit()
}

/// [`write_png_preview`] up to the rename ([`Staged`]).
pub fn stage_png_preview(path: &Path, image: &Image, exposure: f32) -> Result<Staged, Error> {
    let bytes = encode_png(image, exposure).map_err(|m| file_error(path, m))?;
    stage_with(path, |w| w.write_all(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_codes() {
        assert_eq!(to_srgb8(0.0, 1.0), 0);
        assert_eq!(to_srgb8(1.0, 1.0), 255);
        assert_eq!(to_srgb8(f32::NAN, 1.0), 0);
        assert_eq!(to_srgb8(f32::INFINITY, 1.0), 255);
        assert_eq!(to_srgb8(-3.0, 1.0), 0);
        // 18% grey encodes to about 118.
        assert_eq!(to_srgb8(0.18, 1.0), 118);
        assert_eq!(to_srgb8(0.09, 2.0), 118);
    }

    #[test]
    fn preview_path_swaps_extension() {
        assert_eq!(
            preview_path(Path::new("out/a.b.exr")),
            PathBuf::from("out/a.b.png")
        );
        assert_eq!(preview_path(Path::new("x")), PathBuf::from("x.png"));
    }

    #[test]
    fn reserved_or_duplicate_extra_keys_are_rejected() {
        let im = Image::new(1, 1);
        let mut m = RenderMetadata::default();
        m.extra.push(("seed".into(), "1".into()));
        assert!(encode_exr(&im, &m).is_err());
        m.extra = vec![("a".into(), "1".into()), ("a".into(), "2".into())];
        assert!(encode_exr(&im, &m).is_err());
    }
}
