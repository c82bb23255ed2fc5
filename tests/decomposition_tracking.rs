//! Decomposition tracking (Kutz et al. 2017, section 5), issue 12.
//!
//! - grey free flights follow `sigma_t T` (Kolmogorov-Smirnov test of the
//!   probability-integral transform, as tests/estimator_free_flight.rs) on
//!   the shared test fields with grid, global and loose (x3) majorants;
//!   the harness rejects a 10% optical-depth error;
//! - the escape estimates the transmittance within 4 standard errors on every
//!   field, grey and chromatic (hero drawn by the path state, weights divided
//!   by the path-level average), and chromatic weighted distance bins match
//!   each channel's `T_c(a) - T_c(b)` (z-tests, Sidak);
//! - both kinds of real collision report their part's coefficients, whose
//!   ratio is the medium's albedo;
//! - on a dense grid under a loose global majorant it takes fewer density
//!   lookups than delta tracking (deterministic counts, printed);
//! - rendered, it agrees with the ray marcher in single scattering and with
//!   delta tracking in multiple scattering.

#[path = "estimator_support/mod.rs"]
mod estimator_support;
#[path = "freeflight_support/mod.rs"]
mod support;

use estimator_support::*;
use support::{ALPHA, box_scene, floor, grid, mc, raymarch, report};
use voltrace::estimator::{
    FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, sample_free_flight,
};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{Density, Heterogeneous, MajorantKind, Medium, VoxelGrid};
use voltrace::sampling::Sampler;
use voltrace::stats::z_test;

const DECOMP: FreeFlightEstimator = FreeFlightEstimator::DecompositionTracking;

/// The same medium with another majorant (`loose` multiplies its bounds).
fn with_majorant(m: &Medium, kind: MajorantKind, loose: f32) -> Medium {
    match m {
        Medium::Heterogeneous(h) => {
            let n = Heterogeneous::new(
                h.density().clone(),
                h.density_scale(),
                h.params().clone(),
                *h.placement(),
                kind,
            );
            Medium::Heterogeneous(if loose != 1.0 {
                n.with_majorant_scaled(loose)
            } else {
                n
            })
        }
        Medium::Homogeneous(_) => m.clone(),
    }
}

/// Every test field under a 16^3 grid, a global and a 3x loose global
/// majorant.
fn variants(chromatic: bool) -> Vec<(String, Case)> {
    let mut v = Vec::new();
    for c in cases() {
        if c.medium.is_chromatic() != chromatic {
            continue;
        }
        for (label, kind, loose) in [
            ("grid", MajorantKind::default(), 1.0),
            ("global", MajorantKind::Global, 1.0),
            ("global x3", MajorantKind::Global, 3.0),
        ] {
            v.push((
                format!("{} {label}", c.name),
                Case {
                    name: c.name,
                    medium: with_majorant(&c.medium, kind, loose),
                    ray: c.ray,
                    t0: c.t0,
                    t1: c.t1,
                },
            ));
        }
    }
    v
}

/// PIT samples of grey decomposition flights; `scale` multiplies the optical
/// depth used as the truth.
fn pit(case: &Case, n: usize, seed: u64, scale: f32) -> Vec<f64> {
    let mut s = Sampler::from_seed(seed);
    let mut extra = Sampler::from_seed(seed ^ 0xdead_beef);
    let mut stats = MediumStats::default();
    let t_total = (-scale * case.medium.optical_depth(&case.ray, case.t0, case.t1).x).exp() as f64;
    (0..n)
        .map(|i| {
            let path = PathChannels::new(i % 3);
            match sample_free_flight(
                DECOMP,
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
                    assert_eq!(weight, Rgb::ONE);
                    assert_eq!(pdf_ratio, Rgb::ONE);
                    assert!(t >= case.t0 && t < case.t1);
                    // Either part: albedo 0.7 (the fields' albedo).
                    let albedo = sigma_s.x / (sigma_a.x + sigma_s.x);
                    assert!((albedo - 0.7).abs() < 1e-5, "{sigma_a} {sigma_s}");
                    let tau =
                        scale as f64 * case.medium.optical_depth(&case.ray, case.t0, t).x as f64;
                    1.0 - (-tau).exp()
                }
                FreeFlight::Escaped { weight, pdf_ratio } => {
                    assert_eq!((weight, pdf_ratio), (Rgb::ONE, Rgb::ONE));
                    1.0 - t_total + t_total * extra.next_f64()
                }
            }
        })
        .collect()
}

