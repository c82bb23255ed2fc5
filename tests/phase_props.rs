//! Properties every phase function must have: normalisation, reciprocity,
//! sampled pdf == evaluated pdf, moments (mean cosine, E[mu^2]), lobe
//! orientation, the inverse map, and robustness (no NaN/Inf, |mu| <= 1, unit
//! directions) over the parameter grid of issue 3.

use voltrace::math::{Vec2, Vec3};
use voltrace::phase::schlick::schlick_mean_cosine;
use voltrace::phase::{
    Cosine, HenyeyGreenstein, Isotropic, Lobe, ONE_MINUS_EPSILON, PhaseFunction, Rayleigh, Schlick,
};
use voltrace::sampling::{Sampler, warp::uniform_sphere};

fn hg(g: f32) -> Lobe {
    Lobe::HenyeyGreenstein(HenyeyGreenstein::new(g).unwrap())
}

fn schlick(k: f32) -> Lobe {
    Lobe::Schlick(Schlick::new(k).unwrap())
}

/// Models at several parameters (peaked ones included), with their exact
/// mean cosine computed independently of `mean_cosine()`.
fn models() -> Vec<(String, PhaseFunction, f64)> {
    let mut v = vec![
        ("isotropic".to_string(), PhaseFunction::isotropic(), 0.0),
        ("rayleigh".to_string(), PhaseFunction::rayleigh(), 0.0),
    ];
    for g in [0.0f32, 1e-3, 0.3, -0.3, 0.7, -0.7, 0.9, -0.9, 0.99, -0.99] {
        v.push((
            format!("hg {g}"),
            PhaseFunction::henyey_greenstein(g).unwrap(),
            g as f64,
        ));
    }
    for k in [0.0f32, 1e-3, 0.3, -0.3, 0.7, -0.7, 0.9, -0.9, 0.99, -0.99] {
        let want = schlick_closed_form(k as f64);
        v.push((
            format!("schlick {k}"),
            PhaseFunction::schlick(k).unwrap(),
            want,
        ));
    }
    v.push((
        "double hg".into(),
        PhaseFunction::mixture(&[(0.7, hg(0.8)), (0.3, hg(-0.3))]).unwrap(),
        0.7 * 0.8 - 0.3 * 0.3,
    ));
    v.push((
        "all four".into(),
        PhaseFunction::mixture(&[
            (1.0, Lobe::Isotropic(Isotropic)),
            (1.0, Lobe::Rayleigh(Rayleigh)),
            (1.0, hg(0.99)),
            (1.0, schlick(-0.6)),
        ])
        .unwrap(),
        0.25 * (0.99f32 as f64) + 0.25 * schlick_closed_form(-0.6f32 as f64),
    ));
    v
}

/// Schlick's mean cosine straight from the closed form (0 at k = 0; the
/// closed form is only used for |k| >= 1e-3 where f64 does not cancel badly).
fn schlick_closed_form(k: f64) -> f64 {
    if k == 0.0 {
        return 0.0;
    }
    if k.abs() < 0.01 {
        return 2.0 * k / 3.0 + 2.0 * k.powi(3) / 15.0;
    }
    1.0 / k - (1.0 - k * k) / (2.0 * k * k) * ((1.0 + k) / (1.0 - k)).ln()
}

