//! The tile-at-a-time render: each tile takes the job's whole sample range
//! in one task and is developed into the image as soon as it is done, as
//! Mitsuba 3's block-based film does.
//!
//! The pass loop ([`super::pass`]) keeps every pixel's exact statistics
//! ([`PixelStats`], 160 bytes) for the whole window until the end, because a
//! checkpoint, a part file or a time limit needs them between passes. A
//! render that writes an image and needs none of those only has to hold the
//! statistics of the tiles in flight (one tile per worker thread, 40 KiB at
//! 16 x 16 pixels), and the image (32 bytes per pixel). The image is the
//! same bits: a pixel's statistics are exact, order-invariant sums of the
//! same samples, developed by the same function ([`PixelStats::develop`]).
//!
//! The price: an interrupted render has finished tiles and tiles with no
//! samples (0 in the `samples` layer), not an image where every pixel has
//! advanced together. `--samples-per-pass` (or `--checkpoint`) gives that.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::pass::{pixels_error, render_tile};
use super::{Finish, Job, PassReport, Progress, RenderOutput, TILE};
use crate::film::{DevelopedPixel, Image, PixelStats, Rect};
use crate::integrator::Counters;
use crate::scene::Scene;

/// What one tile task hands back: its developed pixels (row-major inside the
/// tile), counters, error estimate and sample count.
struct TileDone {
    rect: Rect,
    pixels: Vec<DevelopedPixel>,
    counters: Counters,
    error: (f64, u64),
    samples: u64,
}

/// Sums over tiles (all integers, so the order of the reduction does not
/// matter, except for the error estimate's `f64` sum, which is only shown).
struct Tally {
    counters: Counters,
    overflow_pixels: u64,
    error: (f64, u64),
    samples: u64,
    /// Tiles rendered.
    done: usize,
    /// Tiles skipped because of the interrupt flag.
    skipped: usize,
}

impl Tally {
    fn new(n_media: usize) -> Self {
        Self {
            counters: Counters::new(n_media),
            overflow_pixels: 0,
            error: (0.0, 0),
            samples: 0,
            done: 0,
            skipped: 0,
        }
    }

    fn add(&mut self, t: &TileDone) {
        self.counters.merge(&t.counters);
        self.overflow_pixels += t.pixels.iter().filter(|p| p.overflow).count() as u64;
        self.error = (self.error.0 + t.error.0, self.error.1 + t.error.1);
        self.samples += t.samples;
        self.done += 1;
    }

    fn merge(mut self, other: Self) -> Self {
        self.counters.merge(&other.counters);
        self.overflow_pixels += other.overflow_pixels;
        self.error = (self.error.0 + other.error.0, self.error.1 + other.error.1);
        self.samples += other.samples;
        self.done += other.done;
        self.skipped += other.skipped;
        self
    }
}

/// Samples per pixel a tile takes between two looks at the interrupt flag
/// (16 x 16 pixels x 64 samples: tens of milliseconds on the peer scenes),
/// here and in the pass loop's tiles.
pub(super) const STOP_CHECK_SAMPLES: u32 = 64;

