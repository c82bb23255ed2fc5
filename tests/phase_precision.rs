//! Floating-point precision of the phase functions (issue 9, items 5 and 6):
//!
//! 1. **Sampling**: `1 - mu`, `1 + mu`, `sin(theta)` and the value of each
//!    sampled cosine against an f64 reference on a dense (g, u) grid that
//!    includes g = +-0.99, +-0.999, +-0.999999 and u = 0, 2^-24, ..., 1 - 2^-24.
//! 2. **Evaluation near a sharp lobe**: `pdf(d_in, d_out)` at sampled
//!    directions against `sample().pdf` and against an f64 reference of the
//!    `f32` direction actually returned, at g = +-0.999 and +-0.9999.
//!
//! Every tolerance is derived, not tuned: `U = 2^-24` is the unit roundoff of
//! `f32` (every correctly rounded operation has relative error <= U); an
//! expression built only from sums and products of non-negative numbers has
//! condition number 1, so its relative error is at most (number of roundings
//! on the longest path) x U to first order. The counts are written next to
//! each bound. A subtraction of nearly equal numbers would have a condition
//! number `(|x| + |y|) / |x - y|`: that is what the old forms had (the
//! literal `1 - g + 2 g u` for g < 0 as u -> 1, `1 - dot(d_in, d_out)` for a
//! sharp lobe) and what these tests catch.
//!
//! The f64 references carry their own estimated error, which is added to each
//! bound and checked to be far below it.

use voltrace::math::{Vec2, Vec3};
use voltrace::phase::{
    Cosine, CosineSample, HenyeyGreenstein, Isotropic, Lobe, ONE_MINUS_EPSILON, PhaseFunction,
    Rayleigh, Schlick,
};
use voltrace::sampling::{Sampler, warp::uniform_sphere};

/// Unit roundoff of f32.
const U: f64 = f32::EPSILON as f64 / 2.0;
/// Unit roundoff of f64.
const U64: f64 = f64::EPSILON / 2.0;
const INV_4PI: f64 = 0.25 / std::f64::consts::PI;

/// Anisotropies of the grid: both signs, the near-isotropic ones of
/// REFERENCE.md sec. 3 and the near-delta ones of the issue.
fn params() -> Vec<f32> {
    let mut v = vec![0.0f32, -0.0];
    for p in [
        1e-7f32, 1e-5, 1e-3, 0.1, 0.3, 0.5, 0.7, 0.9, 0.95, 0.99, 0.999, 0.9999, 0.999_999,
    ] {
        v.push(p);
        v.push(-p);
    }
    v
}

/// Uniform numbers of the grid: a uniform grid of 1024 and both ends
/// resolved down to the last f32 (`2^-k` and `1 - 2^-k`, k = 1..24).
fn uniforms() -> Vec<f32> {
    let mut v: Vec<f32> = (0..1024).map(|i| i as f32 / 1024.0).collect();
    for k in 1..=24 {
        let e = (2.0f64).powi(-k);
        v.push(e as f32);
        v.push((1.0 - e) as f32);
        v.push((3.0 * e / 4.0) as f32);
        v.push((1.0 - 3.0 * e / 4.0) as f32);
    }
    v.extend([1e-20f32, 1e-7, 0.5 - 3e-8, 0.5 + 6e-8, ONE_MINUS_EPSILON]);
    v.retain(|u| (0.0..1.0).contains(u));
    v
}

/// An f64 reference value with its estimated relative error.
#[derive(Clone, Copy, Debug)]
struct Ref {
    value: f64,
    err: f64,
}

/// Reference `(1 - mu, 1 + mu, p)` of an exact inverse-CDF sample.
struct SampleRef {
    one_minus: Ref,
    one_plus: Ref,
    value: Ref,
}

