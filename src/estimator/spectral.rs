//! Spectral tracking for chromatic heterogeneous media.
//!
//! Kutz, Habel, Li, Novak 2017, "Spectral and decomposition tracking for
//! rendering heterogeneous volumes" (ACM TOG 36(4)), section 4. One walk with
//! the max-channel majorant `sigma_maj = max_c sigma_t,c`; at each tentative
//! collision a real collision is chosen with probability `P_t` and a null one
//! with `P_n = 1 - P_t`, and the per-channel weight is multiplied by
//! `sigma_t,c / (sigma_maj P_t)` or `sigma_n,c / (sigma_maj P_n)`.
//!
//! Collision probabilities: max-based and history-aware (the paper's
//! recommended variant): with `h_c` the path throughput before the flight
//! (passed in, any positive scale) times the flight's own weight `w_c`
//! (starting at 1),
//! `P_t = max_c(sigma_t,c h_c) / (max_c(sigma_t,c h_c) + max_c(|sigma_n,c| h_c))`.
//!
//! - **Estimates:** for every channel `c`, `E[1{collision} w_c f(t)] =
//!   int T_c sigma_t,c f dt` and `E[1{escape} w_c] = T_c(t_min, t_max)`, for
//!   any history. No hero channel is involved, so the flight's pdf ratio is 1
//!   for every channel ([`FreeFlight`]) and its weight multiplies the path
//!   throughput directly.
//! - **Bias:** none if the majorant bounds every channel (violations counted).
//! - **Cost:** as delta tracking with the max-channel majorant: about
//!   `tau_maj` lookups at most; one lookup per tentative collision.
//! - **Weights over a whole path:** each event multiplies channel c's weight
//!   by `sigma_x,c / (sigma_maj P_x)` ([`tentative_collision`]), so the
//!   largest `h_c` grows by at most `(max_c sigma_t,c h_c + max_c |sigma_n,c|
//!   h_c) / (sigma_maj max_c h_c) <= 2` per event. The history keeps the
//!   channel that carries the path near its analog weight (a dominant channel
//!   grows by `1 + max(sigma_n h) / max(sigma_t h)` at a real collision, and
//!   the others shrink), but there is no bound over a whole path, even with
//!   the fixed channel ratios of [`Heterogeneous`] media: with channel
//!   extinctions `(1, 1/4) rho`, a real collision where `rho` is at its
//!   majorant turns weights `(H, H)` into `(7/4 H, 7/16 H)` (probability
//!   4/7), and a null one where `rho` is 4/5 of it turns those into
//!   `(7/4 H, 7/4 H)` (probability 1/5), while channel 0's analog weight
//!   stays 1: the cycle grows it by 7/4 each time (the unit test
//!   `weight_grows_without_bound_over_many_events`). The hero-channel delta
//!   tracking of [`super::delta`] has the bound (3 times the analog weight,
//!   through the integrator's path-level MIS).
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::tracking::track;
use super::{FreeFlight, MediumStats};
use crate::math::Rgb;
use crate::medium::DensityField;
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::sampling::Sampler;

/// One tentative collision of max-based spectral tracking with extinction
/// `sigma_t` (per channel) under the majorant `sigma_maj`, history `h` (the
/// path throughput times the flight's weight so far) and a uniform `u`:
/// whether it is real, and the factor the weights are multiplied by
/// (`sigma_t / (sigma_maj P_t)` or `sigma_n / (sigma_maj P_n)`). `None` when
/// every channel's history is zero.
#[inline]
pub fn tentative_collision(sigma_t: Rgb, sigma_maj: f32, h: Rgb, u: f32) -> Option<(bool, Rgb)> {
    let sigma_n = Rgb::splat(sigma_maj) - sigma_t;
    let pt = (sigma_t * h).max_element();
    let pn = (sigma_n.abs() * h).max_element();
    let sum = pt + pn;
    if !(sum > 0.0) {
        return None;
    }
    let p_real = pt / sum;
    Some(if u < p_real {
        (true, sigma_t / (sigma_maj * p_real))
    } else {
        (false, sigma_n / (sigma_maj * (1.0 - p_real)))
    })
}

