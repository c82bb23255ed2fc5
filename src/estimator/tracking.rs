//! The one null-collision loop behind every tracking estimator (pbrt-v4's
//! design: the medium's concrete type is chosen once, then this loop runs and
//! calls back at each tentative collision; delta, spectral, ratio and residual
//! ratio tracking are callbacks over it).
//!
//! The loop walks the majorant grid with the 3D DDA; in each cell it samples
//! exponential steps with the cell's `sigma_maj` (1/scene-units). A step that
//! leaves the cell is discarded and sampling restarts at the cell's exit with
//! the next cell's majorant (exact by memorylessness). Cells with a zero
//! majorant are skipped without random numbers (or density lookups). A step too short to change `t`
//! in `f32` advances `t` by one ulp, so the loop always terminates (REFERENCE
//! hard case 4).
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use crate::math::Vec3;
use crate::medium::heterogeneous::LocalRay;
use crate::medium::majorant::MajorantGrid;
use crate::sampling::Sampler;

/// A tentative collision handed to the callback.
#[derive(Clone, Copy, Debug)]
pub struct Tentative {
    /// World distance along the ray.
    pub t: f32,
    /// Local point (unit-cube coordinates).
    pub p: Vec3,
    /// Majorant cell index.
    pub cell: usize,
    /// The cell's majorant, 1/scene-units.
    pub sigma_maj: f32,
}

/// The smallest `f32` greater than `x` (for finite `x`).
#[inline]
pub(crate) fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        x
    } else if x == 0.0 {
        f32::from_bits(1)
    } else if x > 0.0 {
        f32::from_bits(x.to_bits() + 1)
    } else {
        f32::from_bits(x.to_bits() - 1)
    }
}

/// What the walk of [`track_cells`] reports to its callback.
#[derive(Clone, Copy, Debug)]
pub enum Event {
    /// A tentative collision.
    Collision(Tentative),
    /// The walk leaves majorant cell `cell` at world distance `t` (the cell's
    /// exit, or `tb` for the last cell). Reported for every cell crossed,
    /// including cells skipped for a zero majorant; cells are contiguous, so
    /// the first starts at `ta` and each starts where the previous one ended.
    CellExit {
        /// Exit distance.
        t: f32,
        /// Majorant cell index.
        cell: usize,
    },
}

/// Run the null-collision loop over `[ta, tb]` of the local ray `lr` (already
/// clipped to the unit cube). `sigma_maj_of(cell)` gives the majorant of a
/// cell; `at_collision` returns `Some(r)` to stop the walk with `r`.
/// Returns `None` if the walk reached `tb`.
#[inline(always)]
pub fn track<R>(
    grid: &MajorantGrid,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sigma_maj_of: impl Fn(usize) -> f32,
    sampler: &mut Sampler,
    mut at_collision: impl FnMut(&Tentative, &mut Sampler) -> Option<R>,
) -> Option<R> {
    track_cells(grid, lr, ta, tb, sigma_maj_of, sampler, |e, s| match e {
        Event::Collision(c) => at_collision(&c, s),
        Event::CellExit { .. } => None,
    })
}

/// The loop of [`track`], also reporting each cell exit (for estimators that
/// integrate a per-cell quantity along the walk, like residual ratio
/// tracking's control). `on_event` returns `Some(r)` to stop with `r`.
#[inline(always)]
pub fn track_cells<R>(
    grid: &MajorantGrid,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sigma_maj_of: impl Fn(usize) -> f32,
    sampler: &mut Sampler,
    mut on_event: impl FnMut(Event, &mut Sampler) -> Option<R>,
) -> Option<R> {
    for seg in grid.walk(lr.o, lr.d, ta, tb) {
        let sigma_maj = sigma_maj_of(seg.index);
        if sigma_maj > 0.0 {
            let inv = 1.0 / sigma_maj;
            let mut t = seg.t0;
            loop {
                let u = sampler.next_f32();
                let t_new = t - (1.0 - u).ln() * inv;
                if !(t_new < seg.t1) {
                    break;
                }
                t = if t_new > t { t_new } else { next_up(t) };
                if t >= seg.t1 {
                    break;
                }
                let c = Tentative {
                    t,
                    p: lr.at(t),
                    cell: seg.index,
                    sigma_maj,
                };
                if let Some(r) = on_event(Event::Collision(c), sampler) {
                    return Some(r);
                }
            }
        }
        let exit = Event::CellExit {
            t: seg.t1,
            cell: seg.index,
        };
        if let Some(r) = on_event(exit, sampler) {
            return Some(r);
        }
    }
    None
}