/// HG in f64 with the **literal** `D = 1 - g + 2 g u` (REFERENCE.md's form),
/// whose cancellation for g < 0 is tolerable in f64: its relative error is
/// `U64 (|1 - g| + |2 g u|) / D` (<= 2e-10 on the grid). `t`, `t + 1 -+ g`
/// and the quotients inherit it at most once each (products and sums of
/// positive terms), hence the factor 4.
fn hg_ref(g: f32, u: f32) -> SampleRef {
    let (g, u) = (g as f64, u as f64);
    let d = 1.0 - g + 2.0 * g * u;
    let cond_d = ((1.0 - g).abs() + (2.0 * g * u).abs()) / d;
    let e = U64 * (4.0 * cond_d + 20.0);
    let t = (1.0 - g) * (1.0 + g) / d;
    let one_minus = (1.0 - g) * (1.0 - u) * (t + (1.0 - g)) / d;
    let one_plus = (1.0 + g) * u * (t + (1.0 + g)) / d;
    let value = INV_4PI * d * d * d / ((1.0 - g) * (1.0 - g) * (1.0 + g) * (1.0 + g));
    SampleRef {
        one_minus: Ref {
            value: one_minus,
            err: e,
        },
        one_plus: Ref {
            value: one_plus,
            err: e,
        },
        value: Ref {
            value,
            err: 3.0 * e,
        },
    }
}

/// The same map from REFERENCE.md's textbook inverse CDF
/// `mu = (1 + g^2 - t^2) / (2 g)`, as `1 - mu = (t^2 - (1 - g)^2) / (2 g)`, in
/// f64, with its error estimate (cancellation of the difference of squares).
/// Used only to check [`hg_ref`] where it is well conditioned.
fn hg_textbook_one_minus(g: f32, u: f32) -> Option<Ref> {
    if g == 0.0 {
        return None;
    }
    let (g, u) = (g as f64, u as f64);
    let d = 1.0 - g + 2.0 * g * u;
    let t = (1.0 - g) * (1.0 + g) / d;
    let num = t * t - (1.0 - g) * (1.0 - g);
    let cond = (t * t + (1.0 - g) * (1.0 - g)) / num.abs();
    let cond_d = ((1.0 - g).abs() + (2.0 * g * u).abs()) / d;
    Some(Ref {
        value: num / (2.0 * g),
        err: U64 * (8.0 * cond * (1.0 + cond_d) + 8.0),
    })
}

/// Schlick in f64 with the literal `E = 1 - k + 2 k u` (relative error
/// `U64 (|1 - k| + |2 k u|) / E`).
fn schlick_ref(k: f32, u: f32) -> SampleRef {
    let (k, u) = (k as f64, u as f64);
    let e = 1.0 - k + 2.0 * k * u;
    let cond_e = ((1.0 - k).abs() + (2.0 * k * u).abs()) / e;
    let err = U64 * (2.0 * cond_e + 10.0);
    SampleRef {
        one_minus: Ref {
            value: 2.0 * (1.0 - k) * (1.0 - u) / e,
            err,
        },
        one_plus: Ref {
            value: 2.0 * (1.0 + k) * u / e,
            err,
        },
        value: Ref {
            value: INV_4PI * e * e / ((1.0 - k) * (1.0 + k)),
            err: 2.0 * err,
        },
    }
}

/// Rayleigh in f64: Newton on the pole-side tail equation
/// `x (6 - 3 x + x^2) = 8 m`, `m = min(u, 1 - u)`, `x = 1 - |mu|`, iterated to
/// convergence from x = m (the derivative is >= 3 on [0, 1] and the map is
/// monotone, so it converges from any start in [0, 1]).
fn rayleigh_ref(u: f32) -> SampleRef {
    let u = u as f64;
    let m = u.min(1.0 - u);
    let w = 8.0 * m;
    let mut x = w / 6.0;
    for _ in 0..60 {
        x = (x - (x * (6.0 + x * (x - 3.0)) - w) / (3.0 * (2.0 + x * (x - 2.0)))).clamp(0.0, 1.0);
    }
    let (one_minus, one_plus) = if u >= 0.5 { (x, 2.0 - x) } else { (2.0 - x, x) };
    let mu = 1.0 - one_minus;
    let err = 16.0 * U64;
    SampleRef {
        one_minus: Ref {
            value: one_minus,
            err,
        },
        one_plus: Ref {
            value: one_plus,
            err,
        },
        value: Ref {
            value: 3.0 / (16.0 * std::f64::consts::PI) * (1.0 + mu * mu),
            err,
        },
    }
}

/// Relative error of `got` against a reference (0 when both are 0).
fn rel(got: f32, want: f64) -> f64 {
    if want == 0.0 {
        if got == 0.0 { 0.0 } else { f64::INFINITY }
    } else {
        (got as f64 / want - 1.0).abs()
    }
}

