//! Issue 9, items 2, 3 and 7: residual ratio tracking (and ratio tracking)
//! never give a non-finite estimate, stay unbiased where an `f32` weight
//! overflowed, stop in dense media after a number of lookups bounded by their
//! stopping rule (not growing with the optical depth), stay unbiased with a
//! majorant that is too low while counting the violations; and every
//! estimator gives a defined, finite value for invalid and degenerate
//! queries, with bounded lookups.

#[path = "estimator_support/mod.rs"]
mod support;

use support::*;
use voltrace::estimator::residual::residual_bound;
use voltrace::estimator::{
    FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, ResidualControl,
    TransmittanceEstimator, sample_free_flight, transmittance,
};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{
    Blob, Blobs, ConstantDensity, Density, Heterogeneous, Homogeneous, MajorantKind, Medium,
    MediumParams, Noise, Placement,
};
use voltrace::sampling::Sampler;

const MEAN: TransmittanceEstimator = TransmittanceEstimator::ResidualRatioTracking {
    control: ResidualControl::Mean,
};
const MIN: TransmittanceEstimator = TransmittanceEstimator::ResidualRatioTracking {
    control: ResidualControl::Min,
};

fn all_estimators() -> Vec<TransmittanceEstimator> {
    vec![
        TransmittanceEstimator::ClosedForm,
        TransmittanceEstimator::DeltaTracking,
        TransmittanceEstimator::RatioTracking,
        MEAN,
        MIN,
        TransmittanceEstimator::RayMarching { step: 0.05 },
        TransmittanceEstimator::UnbiasedRayMarching,
    ]
}

fn grey(density: Density, scale: f32, kind: MajorantKind) -> Medium {
    Medium::Heterogeneous(Heterogeneous::new(
        density,
        scale,
        MediumParams::new(Rgb::splat(0.3), Rgb::splat(0.7)),
        unit_box(),
        kind,
    ))
}

/// A narrow Gaussian (sd 0.1, peak 6) at the cube's centre: with one global
/// majorant its mean control is ~1/60 of the bound, so on rays through the
/// thin tail the mean-control factors are ~1.016 each, and an `f32` product
/// of thousands of them overflowed while `exp(-tau_c)` underflowed (`inf * 0`).
fn narrow_blob() -> Density {
    Density::Blobs(Blobs {
        blobs: vec![Blob::new(Vec3::splat(0.5), 0.1, 6.0, Vec3::ZERO, Vec3::ONE)],
    })
}

/// Rays 1e-4 rad off the x axis at heights `y` through the cube.
fn grazing(y: f32) -> Ray {
    let a = 1e-4f32;
    Ray::new(Vec3::new(-0.5, y, 0.5), Vec3::new(a.cos(), a.sin(), 0.0))
}

#[test]
fn residual_estimates_are_always_finite() {
    // The blob and a ramp slab (the mean control of a global majorant is
    // mid-ramp, so rays along the thin side multiply factors near 2), with
    // global and grid majorants, densities up to 1000x.
    let mut media = Vec::new();
    for kind in [MajorantKind::Global, MajorantKind::default()] {
        for scale in [300.0, 1000.0] {
            media.push((
                format!("blob {} x{scale}", kind.name()),
                grey(narrow_blob(), scale, kind),
                grazing(0.05),
            ));
            media.push((
                format!("blob {} x{scale} y 0.15", kind.name()),
                grey(narrow_blob(), scale, kind),
                grazing(0.15),
            ));
        }
        for scale in [30.0, 100.0] {
            media.push((
                format!("ramp slab {} x{scale}", kind.name()),
                grey(ramp(), scale, kind),
                Ray::new(Vec3::new(0.01, -0.5, 0.5), Vec3::Y),
            ));
        }
    }
    let mut s = Sampler::from_seed(21);
    for (name, m, ray) in &media {
        for est in [MEAN, MIN, TransmittanceEstimator::RatioTracking] {
            for _ in 0..1000 {
                let t = transmittance(est, m, ray, 0.0, 4.0, &mut s, &mut no_stats()).x;
                assert!(t.is_finite(), "{name} {est:?}: {t}");
            }
        }
    }
}

