//! The ray marcher's estimate of its own quadrature error.
//!
//! The ray-marched image is a deterministic quadrature of single scattering:
//! its error comes from the step along camera rays (and along shadow rays
//! with `light_transmittance = "march"`), from the fixed set of environment
//! directions, from the fixed points on area lights, and from the pixel
//! integration at edges (the levels of edge refinement, `raymarch.edge_levels`;
//! module docs of [`super::raymarch`], "Pixels"). Before 2026-12-25 the pixel
//! integration was left out (both renders used the same sub-pixel grid): at
//! silhouette pixels the error was 3.5 times the estimate (hostile round 14b).
//! The base grid's error is part of it too (the companion halves the grid:
//! below).
//!
//! **How.** After the image (the *fine* render, the one kept) a *coarse
//! companion* of the whole image is rendered with every quadrature coarser at
//! once: twice the step, unaligned with the density's kinks ("Kinks",
//! below), sub-steps of thick steps at least twice as thick (four times
//! `max_step_depth`, [`coarse_settings`]), a quarter of the environment directions, half the area-light
//! points per edge (a quarter of the points), half the sub-pixel
//! grid per axis with the same levels of edge refinement (or, for a grid of
//! one cell, one level less): leaves twice as large at edges, whose error,
//! first order in the leaf size, about doubles; see [`coarse_settings`].
//! Its leaves whose corner probes disagree (an edge crosses them) are valued
//! at a hashed point rather than the centre, so that an edge parallel to
//! the leaf grid is not put at the same leaf boundary by both renders
//! (hostile round 15 F04: estimate 0 for a 5.2% error; module docs of
//! [`super::raymarch`], "Pixels").
//! (A first version halved the grid and took a level less as well: leaves
//! four times as large, and fog-box's estimate at 32 x 32 was 6 times its
//! measured error.) Before hostile
//! round 15 the companion kept the sub-pixel grid, so the grid's error near
//! a point light's `1 / r^2` peak in fog was invisible to it (point-fog:
//! -13.6% at a pixel whose estimate said 1.9%).
//!
//! **Blind spots.** A quadrature already at its coarsest (one sub-pixel and
//! no edge refinement, one environment direction under an environment
//! light, one point per edge on an area light) has a companion no coarser,
//! so the estimate cannot see its error (round 15 F05: one environment
//! direction, estimate 9.7e-3 for a measured 5.6e-2): such components are
//! listed in [`QuadratureError::blind`], in the header (`blind=...`) and in
//! the summary. The estimate is the difference `|fine - coarse|`,
//! pixel by pixel and channel by channel. It costs about an eighth of the
//! fine render under an environment light, a quarter to a half otherwise.
//!
//! **Parts.** The companion's pixels are summed like the fine film's, in the
//! exact binned sums of [`crate::film::binned`] ([`Companion`]): a render cut
//! into parts (`voltrace render --crop/--samples ... --out P.npz`) renders
//! the companion of each part's pixels and sample indices, the part stores
//! it (`coarse_*` arrays, docs/PARTS.md), and `voltrace merge` adds them up
//! into the companion of the whole image, the same bits as the one rendered
//! by the single render, so the merged `voltrace.raymarch_error` is the
//! single render's.
//!
//! **Why it is honest.** If each refinement (step / 2, directions x 4, points
//! x 4) at least halves that component's error, the fine error is at most
//! `|fine - coarse|` (with `e_c >= 2 e_f`: `|f - c| >= e_c - e_f >= e_f`). At
//! the nominal rates it is an overestimate: the midpoint and trapezoid rules
//! (error ~ step^2) and the sub-triangle centroid rule (~ k^-2) give
//! `e_f ~ |f - c| / 3`; the spherical Fibonacci set with visibility edges in
//! the environment (~ N^-0.75) `|f - c| / 1.8`; only a first-order term (the
//! `left` rule, or jumps of the integrand along the ray, see docs/SCENES.md)
//! makes it tight; an edge parallel to the leaf grid at a boundary of the
//! companion's leaves makes it tight in expectation only (over the hashed
//! leaf points, summed along the edge: 0.96 of the error in
//! tests/raymarch_edges.rs). It can underestimate where component errors of opposite
//! signs cancel in the coarse image, which is why the aggregate numbers, not
//! single pixels, are the ones to trust; tests/raymarch_ground_truth.rs checks
//! `measured <= estimate` against much finer renders.
//!
//! **Kinks.** The premise fails for the step where the density has kinks
//! along the ray (a grid's planes through voxel centres, a ramp's clamp
//! planes): a step straddling one has a first-order error of erratic size
//! and sign, and halving the step did not halve it (hostile round 16 F01:
//! +3.25e-3 at the default step with an estimate of 2.31e-3, 1.4 times
//! under). The fine render therefore cuts its segments at the kinks first
//! (module docs of [`super::raymarch`], "Steps") and converges at its
//! nominal second order, while the companion marches unaligned
//! (`align_kinks = false`) at twice the step, keeping the kink error: its
//! error is about 4 times the fine render's smooth error plus the kink
//! terms, so `|fine - coarse|` is at least the fine error unless the kink
//! terms cancel the smooth part in the coarse image (F01's cases: grey,
//! fine error 3e-8, estimate 5.6e-3; the emitting ea, 1.1e-4 / 2.5e-4
//! (mean / max) against 1.4e-3 / 2.8e-3; `tests/raymarch_kinks.rs`). Where
//! voxels are shorter than the step every piece is one step, and the fine
//! and coarse renders still differ, the companion's steps straddling the
//! kinks: the estimate is then mostly the unaligned march's error, a large
//! overestimate (a 1 x 64 x 1 grid at step 0.02: estimate 0.13, error
//! 9e-5).
//!
//! **What is reported** ([`QuadratureError`]):
//!
//! - `mean_relative = sum |fine - coarse| / sum |fine|` over all pixels and
//!   channels (an L1 relative error of the image);
//! - `max_relative`: the largest `|fine - coarse| / max(|fine|, mean)` over
//!   pixels and channels, `mean` the image's mean value (so that dark pixels
//!   count their error relative to the image's brightness, not their own),
//!   and the pixel where it is.