/// Rounding counts of the f32 sampling formulas (first order, condition 1).
struct Counts {
    one_minus: f64,
    one_plus: f64,
    value: f64,
}

/// HG, g < 0 (the longer path; g >= 0 has fewer roundings):
/// `a = 1 - g` (1), `b = 1 + g` (1), `1 - u` (1), `2 g (1 - u)` (1 more),
/// `D = b + 2 g (1 - u)` (sum of positives: max(1, 2) + 1 = 3),
/// `t = a b / D` (1 + 1 + 3 + 2 ops = 7), `t + a` (8),
/// `1 - mu = a (1 - u) (t + a) / D` (1 + 1 + 8 + 3 + 3 ops = 16),
/// `1 + mu = b u (t + b) / D` (1 + 0 + 8 + 3 + 3 ops = 15),
/// `p = INV_4PI D^3 / (a^2 b^2)` (1 for the constant + 9 + 2 + 2 + 7 ops = 21).
const HG_COUNTS: Counts = Counts {
    one_minus: 16.0,
    one_plus: 15.0,
    value: 21.0,
};

/// Schlick, k < 0 (the longer path): `E = b - 2 k (1 - u)` (3),
/// `1 - mu = 2 a (1 - u) / E` (1 + 1 + 3 + 2 ops = 7),
/// `1 + mu = 2 b u / E` (1 + 3 + 2 ops = 6),
/// `p = INV_4PI E^2 / (a b)` (1 + 6 + 2 + 4 ops = 13).
const SCHLICK_COUNTS: Counts = Counts {
    one_minus: 7.0,
    one_plus: 6.0,
    value: 13.0,
};

/// Rayleigh: the pole-side `x = 1 - |mu|` after the last Newton step. The
/// residual `x (6 + x (x - 3)) - w` carries the roundings of its four
/// operations on terms of size <= 6 x (1 + x), at most 18 x U, divided by the
/// derivative >= 3 (x = 1) or ~6 (x -> 0): <= 6 U of x; the update adds 1; the
/// quadratic remainder of the step, `e1^2 / 2` with `e1 <~ 1e-13` after the
/// first step, is below 1e-25 (negligible against `x >= 2^-24 * 4/3`): 7.
/// The far side `2 - x` adds 1 rounding and inherits at most x / (2 - x) <= 1
/// of x's error: 8. The value `3 / (16 pi) (1 + mu^2)`: `mu` is exact to 8 U
/// of `x <= 1` absolute, `d ln p / d mu = 2 mu / (1 + mu^2) <= 1`, plus 4
/// roundings: 12.
const RAYLEIGH_COUNTS: Counts = Counts {
    one_minus: 8.0,
    one_plus: 8.0,
    value: 12.0,
};

/// `sin(theta)` from the smaller `a` of `1 -+ mu` (relative error `da`):
/// `sin^2 = a (2 - a)` has `da + (da a / (2 - a) + 1) + 1 <= 2 da + 2`,
/// the square root halves it and adds 1.
fn sin_bound(da: f64) -> f64 {
    (2.0 * da + 2.0 * U) / 2.0 + U
}

/// Worst ratio of error to bound seen by [`check_sample`] (printed).
#[derive(Default)]
struct Worst {
    ratio: f64,
    at: String,
    max_value_err: f64,
}

