//! Distance sampling proportional to the majorant transmittance, with its
//! pdf in closed form: the "transmittance-proportional" partner of
//! equiangular sampling in heterogeneous media.
//!
//! In a heterogeneous medium the free-flight density `sigma_t T` is known
//! only through estimates, so it cannot enter an MIS weight. Its majorant
//! counterpart can: `p_maj(t) = sigma_maj(t) e^{-tau_maj(ta, t)}` on
//! `[ta, tb)` (a sub-density; the rest, `e^{-tau_maj(ta, tb)}`, is "no
//! sample"), piecewise exponential over the cells of the majorant grid,
//! sampled by inverting the majorant optical depth and evaluated at any
//! point with one walk of the grid and no density lookups (Kulla and Fajardo
//! 2012 and Novak et al. 2018, section 7: distance sampling over a
//! majorant, the transmittance left to an unbiased estimator as a weight).
//! `sigma_maj` is the max-channel majorant in 1/scene-units.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use crate::medium::heterogeneous::{Heterogeneous, LocalRay};

/// A distance on `[ta, tb)` with density `p_maj` for a uniform `u`, or
/// `None` (probability `e^{-tau_maj(ta, tb)}`).
pub fn sample(het: &Heterogeneous, lr: &LocalRay, ta: f32, tb: f32, u: f32) -> Option<f32> {
    let grid = het.majorant();
    let k = het.k_t_max() as f64;
    let target = -(1.0 - u as f64).ln();
    let mut acc = 0.0f64;
    for seg in grid.walk(lr.o, lr.d, ta, tb) {
        let sigma = k * grid.max[seg.index] as f64;
        if !(sigma > 0.0) {
            continue;
        }
        let tau = sigma * (seg.t1 - seg.t0) as f64;
        if acc + tau > target {
            let t = seg.t0 as f64 + (target - acc) / sigma;
            let t = (t as f32).clamp(seg.t0, seg.t1);
            return (t < tb).then_some(t);
        }
        acc += tau;
    }
    None
}

/// The density `p_maj(t)` (1/scene-units) of [`sample`] at `t`; 0 outside
/// `[ta, tb)`.
pub fn pdf(het: &Heterogeneous, lr: &LocalRay, ta: f32, tb: f32, t: f32) -> f32 {
    if !(t >= ta && t < tb) {
        return 0.0;
    }
    let grid = het.majorant();
    let k = het.k_t_max() as f64;
    let mut tau = 0.0f64;
    for seg in grid.walk(lr.o, lr.d, ta, tb) {
        let sigma = k * grid.max[seg.index] as f64;
        if t < seg.t1 {
            tau += sigma * (t - seg.t0).max(0.0) as f64;
            return (sigma * (-tau).exp()) as f32;
        }
        tau += sigma * (seg.t1 - seg.t0) as f64;
    }
    0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Ray, Rgb, Vec3};
    use crate::medium::{Blob, Blobs, Density, MajorantKind, MediumParams, Placement};

    fn blob_medium() -> Heterogeneous {
        Heterogeneous::new(
            Density::Blobs(Blobs {
                blobs: vec![Blob::new(Vec3::splat(0.5), 0.2, 4.0, Vec3::ZERO, Vec3::ONE)],
            }),
            1.0,
            MediumParams::new(Rgb::splat(0.5), Rgb::splat(1.5)),
            Placement::from_bounds(Vec3::ZERO, Vec3::ONE),
            MajorantKind::Grid { resolution: 8 },
        )
    }

    /// The sampled distances' CDF at a few points matches the integral of
    /// the pdf (midpoint rule), within binomial noise.
    #[test]
    fn samples_follow_the_pdf() {
        let m = blob_medium();
        let ray = Ray::new(
            Vec3::new(-0.2, 0.4, 0.45),
            Vec3::new(1.0, 0.1, 0.05).normalize(),
        );
        let (lr, ta, tb) = m.segment(&ray, 0.0, 10.0).unwrap();
        let n = 200_000;
        let mut s = crate::sampling::Sampler::from_seed(5);
        let ts: Vec<Option<f32>> = (0..n)
            .map(|_| sample(&m, &lr, ta, tb, s.next_f32()))
            .collect();
        for frac in [0.25f32, 0.5, 0.75, 1.0] {
            let x = ta + frac * (tb - ta);
            let k = 20_000;
            let dt = (x - ta) as f64 / k as f64;
            let want: f64 = (0..k)
                .map(|i| pdf(&m, &lr, ta, tb, ta + ((i as f64 + 0.5) * dt) as f32) as f64 * dt)
                .sum();
            let got = ts.iter().filter(|t| t.is_some_and(|t| t < x)).count() as f64 / n as f64;
            let se = (want * (1.0 - want) / n as f64).sqrt();
            assert!(
                (got - want).abs() < 5.0 * se + 1e-4,
                "{frac}: {got} vs {want}"
            );
        }
    }
}
