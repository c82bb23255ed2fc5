//! Fixed-step ray marching (biased, deterministic).
//!
//! The classic estimator of the lecture notes with REFERENCE erratum 4 applied
//! (`exp(-sigma_t dt)` per step, never `1 - sigma_t dt`); see Novak et al.
//! 2018, "Monte Carlo methods for volumetric light transport simulation",
//! section 4.1. The part of the segment inside the medium's cube is cut into
//! `n = ceil(length / step)` equal steps of `dt = length / n <= step`, and the
//! density is taken at each step's midpoint: `T ~ exp(-sum_i sigma_t(m_i) dt)`.
//!
//! - **Estimates:** `T_c` per channel, deterministically (no random numbers).
//! - **Bias:** the midpoint rule's: `O(dt^2)` for densities that are smooth
//!   along the ray (twice differentiable, or piecewise so with finitely many
//!   kinks, like trilinear grids); exact for constant and linear densities.
//!   Halving the step divides the error by about 4.
//! - **Cost:** `n` lookups (at most 2^24, a guard against a zero step). The
//!   segment is the medium's clipped one, so `t_max = inf` costs
//!   `ceil(chord / step)`; an unbounded segment handed in directly gives 0
//!   without lookups.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::MediumStats;
use super::channels::Channels;
use crate::medium::DensityField;
use crate::medium::heterogeneous::LocalRay;

/// Largest number of steps of one march.
pub const MAX_STEPS: u64 = 1 << 24;

/// March `[ta, tb]` of the local ray with steps of at most `step` (scene units).
pub fn transmittance<D: DensityField, C: Channels>(
    field: &D,
    k_t: C,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    step: f32,
    stats: &mut MediumStats,
) -> C {
    let len = (tb - ta) as f64;
    if !(len > 0.0) {
        return C::splat(1.0);
    }
    if !len.is_finite() {
        // Not reached through `transmittance`, which clips to the medium's
        // finite box: an unbounded segment is an invalid query (0, no lookups).
        return C::splat(0.0);
    }
    let n = ((len / step as f64).ceil() as u64).clamp(1, MAX_STEPS);
    let dt = len / n as f64;
    let mut tau = 0.0f64;
    for i in 0..n {
        let t = ta as f64 + (i as f64 + 0.5) * dt;
        tau += field.density(lr.at(t as f32)) as f64;
    }
    tau *= dt;
    stats.density_lookups += n;
    k_t.map(|k| (-(k as f64) * tau).exp() as f32)
}
