//! Rendering: the state of a render in progress and everything that moves it
//! forward, saves it and combines it.
//!
//! - [`job`]: what to render (the full render's spp, a sample range `[A, B)`,
//!   a crop window).
//! - [`state`]: the render in progress (the film, samples done per tile,
//!   counters).
//! - [`pass`]: the pass loop: tiles over rayon, every pixel of the window gets
//!   samples `[a, b)` per pass; time limit, interruption, periodic checkpoints.
//! - [`schedule`]: how many samples each pass takes.
//! - [`stream`]: the tile-at-a-time render (each tile its whole sample range,
//!   developed into the image at once; no film), for renders that write an
//!   image and need no checkpoint, part file or time limit.
//! - [`part`]: the part / checkpoint file (NumPy `.npz`), its format
//!   documented once there, next to its reader and writer ([`npz`] does the
//!   `.npy` encoding).
//! - [`merge`]: combining parts (sample ranges and crops) into one render.
//! - [`identity`]: what makes two parts compatible (scene hash, settings,
//!   seed, build).
//! - [`threads`]: the worker pool.
//!
//! Determinism: a pixel's samples are drawn from streams that depend only on
//! (seed, global pixel index, sample index), and pixel statistics are
//! order-invariant exact sums ([`crate::film::binned`]), so the image is
//! bitwise identical for any number of threads, any pass sizes, any
//! interruption and resumption, and any split into sample ranges and crops
//! merged in any order.

pub mod identity;
pub mod job;
pub mod merge;
mod npz;
pub mod part;
pub mod pass;
pub mod schedule;
pub mod state;
pub mod stream;
pub mod threads;

pub use job::Job;
pub use pass::{Controls, Finish};
pub use schedule::PassSize;
pub use state::RenderState;
pub use threads::with_threads;

use crate::estimator::MediumStats;
use crate::film::{Image, PixelStats};
use crate::integrator::{Counters, IntegratorKind, raymarch, raymarch_error, volpath};
use crate::math::{Rgb, Vec2};
use crate::sampling::Sampler;
use crate::scene::Scene;

/// Tile edge in pixels.
pub const TILE: u32 = crate::film::TILE;

/// What one pass did, for progress reports.
#[derive(Clone, Debug, PartialEq)]
pub struct PassReport {
    /// Pass number in this run, from 1.
    pub pass: u32,
    /// Sample indices `[a, b)` this pass took (per pixel).
    pub samples: (u32, u32),
    /// Samples per pixel done so far in the job's range (the minimum over
    /// tiles; all equal after a finished pass).
    pub spp_done: u32,
    /// Samples per pixel the job's range asks for.
    pub spp_target: u32,
    /// Pixel samples done in this run so far.
    pub samples_done: u64,
    /// Seconds since this run's render loop started.
    pub elapsed_s: f64,
    /// Pixel samples per second over this run.
    pub samples_per_s: f64,
    /// Mean over pixels and channels with a positive mean of the estimated
    /// relative standard error `sqrt(variance of the mean) / mean` (when the
    /// progress asked for it, [`Progress::wants_error_estimate`]).
    pub rel_stderr: Option<f64>,
    /// Estimated seconds until the job's range (or the time limit) is done.
    pub eta_s: Option<f64>,
}

/// Receives progress reports; the CLI shows a bar or JSON lines, tests stay
/// quiet.
pub trait Progress: Sync {
    /// The render will take `total` samples.
    fn start(&self, _total: u64) {}
    /// A resumed render will take `total` samples, `done` of which were
    /// taken before (default: [`Progress::start`], then
    /// [`Progress::advance`]).
    fn start_resumed(&self, total: u64, done: u64) {
        self.start(total);
        self.advance(done);
    }
    /// `n` more samples are done.
    fn advance(&self, _n: u64) {}
    /// A pass ended.
    fn pass(&self, _report: &PassReport) {}
    /// Whether [`PassReport::rel_stderr`] should be computed (a sweep over
    /// the film per pass).
    fn wants_error_estimate(&self) -> bool {
        false
    }
    /// The render is over.
    fn finish(&self) {}
}

