//! The state of a render in progress: everything needed to continue it, save
//! it as a checkpoint or part file ([`super::part`]), or merge it with others
//! ([`super::merge`]).

use super::{Finish, Job, RenderOutput};
use crate::film::{Film, Rect};
use crate::integrator::Counters;
use crate::integrator::raymarch_error::Companion;

/// A render in progress.
///
/// The film covers the job's crop window (film coordinates are crop
/// coordinates). Every pixel of a tile has had the same samples: indices
/// `[A, A + tile_done[t])` of the job's range `[A, B)`. Tiles differ only if a
/// run was interrupted inside a pass (by at most that pass).
#[derive(Clone, Debug)]
pub struct RenderState {
    /// What is being rendered.
    pub job: Job,
    /// Per-pixel statistics of the crop window, tile-major.
    pub film: Film,
    /// Samples per pixel done in each tile, counted from the range start.
    pub tile_done: Vec<u32>,
    /// Counters of every sample taken so far.
    pub counters: Counters,
    /// Render wall-clock time so far, seconds, summed over runs.
    pub render_time_s: f64,
    /// The ray marcher's coarse companion of the job's window and whole
    /// sample range (`raymarch` with `raymarch.error_estimate`, once the job
    /// is complete: [`super::attach_companion`]; else `None`). A part holds
    /// it so that `voltrace merge` can write `voltrace.raymarch_error`.
    pub companion: Option<Companion>,
}

impl RenderState {
    /// A fresh render of `job` in a scene with `n_media` media.
    pub fn new(job: Job, n_media: usize) -> Self {
        let film = Film::new(job.crop.width(), job.crop.height());
        let tiles = film.tile_count();
        Self {
            job,
            film,
            tile_done: vec![0; tiles],
            counters: Counters::new(n_media),
            render_time_s: 0.0,
            companion: None,
        }
    }

    /// Samples per pixel done: `(min, max)` over tiles.
    pub fn spp_done(&self) -> (u32, u32) {
        let min = self.tile_done.iter().copied().min().unwrap_or(0);
        let max = self.tile_done.iter().copied().max().unwrap_or(0);
        (min, max)
    }

    /// Whether every tile has the job's whole range.
    pub fn is_complete(&self) -> bool {
        self.spp_done().0 == self.job.range_len()
    }

    /// Pixel samples done so far.
    pub fn samples_done(&self) -> u64 {
        (0..self.film.tile_count())
            .map(|t| self.film.tile_rect(t).area() * self.tile_done[t] as u64)
            .sum()
    }

    /// Tile `t`'s rectangle in global image coordinates.
    pub fn tile_rect_global(&self, t: usize) -> Rect {
        self.film
            .tile_rect(t)
            .offset(self.job.crop.x0, self.job.crop.y0)
    }

    /// Frees the film's memory (an empty 0 x 0 film remains) and the
    /// companion's, once the
    /// output image has been developed and nothing else will read it.
    pub fn release_film(&mut self) {
        self.film = Film::new(0, 0);
        self.companion = None;
    }

    /// The image so far, with its counts.
    pub fn output(&self, finish: Finish) -> RenderOutput {
        let developed = self.film.develop();
        let nonfinite = developed.image.total_nonfinite();
        RenderOutput {
            image: developed.image,
            counters: self.counters.clone(),
            render_time_s: self.render_time_s,
            nonfinite,
            overflow_pixels: developed.overflow_pixels,
            spp_done: self.spp_done(),
            finish,
            job: self.job.clone(),
            raymarch_error: None,
        }
    }
}