#[test]
fn residual_is_unbiased_where_an_f32_weight_overflowed() {
    // Before the f64 running weight, 100% (y = 0.05) and 93% (y = 0.15) of
    // these mean-control estimates were NaN.
    let m = grey(narrow_blob(), 1000.0, MajorantKind::Global);
    let mut s = Sampler::from_seed(22);
    let mut report = String::new();
    for y in [0.05, 0.15] {
        let ray = grazing(y);
        let truth = (-m.optical_depth(&ray, 0.0, 4.0).x as f64).exp();
        for est in [MEAN, MIN] {
            let mut mo = Moments::default();
            for _ in 0..4000 {
                mo.push(transmittance(est, &m, &ray, 0.0, 4.0, &mut s, &mut no_stats()).x as f64);
            }
            report += &format!(
                "y {y} {est:?}: {} +- {} vs {truth}\n",
                mo.mean(),
                mo.stderr()
            );
            assert!(agrees(&mo, truth), "{report}");
        }
    }
    write_diagnostics("residual-overflow-prone", &report);
}

#[test]
fn residual_is_unbiased_on_the_test_fields_with_a_global_majorant() {
    let mut s = Sampler::from_seed(23);
    for case in cases() {
        let Medium::Heterogeneous(h) = &case.medium else {
            unreachable!()
        };
        let global = Medium::Heterogeneous(Heterogeneous::new(
            h.density().clone(),
            h.density_scale(),
            h.params().clone(),
            *h.placement(),
            MajorantKind::Global,
        ));
        let truth = (-global.optical_depth(&case.ray, case.t0, case.t1)).exp();
        for est in [MEAN, MIN] {
            let mut mo = [Moments::default(), Moments::default(), Moments::default()];
            for _ in 0..4000 {
                let t = transmittance(
                    est,
                    &global,
                    &case.ray,
                    case.t0,
                    case.t1,
                    &mut s,
                    &mut no_stats(),
                );
                for c in 0..3 {
                    mo[c].push(t[c] as f64);
                }
            }
            for c in 0..3 {
                assert!(
                    agrees(&mo[c], truth[c] as f64),
                    "{} {est:?} channel {c}: {} +- {} vs {}",
                    case.name,
                    mo[c].mean(),
                    mo[c].stderr(),
                    truth[c]
                );
            }
        }
    }
}

/// The stopping rule's bound on the expected lookups of one estimate (see
/// `estimator::weight`): `int sigma min(1, c T(ta, t) / 2^-126) dt`, with `c =
/// 1` for ratio tracking (weight >= 2^-126 when alive at a lookup) and `c = e`
/// for residual ratio tracking (its control is folded lazily: weight >=
/// 2^-126 / e). Along a ray whose cells have density >= `rho_min` (the cells'
/// lower bounds) and rate <= `k r_max`, `T(ta, t) <= exp(-k rho_min (t -
/// ta))`, so the integral is at most `(r_max / rho_min) (ln(c 2^126) + 1)`,
/// whatever the optical depth. It is nearly reached in a uniform medium with
/// one global cell (the dense voxel field away from its voxel: within 1% for
/// ratio tracking, 0.5% for residual), so the test allows 4 standard errors
/// above it.
fn lookup_bound(
    m: &Medium,
    ray: &Ray,
    lazy: bool,
    rate: impl Fn(&Heterogeneous, usize) -> f32,
) -> f64 {
    let Medium::Heterogeneous(h) = m else {
        unreachable!()
    };
    let (lr, ta, tb) = h.segment(ray, 0.0, 4.0).unwrap();
    let grid = h.majorant();
    let (mut r_max, mut rho_min) = (0.0f64, f64::INFINITY);
    for seg in grid.walk(lr.o, lr.d, ta, tb) {
        r_max = r_max.max(rate(h, seg.index) as f64);
        rho_min = rho_min.min(grid.min[seg.index] as f64);
    }
    let nats = 126.0 * std::f64::consts::LN_2 + if lazy { 1.0 } else { 0.0 };
    (r_max / rho_min) * (nats + 1.0)
}