use super::{Counters, RayMarchSettings, raymarch};
use crate::film::{Film, Image, Rect};
use crate::light::Light;
use crate::scene::Scene;
use rayon::prelude::*;
use std::ops::Range;
use std::time::Instant;

/// The ray marcher's estimate of its own quadrature error (see the module
/// docs for its definition and why it bounds the error).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadratureError {
    /// `sum |fine - coarse| / sum |fine|` over pixels and channels.
    pub mean_relative: f64,
    /// The largest `|fine - coarse| / max(|fine|, image mean)`.
    pub max_relative: f64,
    /// The pixel `(x, y)` of `max_relative`.
    pub worst_pixel: (u32, u32),
    /// Step of the coarse companion, scene units.
    pub coarse_step: f32,
    /// Environment directions of the coarse companion.
    pub coarse_environment_directions: u32,
    /// Area-light points per edge of the coarse companion.
    pub coarse_light_points: u32,
    /// Edge-refinement levels of the coarse companion.
    pub coarse_edge_levels: u32,
    /// Sub-pixel grid size per axis of the coarse companion.
    pub coarse_subpixels: u32,
    /// The quadratures the estimate cannot see (module docs, "Blind
    /// spots").
    pub blind: Blind,
    /// Wall-clock time of the companion render, seconds (NaN when merged
    /// from parts, which hold no times).
    pub time_s: f64,
    /// Steps the companion took along camera rays.
    pub march_steps: u64,
}

impl QuadratureError {
    /// One line for the render summary (the companion's time when known:
    /// not for a merge, whose parts hold no times).
    pub fn summary_line(&self) -> String {
        format!(
            "raymarch quadrature error (estimated against step {}, {} environment directions, \
             {} light points per edge, {}x{} sub-pixels, {} edge levels{}): mean {:.2e}, \
             max {:.2e} at pixel ({}, {}){}",
            self.coarse_step,
            self.coarse_environment_directions,
            self.coarse_light_points,
            self.coarse_subpixels,
            self.coarse_subpixels,
            self.coarse_edge_levels,
            if self.time_s.is_finite() {
                format!(", {:.3} s", self.time_s)
            } else {
                String::new()
            },
            self.mean_relative,
            self.max_relative,
            self.worst_pixel.0,
            self.worst_pixel.1,
            if self.blind.any() {
                format!(
                    "; blind to the error of {} (already at its coarsest: the companion \
                     cannot be coarser)",
                    self.blind.names().join(", ")
                )
            } else {
                String::new()
            }
        )
    }