/// Reports nothing.
pub struct NoProgress;

impl Progress for NoProgress {}

/// What a render produced.
#[derive(Debug)]
pub struct RenderOutput {
    /// Mean, variance of the mean, sample and non-finite counts per pixel
    /// (of the job's window: the whole image for a full render).
    pub image: Image,
    /// Counters summed over all threads (and over earlier runs when resumed).
    pub counters: Counters,
    /// Wall-clock time of the render alone, seconds (summed over runs when
    /// resumed).
    pub render_time_s: f64,
    /// Samples whose radiance was NaN or infinite (dropped from the pixel).
    pub nonfinite: u64,
    /// The ray marcher's estimate of its own quadrature error (`raymarch`
    /// with `raymarch.error_estimate`, on a complete render of the whole
    /// job; else `None`). See [`attach_raymarch_error`].
    pub raymarch_error: Option<raymarch_error::QuadratureError>,
    /// Pixels whose mean or variance of the mean overflowed `f32` (written
    /// as infinity).
    pub overflow_pixels: u64,
    /// Samples per pixel done in the job's range: `(min, max)` over tiles
    /// (equal unless the render was interrupted inside a pass).
    pub spp_done: (u32, u32),
    /// Why the render loop stopped.
    pub finish: Finish,
    /// What was rendered.
    pub job: Job,
}

/// Estimates one sample of pixel `(x, y)` (global image coordinates).
#[inline]
pub(crate) fn sample_pixel(scene: &Scene, x: u32, y: u32, s: u32, counters: &mut Counters) -> Rgb {
    let settings = &scene.settings;
    let pixel = y as u64 * settings.width as u64 + x as u64;
    match settings.integrator {
        IntegratorKind::RayMarch => {
            raymarch::pixel_sample(scene, &settings.raymarch, x, y, s, counters)
        }
        kind => {
            let mut sampler = Sampler::for_sample(settings.seed, pixel, s as u64);
            let offset = if settings.jitter {
                sampler.next_2d()
            } else {
                Vec2::splat(0.5)
            };
            let film = Vec2::new(x as f32, y as f32) + offset;
            let ray = scene.camera.ray(film);
            volpath::radiance(
                scene,
                ray,
                kind == IntegratorKind::VolPath,
                &mut sampler,
                counters,
            )
        }
    }
}

/// Samples per pixel the integrator will take: `spp` for Monte Carlo, the
/// sub-pixel grid for the ray marcher.
pub fn samples_per_pixel(scene: &Scene) -> u32 {
    match scene.settings.integrator {
        IntegratorKind::RayMarch => scene.settings.raymarch.subpixels.pow(2),
        _ => scene.settings.spp,
    }
}

/// Renders the whole image at the scene's samples per pixel, tile by tile
/// on the current rayon pool ([`stream`]: the same bits as the pass loop,
/// without its film).
///
/// Panics if the scene asks for more than
/// [`crate::film::binned::MAX_SAMPLES`] samples per pixel (the CLI checks
/// this with a clear error: [`Job::new`]).
pub fn render(scene: &Scene, progress: &dyn Progress) -> RenderOutput {
    let job = Job::full(scene).unwrap_or_else(|e| panic!("{e}"));
    let mut out = stream::run(scene, &job, None, progress);
    attach_raymarch_error(scene, &mut out);
    out
}

/// Adds the ray marcher's quadrature-error estimate to `out` when the scene
/// asks for one (`raymarch` with `raymarch.error_estimate`) and `out` is a
/// complete render of the whole image (the estimate renders a coarse companion
/// of the whole image: parts, crops and interrupted renders get none; a
/// complete part gets the companion of its share instead,
/// [`attach_companion`], and `voltrace merge` the estimate from them).
pub fn attach_raymarch_error(scene: &Scene, out: &mut RenderOutput) {
    if wants_raymarch_error(scene) && out.finish == Finish::Complete && out.job.is_full() {
        out.raymarch_error = Some(raymarch_error::estimate(scene, &out.image));
    }
}