#[test]
fn grey_distances_follow_sigma_t_times_transmittance() {
    let n = 12_000;
    let v = variants(false);
    let crit = ks_critical(sidak(ALPHA, v.len()), n);
    let mut lines = String::new();
    let mut bad = Vec::new();
    for (i, (name, case)) in v.iter().enumerate() {
        let d = ks_uniform(pit(case, n, 300 + i as u64, 1.0));
        let line = format!("{name}: D = {d:.5} (critical {crit:.5})\n");
        if d > crit {
            bad.push(line.clone());
        }
        lines.push_str(&line);
    }
    write_diagnostics("decomposition_ks", &lines);
    eprint!("{lines}");
    assert!(bad.is_empty(), "{}", bad.concat());
}

#[test]
fn the_ks_harness_rejects_a_wrong_density() {
    let n = 12_000;
    let (_, case) = &variants(false)[3]; // ramp, grid majorant
    let d = ks_uniform(pit(case, n, 5, 1.1));
    let crit = ks_critical(ALPHA, n);
    eprintln!("wrong density: D = {d:.4} (critical {crit:.4})");
    assert!(d > crit);
}

/// Path states (as tests/estimator_free_flight.rs): the hero is drawn with
/// probability `r_h / 3`.
const STATES: [Rgb; 3] = [Rgb::ONE, Rgb::new(2.2, 0.6, 0.2), Rgb::new(0.05, 0.45, 2.5)];