/// `int_{-1}^{1} f(mu) dmu` for integrands peaked at mu = +-1: each half is
/// integrated in `s = ln(1 -+ mu)` (nodes dense near the poles) by composite
/// Simpson on 4000 intervals down to 1 -+ mu = 1e-12.
fn integrate_mu(f: impl Fn(f64) -> f64) -> f64 {
    let (s0, s1) = ((1e-12f64).ln(), 0.0f64);
    let n = 4000;
    let h = (s1 - s0) / n as f64;
    let mut total = 0.0;
    for sign in [1.0f64, -1.0] {
        let g = |s: f64| {
            let x = s.exp(); // 1 - mu (sign 1) or 1 + mu (sign -1)
            f(sign * (1.0 - x)) * x
        };
        let mut sum = g(s0) + g(s1);
        for i in 1..n {
            sum += g(s0 + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        total += sum * h / 3.0;
    }
    total
}

fn p64(p: &PhaseFunction) -> impl Fn(f64) -> f64 + '_ {
    |mu| p.eval_mu(mu as f32) as f64
}

#[test]
fn integrates_to_one_over_the_sphere() {
    for (name, p, _) in models() {
        let integral = 2.0 * std::f64::consts::PI * integrate_mu(p64(&p));
        assert!((integral - 1.0).abs() < 1e-4, "{name}: {integral}");
    }
}

#[test]
fn quadrature_is_not_fooled_by_a_wrong_normalisation() {
    // The old lecture's Rayleigh 3/4 (1 + mu^2) integrates to 4 pi, not 1.
    let i = 2.0 * std::f64::consts::PI * integrate_mu(|mu| 0.75 * (1.0 + mu * mu));
    assert!((i - 4.0 * std::f64::consts::PI).abs() < 1e-6);
}

#[test]
fn mean_cosine_and_second_moment_by_quadrature() {
    let two_pi = 2.0 * std::f64::consts::PI;
    for (name, p, want) in models() {
        let mean = two_pi * integrate_mu(|mu| mu * p64(&p)(mu));
        assert!(
            (mean - want).abs() < 1e-4,
            "{name}: quadrature {mean} vs {want}"
        );
        assert!(
            (p.mean_cosine() as f64 - want).abs() < 1e-6,
            "{name}: mean_cosine()"
        );
    }
    let r = PhaseFunction::rayleigh();
    let m2 = two_pi * integrate_mu(|mu| mu * mu * p64(&r)(mu));
    assert!((m2 - 0.4).abs() < 1e-6, "Rayleigh E[mu^2] = {m2}");
}

/// Monte Carlo mean and standard error of `f(mu)` over samples of `p` about a
/// random incoming direction.
fn mc_mean(p: &PhaseFunction, seed: u64, n: usize, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let mut rng = Sampler::from_seed(seed);
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let d_in = uniform_sphere(rng.next_2d());
        let s = p.sample(d_in, rng.next_2d());
        let x = f(d_in.dot(s.d_out) as f64);
        s1 += x;
        s2 += x * x;
    }
    let mean = s1 / n as f64;
    let var = (s2 / n as f64 - mean * mean).max(0.0);
    (mean, (var / n as f64).sqrt())
}

#[test]
fn sampled_moments_match_within_four_standard_errors() {
    for (i, (name, p, want)) in models().into_iter().enumerate() {
        let (mean, se) = mc_mean(&p, 100 + i as u64, 200_000, |mu| mu);
        assert!(
            (mean - want).abs() <= 4.0 * se,
            "{name}: {mean} +- {se} vs {want}"
        );
    }
    let (m2, se) = mc_mean(&PhaseFunction::rayleigh(), 7, 200_000, |mu| mu * mu);
    assert!(
        (m2 - 0.4).abs() <= 4.0 * se,
        "Rayleigh E[mu^2] = {m2} +- {se}"
    );
    // Schlick's closed form, at the fit of g = 0.9: 0.942, not 0.9.
    let s = PhaseFunction::schlick_from_g(0.9).unwrap();
    let (mean, se) = mc_mean(&s, 8, 200_000, |mu| mu);
    let want = schlick_mean_cosine(Schlick::from_g(0.9).unwrap().k() as f64);
    assert!((mean - want).abs() <= 4.0 * se && (want - 0.9418).abs() < 1e-4);
}

#[test]
fn moment_test_can_fail() {
    // HG sampled with the wrong sign has mean cosine -g: 4 standard errors of
    // 2e5 samples are far below 2 g = 0.6.
    let p = PhaseFunction::henyey_greenstein(-0.3).unwrap();
    let (mean, se) = mc_mean(&p, 9, 200_000, |mu| mu);
    assert!((mean - 0.3).abs() > 4.0 * se);
}