/// Whether the scene asks for the ray marcher's quadrature-error estimate
/// (`raymarch` with `raymarch.error_estimate`).
pub fn wants_raymarch_error(scene: &Scene) -> bool {
    scene.settings.integrator == IntegratorKind::RayMarch && scene.settings.raymarch.error_estimate
}

/// Renders the coarse companion of a complete `state` (its window, its
/// whole sample range) into [`RenderState::companion`] when the scene asks
/// for the estimate and the state has none yet, so that a part carries what
/// `voltrace merge` needs for `voltrace.raymarch_error`. An incomplete
/// state (interrupted) gets none.
pub fn attach_companion(scene: &Scene, state: &mut RenderState) {
    if wants_raymarch_error(scene) && state.is_complete() && state.companion.is_none() {
        let job = &state.job;
        state.companion = Some(raymarch_error::Companion::render(
            scene,
            job.crop,
            job.samples.clone(),
        ));
    }
}

/// Renders one pixel (for debugging one sample stream): its statistics and
/// the counters.
pub fn render_pixel(scene: &Scene, x: u32, y: u32) -> (PixelStats, Counters) {
    let mut counters = Counters::new(scene.media.len());
    let mut px = PixelStats::default();
    for s in 0..samples_per_pixel(scene) {
        px.add(sample_pixel(scene, x, y, s, &mut counters));
    }
    (px, counters)
}

/// A human-readable summary of a render: wall time, paths per second, rays
/// per path, non-finite samples, pixels that overflowed `f32`, and per medium
/// the density lookups per path, the fraction of null collisions and any
/// majorant violations.
pub fn summary(scene: &Scene, out: &RenderOutput) -> String {
    let c = &out.counters;
    let paths = c.paths.max(1) as f64;
    let (lo, hi) = out.spp_done;
    let spp = if lo == hi {
        lo.to_string()
    } else {
        format!("{lo} to {hi}")
    };
    let job = &out.job;
    let mut what = format!("{}x{}", job.crop.width(), job.crop.height());
    if !job.is_full_image() {
        what.push_str(&format!(
            " (crop {} of {}x{})",
            job.crop, job.width, job.height
        ));
    }
    let mut s = format!(
        "rendered {what} at {spp} samples/pixel{} with {} in {:.3} s (setup {:.3} s){}\n\
         {:.3} M paths/s, {:.2} rays/path, {} non-finite samples",
        if job.samples != (0..job.spp) {
            format!(
                " (sample indices {}..{})",
                job.samples.start,
                job.samples.start + lo
            )
        } else {
            String::new()
        },
        scene.settings.integrator.name(),
        out.render_time_s,
        scene.setup_time_s,
        match out.finish {
            Finish::Complete => String::new(),
            Finish::TimeLimit => format!(" (time limit; ceiling {} spp)", job.samples.len()),
            Finish::Interrupted => " (interrupted)".to_string(),
        },
        c.paths as f64 / out.render_time_s.max(1e-9) / 1e6,
        c.rays as f64 / paths,
        out.nonfinite,
    );
    if out.overflow_pixels > 0 {
        s.push_str(&format!(
            "\nwarning: {} pixels have a mean or variance too large for f32 (written as inf)",
            out.overflow_pixels
        ));
    }
    for w in counter_warnings(c) {
        s.push('\n');
        s.push_str(&w);
    }
    for (name, m) in scene.medium_names.iter().zip(&c.media) {
        s.push_str(&medium_line(name, m, paths));
    }
    if let Some(e) = &out.raymarch_error {
        s.push_str(&format!("\n{}", e.summary_line()));
    }
    s
}

