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
use crate::sampling::Sampler;

/// The majorant optical depth one uniform number is spent on in
/// [`sample`]: past it, a fresh number continues the walk.
const DEPTH_PER_NUMBER: f64 = 16.0;

/// A distance on `[ta, tb)` with density `p_maj`, or `None` (probability
/// `e^{-tau_maj(ta, tb)}`).
///
/// The majorant optical depth at the distance is an `Exp(1)` variate,
/// drawn `DEPTH_PER_NUMBER` at a time: a uniform `u` (53 bits) gives
/// `-ln(1 - u)`; at or beyond 16 the walk goes 16 further and draws again
/// (the exponential is memoryless), so every depth along the segment can
/// be reached. With one `f32` number, `-ln(1 - u) <= 16.6`, and distances
/// deeper than that were never drawn although their pdf is not zero: the
/// in-scatter from there was lost (hostile round 6: a loose global majorant
/// read 7% of the truth; `tests/equiangular.rs`).
pub fn sample(
    het: &Heterogeneous,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
) -> Option<f32> {
    sample_with(het, lr, ta, tb, || sampler.next_f64())
}

/// [`sample`] with its uniform numbers in `[0, 1)` from `next`.
fn sample_with(
    het: &Heterogeneous,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    mut next: impl FnMut() -> f64,
) -> Option<f32> {
    let grid = het.majorant();
    let k = het.k_t_max() as f64;
    // The optical depth left to walk, and whether it is a whole chunk
    // (the variate is deeper: draw again at its end).
    let mut draw = || {
        let depth = -(1.0 - next()).ln();
        if depth >= DEPTH_PER_NUMBER {
            (DEPTH_PER_NUMBER, true)
        } else {
            (depth, false)
        }
    };
    let (mut left, mut more) = draw();
    for seg in grid.walk(lr.o, lr.d, ta, tb) {
        let sigma = k * grid.max[seg.index] as f64;
        if !(sigma > 0.0) {
            continue;
        }
        let mut t0 = seg.t0 as f64;
        loop {
            let tau = sigma * (seg.t1 as f64 - t0);
            if !(tau > left) {
                left -= tau;
                break;
            }
            let t = t0 + left / sigma;
            if more {
                t0 = t;
                (left, more) = draw();
                continue;
            }
            let t = (t as f32).clamp(seg.t0, seg.t1);
            return (t < tb).then_some(t);
        }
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

    /// A variate deeper than one number's share is continued with the next
    /// number: the numbers `1 - e^{-20}` (a whole chunk of 16) and then
    /// `1 - e^{-4.5}` put the distance at a majorant optical depth of 20.5,
    /// where `p_maj = sigma_maj e^{-20.5}`. With one number, 16.6 was the
    /// deepest any distance could be.
    #[test]
    fn deep_distances_are_reached() {
        let m = Heterogeneous::new(
            Density::Blobs(Blobs {
                blobs: vec![Blob::new(Vec3::splat(0.5), 0.2, 4.0, Vec3::ZERO, Vec3::ONE)],
            }),
            1.0,
            MediumParams::new(Rgb::splat(10.0), Rgb::splat(30.0)),
            Placement::from_bounds(Vec3::ZERO, Vec3::ONE),
            MajorantKind::Grid { resolution: 8 },
        );
        let ray = Ray::new(Vec3::new(-0.2, 0.5, 0.45), Vec3::X);
        let (lr, ta, tb) = m.segment(&ray, 0.0, 10.0).unwrap();
        let k = m.k_t_max() as f64;
        let grid = m.majorant();
        // The majorant optical depth from `ta` to `t`.
        let depth = |t: f32| -> f64 {
            grid.walk(lr.o, lr.d, ta, tb)
                .map(|s| k * grid.max[s.index] as f64 * (t.clamp(s.t0, s.t1) - s.t0) as f64)
                .sum()
        };
        assert!(depth(tb) > 21.0, "segment's majorant depth {}", depth(tb));
        let mut numbers = [1.0 - (-20.0f64).exp(), 1.0 - (-4.5f64).exp()].into_iter();
        let t = sample_with(&m, &lr, ta, tb, || numbers.next().unwrap()).expect("a distance");
        assert!((depth(t) - 20.5).abs() < 1e-3, "depth {}", depth(t));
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
        let ts: Vec<Option<f32>> = (0..n).map(|_| sample(&m, &lr, ta, tb, &mut s)).collect();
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
