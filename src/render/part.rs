//! Part and checkpoint files: the state of a render in progress, losslessly,
//! as a NumPy `.npz` archive (a zip of `.npy` arrays; Python reads it with
//! `numpy.load`). The format is documented here and in `docs/PARTS.md`.
//!
//! One format serves both uses:
//!
//! - a **part** (`voltrace render --samples A..B`, `--crop`, `--shard`, or
//!   any `--out NAME.npz`): a sample range of a window of the image, to be
//!   merged with others by `voltrace merge`. It holds no wall-clock times, so
//!   re-running the same part gives the same bytes;
//! - a **checkpoint** (`--checkpoint PATH`): the same, plus the render and
//!   setup times so far; `voltrace render --resume PATH` continues it.
//!
//! ## Entries (format version 1)
//!
//! `H x W` is the crop window's size; arrays are C order, little-endian.
//!
//! | entry | type, shape | meaning |
//! |---|---|---|
//! | `meta.json` | UTF-8 JSON (raw entry; `numpy.load` returns its bytes) | [`Meta`] |
//! | `tile_done.npy` | `uint32 [tiles_y, tiles_x]` | samples per pixel done in each tile (of `tile x tile` pixels from the window's corner), counted from `A` |
//! | `bins.npy` | `int64 [H, W, 3, 2, 3]` | per pixel, channel (R, G, B), quantity (sum, sum of squares): the three window bins `top - 2, top - 1, top` of the binned sum ([`crate::film::binned`]) |
//! | `tops.npy` | `uint8 [H, W, 3, 2]` | the window's `top` bin; 255 = empty (no non-zero sample) |
//! | `count.npy` | `uint32 [H, W]` | finite samples |
//! | `nonfinite.npy` | `uint32 [H, W]` | dropped non-finite samples |
//! | `mean.npy` | `float64 [H, W, 3]` | mean radiance (convenience) |
//! | `variance.npy` | `float64 [H, W, 3]` | variance of the mean (convenience) |
//! | `sum.npy` | `float64 [H, W, 3]` | sum of the samples (convenience, rounded) |
//! | `sum_sq.npy` | `float64 [H, W, 3]` | sum of their squares (convenience, rounded) |
//! | `coarse_bins.npy`, `coarse_tops.npy`, `coarse_count.npy`, `coarse_nonfinite.npy` | as `bins`, `tops`, `count`, `nonfinite` | the ray marcher's coarse companion ([`Companion`]) over the window and the whole range: only in complete parts of `raymarch` renders with `raymarch.error_estimate`, when `meta.json` has `raymarch_companion` ([`CompanionMeta`]) |
//!
//! The exact sum of channel `c` of a pixel is
//! `sum_i bins[..., c, 0, i] * 2^(32 (top - 2 + i) - 149)` and of its squares
//! `sum_i bins[..., c, 1, i] * 2^(32 (top - 2 + i) - 298)`; the convenience
//! arrays are these rounded to `float64`, and the mean and variance computed
//! from them as the EXR's are. Only the bins, tops and counts are read back.
//! Every pixel of tile `t` satisfies `count + nonfinite = tile_done[t]`, and
//! every companion pixel `coarse_count + coarse_nonfinite = B - A`. Files
//! without `raymarch_companion` (builds before 2026-12-25) are read with no
//! companion.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::identity::Identity;
use super::npz::{NpzReader, NpzWriter};
use super::{Job, RenderState};
use crate::error::Error;
use crate::estimator::MediumStats;
use crate::film::binned::Quantity;
use crate::film::{Film, Rect};
use crate::integrator::Counters;
use crate::integrator::raymarch_error::{Blind, Coarse, Companion};

/// `meta.json`'s `format`.
pub const FORMAT: &str = "voltrace-part";
/// `meta.json`'s `version`: the format version this build reads and writes.
pub const VERSION: u32 = 1;

/// Part or checkpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// A part: no wall-clock times (reproducible bytes).
    Part,
    /// A checkpoint: with the render and setup times so far.
    Checkpoint,
}

/// Counters of one medium ([`MediumStats`], every field by its own name).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MediumCounters {
    /// The medium's name in the scene.
    pub name: String,
    /// The counters.
    #[serde(flatten)]
    pub stats: MediumStats,
}

/// [`Counters`] as stored: every field of `Counters` by its own name (a
/// counter added there is stored without further code), with the media's
/// counters named.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CounterMeta {
    /// Path-level counters (`media` is stored below, with names).
    #[serde(flatten)]
    pub totals: Counters,
    /// Per medium, in scene order.
    pub media: Vec<MediumCounters>,
}