/// Weighted masses of up to 8 distance bins and the escape, per channel, of
/// hero-channel decomposition flights with the hero drawn by path state `r`
/// and the weights divided by `mean(r_weight * pdf_ratio)` (right when
/// `r_weight == r`).
fn weighted_bins(case: &Case, r: Rgb, r_weight: Rgb, n: usize, seed: u64) -> Vec<(Moments, f64)> {
    let (a, b) = match &case.medium {
        Medium::Heterogeneous(h) => {
            let (_, a, b) = h.segment(&case.ray, case.t0, case.t1).unwrap();
            (a, b)
        }
        Medium::Homogeneous(_) => (case.t0, case.t1),
    };
    // 8 equal bins, adjacent ones pooled until every channel expects at
    // least 20 of the n samples' worth of mass (a bin expecting 3 samples
    // is empty 5% of the time: its sample variance is 0 and says nothing).
    let fine = 8;
    let tr = |t: f32| (-case.medium.optical_depth(&case.ray, case.t0, t)).exp();
    let mut edges = vec![a];
    for i in 1..=fine {
        let e = a + (b - a) * i as f32 / fine as f32;
        let last = *edges.last().unwrap();
        let mass = (tr(last) - tr(e)).min_element() as f64;
        if mass * n as f64 >= 20.0 || i == fine {
            edges.push(e);
        }
    }
    if edges.len() > 2 {
        let k = edges.len();
        let mass = (tr(edges[k - 2]) - tr(edges[k - 1])).min_element() as f64;
        if mass * (n as f64) < 20.0 {
            edges.remove(k - 2);
        }
    }
    let bins = edges.len() - 1;
    let mut out: Vec<(Moments, f64)> = Vec::new();
    for i in 0..=bins {
        for c in 0..3 {
            let expected = if i < bins {
                tr(edges[i])[c] - tr(edges[i + 1])[c]
            } else {
                tr(case.t1)[c]
            };
            out.push((Moments::default(), expected as f64));
        }
    }
    let mut s = Sampler::from_seed(seed);
    let mut pick = Sampler::from_seed(seed ^ 0x5eed);
    let mut stats = MediumStats::default();
    for _ in 0..n {
        let u = pick.next_f32() * 3.0;
        let hero = if u < r.x {
            0
        } else if u < r.x + r.y {
            1
        } else {
            2
        };
        let ff = sample_free_flight(
            DECOMP,
            &case.medium,
            &case.ray,
            case.t0,
            case.t1,
            PathChannels::new(hero),
            &mut s,
            &mut stats,
        );
        let (bin, weight, ratio) = match ff {
            FreeFlight::Collision {
                t,
                weight,
                pdf_ratio,
                sigma_a,
                sigma_s,
            } => {
                // Both parts have the medium's per-channel albedo 0.7.
                let albedo = sigma_s / (sigma_a + sigma_s);
                assert!((albedo - Rgb::splat(0.7)).abs().max_element() < 1e-5);
                (
                    edges[1..].partition_point(|&e| e <= t).min(bins - 1),
                    weight,
                    pdf_ratio,
                )
            }
            FreeFlight::Escaped { weight, pdf_ratio } => (bins, weight, pdf_ratio),
        };
        assert!(weight.is_finite() && ratio.is_finite());
        let w = weight / ((r_weight * ratio).element_sum() / 3.0);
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

fn bin_failures(bins: &[(Moments, f64)], z_crit: f64, label: &str) -> (Vec<String>, f64) {
    let mut worst = 0.0f64;
    let n = bins[0].0.n as f64;
    let bad = bins
        .iter()
        .enumerate()
        // An escape expecting fewer than 20 samples is not tested (see
        // `weighted_bins`).
        .filter(|(_, (_, e))| e * n >= 20.0)
        .filter_map(|(i, (m, e))| {
            let se = m.stderr();
            let z = if se > 0.0 {
                (m.mean() - e) / se
            } else if (m.mean() - e).abs() < 1e-6 {
                0.0
            } else {
                f64::INFINITY
            };
            worst = worst.max(z.abs());
            (z.abs() > z_crit).then(|| {
                format!(
                    "{label} bin {} channel {}: {:.5} vs {e:.5} (z {z:.2})\n",
                    i / 3,
                    i % 3,
                    m.mean()
                )
            })
        })
        .collect();
    (bad, worst)
}

fn chromatic_variants() -> Vec<(String, Case)> {
    let mut v = variants(true);
    let dense = cases()
        .into_iter()
        .find(|c| c.name == "dense-voxel")
        .unwrap();
    for (label, kind) in [
        ("grid", MajorantKind::default()),
        ("global", MajorantKind::Global),
    ] {
        v.push((
            format!("dense-voxel-chromatic {label}"),
            Case {
                name: "dense-voxel-chromatic",
                medium: with_majorant(
                    &het(dense_voxel(), Rgb::new(1.0, 0.5, 0.25), unit_box()),
                    kind,
                    1.0,
                ),
                ray: dense.ray,
                t0: dense.t0,
                t1: dense.t1,
            },
        ));
    }
    v
}

#[test]
fn chromatic_weighted_distances_follow_each_channel() {
    let n = 30_000;
    let v = chromatic_variants();
    // At most 9 bins of 3 channels per case and state.
    let tests = v.len() * STATES.len() * 27;
    let z_crit = normal_upper_quantile(sidak(ALPHA, tests) / 2.0);
    let mut bad = Vec::new();
    let mut worst = 0.0f64;
    for (i, (name, case)) in v.iter().enumerate() {
        for (j, r) in STATES.iter().enumerate() {
            let bins = weighted_bins(case, *r, *r, n, 900 + 10 * i as u64 + j as u64);
            let (b, w) = bin_failures(&bins, z_crit, &format!("{name} r {r}"));
            worst = worst.max(w);
            bad.extend(b);
        }
    }
    eprintln!("chromatic bins: worst |z| {worst:.2} (threshold {z_crit:.2})");
    write_diagnostics("decomposition_chromatic", &bad.concat());
    assert!(bad.is_empty(), "{}", bad.concat());
}

/// The hero drawn by a skewed path state but weighted as if uniform: the
/// bins see it.
#[test]
fn the_bin_harness_rejects_weights_with_the_wrong_path_state() {
    let v = chromatic_variants();
    let (name, case) = &v[0];
    let bins = weighted_bins(case, STATES[1], Rgb::ONE, 30_000, 17);
    let z_crit = normal_upper_quantile(sidak(ALPHA, 27) / 2.0);
    let (bad, worst) = bin_failures(&bins, z_crit, name);
    eprintln!("wrong state: worst |z| {worst:.2} (threshold {z_crit:.2})");
    assert!(!bad.is_empty());
}

/// The escape estimates the transmittance within 4 standard errors, grey and
/// chromatic, with every majorant.
#[test]
fn escapes_estimate_the_transmittance_within_four_standard_errors() {
    let n = 40_000;
    let mut v = variants(false);
    v.extend(chromatic_variants());
    let mut lines = String::new();
    for (i, (name, case)) in v.iter().enumerate() {
        let truth = case.truth();
        let mut s = Sampler::from_seed(40 + i as u64);
        let mut stats = MediumStats::default();
        let mut m = [Moments::default(), Moments::default(), Moments::default()];
        for k in 0..n {
            let ff = sample_free_flight(
                DECOMP,
                &case.medium,
                &case.ray,
                case.t0,
                case.t1,
                PathChannels::new(k % 3),
                &mut s,
                &mut stats,
            );
            let w = match ff {
                FreeFlight::Escaped { weight, pdf_ratio } => {
                    weight / (pdf_ratio.element_sum() / 3.0)
                }
                FreeFlight::Collision { .. } => Rgb::ZERO,
            };
            for c in 0..3 {
                m[c].push(w[c] as f64);
            }
        }
        for c in 0..3 {
            let z = (m[c].mean() - truth[c] as f64) / m[c].stderr().max(1e-12);
            lines.push_str(&format!(
                "{name} channel {c}: {:.5} +- {:.5} vs {:.5} (z {z:.2})\n",
                m[c].mean(),
                m[c].stderr(),
                truth[c]
            ));
            assert!(
                agrees(&m[c], truth[c] as f64),
                "{name} channel {c}: {lines}"
            );
        }
    }
    write_diagnostics("decomposition_transmittance", &lines);
}

/// A dense 16^3 grid (density 4..8 with one hot voxel of 40) under a global
/// majorant: the majorant is loose almost everywhere.
fn dense_grid_medium(kind: MajorantKind) -> Medium {
    let n = 16usize;
    let mut data = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|v| (v as f32 + 0.5) / n as f32);
                data.push(
                    6.0 + 2.0 * (7.0 * p[0]).sin() * (5.0 * p[1] + 1.0).cos() * (3.0 * p[2]).cos(),
                );
            }
        }
    }
    data[(8 * n + 8) * n + 8] = 40.0;
    let g = Density::Grid(VoxelGrid::new([n as u32; 3], data).unwrap());
    with_majorant(&het(g, Rgb::splat(1.0), unit_box()), kind, 1.0)
}