    /// The value of the EXR header attribute `voltrace.raymarch_error`:
    /// `mean=<e> max=<e> pixel=<x>,<y> coarse_step=<h> coarse_directions=<n>
    /// coarse_light_points=<k> coarse_subpixels=<s> coarse_edge_levels=<l>`,
    /// then ` blind=<a>,<b>` if the estimate has blind spots.
    pub fn header_value(&self) -> String {
        let blind = if self.blind.any() {
            format!(" blind={}", self.blind.names().join(","))
        } else {
            String::new()
        };
        format!(
            "mean={:.4e} max={:.4e} pixel={},{} coarse_step={} coarse_directions={} coarse_light_points={} coarse_subpixels={} coarse_edge_levels={}{blind}",
            self.mean_relative,
            self.max_relative,
            self.worst_pixel.0,
            self.worst_pixel.1,
            self.coarse_step,
            self.coarse_environment_directions,
            self.coarse_light_points,
            self.coarse_subpixels,
            self.coarse_edge_levels
        )
    }
}

/// The quadratures whose error the estimate cannot see: those the scene
/// uses that are at their coarsest already (module docs, "Blind spots").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Blind {
    /// One sub-pixel and no edge refinement: the pixel is a point sample.
    pub pixel: bool,
    /// One direction for an environment light.
    pub environment: bool,
    /// One point per edge on an area light.
    pub light_points: bool,
}

impl Blind {
    /// The blind spots of `scene` rendered with `fine`.
    pub fn of(scene: &Scene, fine: &RayMarchSettings) -> Self {
        let environment = scene
            .lights
            .iter()
            .any(|l| matches!(l, Light::Environment { .. }));
        let area = scene.lights.iter().any(|l| matches!(l, Light::Area(_)));
        Self {
            pixel: fine.subpixels <= 1 && fine.edge_levels == 0,
            environment: fine.environment_directions <= 1 && environment,
            light_points: fine.light_points <= 1 && area,
        }
    }

    /// Whether there is any.
    pub fn any(&self) -> bool {
        self.pixel || self.environment || self.light_points
    }

    /// The blind spots named by `keys` ([`Blind::names`]); the first
    /// unknown key is the error.
    pub fn from_names<S: AsRef<str>>(keys: &[S]) -> Result<Self, String> {
        let mut b = Self::default();
        for k in keys {
            match k.as_ref() {
                "raymarch.subpixels" => b.pixel = true,
                "raymarch.environment_directions" => b.environment = true,
                "raymarch.light_points" => b.light_points = true,
                other => return Err(other.to_string()),
            }
        }
        Ok(b)
    }

    /// The settings at their coarsest, by their scene-file keys.
    pub fn names(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.pixel {
            v.push("raymarch.subpixels");
        }
        if self.environment {
            v.push("raymarch.environment_directions");
        }
        if self.light_points {
            v.push("raymarch.light_points");
        }
        v
    }
}

/// The coarse companion's settings: twice the step, a quarter of the
/// environment directions, half the area-light points per edge and half
/// the sub-pixel grid per axis (each at least 1), the same levels of edge
/// refinement, or one less (none below 0) for a grid of one cell, so that
/// the leaves at edges are twice as large either way; four times the
/// largest optical depth of a sub-step (`max_step_depth`): sub-steps are
/// chosen within a factor 2 of the longest allowed, so with twice the depth
/// the companion's could be as thin as the image's, and in a thick grid the
/// estimate read 0.22 of the error (hostile round 18 F02; with four times,
/// they are at least twice as thick); everything else as in `fine`.
pub fn coarse_settings(fine: &RayMarchSettings) -> RayMarchSettings {
    RayMarchSettings {
        step: 2.0 * fine.step,
        max_step_depth: 4.0 * fine.max_step_depth,
        environment_directions: (fine.environment_directions / 4).max(1),
        light_points: (fine.light_points / 2).max(1),
        subpixels: (fine.subpixels / 2).max(1),
        // The leaves at edges double in size once: through the halved grid,
        // or, where the grid is one cell already, with one level less.
        edge_levels: if fine.subpixels >= 2 {
            fine.edge_levels
        } else {
            fine.edge_levels.saturating_sub(1)
        },
        error_estimate: false,
        offset_edge_leaves: true,
        // The unaligned march: its steps straddle the density's kinks, whose
        // first-order error the aligned fine render does not have (module
        // docs, "Why it is honest").
        align_kinks: false,
        ..*fine
    }
}