/// Checks one sample against its reference; failures are collected (so that
/// a failing run still prints the largest errors per parameter).
fn check_sample(
    what: &str,
    c: &CosineSample,
    r: &SampleRef,
    counts: &Counts,
    extra_u: f64,
    worst: &mut Worst,
    failures: &mut Vec<String>,
) {
    let checks = [
        ("1 - mu", rel(c.one_minus_mu, r.one_minus.value), {
            let b = (counts.one_minus + extra_u) * U;
            assert!(
                r.one_minus.err < 0.01 * b,
                "{what}: reference 1 - mu too coarse"
            );
            b + r.one_minus.err
        }),
        ("1 + mu", rel(c.one_plus_mu, r.one_plus.value), {
            let b = (counts.one_plus + extra_u) * U;
            assert!(
                r.one_plus.err < 0.01 * b,
                "{what}: reference 1 + mu too coarse"
            );
            b + r.one_plus.err
        }),
        ("value", rel(c.value, r.value.value), {
            let b = (counts.value + extra_u) * U;
            assert!(r.value.err < 0.01 * b, "{what}: reference value too coarse");
            b + r.value.err
        }),
        (
            "sin(theta)",
            {
                let small = r.one_minus.value.min(r.one_plus.value);
                rel(c.sin_theta, (small * (2.0 - small)).sqrt())
            },
            sin_bound((counts.one_minus.max(counts.one_plus) + extra_u) * U) + r.one_minus.err,
        ),
    ];
    for (name, err, bound) in checks {
        if name == "value" {
            worst.max_value_err = worst.max_value_err.max(err);
        }
        if err.is_nan() || err > bound {
            failures.push(format!(
                "{what}: {name} relative error {err:.3e} > bound {bound:.3e} ({:.1} U); sample {c:?}",
                bound / U
            ));
        }
        if err / bound > worst.ratio {
            worst.ratio = err / bound;
            worst.at = format!("{what} {name}");
        }
    }
    // mu itself is taken from the smaller of 1 -+ mu: absolute error below
    // one rounding plus that one's error, and never outside [-1, 1].
    assert!(c.mu.abs() <= 1.0, "{what}");
    let mu_ref = if r.one_minus.value < r.one_plus.value {
        1.0 - r.one_minus.value
    } else {
        r.one_plus.value - 1.0
    };
    let da = (counts.one_minus.max(counts.one_plus) + extra_u) * U;
    if (c.mu as f64 - mu_ref).abs() > U + da {
        failures.push(format!("{what}: mu {} vs {mu_ref}", c.mu));
    }
}

fn assert_none(what: &str, failures: &[String]) {
    assert!(
        failures.is_empty(),
        "{what}: {} failures, the first:\n{}",
        failures.len(),
        failures[..failures.len().min(8)].join("\n")
    );
}

#[test]
fn reference_agrees_with_the_textbook_inverse_cdf_where_that_is_well_conditioned() {
    // The f64 reference uses the factored form; REFERENCE.md's textbook
    // `mu = (1 + g^2 - t^2) / (2 g)` is an independent check of it wherever
    // its own cancellation leaves it accurate.
    let mut compared = 0;
    for g in params() {
        for u in uniforms() {
            let Some(text) = hg_textbook_one_minus(g, u) else {
                continue;
            };
            let r = hg_ref(g, u).one_minus;
            if text.err > 1e-9 || r.value == 0.0 {
                continue;
            }
            compared += 1;
            assert!(
                (r.value / text.value - 1.0).abs() <= r.err + text.err,
                "g {g} u {u}: {} vs textbook {}",
                r.value,
                text.value
            );
        }
    }
    assert!(compared > 20_000, "{compared}");
}

#[test]
fn hg_sampling_is_exact_on_both_sides_of_zero_and_at_both_ends() {
    let mut worst = Worst::default();
    let mut failures = Vec::new();
    for g in params() {
        let p = HenyeyGreenstein::new(g).unwrap();
        let mut max_value_err = 0.0f64;
        for u in uniforms() {
            let c = p.sample_cosine(u);
            let mut w = Worst::default();
            check_sample(
                &format!("hg g {g} u {u}"),
                &c,
                &hg_ref(g, u),
                &HG_COUNTS,
                0.0,
                &mut w,
                &mut failures,
            );
            max_value_err = max_value_err.max(w.max_value_err);
            if w.ratio > worst.ratio {
                worst.ratio = w.ratio;
                worst.at = w.at;
            }
        }
        eprintln!("hg g {g:>10}: max relative error of the value {max_value_err:.2e}");
    }
    eprintln!(
        "hg: worst error / bound = {:.3} ({})",
        worst.ratio, worst.at
    );
    assert_none("hg", &failures);
}

