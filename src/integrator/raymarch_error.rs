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
//! once: twice the step, a quarter of the environment directions, half the
//! area-light points per edge (a quarter of the points), half the sub-pixel
//! grid per axis and one level of edge refinement less (leaves twice as
//! large, four times with the halved grid: the edge error, first order in
//! the leaf size, grows as much); see [`coarse_settings`]. Before hostile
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
//! **Why it is honest.** If each refinement (step / 2, directions x 4, points
//! x 4) at least halves that component's error, the fine error is at most
//! `|fine - coarse|` (with `e_c >= 2 e_f`: `|f - c| >= e_c - e_f >= e_f`). At
//! the nominal rates it is an overestimate: the midpoint and trapezoid rules
//! (error ~ step^2) and the sub-triangle centroid rule (~ k^-2) give
//! `e_f ~ |f - c| / 3`; the spherical Fibonacci set with visibility edges in
//! the environment (~ N^-0.75) `|f - c| / 1.8`; only a first-order term (the
//! `left` rule, or jumps of the integrand along the ray, see docs/SCENES.md)
//! makes it tight. It can underestimate where component errors of opposite
//! signs cancel in the coarse image, which is why the aggregate numbers, not
//! single pixels, are the ones to trust; tests/raymarch_ground_truth.rs checks
//! `measured <= estimate` against much finer renders.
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
use crate::film::Image;
use crate::light::Light;
use crate::scene::Scene;
use rayon::prelude::*;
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
    /// Wall-clock time of the companion render, seconds.
    pub time_s: f64,
    /// Steps the companion took along camera rays.
    pub march_steps: u64,
}

impl QuadratureError {
    /// One line for the render summary.
    pub fn summary_line(&self) -> String {
        format!(
            "raymarch quadrature error (estimated against step {}, {} environment directions, \
             {} light points per edge, {}x{} sub-pixels, {} edge levels, {:.3} s): mean {:.2e}, \
             max {:.2e} at pixel ({}, {}){}",
            self.coarse_step,
            self.coarse_environment_directions,
            self.coarse_light_points,
            self.coarse_subpixels,
            self.coarse_subpixels,
            self.coarse_edge_levels,
            self.time_s,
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
/// the sub-pixel grid per axis (each at least 1), one level of edge
/// refinement less (none below 0), everything else as in `fine`.
pub fn coarse_settings(fine: &RayMarchSettings) -> RayMarchSettings {
    RayMarchSettings {
        step: 2.0 * fine.step,
        max_step_depth: 2.0 * fine.max_step_depth,
        environment_directions: (fine.environment_directions / 4).max(1),
        light_points: (fine.light_points / 2).max(1),
        subpixels: (fine.subpixels / 2).max(1),
        edge_levels: fine.edge_levels.saturating_sub(1),
        error_estimate: false,
        ..*fine
    }
}

/// Renders the coarse companion of `fine` (the image the scene's settings
/// produced) and compares. Deterministic: each pixel is computed on its own
/// and the sums are taken in pixel order, whatever the number of threads.
pub fn estimate(scene: &Scene, fine: &Image) -> QuadratureError {
    let start = Instant::now();
    let rm = coarse_settings(&scene.settings.raymarch);
    let w = fine.width;
    let (coarse, march_steps) = companion(scene, w, fine.height);
    let (mean_relative, max_relative, worst) = compare(fine, &coarse);
    QuadratureError {
        mean_relative,
        max_relative,
        worst_pixel: ((worst % w as usize) as u32, (worst / w as usize) as u32),
        coarse_step: rm.step,
        coarse_environment_directions: rm.environment_directions,
        coarse_light_points: rm.light_points,
        coarse_edge_levels: rm.edge_levels,
        coarse_subpixels: rm.subpixels,
        blind: Blind::of(scene, &scene.settings.raymarch),
        time_s: start.elapsed().as_secs_f64(),
        march_steps,
    }
}

/// The coarse companion ([`coarse_settings`]) of the scene's whole image
/// (`w x h` pixels), row-major, and the steps it took along camera rays.
/// Deterministic: each pixel is computed on its own, whatever the number of
/// threads.
pub fn companion(scene: &Scene, w: u32, h: u32) -> (Vec<[f64; 3]>, u64) {
    let rm = coarse_settings(&scene.settings.raymarch);
    let n = rm.subpixels.pow(2);
    let rows: Vec<(Vec<[f64; 3]>, u64)> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut counters = Counters::new(scene.media.len());
            let row = (0..w)
                .map(|x| {
                    let mut sum = [0.0f64; 3];
                    for s in 0..n {
                        let l = raymarch::pixel_sample(scene, &rm, x, y, s, &mut counters);
                        for (acc, v) in sum.iter_mut().zip(l.to_array()) {
                            *acc += v as f64;
                        }
                    }
                    sum.map(|v| v / n as f64)
                })
                .collect();
            (row, counters.march_steps)
        })
        .collect();
    let march_steps = rows.iter().map(|r| r.1).sum();
    (rows.into_iter().flat_map(|r| r.0).collect(), march_steps)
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