/// Runs `estimate` 100 times, adds its mean density lookups per estimate
/// (with their standard error) to `report` under `label`, and fails unless
/// the mean is within 4 standard errors of `bound`.
fn check_lookups(
    report: &mut String,
    label: &str,
    bound: f64,
    mut estimate: impl FnMut(&mut MediumStats),
) {
    let mut lookups = Moments::default();
    for _ in 0..100 {
        let mut stats = MediumStats::default();
        estimate(&mut stats);
        lookups.push(stats.density_lookups as f64);
    }
    *report += &format!(
        "{label}: {:.1} +- {:.1} lookups/estimate, bound {bound:.1}\n",
        lookups.mean(),
        lookups.stderr()
    );
    assert!(lookups.mean() <= bound + 4.0 * lookups.stderr(), "{report}");
}

#[test]
fn dense_media_give_zero_after_a_bounded_number_of_lookups() {
    // Slabs of optical depth ~3e4 and ~3e8. Before: residual ratio tracking
    // made ~tau_r lookups (1.6e7 at 3e8) and ratio tracking's f32 weight
    // stuck at the smallest subnormal (2^-149 * 0.98 rounds back up).
    let ray = Ray::new(Vec3::new(-0.5, 0.5, 0.5), Vec3::X);
    let mut s = Sampler::from_seed(24);
    let mut report = String::new();
    for (fname, d) in [
        ("smooth-grid", smooth_grid()),
        ("dense-voxel", dense_voxel()),
        ("ramp", ramp()),
    ] {
        for kind in [MajorantKind::Global, MajorantKind::default()] {
            let unit_tau = grey(d.clone(), 1.0, kind).optical_depth(&ray, 0.0, 4.0).x;
            for tau in [3e4f32, 3e8] {
                let m = grey(d.clone(), tau / unit_tau, kind);
                for (est, control) in [
                    (TransmittanceEstimator::RatioTracking, None),
                    (MEAN, Some(ResidualControl::Mean)),
                    (MIN, Some(ResidualControl::Min)),
                ] {
                    let bound = lookup_bound(&m, &ray, control.is_some(), |h, c| match control {
                        None => h.majorant().max[c],
                        Some(ctrl) => residual_bound(h.majorant(), ctrl.of(h.majorant()), c),
                    });
                    let label = format!("{fname} {} tau {tau:e} {est:?}", kind.name());
                    check_lookups(&mut report, &label, bound, |stats| {
                        let t = transmittance(est, &m, &ray, 0.0, 4.0, &mut s, stats);
                        assert_eq!(t, Rgb::ZERO, "{label}");
                    });
                }
            }
        }
    }
    write_diagnostics("dense-lookups", &report);
}

#[test]
fn residual_with_a_too_low_majorant_is_unbiased_and_counts_violations() {
    // Before: cells whose scaled bounds collapsed (max == min == control)
    // were skipped without a lookup: 0.21 for T = 0.126 on the blob at x0.5,
    // 0.77 at x0.1, with (almost) no violations counted.
    let mut s = Sampler::from_seed(25);
    for case in cases() {
        let Medium::Heterogeneous(h) = &case.medium else {
            unreachable!()
        };
        let truth = case.truth().x as f64;
        for factor in [0.5, 0.1] {
            let low = Medium::Heterogeneous(h.clone().with_majorant_scaled(factor));
            for est in [MEAN, MIN] {
                let mut mo = Moments::default();
                let mut stats = MediumStats::default();
                for _ in 0..20_000 {
                    mo.push(
                        transmittance(est, &low, &case.ray, case.t0, case.t1, &mut s, &mut stats).x
                            as f64,
                    );
                }
                assert!(
                    stats.majorant_violations > 0,
                    "{} x{factor} {est:?}: no violation counted",
                    case.name
                );
                assert!(
                    agrees(&mo, truth),
                    "{} x{factor} {est:?}: {} +- {} vs {truth}",
                    case.name,
                    mo.mean(),
                    mo.stderr()
                );
            }
        }
    }
}