fn random_dirs(seed: u64, n: usize) -> Vec<Vec3> {
    let mut rng = Sampler::from_seed(seed);
    (0..n).map(|_| uniform_sphere(rng.next_2d())).collect()
}

#[test]
fn reciprocal_and_rotation_invariant() {
    let dirs = random_dirs(11, 400);
    for (name, p, _) in models() {
        for pair in dirs.chunks(2) {
            let (a, b) = (pair[0], pair[1]);
            // swapping the two directions; reversing propagation
            assert_eq!(p.eval(a, b), p.eval(b, a), "{name}");
            assert_eq!(p.eval(a, b), p.eval(-b, -a), "{name}");
            let (v, pdf) = p.eval_pdf(a, b);
            assert_eq!((v, pdf), (p.eval(a, b), p.pdf(a, b)), "{name}");
            assert_eq!(
                p.eval(a, b),
                p.eval_cosine(&Cosine::between(a, b)),
                "{name}"
            );
            // From mu alone the value is as good as mu (a few ulps of 1 - mu
            // away from the peaks of these lobes).
            let from_mu = p.eval_mu(a.dot(b)) as f64;
            assert!(
                (p.eval(a, b) as f64 / from_mu - 1.0).abs() < value_tolerance(&name),
                "{name}"
            );
        }
    }
}

/// Relative tolerance between a value at a sampled direction and the value
/// re-evaluated from the f32 direction: mu is only known to a few ulps, and
/// the relative change of p per unit mu is at most `3 |g| / (1 - |g|)^2` (HG)
/// or `2 |k| / (1 - |k|)^2` (Schlick).
fn value_tolerance(name: &str) -> f64 {
    let param: f64 = name
        .split_whitespace()
        .last()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.99);
    let cond = 3.0 * param.abs() / (1.0 - param.abs()).powi(2);
    1e-5 + 8.0 * f32::EPSILON as f64 * cond.max(1.0)
}

#[test]
fn sampled_pdf_equals_value_and_evaluated_pdf() {
    let dirs = random_dirs(12, 64);
    let mut rng = Sampler::from_seed(13);
    for (name, p, _) in models() {
        let tol = value_tolerance(&name);
        for &d_in in &dirs {
            for _ in 0..64 {
                let s = p.sample(d_in, rng.next_2d());
                assert_eq!(s.value, s.pdf, "{name}");
                let (v, pdf) = p.eval_pdf(d_in, s.d_out);
                assert!(
                    ((s.pdf as f64) / (pdf as f64) - 1.0).abs() < tol,
                    "{name}: sampled pdf {} vs pdf {pdf}",
                    s.pdf
                );
                assert!(((s.value as f64) / (v as f64) - 1.0).abs() < tol, "{name}");
            }
        }
    }
}

#[test]
fn sample_mu_agrees_with_sample() {
    for (name, p, _) in models() {
        for i in 0..=50 {
            let u = (i as f32 / 50.0).min(ONE_MINUS_EPSILON);
            let mu = p.sample_mu(u);
            let d = p.sample(Vec3::Z, Vec2::new(u, 0.3)).d_out;
            assert!((d.z - mu).abs() < 1e-6, "{name}: u {u}");
            assert!(
                (p.sample_cosine(u).value - p.eval_mu(mu)).abs()
                    <= p.eval_mu(mu) * value_tolerance(&name) as f32
            );
        }
    }
}