fn lookups(est: FreeFlightEstimator, m: &Medium, n: usize) -> (MediumStats, f64) {
    let mut s = Sampler::from_seed(8);
    let mut stats = MediumStats::default();
    let start = std::time::Instant::now();
    for i in 0..n {
        let y = 0.05 + 0.9 * ((i * 7919) % 1000) as f32 / 1000.0;
        let ray = Ray::new(
            Vec3::new(-0.5, y, 0.37),
            Vec3::new(1.0, 0.05, 0.1).normalize(),
        );
        let _ = sample_free_flight(
            est,
            m,
            &ray,
            0.0,
            4.0,
            PathChannels::new(0),
            &mut s,
            &mut stats,
        );
    }
    (stats, start.elapsed().as_secs_f64())
}

/// Deterministic counts (fixed seed); the times are printed, not asserted.
#[test]
fn decomposition_takes_fewer_lookups_than_delta_under_a_loose_global_majorant() {
    let n = 20_000;
    let mut lines = String::new();
    for (label, kind) in [
        ("global", MajorantKind::Global),
        ("grid 16^3", MajorantKind::default()),
    ] {
        let m = dense_grid_medium(kind);
        let (delta, t_delta) = lookups(FreeFlightEstimator::DeltaTracking, &m, n);
        let (dec, t_dec) = lookups(DECOMP, &m, n);
        lines.push_str(&format!(
            "{label} majorant: delta {} lookups ({:.3}/flight, {:.1}% null, {:.3} s), decomposition {} lookups ({:.3}/flight, {:.1}% null, {:.3} s); ratio {:.3}\n",
            delta.density_lookups,
            delta.density_lookups as f64 / n as f64,
            100.0 * delta.null_fraction(),
            t_delta,
            dec.density_lookups,
            dec.density_lookups as f64 / n as f64,
            100.0 * dec.null_fraction(),
            t_dec,
            dec.density_lookups as f64 / delta.density_lookups as f64,
        ));
        assert_eq!(delta.majorant_violations + dec.majorant_violations, 0);
        assert!(dec.density_lookups < delta.density_lookups, "{lines}");
    }
    write_diagnostics("decomposition_cost", &lines);
    eprint!("{lines}");
}

