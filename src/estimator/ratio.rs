//! Ratio tracking.
//!
//! Cramer 1978, "Application of the fictitious scattering radiation transport
//! model for deep-penetration Monte Carlo calculations"; introduced to
//! graphics by Novak, Selle, Jarosz 2014, "Residual ratio tracking for
//! estimating attenuation in participating media" (ACM TOG 33(6)), section 3.
//!
//! - **Estimates:** `T_c(t_min, t_max)` per channel: the product over the
//!   tentative collisions (sampled from `sigma_maj`, the max-channel majorant)
//!   of `1 - sigma_t,c / sigma_maj`.
//! - **Bias:** none, even if the majorant is too low (weights then leave
//!   [0, 1] and the variance grows; such collisions are counted as violations).
//! - **Cost:** about `tau_maj` density lookups over the whole segment; it
//!   stops early when every weight is exactly 0 (e.g. at `sigma_t =
//!   sigma_maj`) and, by Russian roulette on a weight below 2^-126 (played
//!   before each lookup, unbiased; [`super::weight`]), after about
//!   `88.3 sigma_maj / sigma_t` lookups in a dense medium however deep (in
//!   expectation at most `int sigma_maj min(1, T(ta, t) / 2^-126) dt` when
//!   the majorant holds). Variance at most delta tracking's. The weight is
//!   carried in `f64`; never NaN or infinite.

use super::MediumStats;
use super::channels::Channels;
use super::tracking::track;
use super::weight::RunningWeight;
use crate::medium::DensityField;
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::sampling::Sampler;

/// Ratio tracking over `[ta, tb]` of the local ray; `k_t` is the medium's
/// extinction per unit density (`f32` for grey media, `Rgb` for chromatic ones).
#[allow(clippy::too_many_arguments)]
pub fn transmittance<D: DensityField, C: Channels>(
    het: &Heterogeneous,
    field: &D,
    k_t: C,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> C {
    let k_max = k_t.max_channel();
    let grid = het.majorant();
    let (mut lookups, mut viol) = (0u64, 0u64);
    let mut w = RunningWeight::new(k_t);
    let stopped = track(
        grid,
        lr,
        ta,
        tb,
        |c| grid.max[c] * k_max,
        sampler,
        |c, s| {
            if !w.survives(s) {
                return Some(());
            }
            let rho = field.density(c.p);
            lookups += 1;
            if rho * k_max > c.sigma_maj {
                viol += 1;
            }
            if w.apply(rho as f64 / c.sigma_maj as f64) {
                Some(())
            } else {
                None
            }
        },
    );
    stats.density_lookups += lookups;
    stats.majorant_violations += viol;
    if stopped.is_some() {
        C::splat(0.0)
    } else {
        w.value()
    }
}
