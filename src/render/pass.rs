//! The pass loop: moves a [`RenderState`] forward one pass at a time.
//!
//! A pass takes sample indices `[a, b)` of every pixel of the job's window:
//! the tiles run in parallel on the current rayon pool, each task owning a
//! disjoint tile of the film. Between passes the loop checks the time limit
//! and writes periodic checkpoints; before starting each tile it checks the
//! interruption flag, so an interrupted pass leaves some tiles one pass ahead
//! (recorded per tile in [`RenderState::tile_done`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::schedule::{PassSize, Schedule};
use super::{PassReport, Progress, RenderState, sample_pixel};
use crate::error::Result;
use crate::film::{FilmTile, PixelStats, Rect};
use crate::integrator::Counters;
use crate::scene::Scene;

/// Why the loop stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finish {
    /// Every tile has the job's whole sample range.
    Complete,
    /// The time limit was reached at the end of a pass (every pixel has the
    /// same number of samples).
    TimeLimit,
    /// The interruption flag was set; tiles in flight were finished.
    Interrupted,
}

impl Finish {
    /// `complete`, `time_limit` or `interrupted` (as in the EXR header).
    pub fn name(&self) -> &'static str {
        match self {
            Finish::Complete => "complete",
            Finish::TimeLimit => "time_limit",
            Finish::Interrupted => "interrupted",
        }
    }
}

/// A checkpoint writer, called with the state at the end of a pass.
pub type CheckpointFn<'a> = dyn FnMut(&RenderState) -> Result<()> + Send + 'a;

/// What steers a run besides the job.
#[derive(Default)]
pub struct Controls<'a> {
    /// Stop at the end of the pass that reaches this many seconds of this
    /// run (at least one pass runs).
    pub time_limit_s: Option<f64>,
    /// Pass size policy.
    pub pass_size: PassSize,
    /// Set (by a signal handler) to stop after the tiles in flight.
    pub interrupt: Option<&'a AtomicBool>,
    /// Write a checkpoint at the end of the first pass that ends at least this
    /// many seconds after the previous one (or the start).
    pub checkpoint_every_s: Option<f64>,
    /// The checkpoint writer for `checkpoint_every_s`.
    pub checkpoint: Option<&'a mut CheckpointFn<'a>>,
}

/// What one tile task returns.
struct TileRun {
    counters: Counters,
    /// Sum and count of per-channel relative-error estimates of its pixels.
    error: (f64, u64),
    /// Pixel samples taken.
    samples: u64,
}

/// Runs passes until the job's range is done, the time limit is reached or
/// the interrupt flag is set. Adds this run's wall time to
/// `state.render_time_s`. Errors only come from the checkpoint writer.
pub fn run(
    scene: &Scene,
    state: &mut RenderState,
    controls: &mut Controls<'_>,
    progress: &dyn Progress,
) -> Result<Finish> {
    let start = Instant::now();
    let range_len = state.job.range_len();
    progress.start_resumed(state.job.total_samples(), state.samples_done());
    let want_error = progress.wants_error_estimate();
    let mut tile_error = vec![(0.0, 0u64); state.film.tile_count()];
    let mut schedule = Schedule::new(controls.pass_size);
    let mut last_checkpoint = Instant::now();
    let mut passes = 0u32;
    let mut samples_this_run = 0u64;
    let interrupted = |c: &Controls| c.interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
    let result = loop {
        let (done, _) = state.spp_done();
        if done >= range_len {
            break Finish::Complete;
        }
        if interrupted(controls) {
            break Finish::Interrupted;
        }
        let elapsed = start.elapsed().as_secs_f64();
        if let Some(limit) = controls.time_limit_s
            && passes > 0
            && elapsed >= limit
        {
            break Finish::TimeLimit;
        }
        let n = schedule.next(
            range_len - done,
            elapsed,
            controls.time_limit_s.map(|l| l - elapsed),
            controls
                .checkpoint_every_s
                .map(|e| e - last_checkpoint.elapsed().as_secs_f64()),
        );
        // A checkpoint interrupted inside a pass has tiles one pass ahead:
        // the first pass of the resumed run brings every tile at least to
        // the furthest, so that a time limit never stops with unequal
        // counts (hostile round 8: 439 to 511 samples per pixel).
        let target = (done + n).max(state.spp_done().1);
        let t0 = Instant::now();
        let runs = run_pass(
            scene,
            state,
            target,
            controls.interrupt,
            want_error,
            progress,
        );
        let parallel_s = t0.elapsed().as_secs_f64();
        let mut pass_samples = 0;
        for (t, r) in runs.into_iter().enumerate() {
            if let Some(r) = r {
                state.counters.merge(&r.counters);
                tile_error[t] = r.error;
                pass_samples += r.samples;
            }
        }
        samples_this_run += pass_samples;
        passes += 1;
        let elapsed = start.elapsed().as_secs_f64();
        let (done_now, _) = state.spp_done();
        let rel_stderr = if want_error {
            let (s, c) = tile_error
                .iter()
                .fold((0.0, 0u64), |(s, c), &(a, b)| (s + a, c + b));
            (c > 0).then(|| s / c as f64)
        } else {
            None
        };
        let rate = samples_this_run as f64 / elapsed.max(1e-9);
        let left = state.job.total_samples() - state.samples_done();
        let mut eta = (rate > 0.0).then(|| left as f64 / rate);
        if let (Some(e), Some(limit)) = (eta, controls.time_limit_s) {
            eta = Some(e.min((limit - elapsed).max(0.0)));
        }
        progress.pass(&PassReport {
            pass: passes,
            samples: (
                state.job.samples.start + done,
                state.job.samples.start + target,
            ),
            spp_done: done_now,
            spp_target: range_len,
            samples_done: samples_this_run,
            elapsed_s: elapsed,
            samples_per_s: rate,
            rel_stderr,
            eta_s: eta,
        });
        let overhead = t0.elapsed().as_secs_f64() - parallel_s;
        let spp_equivalent = pass_samples as f64 / state.job.crop.area().max(1) as f64;
        schedule.record(n, spp_equivalent, parallel_s, overhead);
        if let (Some(every), Some(write)) =
            (controls.checkpoint_every_s, controls.checkpoint.as_mut())
            && last_checkpoint.elapsed().as_secs_f64() >= every
            && !state.is_complete()
        {
            state.render_time_s += start.elapsed().as_secs_f64();
            let r = write(state);
            state.render_time_s -= start.elapsed().as_secs_f64();
            r?;
            last_checkpoint = Instant::now();
        }
    };
    state.render_time_s += start.elapsed().as_secs_f64();
    progress.finish();
    Ok(result)
}