#[test]
fn schlick_sampling_is_exact_on_both_sides_of_zero_and_at_both_ends() {
    let mut worst = Worst::default();
    let mut failures = Vec::new();
    for k in params() {
        let p = Schlick::new(k).unwrap();
        let mut w = Worst::default();
        for u in uniforms() {
            let c = p.sample_cosine(u);
            check_sample(
                &format!("schlick k {k} u {u}"),
                &c,
                &schlick_ref(k, u),
                &SCHLICK_COUNTS,
                0.0,
                &mut w,
                &mut failures,
            );
        }
        eprintln!(
            "schlick k {k:>10}: max relative error of the value {:.2e}",
            w.max_value_err
        );
        if w.ratio > worst.ratio {
            worst.ratio = w.ratio;
            worst.at = w.at;
        }
    }
    eprintln!(
        "schlick: worst error / bound = {:.3} ({})",
        worst.ratio, worst.at
    );
    assert_none("schlick", &failures);
}

#[test]
fn rayleigh_and_isotropic_sampling_are_exact_at_the_poles() {
    let mut worst = Worst::default();
    let mut failures = Vec::new();
    for u in uniforms() {
        let c = Rayleigh.sample_cosine(u);
        check_sample(
            &format!("rayleigh u {u}"),
            &c,
            &rayleigh_ref(u),
            &RAYLEIGH_COUNTS,
            0.0,
            &mut worst,
            &mut failures,
        );
        // Isotropic: 1 - mu = 2 (1 - u) and 1 + mu = 2 u, one rounding at most.
        let c = Isotropic.sample_cosine(u);
        let ud = u as f64;
        assert!(rel(c.one_minus_mu, 2.0 * (1.0 - ud)) <= U, "iso u {u}");
        assert!(rel(c.one_plus_mu, 2.0 * ud) <= U, "iso u {u}");
    }
    eprintln!(
        "rayleigh: worst error / bound = {:.3} ({})",
        worst.ratio, worst.at
    );
    assert_none("rayleigh", &failures);
}

#[test]
fn mixtures_pass_one_minus_the_rescaled_number_accurately() {
    // Component 2 of weight 0.3 occupies u in [c, 1) with c = f32(0.7): its
    // rescaled number is v = (u - c) / (1 - c), and 1 - v = (1 - u) / (1 - c)
    // must reach the lobe to a few ulps (1 - u and 1 - c are exact by
    // Sterbenz's lemma, the quotient rounds once, the clamp is inactive).
    // Recovering it as 1 - v from a rounded v would be off by up to
    // 2^-25 / (1 - v): 15% at u = 1 - 2^-24.
    for g in [0.999f32, 0.9999, 0.999_999, -0.999, -0.999_999, 0.5] {
        let lobe = HenyeyGreenstein::new(g).unwrap();
        let m = PhaseFunction::mixture(&[
            (0.7, Lobe::Isotropic(Isotropic)),
            (0.3, Lobe::HenyeyGreenstein(lobe)),
        ])
        .unwrap();
        let c_lo = 0.7f64 as f32 as f64;
        let mut us: Vec<f32> = (1..=24)
            .map(|k| (1.0 - (2.0f64).powi(-k)) as f32)
            .filter(|&u| u as f64 > c_lo)
            .collect();
        us.extend((0..64).map(|i| (0.70001 + 0.29998 * i as f64 / 63.0) as f32));
        for u in us {
            let ud = u as f64;
            let (v, one_minus_v) = ((ud - c_lo) / (1.0 - c_lo), (1.0 - ud) / (1.0 - c_lo));
            // The lobe's f64 reference at the exact rescaled number.
            let r = hg_ref_split(g, v, one_minus_v);
            let c = m.sample_cosine(u);
            // The rescaled numbers round once each ((u - c) and (1 - u) are
            // exact by Sterbenz's lemma, the quotient by w = 1 - c rounds):
            // one more rounding in the factor (1 - v) or v, one more in D,
            // which t + 1 -+ g and the division by D inherit: +3 for each of
            // 1 -+ mu.
            let mut worst = Worst::default();
            let what = format!("mixture g {g} u {u}");
            for (name, got, want, count) in [
                (
                    "1 - mu",
                    c.one_minus_mu,
                    r.one_minus.value,
                    HG_COUNTS.one_minus,
                ),
                (
                    "1 + mu",
                    c.one_plus_mu,
                    r.one_plus.value,
                    HG_COUNTS.one_plus,
                ),
            ] {
                let bound = (count + 3.0) * U + r.one_minus.err;
                let err = rel(got, want);
                assert!(
                    err <= bound,
                    "{what}: {name} relative error {err:.3e} > {bound:.3e}"
                );
                worst.ratio = worst.ratio.max(err / bound);
            }
            // The value is the whole mixture's: the lobe's D^3 inherits 3 x the
            // extra rounding of D, and the weighted sum of two positive terms
            // adds 3 (weight, product, sum): +6.
            let want = 0.7 * INV_4PI + 0.3 * r.value.value;
            assert!(rel(c.value, want) <= (HG_COUNTS.value + 6.0) * U, "{what}");
        }
    }
}