/// Renders `job` tile by tile on the current rayon pool and returns its
/// image (the crop window). Before starting each tile, and every
/// [`STOP_CHECK_SAMPLES`] samples inside one, it checks `interrupt`; tiles
/// not finished when it is set keep no samples ([`Finish::Interrupted`]). Never holds more than the tiles in flight of
/// per-pixel statistics.
pub fn run(
    scene: &Scene,
    job: &Job,
    interrupt: Option<&AtomicBool>,
    progress: &dyn Progress,
) -> RenderOutput {
    let start = Instant::now();
    let (w, h) = (job.crop.width(), job.crop.height());
    let range_len = job.range_len();
    progress.start(job.total_samples());
    let want_error = progress.wants_error_estimate();
    let mut image = Image::new(w, h);
    let strip_len = (w * TILE) as usize;
    let n_media = scene.media.len();
    let render_one = |rect: Rect| -> Option<TileDone> {
        if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return None;
        }
        let mut stats = vec![PixelStats::EMPTY; rect.area() as usize];
        let mut counters = Counters::new(n_media);
        // The range in chunks of samples, with the interrupt flag checked
        // between them: a tile in flight carried all its samples, and a stop
        // waited for it (hostile round 8: 16 s after SIGTERM at 20000 spp,
        // past Slurm's 30 s grace at more). A tile interrupted inside its
        // range is dropped like one not started. The same bits either way:
        // the statistics are exact sums, whatever the chunks.
        let mut samples = 0;
        let mut next = job.samples.start;
        while next < job.samples.end {
            if next > job.samples.start && interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return None;
            }
            let end = next.saturating_add(STOP_CHECK_SAMPLES).min(job.samples.end);
            samples += render_tile(
                scene,
                rect,
                &mut stats,
                (job.crop.x0, job.crop.y0),
                next..end,
                &mut counters,
            );
            next = end;
        }
        progress.advance(samples);
        let error = if want_error {
            pixels_error(&stats)
        } else {
            (0.0, 0)
        };
        Some(TileDone {
            rect,
            pixels: stats.iter().map(PixelStats::develop).collect(),
            counters,
            error,
            samples,
        })
    };
    let tally = image
        .mean
        .par_chunks_mut(strip_len.max(1))
        .zip(image.variance.par_chunks_mut(strip_len.max(1)))
        .zip(image.samples.par_chunks_mut(strip_len.max(1)))
        .zip(image.nonfinite.par_chunks_mut(strip_len.max(1)))
        .enumerate()
        .map(|(ty, (((mean, variance), samples), nonfinite))| {
            // One strip of tiles: rendered in parallel, then copied into the
            // strip's rows of the image (which this task owns).
            let y0 = ty as u32 * TILE;
            let y1 = (y0 + TILE).min(h);
            let tiles: Vec<Option<TileDone>> = (0..w.div_ceil(TILE))
                .into_par_iter()
                .map(|tx| {
                    render_one(Rect {
                        x0: tx * TILE,
                        y0,
                        x1: ((tx + 1) * TILE).min(w),
                        y1,
                    })
                })
                .collect();
            let mut tally = Tally::new(n_media);
            for t in &tiles {
                let Some(t) = t else {
                    tally.skipped += 1;
                    continue;
                };
                tally.add(t);
                let tw = t.rect.width() as usize;
                for (i, p) in t.pixels.iter().enumerate() {
                    let k = (i / tw) * w as usize + t.rect.x0 as usize + i % tw;
                    mean[k] = p.mean;
                    variance[k] = p.variance;
                    samples[k] = p.samples;
                    nonfinite[k] = p.nonfinite;
                }
            }
            tally
        })
        .reduce(|| Tally::new(n_media), Tally::merge);
    let Tally {
        counters,
        overflow_pixels,
        error,
        samples: taken,
        done,
        skipped,
    } = tally;
    let elapsed = start.elapsed().as_secs_f64();
    let spp_done = (
        if skipped > 0 { 0 } else { range_len },
        if done > 0 { range_len } else { 0 },
    );
    progress.pass(&PassReport {
        pass: 1,
        samples: (job.samples.start, job.samples.end),
        spp_done: spp_done.0,
        spp_target: range_len,
        samples_done: taken,
        elapsed_s: elapsed,
        samples_per_s: taken as f64 / elapsed.max(1e-9),
        rel_stderr: (want_error && error.1 > 0).then(|| error.0 / error.1 as f64),
        eta_s: Some(0.0),
    });
    progress.finish();
    let finish = if skipped > 0 {
        Finish::Interrupted
    } else {
        Finish::Complete
    };
    let nonfinite = image.total_nonfinite();
    RenderOutput {
        image,
        counters,
        render_time_s: elapsed,
        nonfinite,
        raymarch_error: None,
        overflow_pixels,
        spp_done,
        finish,
        job: job.clone(),
    }
}