/// Every medium kind: homogeneous grey and chromatic, and each density type
/// (grey and chromatic, axis-aligned and transformed).
fn every_medium() -> Vec<(&'static str, Medium)> {
    let transformed =
        Placement::from_local_to_world(glam::Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 0.5, 1.5),
            glam::Quat::from_rotation_y(0.6),
            Vec3::new(-1.0, 0.2, 0.1),
        ));
    let het = |d: Density, k: Rgb, p: Placement| {
        Medium::Heterogeneous(Heterogeneous::new(
            d,
            1.0,
            MediumParams::new(k * 0.3, k * 0.7),
            p,
            MajorantKind::default(),
        ))
    };
    vec![
        (
            "homogeneous",
            Medium::Homogeneous(Homogeneous::new(MediumParams::new(
                Rgb::splat(0.2),
                Rgb::splat(0.5),
            ))),
        ),
        (
            "homogeneous chromatic",
            Medium::Homogeneous(Homogeneous::new(MediumParams::new(
                Rgb::splat(0.1),
                Rgb::new(0.2, 0.5, 0.9),
            ))),
        ),
        (
            "constant",
            het(
                Density::Constant(ConstantDensity(1.5)),
                Rgb::ONE,
                unit_box(),
            ),
        ),
        ("ramp", het(ramp(), Rgb::ONE, unit_box())),
        ("blobs", het(blob(), Rgb::ONE, unit_box())),
        (
            "noise",
            het(
                Density::Noise(Noise::new(0.6, 0.5, 5.0, 3, 3, Vec3::ZERO, Vec3::ONE)),
                Rgb::ONE,
                unit_box(),
            ),
        ),
        ("grid", het(smooth_grid(), Rgb::ONE, unit_box())),
        (
            "chromatic",
            het(blob(), Rgb::new(0.3, 0.7, 1.5), unit_box()),
        ),
        ("transformed", het(smooth_grid(), Rgb::ONE, transformed)),
    ]
}

#[test]
fn invalid_and_degenerate_queries_have_defined_results() {
    let o = Vec3::new(-1.0, 0.45, 0.5);
    let d = Vec3::new(1.0, 0.1, 0.05).normalize();
    let (nan, inf) = (f32::NAN, f32::INFINITY);
    // (ray, t_min, t_max, expected transmittance)
    let queries = [
        (Ray::new(Vec3::new(nan, 0.5, 0.5), d), 0.0, 4.0, 0.0),
        (Ray::new(Vec3::new(-inf, 0.5, 0.5), d), 0.0, 4.0, 0.0),
        (Ray::new(o, Vec3::new(nan, 0.0, 0.0)), 0.0, 4.0, 0.0),
        (Ray::new(o, Vec3::new(1.0, nan, 0.0)), 0.0, inf, 0.0),
        (Ray::new(o, Vec3::new(inf, 0.0, 0.0)), 0.0, 4.0, 0.0),
        (Ray::new(o, Vec3::ZERO), 0.0, 4.0, 0.0),
        (Ray::new(o, Vec3::new(-0.0, 0.0, -0.0)), 0.0, inf, 0.0),
        (Ray::new(o, d), nan, 4.0, 0.0),
        (Ray::new(o, d), 0.0, nan, 0.0),
        (Ray::new(o, d), -inf, 4.0, 0.0),
        (Ray::new(o, d), inf, inf, 0.0),
        (Ray::new(o, d), 3.0, 1.0, 1.0),
        (Ray::new(o, d), 1.5, 1.5, 1.0),
        (Ray::new(o, d), 0.0, -inf, 1.0),
        (Ray::new(o, d * 7.0), 2.0, 1.0, 1.0),
    ];
    let mut s = Sampler::from_seed(26);
    for (name, m) in every_medium() {
        for &(ray, a, b, want) in &queries {
            for est in all_estimators() {
                let mut stats = MediumStats::default();
                let t = transmittance(est, &m, &ray, a, b, &mut s, &mut stats);
                assert_eq!(t, Rgb::splat(want), "{name} {est:?} {ray:?} [{a}, {b}]");
                assert_eq!(stats.density_lookups, 0, "{name} {est:?} {ray:?}");
            }
            for est in FreeFlightEstimator::ALL {
                let mut stats = MediumStats::default();
                let ff = sample_free_flight(
                    est,
                    &m,
                    &ray,
                    a,
                    b,
                    PathChannels::new(0),
                    &mut s,
                    &mut stats,
                );
                assert_eq!(
                    ff,
                    FreeFlight::Escaped {
                        weight: Rgb::splat(want),
                        pdf_ratio: Rgb::ONE,
                    },
                    "{name} {est:?} {ray:?} [{a}, {b}]"
                );
                assert_eq!(stats.density_lookups, 0);
            }
        }
    }
}

