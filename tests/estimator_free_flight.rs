//! Free-flight sampling: the distribution of sampled distances matches
//! `sigma_t(t) T(t)` (with the escape probability `T(t_max)`).
//!
//! - Grey media: a Kolmogorov-Smirnov test of the probability-integral
//!   transform `U = 1 - T(t_min, t)` of each collision (escapes: `U` uniform
//!   on `[1 - T(t_max), 1)`), which is Uniform(0, 1) exactly when the
//!   distribution is right. Sidak-corrected over fields, family level 0.01.
//! - Chromatic media: the weighted per-channel mass of each distance bin,
//!   `E[1{t in bin} w_c] = T_c(a) - T_c(b)`, and of the escape, `T_c(t_max)`,
//!   by z-tests Sidak-corrected over bins, channels, fields, estimators and
//!   path states. A flight is one segment of a path-level spectral MIS
//!   (`FreeFlight`): the hero is drawn with probability `r_h / 3` for a path
//!   state `r` (mean 1; uniform, and two skewed ones standing for paths whose
//!   earlier segments favoured a channel), the history of spectral tracking is
//!   a path throughput, and `w_c = weight_c / mean_k(r_k pdf_ratio_k)`.

#[path = "estimator_support/mod.rs"]
mod support;

use support::*;
use voltrace::estimator::{
    FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, sample_free_flight,
};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{Homogeneous, Medium, MediumParams};
use voltrace::sampling::Sampler;

const ALPHA: f64 = 0.01;

fn homogeneous(sigma_t: Rgb) -> Medium {
    Medium::Homogeneous(Homogeneous::new(MediumParams::new(
        sigma_t * 0.25,
        sigma_t * 0.75,
    )))
}

/// `scale` multiplies the optical depth used as the truth (1 = correct).
fn pit_samples(est: FreeFlightEstimator, case: &Case, n: usize, seed: u64, scale: f32) -> Vec<f64> {
    let mut s = Sampler::from_seed(seed);
    let mut extra = Sampler::from_seed(seed ^ 0xdead_beef);
    let mut stats = MediumStats::default();
    let t_total = (-scale * case.medium.optical_depth(&case.ray, case.t0, case.t1).x).exp() as f64;
    (0..n)
        .map(|i| {
            // Grey media ignore the path's hero and history.
            let path = PathChannels {
                hero: i % 3,
                throughput: Rgb::new(1.0, 0.5, 0.1),
            };
            match sample_free_flight(
                est,
                &case.medium,
                &case.ray,
                case.t0,
                case.t1,
                path,
                &mut s,
                &mut stats,
            ) {
                FreeFlight::Collision {
                    t,
                    weight,
                    pdf_ratio,
                    sigma_a,
                    sigma_s,
                } => {
                    assert_eq!(weight, Rgb::ONE, "grey delta tracking has weight 1");
                    assert_eq!(pdf_ratio, Rgb::ONE, "grey flights have pdf ratio 1");
                    assert!(t >= case.t0 && t < case.t1);
                    let (sa, ss) = case.medium.sigma_a_s(case.ray.at(t));
                    assert!((sa - sigma_a).abs().max_element() <= 1e-4 * (1.0 + sa.max_element()));
                    assert!((ss - sigma_s).abs().max_element() <= 1e-4 * (1.0 + ss.max_element()));
                    let tau =
                        scale as f64 * case.medium.optical_depth(&case.ray, case.t0, t).x as f64;
                    1.0 - (-tau).exp()
                }
                FreeFlight::Escaped { weight, pdf_ratio } => {
                    assert_eq!(weight, Rgb::ONE);
                    assert_eq!(pdf_ratio, Rgb::ONE);
                    1.0 - t_total + t_total * extra.next_f64()
                }
            }
        })
        .collect()
}

fn grey_cases() -> Vec<Case> {
    let mut v: Vec<Case> = cases()
        .into_iter()
        .filter(|c| !c.medium.is_chromatic())
        .collect();
    v.push(Case {
        name: "homogeneous",
        medium: homogeneous(Rgb::splat(0.8)),
        ray: Ray::new(Vec3::ZERO, Vec3::Z),
        t0: 0.5,
        t1: 3.0,
    });
    v
}

#[test]
fn grey_distances_follow_sigma_t_times_transmittance() {
    let n = 12_000;
    let cases = grey_cases();
    let tests = cases.len() * 2;
    let crit = ks_critical(sidak(ALPHA, tests), n);
    let mut report = String::new();
    let mut bad = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        for est in FreeFlightEstimator::ALL {
            let d = ks_uniform(pit_samples(est, case, n, 50 + i as u64, 1.0));
            let line = format!(
                "{} {} D = {d:.5} (critical {crit:.5})\n",
                case.name,
                est.name()
            );
            report.push_str(&line);
            if d > crit {
                bad.push(line);
            }
        }
    }
    write_diagnostics("free_flight_ks", &report);
    assert!(bad.is_empty(), "{}", bad.concat());
}