/// The quadratures of a coarse companion: what `voltrace.raymarch_error`
/// names it by ([`coarse_settings`] of the render's settings).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coarse {
    /// Step, scene units.
    pub step: f32,
    /// Environment directions.
    pub environment_directions: u32,
    /// Area-light points per edge.
    pub light_points: u32,
    /// Edge-refinement levels.
    pub edge_levels: u32,
    /// Sub-pixel grid size per axis.
    pub subpixels: u32,
    /// The fine render's quadratures this companion is no coarser in.
    pub blind: Blind,
}

impl Coarse {
    /// The companion's quadratures for `scene` (its ray-marcher settings
    /// and, for the blind spots, its lights).
    pub fn of(scene: &Scene) -> Self {
        let fine = &scene.settings.raymarch;
        let rm = coarse_settings(fine);
        Self {
            step: rm.step,
            environment_directions: rm.environment_directions,
            light_points: rm.light_points,
            edge_levels: rm.edge_levels,
            subpixels: rm.subpixels,
            blind: Blind::of(scene, fine),
        }
    }
}

/// The coarse companion of a window of the image and a range of its sample
/// indices (the sub-pixel cells), as the fine image is kept: a [`Film`] of
/// the window, whose pixels hold the exact binned sums of
/// [`crate::film::binned`]. Companions of any split of the image into
/// windows and sample ranges therefore merge ([`Companion::merge_at`]) into
/// the same bits as the companion of the whole image rendered in one go,
/// which is what lets `voltrace merge` write the single render's
/// `voltrace.raymarch_error`.
#[derive(Clone, Debug, PartialEq)]
pub struct Companion {
    /// Its quadratures.
    pub coarse: Coarse,
    /// Its pixel statistics (film coordinates: the window's).
    pub film: Film,
    /// Steps it took along camera rays.
    pub march_steps: u64,
}

impl Companion {
    /// An empty companion of a `w x h` window.
    pub fn empty(coarse: Coarse, w: u32, h: u32) -> Self {
        Self {
            coarse,
            film: Film::new(w, h),
            march_steps: 0,
        }
    }

    /// Renders the companion of window `crop` (global image pixels) over
    /// the fine render's sample indices `samples`. Deterministic: each
    /// sample is computed on its own and summed exactly, whatever the number
    /// of threads.
    ///
    /// The fine render's sample `s` is its cell `(i, j)` of the `n x n`
    /// grid; the companion's sample `s` is the value of the coarse `m x m`
    /// grid's cell that holds that cell's corner, `(i m / n, j m / n)`
    /// (`m = n / 2`, at least 1). So the companion has the fine render's
    /// sample indices (parts split both alike) and, for an even `n`, its
    /// mean is exactly the coarse grid's (each coarse cell counted
    /// `(n / m)^2` times); for an odd `n` the coarse cells are weighted by
    /// the fine cells they hold. Each coarse cell is marched once per pixel.
    pub fn render(scene: &Scene, crop: Rect, samples: Range<u32>) -> Self {
        let rm = coarse_settings(&scene.settings.raymarch);
        let (n, m) = (scene.settings.raymarch.subpixels, rm.subpixels);
        let coarse_sample = |s: u32| {
            let (i, j) = (s % n, (s / n) % n);
            i * m / n + (j * m / n) * m
        };
        let mut film = Film::new(crop.width(), crop.height());
        let march_steps = film
            .tiles_mut()
            .into_par_iter()
            .map(|tile| {
                let mut counters = Counters::new(scene.media.len());
                let mut cells = vec![None; (m * m) as usize];
                let r = tile.rect;
                for (i, px) in tile.pixels.iter_mut().enumerate() {
                    let x = crop.x0 + r.x0 + i as u32 % r.width();
                    let y = crop.y0 + r.y0 + i as u32 / r.width();
                    cells.fill(None);
                    for s in samples.clone() {
                        let c = coarse_sample(s);
                        let v = *cells[c as usize].get_or_insert_with(|| {
                            raymarch::pixel_sample(scene, &rm, x, y, c, &mut counters)
                        });
                        px.add(v);
                    }
                }
                counters.march_steps
            })
            .sum();
        Self {
            coarse: Coarse::of(scene),
            film,
            march_steps,
        }
    }

    /// Adds `other`, a companion of disjoint samples of the window whose
    /// corner is `(x0, y0)` in this one's coordinates. Exact
    /// ([`crate::film::PixelStats::merge`]).
    pub fn merge_at(&mut self, other: &Companion, x0: u32, y0: u32) {
        let f = &other.film;
        for y in 0..f.height() {
            for x in 0..f.width() {
                let px = *f.pixel(x, y);
                self.film.pixel_mut(x0 + x, y0 + y).merge(&px);
            }
        }
        self.march_steps += other.march_steps;
    }