impl PartialEq for CounterMeta {
    fn eq(&self, other: &Self) -> bool {
        self.counters() == other.counters() && self.names() == other.names()
    }
}

impl CounterMeta {
    /// From counters and the media names.
    pub fn new(c: &Counters, names: &[String]) -> Self {
        let mut totals = c.clone();
        totals.media.clear();
        Self {
            totals,
            media: c
                .media
                .iter()
                .enumerate()
                .map(|(i, m)| MediumCounters {
                    name: names.get(i).cloned().unwrap_or_default(),
                    stats: *m,
                })
                .collect(),
        }
    }

    /// Back to counters.
    pub fn counters(&self) -> Counters {
        let mut c = self.totals.clone();
        c.media = self.media.iter().map(|m| m.stats).collect();
        c
    }

    /// The media names.
    pub fn names(&self) -> Vec<String> {
        self.media.iter().map(|m| m.name.clone()).collect()
    }
}

/// What a render records about itself in `meta.json` besides its state.
#[derive(Clone, Debug, PartialEq)]
pub struct Info {
    /// Part or checkpoint.
    pub kind: Kind,
    /// Scene, settings, seed and build.
    pub identity: Identity,
    /// The scene file as given (for messages).
    pub scene_file: String,
    /// The media names, in scene order.
    pub medium_names: Vec<String>,
    /// Extra EXR header attributes describing the render (`voltrace.<key>`),
    /// written by `voltrace merge` as a direct render would.
    pub header: Vec<(String, String)>,
    /// Exposure of the PNG preview, stops.
    pub preview_exposure: f32,
    /// Setup time of the run that wrote the file (checkpoints only).
    pub setup_time_s: f64,
}

/// `meta.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version, [`VERSION`].
    pub version: u32,
    /// `part` or `checkpoint`.
    pub kind: Kind,
    /// Build, scene hash, settings (hash and lines) and seed.
    pub identity: Identity,
    /// The scene file as given.
    pub scene_file: String,
    /// Image width (the full image), pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Samples per pixel of the full render (sample indices `[0, spp)`).
    pub spp: u32,
    /// The job's sample range `[A, B)`.
    pub samples: [u32; 2],
    /// The crop window `[x0, y0, x1, y1)` in image pixels.
    pub crop: [u32; 4],
    /// Tile edge, pixels (for `tile_done`).
    pub tile: u32,
    /// Samples per pixel done, `[min, max]` over tiles.
    pub spp_done: [u32; 2],
    /// Whether every tile has the whole range.
    pub complete: bool,
    /// Counters of the samples taken.
    pub counters: CounterMeta,
    /// EXR header extras, `[key, value]` pairs.
    pub header: Vec<(String, String)>,
    /// Exposure of the PNG preview, stops.
    pub preview_exposure: f32,
    /// Render wall-clock time so far, seconds (checkpoints only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub render_time_s: Option<f64>,
    /// Setup time of the run that wrote it, seconds (checkpoints only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setup_time_s: Option<f64>,
    /// The ray marcher's coarse companion, when the file holds its arrays
    /// (complete parts of `raymarch` renders with `raymarch.error_estimate`;
    /// absent in files of builds before 2026-12-25).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub raymarch_companion: Option<CompanionMeta>,
}

/// `meta.json`'s `raymarch_companion`: the coarse companion's quadratures
/// (what `voltrace.raymarch_error` names) and the steps it took.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompanionMeta {
    /// Step, scene units (an `f32`, stored widened to `f64` so that it
    /// reads back exactly).
    pub coarse_step: f64,
    /// Environment directions.
    pub coarse_environment_directions: u32,
    /// Area-light points per edge.
    pub coarse_light_points: u32,
    /// Edge-refinement levels.
    pub coarse_edge_levels: u32,
    /// Sub-pixel grid size per axis.
    pub coarse_subpixels: u32,
    /// The estimate's blind spots (`raymarch_error::Blind`), by their
    /// scene-file keys.
    pub blind: Vec<String>,
    /// Steps the companion took along camera rays.
    pub march_steps: u64,
}

impl Meta {
    /// The job described.
    pub fn job(&self) -> Result<Job, String> {
        let [x0, y0, x1, y1] = self.crop;
        Job::with_size(
            self.width,
            self.height,
            self.spp,
            Some(self.samples[0]..self.samples[1]),
            Some(Rect { x0, y0, x1, y1 }),
        )
    }