#[test]
fn invert_maps_back_to_the_uniforms() {
    let dirs = random_dirs(14, 32);
    let mut rng = Sampler::from_seed(15);
    for (name, p, _) in models() {
        if matches!(p, PhaseFunction::Mixture(_)) {
            assert!(p.invert(Vec3::Z, Vec3::X).is_none());
            continue;
        }
        for &d_in in &dirs {
            for _ in 0..32 {
                let u = rng.next_2d();
                let s = p.sample(d_in, u);
                let back = p.invert(d_in, s.d_out).unwrap();
                // u.x = F(mu): error ~ dF/dmu * (mu error) = 2 pi p * a few ulps.
                let tol_x = 1e-5 + 2.0 * std::f32::consts::PI * s.pdf * 4e-7;
                assert!((back.x - u.x).abs() < tol_x, "{name}: {u} -> {back}");
                // the azimuth is ill-conditioned where sin(theta) is tiny
                let sin = (1.0 - d_in.dot(s.d_out).powi(2)).max(0.0).sqrt();
                let dphi = (back.y - u.y).abs();
                let dphi = dphi.min(1.0 - dphi);
                assert!(dphi < 1e-5 + 1e-6 / sin.max(1e-12), "{name}: {u} -> {back}");
            }
        }
    }
}

fn forward_fraction(p: &PhaseFunction, seed: u64, n: usize) -> f64 {
    let mut rng = Sampler::from_seed(seed);
    let d_in = Vec3::new(0.36, 0.48, -0.8);
    (0..n)
        .filter(|_| d_in.dot(p.sample(d_in, rng.next_2d()).d_out) > 0.0)
        .count() as f64
        / n as f64
}

#[test]
fn lobes_point_the_right_way() {
    let n = 100_000;
    for g in [0.9f32, -0.9] {
        let lobes: [(String, PhaseFunction, f64); 3] = [
            {
                let h = HenyeyGreenstein::new(g).unwrap();
                (
                    "hg".into(),
                    PhaseFunction::HenyeyGreenstein(h),
                    1.0 - h.cdf(0.0) as f64,
                )
            },
            {
                let s = Schlick::from_g(g).unwrap();
                (
                    "schlick(g)".into(),
                    PhaseFunction::Schlick(s),
                    1.0 - s.cdf(0.0) as f64,
                )
            },
            {
                let (a, b) = (
                    HenyeyGreenstein::new(g).unwrap(),
                    HenyeyGreenstein::new(-0.3 * g).unwrap(),
                );
                let m = PhaseFunction::mixture(&[
                    (0.8, Lobe::HenyeyGreenstein(a)),
                    (0.2, Lobe::HenyeyGreenstein(b)),
                ])
                .unwrap();
                let f = 0.8 * (1.0 - a.cdf(0.0) as f64) + 0.2 * (1.0 - b.cdf(0.0) as f64);
                ("mixture".into(), m, f)
            },
        ];
        for (i, (name, p, exact)) in lobes.iter().enumerate() {
            let f = forward_fraction(p, 20 + i as u64, n);
            let se = (exact * (1.0 - exact) / n as f64).sqrt();
            assert!(
                (f - exact).abs() <= 4.0 * se,
                "{name} g {g}: {f} vs {exact}"
            );
            // "most samples forward" (backward for g < 0), and the mean cosine
            // has the sign of g
            if g > 0.0 {
                assert!(
                    f > 0.5 && p.mean_cosine() > 0.5,
                    "{name} g {g}: forward {f}"
                );
            } else {
                assert!(
                    f < 0.5 && p.mean_cosine() < -0.5,
                    "{name} g {g}: forward {f}"
                );
            }
        }
    }
}

