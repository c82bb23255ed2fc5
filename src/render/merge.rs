//! Merging parts: sample ranges and crop windows of one render, given in any
//! order, into the full render.
//!
//! Before any statistics are read, every part's `meta.json` and per-tile
//! progress are checked: the same scene, settings, seed and build
//! ([`super::identity`]), the same image size, spp and preview exposure,
//! and together exactly the sample indices `[0, spp)` for every pixel, once
//! (no overlap, nothing missing). The statistics are then added pixel by pixel; the binned sums
//! make the result independent of the order and bitwise equal to the render
//! done in one go.

use std::path::{Path, PathBuf};

use super::part::{self, Info, Meta};
use super::{Job, RenderState};
use crate::error::Error;
use crate::film::Rect;
use crate::integrator::raymarch_error::Companion;

/// The merged render.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The full render's state (complete).
    pub state: RenderState,
    /// What the parts recorded about the render.
    pub info: Info,
    /// Parts without the ray marcher's coarse companion, when the render
    /// asked for its estimate (`raymarch` with `raymarch.error_estimate`):
    /// parts of a build before 2026-12-25, or interrupted parts whose
    /// samples another part finishes. The merged state then has no
    /// companion (and the merged image no `voltrace.raymarch_error`).
    pub lacking_companion: Vec<PathBuf>,
}

/// One part's coverage: its file, its window, its range start, its tiling
/// and samples done per tile.
struct Coverage<'a> {
    path: &'a Path,
    crop: Rect,
    start: u32,
    tile: u32,
    tiles_x: u32,
    tile_done: Vec<u32>,
}

impl Coverage<'_> {
    /// The sample interval of pixel `(x, y)` (inside the crop).
    fn interval(&self, x: u32, y: u32) -> (u32, u32) {
        let t = ((y - self.crop.y0) / self.tile * self.tiles_x + (x - self.crop.x0) / self.tile)
            as usize;
        (self.start, self.start + self.tile_done[t])
    }
}

fn name(p: &Path) -> String {
    p.display().to_string()
}

fn usage(message: String) -> Error {
    Error::Usage(message)
}

/// Checks that the parts are of one render and cover it exactly; returns
/// their metas.
fn plan<'a>(paths: &'a [PathBuf]) -> Result<(Vec<Meta>, Vec<Coverage<'a>>), Error> {
    if paths.is_empty() {
        return Err(usage("merge: give at least one part file".into()));
    }
    let mut metas = Vec::new();
    let mut cover = Vec::new();
    for p in paths {
        let (meta, tile_done) = part::read_header(p)?;
        let job = meta.job().map_err(|m| Error::File {
            file: p.clone(),
            message: m,
        })?;
        cover.push(Coverage {
            path: p,
            crop: job.crop,
            start: job.samples.start,
            tile: meta.tile,
            tiles_x: job.crop.width().div_ceil(meta.tile),
            tile_done,
        });
        metas.push(meta);
    }
    let first = &metas[0];
    for (m, p) in metas.iter().zip(paths).skip(1) {
        if let Some(d) = first
            .identity
            .differences(&m.identity, &name(&paths[0]), &name(p))
        {
            return Err(usage(format!(
                "merge: {} and {} are not parts of the same render: {d}",
                name(&paths[0]),
                name(p)
            )));
        }
        if (m.width, m.height, m.spp) != (first.width, first.height, first.spp) {
            return Err(usage(format!(
                "merge: {} is part of a {}x{} render at {} samples per pixel, {} of a {}x{} \
                 render at {}",
                name(p),
                m.width,
                m.height,
                m.spp,
                name(&paths[0]),
                first.width,
                first.height,
                first.spp
            )));
        }
        // Not part of the identity (it changes no statistic), but the merged
        // preview has one exposure: the first part's was used without a
        // word (hostile round 14a F1).
        if m.preview_exposure != first.preview_exposure {
            return Err(usage(format!(
                "merge: {} has render.preview_exposure = {} and {} has {}: the parts of one \
                 render have one preview exposure (render them again with the same value)",
                name(&paths[0]),
                first.preview_exposure,
                name(p),
                m.preview_exposure
            )));
        }
    }
    check_coverage(&cover, first.width, first.height, first.spp).map_err(|e| {
        // Samples in no part are often those an incomplete part has yet to
        // take (a time limit or an interruption): name it, rather than let
        // the message suggest a missing task (hostile round 8).
        let incomplete: Vec<String> = metas
            .iter()
            .zip(paths)
            .filter(|(m, _)| !m.complete)
            .map(|(m, p)| {
                let p = name(p);
                let out = p
                    .strip_suffix(".partial.npz")
                    .map_or(p.clone(), |stem| format!("{stem}.npz"));
                format!(
                    "{p} holds {} of its {} samples per pixel (sample indices {}..{}): finish it \
                     with its render command (the scene {} and the same flags, without \
                     --samples, --shard or --crop) and `--resume {p} --out {out}`, adding \
                     `--time-limit none` if the scene sets a time limit",
                    m.spp_done[0],
                    m.samples[1] - m.samples[0],
                    m.samples[0],
                    m.samples[1],
                    m.scene_file,
                )
            })
            .collect();
        match e {
            Error::Usage(text) if !incomplete.is_empty() && text.contains("in no part") => usage(
                format!("{text}; incomplete parts: {}", incomplete.join("; ")),
            ),
            e => e,
        }
    })?;
    Ok((metas, cover))
}