#[test]
fn infinite_segments_cost_what_the_medium_box_allows() {
    // t_max = inf through a heterogeneous medium: every estimator works on the
    // clipped chord; ray marching makes ceil(chord / step) lookups, and the
    // chord is at most the box's world diagonal.
    let mut s = Sampler::from_seed(27);
    let rays = [
        Ray::new(
            Vec3::new(-1.0, 0.45, 0.5),
            Vec3::new(1.0, 0.1, 0.05).normalize(),
        ),
        Ray::new(
            Vec3::new(0.3, 0.4, 0.5),
            Vec3::new(-0.2, 0.9, -0.3).normalize(),
        ),
    ];
    for (name, m) in every_medium() {
        for ray in &rays {
            for est in all_estimators() {
                let mut stats = MediumStats::default();
                let t = transmittance(est, &m, ray, 0.0, f32::INFINITY, &mut s, &mut stats);
                assert!(t.is_finite(), "{name} {est:?}: {t}");
                if m.is_homogeneous() {
                    assert_eq!(t, Rgb::ZERO, "{name}: an unbounded fog transmits nothing");
                    continue;
                }
                if let TransmittanceEstimator::RayMarching { step } = est {
                    let (lo, hi) = m.bounds().unwrap();
                    let steps = ((hi - lo).length() / step).ceil() as u64;
                    assert!(
                        stats.density_lookups <= steps,
                        "{name}: {} lookups > {steps}",
                        stats.density_lookups
                    );
                }
            }
        }
    }
}

#[test]
fn non_unit_directions_keep_the_callers_parameter() {
    // (o, 2 d) over [a / 2, b / 2] is the segment (o, d) over [a, b]: the
    // same estimates bit for bit (scaling by 2 is exact), and free-flight
    // collisions come back at half the unit ray's distance.
    let o = Vec3::new(-1.0, 0.45, 0.5);
    let d = Vec3::new(1.0, 0.1, 0.05).normalize();
    let (unit, double) = (Ray::new(o, d), Ray::new(o, d * 2.0));
    for (name, m) in every_medium() {
        for est in all_estimators() {
            let (mut s1, mut s2) = (Sampler::from_seed(28), Sampler::from_seed(28));
            for _ in 0..50 {
                let a = transmittance(est, &m, &unit, 0.5, 3.0, &mut s1, &mut no_stats());
                let b = transmittance(est, &m, &double, 0.25, 1.5, &mut s2, &mut no_stats());
                assert_eq!(a, b, "{name} {est:?}");
            }
        }
        for est in FreeFlightEstimator::ALL {
            let (mut s1, mut s2) = (Sampler::from_seed(29), Sampler::from_seed(29));
            for _ in 0..200 {
                let a = sample_free_flight(
                    est,
                    &m,
                    &unit,
                    0.5,
                    3.0,
                    PathChannels::new(0),
                    &mut s1,
                    &mut no_stats(),
                );
                let b = sample_free_flight(
                    est,
                    &m,
                    &double,
                    0.25,
                    1.5,
                    PathChannels::new(0),
                    &mut s2,
                    &mut no_stats(),
                );
                match (a, b) {
                    (
                        FreeFlight::Collision {
                            t: ta, weight: wa, ..
                        },
                        FreeFlight::Collision {
                            t: tb, weight: wb, ..
                        },
                    ) => {
                        assert_eq!((ta / 2.0, wa), (tb, wb), "{name} {est:?}");
                        assert!((0.25..1.5).contains(&tb));
                    }
                    (a, b) => assert_eq!(a, b, "{name} {est:?}"),
                }
            }
        }
        // A scale that is not a power of two: the deterministic estimators agree
        // with the unit ray to f32 rounding.
        let tripled = Ray::new(o, d * 3.0);
        for est in [
            TransmittanceEstimator::ClosedForm,
            TransmittanceEstimator::RayMarching { step: 0.05 },
        ] {
            let mut s = Sampler::from_seed(30);
            let a = transmittance(est, &m, &unit, 0.5, 3.0, &mut s, &mut no_stats());
            let b = transmittance(est, &m, &tripled, 0.5 / 3.0, 1.0, &mut s, &mut no_stats());
            assert!(
                (a - b).abs().max_element() <= 1e-5 * a.max_element() + 1e-7,
                "{name} {est:?}: {a} vs {b}"
            );
        }
    }
}