/// [`hg_ref`] at a real-valued `v` given with its complement (both f64).
fn hg_ref_split(g: f32, v: f64, one_minus_v: f64) -> SampleRef {
    let g = g as f64;
    let d = if g >= 0.0 {
        1.0 - g + 2.0 * g * v
    } else {
        1.0 + g - 2.0 * g * one_minus_v
    };
    let t = (1.0 - g) * (1.0 + g) / d;
    let e = 40.0 * U64;
    SampleRef {
        one_minus: Ref {
            value: (1.0 - g) * one_minus_v * (t + (1.0 - g)) / d,
            err: e,
        },
        one_plus: Ref {
            value: (1.0 + g) * v * (t + (1.0 + g)) / d,
            err: e,
        },
        value: Ref {
            value: INV_4PI * d * d * d / ((1.0 - g) * (1.0 - g) * (1.0 + g) * (1.0 + g)),
            err: e,
        },
    }
}

// ---- evaluation near a sharp lobe -----------------------------------------

/// A single lobe of the models under test, in f64: the pdf at `1 - mu = a`
/// (forward form) or `1 + mu = b` (backward form), and the condition number
/// `|d ln p / d ln s|` of the value in the small one `s` of `a`, `b` (the one
/// the f32 evaluation reads).
#[derive(Clone, Copy)]
enum Model {
    Hg(f64),
    Schlick(f64),
}

impl Model {
    /// (pdf, condition number in the quantity read by the f32 code).
    fn pdf_and_cond(&self, a: f64, b: f64) -> (f64, f64) {
        match *self {
            Model::Hg(g) => {
                let (s, q) = if g >= 0.0 {
                    ((1.0 - g) * (1.0 - g) + 2.0 * g * a, 2.0 * g * a)
                } else {
                    ((1.0 + g) * (1.0 + g) - 2.0 * g * b, -2.0 * g * b)
                };
                ((1.0 - g * g) * INV_4PI / (s * s.sqrt()), 1.5 * q / s)
            }
            Model::Schlick(k) => {
                let (s, q) = if k >= 0.0 {
                    (1.0 - k + k * a, k * a)
                } else {
                    (1.0 + k - k * b, -k * b)
                };
                ((1.0 - k * k) * INV_4PI / (s * s), 2.0 * q / s)
            }
        }
    }

    /// Whether the f32 code reads `1 - mu` (true) or `1 + mu`.
    fn forward(&self) -> bool {
        match *self {
            Model::Hg(g) | Model::Schlick(g) => g >= 0.0,
        }
    }
}

/// `1 - cos` and `1 + cos` of the angle between two f32 vectors, in f64,
/// exact to a few f64 ulps whatever their norms:
/// `|a -+ b|^2 = (|a| - |b|)^2 + 2 |a| |b| (1 -+ cos)`.
fn exact_one_minus_plus(a: Vec3, b: Vec3) -> (f64, f64) {
    let a = a.as_dvec3();
    let b = b.as_dvec3();
    let (na, nb) = (a.length(), b.length());
    let dn2 = (na - nb) * (na - nb);
    (
        ((a - b).length_squared() - dn2) / (2.0 * na * nb),
        ((a + b).length_squared() - dn2) / (2.0 * na * nb),
    )
}

/// Relative error bound of [`Cosine::between`]'s `1 -+ mu` (the small one,
/// `s`, exact value `s_ref`) for vectors of norms `1 + e1`, `1 + e2`:
/// each component difference rounds once (1), its square (1 + 2 = 3), the sum
/// of three positives (+2): 5 U; against the true `1 -+ cos` of the vectors,
/// `|a -+ b|^2 / 2 = (1 + e1)(1 + e2)(1 -+ cos) + (e1 - e2)^2 / 2` adds
/// `|e1| + |e2|` and `(e1 - e2)^2 / (2 s_ref)`.
fn between_bound(a: Vec3, b: Vec3, s_ref: f64) -> f64 {
    let e1 = a.as_dvec3().length() - 1.0;
    let e2 = b.as_dvec3().length() - 1.0;
    5.0 * U + e1.abs() + e2.abs() + (e1 - e2).powi(2) / (2.0 * s_ref)
}