#[test]
fn ks_harness_rejects_a_wrong_density() {
    let n = 12_000;
    let case = &grey_cases()[2]; // blob
    let crit = ks_critical(ALPHA, n);
    let d = ks_uniform(pit_samples(
        FreeFlightEstimator::DeltaTracking,
        case,
        n,
        3,
        1.1,
    ));
    assert!(
        d > crit,
        "a 10% optical-depth error passed: D = {d}, critical {crit}"
    );
}

/// A path's state before a flight: `r` (mean 1; the hero is drawn with
/// probability `r_h / 3`) and the throughput that spectral tracking uses as
/// history.
#[derive(Clone, Copy, Debug)]
struct PathState {
    r: Rgb,
    throughput: Rgb,
}

/// The histories stay within a factor 3 between channels: under a far more
/// skewed history spectral tracking stays unbiased, but a channel whose
/// history is tiny is sampled as an afterthought (rare, large weights, which
/// stay bounded by the dominant channel's once multiplied by the history), and
/// 30 000 samples would not resolve its mass in the sparse bins (the z-test's
/// normal approximation fails for want of samples, not for bias).
const PATH_STATES: [PathState; 3] = [
    PathState {
        r: Rgb::ONE,
        throughput: Rgb::ONE,
    },
    PathState {
        r: Rgb::new(2.2, 0.6, 0.2),
        throughput: Rgb::new(1.0, 0.6, 0.35),
    },
    PathState {
        r: Rgb::new(0.05, 0.45, 2.5),
        throughput: Rgb::new(0.4, 0.7, 1.2),
    },
];

/// Weighted bin masses per channel: returns (observed moments, expected) per (bin, channel).
fn weighted_bins(
    est: FreeFlightEstimator,
    case: &Case,
    state: PathState,
    n: usize,
    seed: u64,
    scale: f32,
) -> Vec<(Moments, f64)> {
    let (a, b) = match &case.medium {
        Medium::Heterogeneous(h) => {
            let (_, a, b) = h.segment(&case.ray, case.t0, case.t1).unwrap();
            (a, b)
        }
        Medium::Homogeneous(_) => (case.t0, case.t1),
    };
    let bins = 8;
    let edge = |i: usize| a + (b - a) * i as f32 / bins as f32;
    let tr = |t: f32| (-scale * case.medium.optical_depth(&case.ray, case.t0, t)).exp();
    let mut out: Vec<(Moments, f64)> = Vec::new();
    for i in 0..=bins {
        for c in 0..3 {
            let expected = if i < bins {
                tr(edge(i))[c] - tr(edge(i + 1))[c]
            } else {
                tr(case.t1)[c]
            };
            out.push((Moments::default(), expected as f64));
        }
    }
    let mut s = Sampler::from_seed(seed);
    let mut pick = Sampler::from_seed(seed ^ 0x5eed);
    let mut stats = MediumStats::default();
    let r = state.r;
    for _ in 0..n {
        let u = pick.next_f32() * 3.0;
        let hero = if u < r.x {
            0
        } else if u < r.x + r.y {
            1
        } else {
            2
        };
        let path = PathChannels {
            hero,
            throughput: state.throughput,
        };
        let ff = sample_free_flight(
            est,
            &case.medium,
            &case.ray,
            case.t0,
            case.t1,
            path,
            &mut s,
            &mut stats,
        );
        let (bin, weight, ratio) = match ff {
            FreeFlight::Collision {
                t,
                weight,
                pdf_ratio,
                ..
            } => (
                (((t - a) / (b - a)) * bins as f32).clamp(0.0, bins as f32 - 1.0) as usize,
                weight,
                pdf_ratio,
            ),
            FreeFlight::Escaped { weight, pdf_ratio } => (bins, weight, pdf_ratio),
        };
        let d = (r * ratio).element_sum() / 3.0;
        let w = weight / d;
        for i in 0..=bins {
            for c in 0..3 {
                out[i * 3 + c]
                    .0
                    .push(if i == bin { w[c] as f64 } else { 0.0 });
            }
        }
    }
    out
}