/// Every pixel must have every sample index `[0, spp)` exactly once.
///
/// The image is cut along every part's crop and tile edges into cells on
/// which every part's sample interval is constant; each cell's intervals,
/// sorted, must tile `[0, spp)`.
fn check_coverage(cover: &[Coverage<'_>], width: u32, height: u32, spp: u32) -> Result<(), Error> {
    let mut xs = vec![0, width];
    let mut ys = vec![0, height];
    for c in cover {
        xs.extend((c.crop.x0..c.crop.x1).step_by(c.tile as usize));
        xs.push(c.crop.x1);
        ys.extend((c.crop.y0..c.crop.y1).step_by(c.tile as usize));
        ys.push(c.crop.y1);
    }
    xs.sort_unstable();
    xs.dedup();
    ys.sort_unstable();
    ys.dedup();
    let mut intervals: Vec<(u32, u32, usize)> = Vec::new();
    // Cells with missing samples: (x0, x1, y0, y1, first missing range).
    let mut missing: Vec<(u32, u32, u32, u32, u32, u32)> = Vec::new();
    for yw in ys.windows(2) {
        for xw in xs.windows(2) {
            let (x, y) = (xw[0], yw[0]);
            let cell = || format!("pixels x {}..{}, y {}..{}", xw[0], xw[1], yw[0], yw[1]);
            intervals.clear();
            for (i, c) in cover.iter().enumerate() {
                if c.crop.contains(x, y) {
                    let (a, b) = c.interval(x, y);
                    if b > a {
                        intervals.push((a, b, i));
                    }
                }
            }
            intervals.sort_unstable();
            let mut next = 0;
            let mut last: Option<usize> = None;
            let mut hole: Option<(u32, u32)> = None;
            for &(a, b, i) in &intervals {
                if a > next {
                    hole.get_or_insert((next, a));
                }
                if a < next {
                    let other = last.map_or(String::new(), |j| name(cover[j].path));
                    // An interrupted run's image so far (NAME.partial.npz)
                    // beside the re-run's finished part: say which to drop.
                    let leftover = last
                        .into_iter()
                        .chain([i])
                        .map(|j| cover[j].path)
                        .find(|p| p.to_string_lossy().ends_with(".partial.npz"))
                        .map_or(String::new(), |p| {
                            format!(
                                "; {} is what an interrupted run had rendered so far: if its \
                                 task was re-run to the end, delete it",
                                name(p)
                            )
                        });
                    return Err(usage(format!(
                        "merge: sample indices {a}..{} of {} are in both {other} and {} \
                         (overlapping parts){leftover}",
                        next.min(b),
                        cell(),
                        name(cover[i].path)
                    )));
                }
                next = b;
                last = Some(i);
            }
            if next < spp {
                hole.get_or_insert((next, spp));
            }
            if let Some((a, b)) = hole {
                missing.push((xw[0], xw[1], yw[0], yw[1], a, b));
            }
        }
    }
    if let Some(&(x0, x1, y0, y1, a, b)) = missing.first() {
        let mut text = format!(
            "merge: sample indices {a}..{b} of pixels x {x0}..{x1}, y {y0}..{y1} are in no part"
        );
        if missing.len() > 1 {
            let (bx0, bx1, by0, by1) = missing
                .iter()
                .fold((u32::MAX, 0, u32::MAX, 0), |(a0, a1, b0, b1), m| {
                    (a0.min(m.0), a1.max(m.1), b0.min(m.2), b1.max(m.3))
                });
            text.push_str(&format!(
                " (and samples of {} more cells: the missing pixels lie in x {bx0}..{bx1}, \
                 y {by0}..{by1})",
                missing.len() - 1
            ));
        }
        return Err(usage(text));
    }
    Ok(())
}

/// Merges the part files `paths` (any order) into the full render. Errors
/// name the files and what is wrong.
pub fn merge(paths: &[PathBuf]) -> Result<Merged, Error> {
    let (metas, cover) = plan(paths)?;
    let first = &metas[0];
    let job = Job::with_size(first.width, first.height, first.spp, None, None).map_err(|m| {
        Error::File {
            file: paths[0].clone(),
            message: m,
        }
    })?;
    let mut state = RenderState::new(job, first.counters.media.len());
    let mut companion = None;
    let mut lacking_companion = Vec::new();
    for c in &cover {
        let p = part::read(c.path)?;
        let crop = p.state.job.crop;
        match &p.state.companion {
            Some(pc) => companion
                .get_or_insert_with(|| Companion::empty(pc.coarse, first.width, first.height))
                .merge_at(pc, crop.x0, crop.y0),
            None => lacking_companion.push(c.path.to_path_buf()),
        }
        for y in 0..crop.height() {
            for x in 0..crop.width() {
                let px = *p.state.film.pixel(x, y);
                state.film.pixel_mut(crop.x0 + x, crop.y0 + y).merge(&px);
            }
        }
        state.counters.merge(&p.state.counters);
    }
    let spp = state.job.range_len();
    state.tile_done.iter_mut().for_each(|d| *d = spp);
    if lacking_companion.is_empty() {
        state.companion = companion;
    } else if !wants_companion(first) {
        lacking_companion.clear();
    }
    Ok(Merged {
        state,
        info: first.info(),
        lacking_companion,
    })
}

/// Whether the parts are of a render that asks for the ray marcher's
/// estimate: the identity's settings lines (`settings_lines`, the pretty
/// `Debug` form) hold the ray marcher's block only for `raymarch`, and its
/// `error_estimate: true,` line when the estimate is on.
fn wants_companion(meta: &Meta) -> bool {
    meta.identity
        .settings
        .iter()
        .any(|l| l.trim() == "error_estimate: true,")
}