/// Relative error bound of the f32 value computed from a small quantity of
/// relative error `ds`, condition number `cond`: HG reads
/// `t^2 = (1 -+ g)^2 + 2 |g| s` (2 roundings plus `w ds`, `w = 2 |g| s / t^2`),
/// then `INV_4PI (1 - g)(1 + g) / (t^2 sqrt(t^2))` (1.5 times that, plus
/// 1 + 1 + 2 + 2 + 1 = 7): `cond ds + 10 U` with `cond = 1.5 w`. Schlick's
/// `s = (1 -+ k) + |k| s` and `/ s^2` give the same shape, `cond = 2 w`,
/// twice 2 plus 6, 10 roundings.
fn value_bound(cond: f64, ds: f64) -> f64 {
    cond * ds + 10.0 * U
}

/// Relative error bound of `|d_in -+ d_out|^2 / 2` of the built direction
/// against the sampled `1 -+ mu` (`s`): the offset `perp -+ d_in s` is formed
/// from the sampled `sin(theta)` (itself `sin_bound(16 U)` = 18 U, doubled in
/// `|perp|^2`: 36), the azimuth's sine and cosine (1 each, doubled: 4), their
/// products with `sin(theta)` and the frame vectors (3, doubled: 6) and the
/// frame's own departure from orthonormality (Duff et al. 2017: ~3 roundings
/// per component, doubled: 6): 52 U relative. The one final addition
/// `+-d_in + offset` rounds each component by <= U |d_out_i|, a vector `e` with
/// `|e| <= U |d_out|`, which moves `|diff|^2` by `2 diff.e + |e|^2`: relative
/// `2 U / |diff| + U^2 / |diff|^2`, `|diff| = sqrt(2 s)`.
fn direction_bound(s: f64) -> f64 {
    let diff = (2.0 * s).sqrt();
    52.0 * U + 2.0 * U / diff + (U / diff).powi(2)
}

struct LobeCase {
    name: String,
    phase: PhaseFunction,
    model: Model,
    /// The f32 sampling counts of this model (for the sampled value).
    counts: Counts,
}

fn sharp_cases() -> Vec<LobeCase> {
    let mut v = Vec::new();
    for g in [0.999f32, 0.9999, -0.999, -0.9999, 0.99] {
        v.push(LobeCase {
            name: format!("hg {g}"),
            phase: PhaseFunction::henyey_greenstein(g).unwrap(),
            model: Model::Hg(g as f64),
            counts: HG_COUNTS,
        });
        v.push(LobeCase {
            name: format!("schlick {g}"),
            phase: PhaseFunction::schlick(g).unwrap(),
            model: Model::Schlick(g as f64),
            counts: SCHLICK_COUNTS,
        });
    }
    v
}

/// Incoming directions: axes, negative zeros and random ones.
fn incoming() -> Vec<Vec3> {
    let mut dirs = vec![
        Vec3::Z,
        -Vec3::Z,
        Vec3::X,
        Vec3::new(-0.0, -1.0, -0.0),
        Vec3::new(0.6, 0.0, 0.8),
    ];
    let mut rng = Sampler::from_seed(31);
    dirs.extend((0..27).map(|_| uniform_sphere(rng.next_2d())));
    dirs
}

/// Uniform numbers for the cosine: random, plus the peak's last ulps.
fn peak_uniforms(rng: &mut Sampler, forward: bool) -> Vec<f32> {
    let mut v: Vec<f32> = (0..96).map(|_| rng.next_f32()).collect();
    for k in 1..=24 {
        let e = (2.0f64).powi(-k);
        v.push(if forward { 1.0 - e } else { e } as f32);
    }
    v
}