    /// The stored info.
    pub fn info(&self) -> Info {
        Info {
            kind: self.kind,
            identity: self.identity.clone(),
            scene_file: self.scene_file.clone(),
            medium_names: self.counters.names(),
            header: self.header.clone(),
            preview_exposure: self.preview_exposure,
            setup_time_s: self.setup_time_s.unwrap_or(0.0),
        }
    }
}

/// A part file read back.
#[derive(Clone, Debug)]
pub struct Part {
    /// Its `meta.json`.
    pub meta: Meta,
    /// The render state it holds.
    pub state: RenderState,
}

fn file_error(path: &Path, message: impl Into<String>) -> Error {
    Error::File {
        file: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes `state` as a part or checkpoint file at `path`, atomically (a
/// temporary file in the same folder renamed over it; an existing file is
/// never truncated).
pub fn write(path: &Path, state: &RenderState, info: &Info) -> Result<(), Error> {
    let job = &state.job;
    let meta = Meta {
        format: FORMAT.into(),
        version: VERSION,
        kind: info.kind,
        identity: info.identity.clone(),
        scene_file: info.scene_file.clone(),
        width: job.width,
        height: job.height,
        spp: job.spp,
        samples: [job.samples.start, job.samples.end],
        crop: [job.crop.x0, job.crop.y0, job.crop.x1, job.crop.y1],
        tile: state.film.tile(),
        spp_done: {
            let (a, b) = state.spp_done();
            [a, b]
        },
        complete: state.is_complete(),
        counters: CounterMeta::new(&state.counters, &info.medium_names),
        header: info.header.clone(),
        preview_exposure: info.preview_exposure,
        render_time_s: (info.kind == Kind::Checkpoint).then_some(state.render_time_s),
        setup_time_s: (info.kind == Kind::Checkpoint).then_some(info.setup_time_s),
        raymarch_companion: state.companion.as_ref().map(|c| CompanionMeta {
            coarse_step: c.coarse.step as f64,
            coarse_environment_directions: c.coarse.environment_directions,
            coarse_light_points: c.coarse.light_points,
            coarse_edge_levels: c.coarse.edge_levels,
            coarse_subpixels: c.coarse.subpixels,
            blind: c
                .coarse
                .blind
                .names()
                .iter()
                .map(|k| k.to_string())
                .collect(),
            march_steps: c.march_steps,
        }),
    };
    let json = serde_json::to_vec_pretty(&meta)
        .map_err(|e| file_error(path, format!("cannot encode meta.json: {e}")))?;
    let film = &state.film;
    let (w, h) = (film.width() as usize, film.height() as usize);
    // Row-major mean and variance, developed in parallel.
    let moments: Vec<(glam::DVec3, glam::DVec3)> = (0..film.height())
        .into_par_iter()
        .flat_map_iter(|y| (0..film.width()).map(move |x| film.pixel(x, y).mean_and_variance()))
        .collect();
    let rows = || (0..film.height()).flat_map(|y| (0..film.width()).map(move |x| film.pixel(x, y)));
    crate::output::write_atomic_with(path, |out| {
        let mut z = NpzWriter::new(out);
        z.bytes("meta.json", &json)?;
        z.array::<u32>(
            "tile_done",
            &[film.tiles_y() as usize, film.tiles_x() as usize],
            |push| state.tile_done.iter().for_each(|&d| push(d)),
        )?;
        write_film(&mut z, "", film)?;
        z.array::<f64>("mean", &[h, w, 3], |push| {
            moments
                .iter()
                .for_each(|m| m.0.to_array().into_iter().for_each(&mut *push))
        })?;
        z.array::<f64>("variance", &[h, w, 3], |push| {
            moments
                .iter()
                .for_each(|m| m.1.to_array().into_iter().for_each(&mut *push))
        })?;
        z.array::<f64>("sum", &[h, w, 3], |push| {
            for p in rows() {
                (0..3).for_each(|c| push(p.sum(c).value(Quantity::Sum)));
            }
        })?;
        z.array::<f64>("sum_sq", &[h, w, 3], |push| {
            for p in rows() {
                (0..3).for_each(|c| push(p.sum_of_squares(c).value(Quantity::SumOfSquares)));
            }
        })?;
        if let Some(c) = &state.companion {
            write_film(&mut z, COMPANION_PREFIX, &c.film)?;
        }
        z.finish()?;
        Ok(())
    })
}

/// Prefix of the companion's arrays (`coarse_bins`, ...).
const COMPANION_PREFIX: &str = "coarse_";

/// The exact statistics of `film`, row-major: `{prefix}bins`, `{prefix}tops`,
/// `{prefix}count`, `{prefix}nonfinite`.
fn write_film<W: std::io::Write + std::io::Seek>(
    z: &mut NpzWriter<W>,
    prefix: &str,
    film: &Film,
) -> std::io::Result<()> {
    let (w, h) = (film.width() as usize, film.height() as usize);
    let rows = || (0..film.height()).flat_map(|y| (0..film.width()).map(move |x| film.pixel(x, y)));
    z.array::<i64>(&format!("{prefix}bins"), &[h, w, 3, 2, 3], |push| {
        for p in rows() {
            for s in p.windows() {
                s.bins().into_iter().for_each(&mut *push);
            }
        }
    })?;
    z.array::<u8>(&format!("{prefix}tops"), &[h, w, 3, 2], |push| {
        for p in rows() {
            p.windows().iter().for_each(|s| push(s.raw_top()));
        }
    })?;
    z.array::<u32>(&format!("{prefix}count"), &[h, w], |push| {
        rows().for_each(|p| push(p.count()))
    })?;
    z.array::<u32>(&format!("{prefix}nonfinite"), &[h, w], |push| {
        rows().for_each(|p| push(p.nonfinite()))
    })
}

/// Reads what [`write_film`] wrote into `film` (of the arrays' size).
fn read_film<R: std::io::Read + std::io::Seek>(
    z: &mut NpzReader<R>,
    prefix: &str,
    film: &mut Film,
) -> Result<(), String> {
    let (w, h) = (film.width() as usize, film.height() as usize);
    // The arrays are row-major; the film is tile-major.
    let at = |film: &Film, i: usize| film.offset((i % w) as u32, (i / w) as u32);
    {
        let mut cached = (usize::MAX, 0);
        z.array::<i64>(&format!("{prefix}bins"), &[h, w, 3, 2, 3], |i, v| {
            if cached.0 != i / 18 {
                cached = (i / 18, at(film, i / 18));
            }
            film.pixels_mut_raw()[cached.1].raw_mut().0[(i / 3) % 6][i % 3] = v;
        })?;
    }
    z.array::<u8>(&format!("{prefix}tops"), &[h, w, 3, 2], |i, v| {
        let o = at(film, i / 6);
        film.pixels_mut_raw()[o].raw_mut().1[i % 6] = v;
    })?;
    z.array::<u32>(&format!("{prefix}count"), &[h, w], |i, v| {
        let o = at(film, i);
        *film.pixels_mut_raw()[o].raw_mut().2 = v;
    })?;
    z.array::<u32>(&format!("{prefix}nonfinite"), &[h, w], |i, v| {
        let o = at(film, i);
        *film.pixels_mut_raw()[o].raw_mut().3 = v;
    })
}

fn open(path: &Path) -> Result<NpzReader<BufReader<File>>, Error> {
    let f = File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    NpzReader::new(BufReader::new(f)).map_err(|m| file_error(path, m))
}

fn read_meta_from(
    path: &Path,
    z: &mut NpzReader<BufReader<File>>,
) -> Result<(Meta, Job, Vec<u32>), Error> {
    let fail = |m: String| file_error(path, m);
    let bytes = z
        .bytes("meta.json")
        .map_err(|m| fail(format!("{m} (not a voltrace part or checkpoint file)")))?;
    let value: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| fail(format!("meta.json: {e}")))?;
    let format = value.get("format").and_then(|v| v.as_str()).unwrap_or("");
    let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
    if format != FORMAT {
        return Err(fail(format!(
            "meta.json: format = {format:?}: not a voltrace part or checkpoint file"
        )));
    }
    if version != VERSION as u64 {
        return Err(fail(format!(
            "meta.json: version = {version}: this voltrace reads version {VERSION}"
        )));
    }
    let meta: Meta = serde_json::from_value(value).map_err(|e| fail(format!("meta.json: {e}")))?;
    let job = meta.job().map_err(|m| fail(format!("meta.json: {m}")))?;
    if meta.tile == 0 {
        return Err(fail("meta.json: tile = 0: must be >= 1".into()));
    }
    let probe = Film::with_tile(job.crop.width(), job.crop.height(), meta.tile);
    let mut tile_done = vec![0u32; probe.tile_count()];
    z.array::<u32>(
        "tile_done",
        &[probe.tiles_y() as usize, probe.tiles_x() as usize],
        |i, v| tile_done[i] = v,
    )
    .map_err(fail)?;
    if let Some(t) = tile_done.iter().position(|&d| d > job.range_len()) {
        return Err(fail(format!(
            "tile_done[{t}] = {}: more than the range's {} samples",
            tile_done[t],
            job.range_len()
        )));
    }
    Ok((meta, job, tile_done))
}

/// Reads only `meta.json` and the per-tile progress (cheap: for planning a
/// merge or checking a resume before loading the statistics).
pub fn read_header(path: &Path) -> Result<(Meta, Vec<u32>), Error> {
    let mut z = open(path)?;
    let (meta, _, tile_done) = read_meta_from(path, &mut z)?;
    Ok((meta, tile_done))
}

/// Reads a part or checkpoint file, checking that it is consistent (shapes,
/// windows, counts against the per-tile progress).
pub fn read(path: &Path) -> Result<Part, Error> {
    let fail = |m: String| file_error(path, m);
    let mut z = open(path)?;
    let (meta, job, tile_done) = read_meta_from(path, &mut z)?;
    let mut film = Film::with_tile(job.crop.width(), job.crop.height(), meta.tile);
    read_film(&mut z, "", &mut film).map_err(fail)?;
    for y in 0..film.height() {
        for x in 0..film.width() {
            let p = film.pixel(x, y);
            let expected = tile_done[film.tile_of(x, y)];
            if !p.is_consistent() || p.count() as u64 + p.nonfinite() as u64 != expected as u64 {
                return Err(fail(format!(
                    "pixel ({}, {}) is inconsistent (bins, tops or counts: {} finite + {} \
                     non-finite samples, its tile has {expected})",
                    job.crop.x0 + x,
                    job.crop.y0 + y,
                    p.count(),
                    p.nonfinite()
                )));
            }
        }
    }
    let companion = match &meta.raymarch_companion {
        None => None,
        Some(c) => Some(read_companion(&mut z, &meta, &job, c).map_err(fail)?),
    };
    let state = RenderState {
        counters: meta.counters.counters(),
        render_time_s: meta.render_time_s.unwrap_or(0.0),
        job,
        film,
        tile_done,
        companion,
    };
    Ok(Part { meta, state })
}

/// Reads the companion's arrays of a part whose `meta.json` has
/// `raymarch_companion` `c`, checking that the part is complete and that
/// every companion pixel has the job's whole range.
fn read_companion<R: std::io::Read + std::io::Seek>(
    z: &mut NpzReader<R>,
    meta: &Meta,
    job: &Job,
    c: &CompanionMeta,
) -> Result<Companion, String> {
    if !meta.complete {
        return Err(
            "meta.json: raymarch_companion in an incomplete part (a companion is rendered \
             only for a complete one)"
                .into(),
        );
    }
    let coarse = Coarse {
        step: c.coarse_step as f32,
        environment_directions: c.coarse_environment_directions,
        light_points: c.coarse_light_points,
        edge_levels: c.coarse_edge_levels,
        subpixels: c.coarse_subpixels,
        blind: Blind::from_names(&c.blind)
            .map_err(|k| format!("meta.json: raymarch_companion.blind: unknown key '{k}'"))?,
    };
    let mut film = Film::with_tile(job.crop.width(), job.crop.height(), meta.tile);
    read_film(z, COMPANION_PREFIX, &mut film)?;
    let n = job.range_len() as u64;
    for y in 0..film.height() {
        for x in 0..film.width() {
            let p = film.pixel(x, y);
            if !p.is_consistent() || p.count() as u64 + p.nonfinite() as u64 != n {
                return Err(format!(
                    "companion pixel ({}, {}) is inconsistent (coarse_bins, coarse_tops or \
                     counts: {} finite + {} non-finite samples, the part's range has {n})",
                    job.crop.x0 + x,
                    job.crop.y0 + y,
                    p.count(),
                    p.nonfinite()
                ));
            }
        }
    }
    Ok(Companion {
        coarse,
        film,
        march_steps: c.march_steps,
    })
}

/// The default name of a part file for `job` of the scene whose file stem is
/// `stem`: `STEM[.samples-A-B][.crop-X0-Y0-X1-Y1].npz`.
pub fn default_name(stem: &str, job: &Job) -> PathBuf {
    let mut name = stem.to_string();
    if job.samples != (0..job.spp) {
        name.push_str(&format!(
            ".samples-{}-{}",
            job.samples.start, job.samples.end
        ));
    }
    if !job.is_full_image() {
        let c = job.crop;
        name.push_str(&format!(".crop-{}-{}-{}-{}", c.x0, c.y0, c.x1, c.y1));
    }
    name.push_str(".npz");
    PathBuf::from(name)
}