/// The null-scattering MIS shadow estimates (`estimator::nsmis`) follow the
/// same stopping rule: in slabs of optical depth ~3e4 and ~3e8 the ratio
/// pairing (delta tracking) and the decomposition pairing (minimum control,
/// folded lazily) return exactly 0, never NaN, within the lookup bound of
/// ratio tracking and of residual tracking with the minimum control. Before
/// (an `f32` product): the ratio pairing's weight stuck at the smallest
/// subnormal and walked the whole segment, returning 2^-149; the
/// decomposition pairing applied its control once at the end and so walked
/// the whole residual depth (measured before the change, 3 estimates each:
/// 7.4e6 lookups per estimate at 3e8 in the dense-voxel field under a global
/// majorant, 1.1e6 under the grid, 54,000 on the ramp; this test used to skip
/// that depth). Now 12 to 39 at 3e8 under the global majorant.
#[test]
fn null_scattering_shadow_estimates_stop_in_dense_media() {
    use voltrace::estimator::nsmis;
    let ray = Ray::new(Vec3::new(-0.5, 0.5, 0.5), Vec3::X);
    let mut s = Sampler::from_seed(25);
    let mut report = String::new();
    for (fname, d) in [
        ("smooth-grid", smooth_grid()),
        ("dense-voxel", dense_voxel()),
        ("ramp", ramp()),
    ] {
        for kind in [MajorantKind::Global, MajorantKind::default()] {
            let unit_tau = grey(d.clone(), 1.0, kind).optical_depth(&ray, 0.0, 4.0).x;
            for tau in [3e4f32, 3e8] {
                let m = grey(d.clone(), tau / unit_tau, kind);
                for (ff, lazy) in [
                    (FreeFlightEstimator::DeltaTracking, false),
                    (FreeFlightEstimator::DecompositionTracking, true),
                ] {
                    let bound = lookup_bound(&m, &ray, lazy, |h, c| {
                        let g = h.majorant();
                        if lazy {
                            (g.max[c] - g.min[c]).max(0.0)
                        } else {
                            g.max[c]
                        }
                    });
                    let label = format!("nsmis {fname} {} tau {tau:e} {ff:?}", kind.name());
                    check_lookups(&mut report, &label, bound, |stats| {
                        let t = nsmis::transmittance(ff, &m, &ray, 0.0, 4.0, &mut s, stats);
                        assert_eq!(t.tr, Rgb::ZERO, "{label}");
                        assert!(t.uni.is_finite() && t.light.is_finite(), "{t:?}");
                    });
                }
            }
        }
    }
    write_diagnostics("nsmis-dense-lookups", &report);
    eprint!("{report}");
}