const PHASE: &str = "{ type = \"hg\", g = 0.5 }";

#[test]
fn single_scattering_matches_raymarch() {
    for (name, medium) in [
        (
            "grid",
            grid(
                1.5,
                "0.2",
                "0.8",
                PHASE,
                "{ type = \"grid\", resolution = 8 }",
            ),
        ),
        (
            "global",
            grid(1.5, "0.2", "0.8", PHASE, "{ type = \"global\" }"),
        ),
        (
            "chromatic",
            grid(
                1.5,
                "0.2",
                "[0.3, 0.8, 1.6]",
                PHASE,
                "{ type = \"global\" }",
            ),
        ),
    ] {
        for light in ["area", "directional"] {
            let text = box_scene(&medium, light, 384, "");
            let (_, reference) = support::common::render_str(&text, &raymarch());
            let (z, _) = support::agrees_with(
                &format!("{name} {light}"),
                &text,
                &mc("decomposition", "transmittance", "direction", true),
                &reference.image,
                floor(&reference.image),
            );
            assert!(z.passed, "{name} {light}: {z:?}");
        }
    }
}

#[test]
fn multiple_scattering_matches_delta_tracking() {
    for (name, medium) in [
        (
            "grey",
            grid(3.0, "0.1", "0.9", PHASE, "{ type = \"global\" }"),
        ),
        (
            "chromatic",
            grid(
                3.0,
                "0.1",
                "[0.5, 0.9, 1.8]",
                PHASE,
                "{ type = \"grid\", resolution = 8 }",
            ),
        ),
    ] {
        let text = box_scene(
            &medium,
            "area+environment",
            512,
            "max_depth = \"unlimited\"\nrr_depth = 3",
        );
        let (_, reference) =
            support::common::render_str(&text, &mc("delta", "transmittance", "direction", false));
        let mut ov = mc("decomposition", "transmittance", "direction", false);
        ov.seed = Some(23);
        let (_, test) = support::common::render_str(&text, &ov);
        let z = z_test(&test.image, &reference.image, ALPHA, 0.0);
        report(&format!("multiple {name}"), &z);
        assert!(z.passed, "{name}: {z:?}");
    }
}