#[test]
fn robust_over_the_parameter_grid() {
    let params = [
        0.0f32, -0.0, 1e-7, -1e-7, 1e-3, -1e-3, 0.5, -0.5, 0.9, -0.9, 0.99, -0.99, 0.999, -0.999,
    ];
    let mut phases = vec![PhaseFunction::isotropic(), PhaseFunction::rayleigh()];
    for &g in &params {
        phases.push(PhaseFunction::henyey_greenstein(g).unwrap());
        phases.push(PhaseFunction::schlick(g).unwrap());
        if g.abs() < 0.999 {
            phases.push(PhaseFunction::schlick_from_g(g).unwrap());
        }
        phases.push(
            PhaseFunction::mixture(&[(0.0, hg(g)), (1.0, schlick(g)), (0.0, hg(-g))]).unwrap(),
        );
        phases.push(PhaseFunction::mixture(&[(0.5, hg(g)), (0.5, schlick(-g))]).unwrap());
    }
    let mut dirs = vec![
        Vec3::X,
        Vec3::Y,
        Vec3::Z,
        -Vec3::X,
        -Vec3::Y,
        -Vec3::Z,
        Vec3::new(-0.0, -0.0, -1.0),
        Vec3::new(-0.0, 0.0, 1.0),
        Vec3::new(-1.0, -0.0, -0.0),
        Vec3::new(-0.0, -1.0, 0.0),
    ];
    dirs.extend(random_dirs(16, 8));
    let us = [0.0f32, 0.5, ONE_MINUS_EPSILON];
    for p in &phases {
        for &d_in in &dirs {
            for &ux in &us {
                for &uy in &us {
                    let s = p.sample(d_in, Vec2::new(ux, uy));
                    let ctx = format!("{p:?} d_in {d_in:?} u ({ux}, {uy}): {s:?}");
                    assert!(
                        s.d_out.is_finite() && (s.d_out.length() - 1.0).abs() < 1e-5,
                        "{ctx}"
                    );
                    assert!(s.value.is_finite() && s.value > 0.0, "{ctx}");
                    assert!(s.pdf.is_finite() && s.pdf > 0.0, "{ctx}");
                    let mu = p.sample_mu(ux);
                    assert!(mu.is_finite() && mu.abs() <= 1.0, "{ctx}");
                    assert!(d_in.dot(s.d_out).abs() <= 1.0 + 1e-6, "{ctx}");
                    let (v, pdf) = p.eval_pdf(d_in, s.d_out);
                    assert!(
                        v.is_finite() && v > 0.0 && pdf.is_finite() && pdf > 0.0,
                        "{ctx}"
                    );
                    if let Some(u) = p.invert(d_in, s.d_out) {
                        assert!(
                            u.is_finite()
                                && (0.0..=1.0).contains(&u.x)
                                && (0.0..1.0).contains(&u.y),
                            "{ctx}"
                        );
                    }
                }
            }
            for mu in [-1.0f32, -0.0, 0.0, 1.0] {
                let v = p.eval_mu(mu);
                assert!(v.is_finite() && v > 0.0, "{p:?} mu {mu}");
            }
        }
    }
}

#[test]
fn tiny_anisotropy_does_not_cancel() {
    // REFERENCE.md: the naive HG inverse CDF gives |mu| > 1 for half the
    // samples at g = 1e-7; here mu stays within O(g) of the isotropic 2u - 1.
    for g in [1e-7f32, -1e-7] {
        let h = PhaseFunction::henyey_greenstein(g).unwrap();
        let s = PhaseFunction::schlick(g).unwrap();
        for i in 0..=1000 {
            let u = (i as f32 / 1000.0).min(ONE_MINUS_EPSILON);
            for p in [&h, &s] {
                let mu = p.sample_mu(u);
                assert!((mu - (2.0 * u - 1.0)).abs() < 3e-7, "{p:?} u {u}: {mu}");
            }
        }
    }
}

#[test]
fn rejects_unit_and_larger_anisotropy() {
    for g in [1.0f32, -1.0, 1.0001, -2.0, f32::NAN] {
        assert!(PhaseFunction::henyey_greenstein(g).is_err());
        assert!(PhaseFunction::schlick(g).is_err());
        assert!(PhaseFunction::schlick_from_g(g).is_err());
    }
    let e = PhaseFunction::henyey_greenstein(1.0).unwrap_err();
    assert_eq!(e.to_string(), "g = 1: must be in (-1, 1)");
}