fn chromatic_cases() -> Vec<Case> {
    let mut v: Vec<Case> = cases()
        .into_iter()
        .filter(|c| c.medium.is_chromatic())
        .collect();
    v.push(Case {
        name: "homogeneous-chromatic",
        medium: homogeneous(Rgb::new(0.2, 0.6, 1.5)),
        ray: Ray::new(Vec3::ZERO, Vec3::Z),
        t0: 0.0,
        t1: 2.0,
    });
    v.push(Case {
        name: "dense-voxel-chromatic",
        medium: het(dense_voxel(), Rgb::new(1.0, 0.5, 0.25), unit_box()),
        ray: cases()[3].ray,
        t0: 0.0,
        t1: 3.0,
    });
    v
}

fn z_failures(bins: &[(Moments, f64)], z_crit: f64, label: &str) -> Vec<String> {
    bins.iter()
        .enumerate()
        .filter_map(|(i, (m, e))| {
            let se = m.stderr();
            let z = if se > 0.0 {
                (m.mean() - e) / se
            } else if (m.mean() - e).abs() < 1e-6 {
                0.0
            } else {
                f64::INFINITY
            };
            (z.abs() > z_crit).then(|| {
                format!(
                    "{label} bin {} channel {}: mean {:.5} expected {e:.5} z {z:.2}\n",
                    i / 3,
                    i % 3,
                    m.mean()
                )
            })
        })
        .collect()
}

#[test]
fn chromatic_weighted_distances_follow_each_channel() {
    let n = 30_000;
    let cases = chromatic_cases();
    let tests = cases.len() * 2 * PATH_STATES.len() * 9 * 3;
    let z_crit = normal_upper_quantile(sidak(ALPHA, tests) / 2.0);
    let mut bad = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        for est in FreeFlightEstimator::ALL {
            for (j, state) in PATH_STATES.iter().enumerate() {
                let seed = 700 + 10 * i as u64 + j as u64;
                let bins = weighted_bins(est, case, *state, n, seed, 1.0);
                bad.extend(z_failures(
                    &bins,
                    z_crit,
                    &format!("{} {} r {:?}", case.name, est.name(), state.r),
                ));
            }
        }
    }
    write_diagnostics("free_flight_chromatic", &bad.concat());
    assert!(bad.is_empty(), "{}", bad.concat());
}

#[test]
fn weighted_bin_harness_rejects_a_wrong_density() {
    let case = &chromatic_cases()[0];
    for est in FreeFlightEstimator::ALL {
        let bins = weighted_bins(est, case, PATH_STATES[1], 30_000, 9, 1.1);
        let z_crit = normal_upper_quantile(sidak(ALPHA, 27) / 2.0);
        assert!(
            !z_failures(&bins, z_crit, "wrong").is_empty(),
            "{}: a 10% optical-depth error passed",
            est.name()
        );
    }
}

/// A hero drawn uniformly while the weights assume the path state `r`: the
/// harness sees that the pdf ratios must enter with the path's `r`.
#[test]
fn weighted_bin_harness_rejects_a_hero_drawn_against_the_path_state() {
    let case = chromatic_cases()
        .into_iter()
        .find(|c| c.name == "homogeneous-chromatic")
        .unwrap();
    let state = PathState {
        r: Rgb::ONE,
        throughput: Rgb::ONE,
    };
    // Weights with the skewed state's r, hero drawn uniformly (state r = 1):
    // emulate by drawing with r = 1 and weighting with r = PATH_STATES[1].r.
    let mut s = Sampler::from_seed(11);
    let mut stats = MediumStats::default();
    let r_wrong = PATH_STATES[1].r;
    let mut escape = [Moments::default(), Moments::default(), Moments::default()];
    for i in 0..30_000usize {
        let path = PathChannels {
            hero: i % 3,
            throughput: state.throughput,
        };
        let ff = sample_free_flight(
            FreeFlightEstimator::DeltaTracking,
            &case.medium,
            &case.ray,
            case.t0,
            case.t1,
            path,
            &mut s,
            &mut stats,
        );
        let (escaped, weight, ratio) = match ff {
            FreeFlight::Collision {
                weight, pdf_ratio, ..
            } => (false, weight, pdf_ratio),
            FreeFlight::Escaped { weight, pdf_ratio } => (true, weight, pdf_ratio),
        };
        let w = weight / ((r_wrong * ratio).element_sum() / 3.0);
        for c in 0..3 {
            escape[c].push(if escaped { w[c] as f64 } else { 0.0 });
        }
    }
    let truth = (-case.medium.optical_depth(&case.ray, case.t0, case.t1)).exp();
    let z_crit = normal_upper_quantile(sidak(ALPHA, 3) / 2.0);
    let worst = (0..3)
        .map(|c| ((escape[c].mean() - truth[c] as f64) / escape[c].stderr()).abs())
        .fold(0.0f64, f64::max);
    assert!(worst > z_crit, "wrong path state passed: worst |z| {worst}");
}