#[test]
fn pdf_at_sampled_directions_matches_the_sample_and_an_f64_reference() {
    let mut rng = Sampler::from_seed(41);
    for case in sharp_cases() {
        let (mut worst_sample, mut worst_ref, mut max_err) = (0.0f64, 0.0f64, 0.0f64);
        let mut max_ref_err = 0.0f64;
        let mut checked = 0usize;
        for &d_in in &incoming() {
            for ux in peak_uniforms(&mut rng, case.model.forward()) {
                let u = Vec2::new(ux, rng.next_f32());
                let s = case.phase.sample(d_in, u);
                let c = case.phase.sample_cosine(ux);
                let pdf = case.phase.pdf(d_in, s.d_out);
                let ctx = format!("{} d_in {d_in:?} u {u:?}", case.name);
                // (a) the f32 evaluation against the f64 pdf of the f32
                //     direction actually returned.
                let (a_ref, b_ref) = exact_one_minus_plus(d_in, s.d_out);
                let s_ref = if case.model.forward() { a_ref } else { b_ref };
                if s_ref <= 0.0 {
                    // d_out == +-d_in exactly: nothing to resolve.
                    continue;
                }
                let (p_ref, cond) = case.model.pdf_and_cond(a_ref, b_ref);
                let bound = value_bound(cond, between_bound(d_in, s.d_out, s_ref));
                let err = rel(pdf, p_ref);
                max_ref_err = max_ref_err.max(err);
                assert!(
                    err <= bound,
                    "{ctx}: pdf {pdf} vs f64 {p_ref}: {err:.3e} > {bound:.3e}"
                );
                worst_ref = worst_ref.max(err / bound);
                // (b) the pdf at the returned direction against the pdf the
                //     sample reported (computed from the sampled 1 -+ mu): the
                //     difference is the direction's rounding.
                let s_sampled = if case.model.forward() {
                    c.one_minus_mu as f64
                } else {
                    c.one_plus_mu as f64
                };
                let ds = direction_bound(s_sampled)
                    + (case.counts.one_minus.max(case.counts.one_plus)) * U
                    + between_bound(d_in, s.d_out, s_ref);
                let bound = value_bound(cond, ds) + case.counts.value * U;
                let err = rel(pdf, s.pdf as f64);
                max_err = max_err.max(err);
                assert!(
                    err <= bound,
                    "{ctx}: pdf {pdf} vs sample().pdf {}: {err:.3e} > {bound:.3e}",
                    s.pdf
                );
                worst_sample = worst_sample.max(err / bound);
                checked += 1;
            }
        }
        assert!(checked > 3000, "{}: {checked}", case.name);
        eprintln!(
            "{:>14}: max |pdf(d_out) / sample().pdf - 1| = {max_err:.2e}, vs f64 {max_ref_err:.2e}; worst error / bound: \
             vs sample {worst_sample:.3}, vs f64 {worst_ref:.3}",
            case.name
        );
    }
}

#[test]
fn between_forms_one_minus_mu_where_the_dot_product_cannot() {
    // Two directions 1e-4 rad apart: 1 - mu = 5e-9, below the f32 spacing of
    // mu near 1. The dot product rounds to 1 (or one ulp below); the squared
    // difference keeps 1 - mu to a few ulps.
    let theta = 1e-4f64;
    let a = Vec3::new(0.36, 0.48, 0.8);
    let f = voltrace::math::Frame::from_z(a);
    let b = (f.n.as_dvec3() * theta.cos() + f.s.as_dvec3() * theta.sin())
        .normalize()
        .as_vec3();
    let (want, _) = exact_one_minus_plus(a, b);
    let c = Cosine::between(a, b);
    assert!(rel(c.one_minus_mu, want) <= between_bound(a, b, want));
    let from_dot = Cosine::from_mu(a.dot(b));
    assert!(
        rel(from_dot.one_minus_mu, want) > 0.5,
        "{} vs {want}",
        from_dot.one_minus_mu
    );
    // and the HG value there at g = 0.9999 follows.
    let p = PhaseFunction::henyey_greenstein(0.9999f32).unwrap();
    let (p_ref, cond) = Model::Hg(0.9999f32 as f64).pdf_and_cond(want, 2.0 - want);
    assert!(rel(p.eval(a, b), p_ref) <= value_bound(cond, between_bound(a, b, want)));
    assert!(rel(p.eval_mu(a.dot(b)), p_ref) > 0.1);
}