/// How a walk of [`track_decomposed`] ended. `control_depth` is the integral
/// of the per-cell control density from the walk's start to the event (or to
/// its end), in density x distance: the control optical depth per unit
/// extinction coefficient.
#[derive(Clone, Copy, Debug)]
pub enum Decomposed<R> {
    /// The control process collided first, at `t` in cell `cell`.
    Control {
        /// World distance along the ray.
        t: f32,
        /// Majorant cell index.
        cell: usize,
        /// Control optical depth (density units) up to `t`.
        control_depth: f64,
    },
    /// The residual callback stopped the walk with `r`.
    Residual {
        /// The callback's value.
        r: R,
        /// Control optical depth (density units) up to the residual event.
        control_depth: f64,
    },
    /// The walk reached its end without an event.
    Escaped {
        /// Control optical depth (density units) of the whole walk.
        control_depth: f64,
    },
}

/// The collision loop of decomposition tracking (Kutz, Habel, Li, Novak
/// 2017, section 5): in each majorant cell two independent processes run,
/// the *control* one with constant rate `k_control * control[cell]`
/// (1/scene-units), sampled in closed form (one exponential per cell), and
/// the *residual* one, whose tentative collisions have rate
/// `residual_maj_of(cell)` and are handed to `at_residual` (which returns
/// `Some(r)` to stop). The earlier event wins; on leaving a cell both
/// restart at its exit (exact by memorylessness). `control` is in density
/// units; the control optical depth is accumulated for the caller (chromatic
/// ratios need it per channel). Guards as in [`track`]: cells with nothing to
/// sample are crossed without random numbers, and a residual step too short
/// to change `t` advances it by one ulp.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn track_decomposed<R>(
    grid: &MajorantGrid,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    control: &[f32],
    k_control: f32,
    residual_maj_of: impl Fn(usize) -> f32,
    sampler: &mut Sampler,
    mut at_residual: impl FnMut(&Tentative, &mut Sampler) -> Option<R>,
) -> Decomposed<R> {
    let mut depth = 0.0f64;
    for seg in grid.walk(lr.o, lr.d, ta, tb) {
        let rho_c = control[seg.index];
        let rate_c = k_control * rho_c;
        let sigma_r = residual_maj_of(seg.index);
        // The control collision candidate of this cell (closed form).
        let t_control = if rate_c > 0.0 {
            seg.t0 - (1.0 - sampler.next_f32()).ln() / rate_c
        } else {
            f32::INFINITY
        };
        let t_end = if t_control < seg.t1 {
            t_control
        } else {
            seg.t1
        };
        if sigma_r > 0.0 {
            let inv = 1.0 / sigma_r;
            let mut t = seg.t0;
            loop {
                let u = sampler.next_f32();
                let t_new = t - (1.0 - u).ln() * inv;
                if !(t_new < t_end) {
                    break;
                }
                t = if t_new > t { t_new } else { next_up(t) };
                if t >= t_end {
                    break;
                }
                let c = Tentative {
                    t,
                    p: lr.at(t),
                    cell: seg.index,
                    sigma_maj: sigma_r,
                };
                if let Some(r) = at_residual(&c, sampler) {
                    return Decomposed::Residual {
                        r,
                        control_depth: depth + rho_c as f64 * (t - seg.t0) as f64,
                    };
                }
            }
        }
        if t_control < seg.t1 {
            return Decomposed::Control {
                t: t_control,
                cell: seg.index,
                control_depth: depth + rho_c as f64 * (t_control - seg.t0) as f64,
            };
        }
        depth += rho_c as f64 * (seg.t1 - seg.t0) as f64;
    }
    Decomposed::Escaped {
        control_depth: depth,
    }
}
