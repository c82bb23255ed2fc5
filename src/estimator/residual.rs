//! Residual ratio tracking.
//!
//! Novak, Selle, Jarosz 2014, "Residual ratio tracking for estimating
//! attenuation in participating media" (ACM TOG 33(6)), section 4. With a
//! control extinction `sigma_c` (constant per majorant cell), `T = T_c T_r`:
//! `T_c = exp(-int sigma_c dt)` is integrated analytically along the majorant
//! walk and `T_r` is estimated by ratio tracking of the residual
//! `sigma_t - sigma_c` with a residual rate `sigma_r` per cell: each tentative
//! collision multiplies the weight by `1 - (sigma_t - sigma_c) / sigma_r`.
//!
//! Control per cell ([`ResidualControl`]): the cell's sampled mean density
//! (factors in [0, 2]; smallest residual for smooth fields) or the cell's
//! lower bound (residual >= 0, factors in [0, 1]).
//!
//! **Residual rate.** `sigma_r = k_max max(max - c, c - min)` from the cell's
//! density bounds `[min, max]` and control `c`. A cell whose bounds collapse
//! onto a non-zero control (`max == min == c > 0`; a built grid never has one,
//! its bounds carry a relative 1e-6 margin each way, but a grid whose bounds
//! were changed, e.g. by [`Heterogeneous::with_majorant_scaled`], can) is
//! tracked at the rate of its upper bound, `k_max max`, instead of being
//! skipped: only cells whose upper bound is 0 are skipped without a look at
//! the density, as in every tracking estimator.
//!
//! **The running estimate.** The walk carries the estimate of `T(ta, t)` so
//! far in `f64` ([`RunningWeight`]): the control transmittance of each
//! stretch is folded in as the walk passes it (whenever a unit of control
//! optical depth has accumulated, and whenever the weight nears the roulette
//! threshold), not applied once at the end, so the weight never overflows
//! while the control underflows (no `inf * 0`). The walk stops when the
//! estimate is exactly 0 and plays Russian roulette before a density lookup
//! when it is below 2^-126 (unbiased; see [`super::weight`]). With the
//! control folded lazily, a walk alive at a lookup has weight >= `2^-126 / e`,
//! one nat more than the eager rule of [`super::weight`].
//!
//! - **Estimates:** `T_c` per channel; never NaN or infinite.
//! - **Bias:** none, even when the bounds are wrong (as ratio tracking): the
//!   product over a Poisson process of rate `sigma_r > 0` of
//!   `1 - f / sigma_r` has mean `exp(-int f)` for any residual `f`, and the
//!   rate is > 0 in every cell but those whose upper bound is 0 (taken as
//!   empty by every tracker). Densities outside a cell's `[min, max]` are
//!   counted as majorant violations (weights then leave [0, 2] and the
//!   variance grows).
//! - **Cost:** about `tau_r = int sigma_r dt` lookups (0 where the field is
//!   constant over a cell), and, because of the roulette, in expectation at
//!   most `int sigma_r min(1, e T(ta, t) / 2^-126) dt` (grey media, bounds
//!   that hold), about `89.3 sigma_r / sigma_t` in a dense uniform medium
//!   however deep; zero variance for a perfect control.

use super::MediumStats;
use super::channels::Channels;
use super::tracking::{Event, track_cells};
use super::weight::{LazyControl, RunningWeight};
use crate::medium::DensityField;
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::medium::majorant::MajorantGrid;
use crate::sampling::Sampler;

/// The control of residual ratio tracking, per majorant cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ResidualControl {
    /// The cell's sampled mean density.
    #[default]
    Mean,
    /// The cell's lower density bound.
    Min,
}

impl ResidualControl {
    /// Name: "mean" or "min".
    pub fn name(&self) -> &'static str {
        match self {
            ResidualControl::Mean => "mean",
            ResidualControl::Min => "min",
        }
    }

    /// Parse "mean" or "min".
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "mean" => Some(ResidualControl::Mean),
            "min" => Some(ResidualControl::Min),
            _ => None,
        }
    }

    /// The per-cell control densities of `grid`.
    pub fn of(self, grid: &MajorantGrid) -> &[f32] {
        match self {
            ResidualControl::Mean => &grid.mean,
            ResidualControl::Min => &grid.min,
        }
    }
}

/// The residual rate of cell `c` in density units (multiply by `k_max`): the
/// largest `|density - control|` the cell's bounds allow, or the upper bound
/// when the bounds collapse onto the control (see the module docs). 0 only
/// for cells whose upper bound is 0.
#[inline]
pub fn residual_bound(grid: &MajorantGrid, control: &[f32], c: usize) -> f32 {
    let r = (grid.max[c] - control[c]).max(control[c] - grid.min[c]);
    if r > 0.0 { r } else { grid.max[c].max(0.0) }
}

/// Residual ratio tracking over `[ta, tb]` of the local ray.
#[allow(clippy::too_many_arguments)]
pub fn transmittance<D: DensityField, C: Channels>(
    het: &Heterogeneous,
    field: &D,
    k_t: C,
    control: ResidualControl,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> C {
    let k_max = k_t.max_channel();
    let grid = het.majorant();
    let ctrl = control.of(grid);
    let (mut lookups, mut viol) = (0u64, 0u64);
    let mut w = RunningWeight::new(k_t);
    let mut control_fold = LazyControl::new(ta, k_max);
    let stopped = track_cells(
        grid,
        lr,
        ta,
        tb,
        |c| residual_bound(grid, ctrl, c) * k_max,
        sampler,
        |e, s| {
            let (t, cell) = match e {
                Event::Collision(c) => (c.t, c.cell),
                Event::CellExit { t, cell } => (t, cell),
            };
            if !control_fold.advance(&mut w, ctrl[cell], t, s) {
                return Some(());
            }
            let Event::Collision(c) = e else {
                return None;
            };
            let rho = field.density(c.p);
            lookups += 1;
            if rho > grid.max[c.cell] || rho < grid.min[c.cell] {
                viol += 1;
            }
            let x = (rho - ctrl[c.cell]) as f64 / c.sigma_maj as f64;
            if w.apply(x) { Some(()) } else { None }
        },
    );
    control_fold.finish(&mut w);
    stats.density_lookups += lookups;
    stats.majorant_violations += viol;
    if stopped.is_some() {
        C::splat(0.0)
    } else {
        w.value()
    }
}