/// Brings every tile that has fewer to `target` samples per pixel (counted
/// from the range start), skipping tiles not started when the interrupt flag
/// is set. Returns per tile what it did (`None`: nothing).
fn run_pass(
    scene: &Scene,
    state: &mut RenderState,
    target: u32,
    interrupt: Option<&AtomicBool>,
    want_error: bool,
    progress: &dyn Progress,
) -> Vec<Option<TileRun>> {
    let job = &state.job;
    let (x0, y0, a) = (job.crop.x0, job.crop.y0, job.samples.start);
    let n_media = scene.media.len();
    let tiles = state.film.tiles_mut();
    tiles
        .into_par_iter()
        .zip(state.tile_done.par_iter_mut())
        .map(|(tile, done)| {
            if *done >= target || interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return None;
            }
            let FilmTile { rect, pixels, .. } = tile;
            let mut counters = Counters::new(n_media);
            // In chunks of samples with the interrupt flag checked between
            // them (as the tile-at-a-time render does): a pass of the whole
            // range (`--samples-per-pass all` with a checkpoint or a part
            // file) otherwise ran its tiles to the end after a stop signal
            // (hostile round 9: 8.6 s after SIGTERM). A tile stopped inside
            // the pass keeps the samples of its finished chunks, recorded in
            // its count like any tile a pass ahead or behind.
            let mut samples = 0;
            while *done < target {
                if samples > 0 && interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                    break;
                }
                let end = done
                    .saturating_add(super::stream::STOP_CHECK_SAMPLES)
                    .min(target);
                samples += render_tile(
                    scene,
                    rect,
                    pixels,
                    (x0, y0),
                    a + *done..a + end,
                    &mut counters,
                );
                *done = end;
            }
            progress.advance(samples);
            let error = if want_error {
                pixels_error(pixels)
            } else {
                (0.0, 0)
            };
            Some(TileRun {
                counters,
                error,
                samples,
            })
        })
        .collect()
}

/// Adds samples `range` to every pixel of a tile whose film rectangle is
/// `rect`; `origin` is the crop window's corner in the image. Returns the
/// number of pixel samples taken.
pub(super) fn render_tile(
    scene: &Scene,
    rect: Rect,
    pixels: &mut [PixelStats],
    origin: (u32, u32),
    range: std::ops::Range<u32>,
    counters: &mut Counters,
) -> u64 {
    let w = rect.width() as usize;
    for (i, px) in pixels.iter_mut().enumerate() {
        let x = origin.0 + rect.x0 + (i % w) as u32;
        let y = origin.1 + rect.y0 + (i / w) as u32;
        for s in range.clone() {
            px.add(sample_pixel(scene, x, y, s, counters));
        }
    }
    pixels.len() as u64 * range.len() as u64
}

/// Sum and count of the per-channel relative-error estimates of `pixels`.
pub(super) fn pixels_error(pixels: &[PixelStats]) -> (f64, u64) {
    pixels.iter().fold((0.0, 0), |(s, c), p| {
        let (a, b) = p.relative_error_estimate();
        (s + a, c + b as u64)
    })
}