    /// The mean of every pixel, row-major; a pixel with a non-finite sample
    /// is NaN (left out by [`compare`]).
    pub fn means(&self) -> Vec<[f64; 3]> {
        let f = &self.film;
        (0..f.height())
            .flat_map(|y| (0..f.width()).map(move |x| f.pixel(x, y)))
            .map(|p| {
                if p.nonfinite() > 0 {
                    [f64::NAN; 3]
                } else {
                    p.mean().to_array()
                }
            })
            .collect()
    }

    /// The estimate for the fine image `fine` (this companion must be of
    /// the whole image, all its samples). `time_s` is NaN: the caller that
    /// timed the companion fills it in.
    pub fn estimate(&self, fine: &Image) -> QuadratureError {
        assert_eq!(
            (self.film.width(), self.film.height()),
            (fine.width, fine.height),
            "the companion is of the whole image"
        );
        let w = fine.width as usize;
        let (mean_relative, max_relative, worst) = compare(fine, &self.means());
        QuadratureError {
            mean_relative,
            max_relative,
            worst_pixel: ((worst % w) as u32, (worst / w) as u32),
            coarse_step: self.coarse.step,
            coarse_environment_directions: self.coarse.environment_directions,
            coarse_light_points: self.coarse.light_points,
            coarse_edge_levels: self.coarse.edge_levels,
            coarse_subpixels: self.coarse.subpixels,
            blind: self.coarse.blind,
            time_s: f64::NAN,
            march_steps: self.march_steps,
        }
    }
}

/// Renders the coarse companion of `fine` (the image the scene's settings
/// produced, the whole image) and compares. Deterministic: each pixel is
/// computed on its own, its samples summed exactly ([`Companion`]), and the
/// comparison's sums are taken in pixel order, whatever the number of
/// threads.
pub fn estimate(scene: &Scene, fine: &Image) -> QuadratureError {
    let start = Instant::now();
    let n = scene.settings.raymarch.subpixels.pow(2);
    let c = Companion::render(scene, Rect::full(fine.width, fine.height), 0..n);
    QuadratureError {
        time_s: start.elapsed().as_secs_f64(),
        ..c.estimate(fine)
    }
}

/// The coarse companion ([`coarse_settings`]) of the scene's whole image
/// (`w x h` pixels): its pixel means row-major ([`Companion::means`]), and
/// the steps it took along camera rays.
pub fn companion(scene: &Scene, w: u32, h: u32) -> (Vec<[f64; 3]>, u64) {
    let n = scene.settings.raymarch.subpixels.pow(2);
    let c = Companion::render(scene, Rect::full(w, h), 0..n);
    (c.means(), c.march_steps)
}

/// `(sum |f - c| / sum |f|, max |f - c| / max(|f|, mean |f|), index of the
/// max)` over the finite pixels of `fine` (row-major order, like `coarse`).
pub fn compare(fine: &Image, coarse: &[[f64; 3]]) -> (f64, f64, usize) {
    let finite = |i: usize| fine.nonfinite[i] == 0 && coarse[i].iter().all(|v| v.is_finite());
    let (mut abs_sum, mut diff_sum, mut count) = (0.0f64, 0.0f64, 0usize);
    for (i, (f, c)) in fine.mean.iter().zip(coarse).enumerate() {
        if !finite(i) {
            continue;
        }
        for k in 0..3 {
            abs_sum += (f[k] as f64).abs();
            diff_sum += (f[k] as f64 - c[k]).abs();
            count += 1;
        }
    }
    let mean_relative = if abs_sum > 0.0 {
        diff_sum / abs_sum
    } else {
        0.0
    };
    let floor = abs_sum / count.max(1) as f64;
    let (mut max_relative, mut worst) = (0.0f64, 0usize);
    for (i, (f, c)) in fine.mean.iter().zip(coarse).enumerate() {
        if !finite(i) {
            continue;
        }
        for k in 0..3 {
            let d = (f[k] as f64 - c[k]).abs();
            let scale = (f[k] as f64).abs().max(floor);
            if scale > 0.0 && d / scale > max_relative {
                max_relative = d / scale;
                worst = i;
            }
        }
    }
    (mean_relative, max_relative, worst)
}