/// Spectral-tracking free flight over `[ta, tb]` of the local ray, with the
/// path throughput `history` (any positive scale; `Rgb::ONE` for a flight on
/// its own, as the delta transmittance estimator uses it).
#[allow(clippy::too_many_arguments)]
pub fn free_flight<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    history: Rgb,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> FreeFlight {
    let k_t = het.k_t();
    let k_max = het.k_t_max();
    let grid = het.majorant();
    let (mut lookups, mut nulls, mut viol) = (0u64, 0u64, 0u64);
    // Only the direction of the history matters: normalise it so that the
    // products below stay in range.
    let hmax = history.max_element();
    let history = if hmax > 0.0 && hmax.is_finite() {
        history / hmax
    } else {
        Rgb::ONE
    };
    let mut w = Rgb::ONE;
    let hit = track(
        grid,
        lr,
        ta,
        tb,
        |c| grid.max[c] * k_max,
        sampler,
        |c, s| {
            let rho = field.density(c.p);
            lookups += 1;
            let sigma_t = k_t * rho;
            if sigma_t.max_element() > c.sigma_maj {
                viol += 1;
            }
            match tentative_collision(sigma_t, c.sigma_maj, history * w, s.next_f32()) {
                // Every weight is zero: the estimate is 0 whatever follows.
                None => Some(None),
                Some((true, f)) => {
                    w *= f;
                    Some(Some((c.t, rho)))
                }
                Some((false, f)) => {
                    nulls += 1;
                    w *= f;
                    None
                }
            }
        },
    );
    stats.add_tracking_walk(lookups, nulls, viol);
    match hit {
        Some(Some((t, rho))) => {
            stats.real_collisions += 1;
            FreeFlight::Collision {
                t,
                weight: w,
                pdf_ratio: Rgb::ONE,
                sigma_a: het.k_a() * rho,
                sigma_s: het.k_s() * rho,
            }
        }
        Some(None) => FreeFlight::Escaped {
            weight: Rgb::ZERO,
            pdf_ratio: Rgb::ONE,
        },
        None => FreeFlight::Escaped {
            weight: w,
            pdf_ratio: Rgb::ONE,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cycle of the module docs: channel extinctions `(1, 1/4, 1/4) rho`
    /// per unit majorant, a real collision at `rho = 1` then a null one at
    /// `rho = 4/5`, both with positive probability, grow channel 0's weight by
    /// 7/4 per cycle while its analog weight (delta tracking of channel 0,
    /// `f / p = 1` at every event) stays 1.
    #[test]
    fn weight_grows_without_bound_over_many_events() {
        let k = Rgb::new(1.0, 0.25, 0.25);
        let mut h = Rgb::ONE;
        for cycle in 1..=20 {
            // u = 0 picks "real" whenever its probability is positive, u just
            // below 1 picks "null" whenever its probability is positive.
            let (real, f) = tentative_collision(k, 1.0, h, 0.0).unwrap();
            assert!(real);
            h *= f;
            let (real, f) = tentative_collision(k * 0.8, 1.0, h, 1.0 - 1e-7).unwrap();
            assert!(!real);
            h *= f;
            let want = 1.75f32.powi(cycle);
            assert!((h.x - want).abs() <= 1e-4 * want, "cycle {cycle}: {h}");
        }
        assert!(h.x > 70_000.0);
    }

    #[test]
    fn the_cycle_has_positive_probability_at_every_event() {
        let k = Rgb::new(1.0, 0.25, 0.25);
        let h = Rgb::ONE;
        // P(real) at rho = 1 is 4/7: u = 0.56 is real, u = 0.58 is not.
        assert!(tentative_collision(k, 1.0, h, 0.56).unwrap().0);
        assert!(!tentative_collision(k, 1.0, h, 0.58).unwrap().0);
        // After it, P(null) at rho = 4/5 is 1/5.
        let h = h * tentative_collision(k, 1.0, h, 0.0).unwrap().1;
        assert!(!tentative_collision(k * 0.8, 1.0, h, 0.81).unwrap().0);
        assert!(tentative_collision(k * 0.8, 1.0, h, 0.79).unwrap().0);
    }
}