/// Medium mismatches per path at or below which [`counter_warnings`] reads
/// them as rays grazing an edge rather than contradicting declarations.
const RARE_MISMATCHES: f64 = 1e-5;

/// The warnings a render's counters call for (paths abandoned between
/// interfaces, medium-declaration contradictions, paths cut at the depth
/// cap), one line each starting with `warning: `; shared by the summary and
/// `--pixel`.
pub fn counter_warnings(c: &crate::integrator::Counters) -> Vec<String> {
    let mut out = Vec::new();
    if c.stuck_paths > 0 {
        out.push(format!(
            "warning: {} paths were abandoned after {} null-interface crossings in a row \
             (overlapping or degenerate medium boundaries?)",
            c.stuck_paths,
            crate::integrator::volpath::MAX_NULL_CROSSINGS
        ));
    }
    if c.medium_mismatches > 0 {
        // A ray grazing a boundary's edge can meet the two faces' crossings
        // rounded into the wrong order: one in a million paths is that, not
        // a modelling error (hostile round 22 F01: one crossing in 1.18 M
        // paths through a single valid box read "the declarations
        // contradict each other ... the image is wrong").
        let rare = (c.medium_mismatches as f64) <= RARE_MISMATCHES * c.paths as f64;
        out.push(if rare {
            format!(
                "warning: {} medium-interface crossings (of {} paths) found the ray in a medium \
                 other than the one declared on the side it came from: at this rate most likely \
                 rays grazing a boundary's edge, whose two faces' crossings rounded into the wrong \
                 order (each such ray is off for its grazing chord only); many more would mean \
                 interior/exterior declarations that contradict each other",
                c.medium_mismatches, c.paths
            )
        } else {
            format!(
                "warning: {} medium-interface crossings (of {} paths) found the ray in a medium \
                 other than the one declared on the side it came from: the scene's \
                 interior/exterior declarations contradict each other (media boxes sharing a \
                 face? a nested boundary without its exterior? an orthographic camera plane \
                 across a boundary?), so the image is wrong where those rays go",
                c.medium_mismatches, c.paths
            )
        });
    }
    if c.depth_capped_paths > 0 {
        out.push(format!("warning: {} paths were cut at the hard cap of {} scattering events (biased; an albedo-1 scene?)", c.depth_capped_paths, crate::integrator::volpath::MAX_PATH_DEPTH));
    }
    out
}

/// One medium's line of the summary.
pub(crate) fn medium_line(name: &str, m: &MediumStats, paths: f64) -> String {
    let null_fraction = if m.tentative_collisions > 0 {
        m.null_collisions as f64 / m.tentative_collisions as f64
    } else {
        0.0
    };
    let mut line = format!(
        "\nmedium {name}: {:.2} density lookups/path, {:.1}% of tentative collisions null",
        m.density_lookups as f64 / paths,
        100.0 * null_fraction
    );
    if m.majorant_violations > 0 {
        line.push_str(&format!(
            "\nwarning: medium {name}: {} lookups exceeded the majorant (results are biased)",
            m.majorant_violations
        ));
    }
    line
}

#[cfg(test)]
mod tests {
    use super::counter_warnings;
    use crate::integrator::Counters;

    /// Hostile round 22 F01: one mismatch in a million paths is a ray
    /// grazing an edge, not contradicting declarations; many are.
    #[test]
    fn rare_medium_mismatches_are_read_as_grazing_rays() {
        let warning = |mismatches: u64, paths: u64| {
            let c = Counters {
                paths,
                medium_mismatches: mismatches,
                ..Counters::default()
            };
            counter_warnings(&c).join("\n")
        };
        let rare = warning(1, 1_180_000);
        assert!(
            rare.contains("grazing") && !rare.contains("image is wrong"),
            "{rare}"
        );
        let many = warning(500, 1_180_000);
        assert!(
            many.contains("contradict each other") && many.contains("image is wrong"),
            "{many}"
        );
        assert!(warning(0, 1000).is_empty());
    }
}
