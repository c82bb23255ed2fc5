//! Error metrics of an image against a reference, across-repeat bias and
//! variance, convergence slopes and the time to reach a target error.
//!
//! Every mean below runs over all pixels and all three RGB channels, with
//! the error `e = x - r` of the test value `x` against the reference `r`:
//!
//! - `MSE = mean(e^2)`, `RMSE = sqrt(MSE)`, `MAE = mean(|e|)`;
//! - relative MSE `relMSE = mean(e^2 / (r^2 + eps))`, with `eps` (squared
//!   radiance units, default 0.01) keeping near-black pixels from dominating
//!   (the relMSE of Rousselle, Knaus and Zwicker 2011, "Adaptive sampling and
//!   reconstruction using greedy error minimization", SIGGRAPH Asia);
//! - the squared-bias estimate `bias2 = mean(e^2 - v_x - v_r)` with `v_x`,
//!   `v_r` the variance-of-the-mean layers of the two images: since
//!   `E[e^2] = B^2 + Var(x) + Var(r)` and each `v` is an unbiased variance
//!   estimate, `E[bias2] = mean(B^2)`, zero for an unbiased estimator, at any
//!   spp >= 2. Its standard error comes from the spread of the per-pixel
//!   terms (averaged over channels, which share random numbers; pixels use
//!   independent streams), so `bias2 / se` is a z-score. Pixels of exactly
//!   one sample (no variance estimate) are left out; `NaN` if none is left;
//! - the mean error `mean(e)` and its standard error from the spread of the
//!   per-pixel errors (averaged over channels, as above): `mean(e) / se` is a
//!   z-score (a one-sample t statistic over pixels) that sees a bias of one
//!   sign in every pixel long before `bias2` does, whose power against such a
//!   bias `b` is weaker by about `sqrt(2 v) / b` (hostile round 8: fixed-step
//!   marching +0.36% read bias2 z 1.9, mean-error z 5.0);
//! - the relative squared-bias estimate `rel_bias2 = mean((e^2 - v_x - v_r)
//!   w(r) - v_r^2 w''(r))`, `w(r) = 1 / (r^2 + eps)`: the part of the
//!   relative MSE that more samples do not remove, the floor a time to a
//!   relative-MSE target runs into. `bias2` weighs pixels by their
//!   brightness and can miss a bias confined to dark pixels that dominates
//!   the relative MSE (hostile round 12: fixed-step transmittance 6% dark in
//!   the dark pixels, a relative bias floor of 1.06e-3 above a 1e-3 target,
//!   read bias2 z -1.2 and was given an extrapolated time to the target).
//!   The weight is the reference's, whose error is in `e`: for an unbiased
//!   test `E[(b^2 - v_r) w(mu + b)] = w''(mu) sigma_r^4` to second order in
//!   the reference's error `b` (Gaussian, of variance `sigma_r^2`), which
//!   the `v_r^2 w''(r)` term removes (in simulation a reference with 20%
//!   relative noise per pixel gave a mean z of 1.6 without it, -0.2 with
//!   it). Standard error as for `bias2`;
//! - **Rounding.** Each standard error above also holds, in quadrature, a
//!   bound on the f32 rounding of the stored inputs (each mean and variance
//!   within `u = 2^-24` of its own size, so a term `e^2 - v` is within
//!   `u (2 |e| (|x| + |r|) + v_x + v_r)`): over pixels whose terms have no
//!   spread the rounding is all the uncertainty left, and a residue like
//!   `(0.51 - 0.5)^2 - 1e-4 = -1.9e-10` in f32 read z = -inf, "significantly
//!   negative" (hostile round 19 F03). Two exact images one ulp apart read a
//!   z of about 1, not infinity.
//! - efficiency `1 / (MSE * time)` (Veach's efficiency of a Monte Carlo
//!   estimator, 1997 thesis, section 2.4: inverse variance per unit cost).
//!
//! Across `R` repeats with per-pixel mean `xbar` and sample variance `s^2`:
//! the per-pixel bias estimate is `xbar - r`; the squared bias
//! `mean((xbar - r)^2 - s^2 / R)`; the variance of one render `mean(s^2)`.

use crate::film::Image;

/// Error metrics of one image against a reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Mean squared error.
    pub mse: f64,
    /// Root mean squared error.
    pub rmse: f64,
    /// Relative MSE, `mean(e^2 / (r^2 + eps))`.
    pub rel_mse: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// Mean signed error `mean(x - r)` (negative: the test is too dark).
    pub mean_error: f64,
    /// Largest `|e|` over pixels and channels.
    pub max_abs_error: f64,
    /// Standard error of `mean_error`, from the spread of the per-pixel
    /// channel-averaged errors.
    pub mean_error_se: f64,
    /// Squared-bias estimate `mean(e^2 - v_x - v_r)` (may be negative).
    pub bias2: f64,
    /// Standard error of `bias2`.
    pub bias2_se: f64,
    /// Relative squared-bias estimate `mean((e^2 - v_x - v_r) w(r) - v_r^2
    /// w''(r))`, `w(r) = 1 / (r^2 + eps)` (module docs; may be negative).
    pub rel_bias2: f64,
    /// Standard error of `rel_bias2`.
    pub rel_bias2_se: f64,
    /// The part of `mean_error_se` that is the reference's own noise
    /// (`sqrt(sum_i mean_c v_r) / N` over the `N` pixels: an upper bound, the
    /// channels' covariance taken at its largest). It is common to every
    /// render compared with this reference, so it does not average down
    /// over repeats ([`pooled_se`]); 0 for a noise-free reference.
    pub ref_mean_error_se: f64,
    /// The reference's common part of `bias2_se`: `sqrt(sum_i 2 (mean_c
    /// v_r)^2) / N` (the variance of `b^2 - v_r` for a Gaussian reference
    /// error `b` of variance `v_r` is `2 v_r^2`; channels as above).
    pub ref_bias2_se: f64,
    /// The reference's common part of `rel_bias2_se`: `sqrt(sum_i 2 (mean_c
    /// v_r w(r))^2) / N`, as for `ref_bias2_se`.
    pub ref_rel_bias2_se: f64,
    /// The bound on `bias2`'s error from the inputs' f32 rounding (module
    /// docs, "Rounding"; part of `bias2_se`): the whole uncertainty of a
    /// deterministic image against a noise-free reference.
    pub bias2_rounding: f64,
    /// The same bound for `rel_bias2`.
    pub rel_bias2_rounding: f64,
}

/// The standard error of the mean of `k` estimates whose standard errors
/// are `se` and which share a common part of standard error `common` (the
/// reference they were all measured against): the independent parts average
/// down, the common one does not, `sqrt((sum se^2 - k common^2) / k^2 +
/// common^2)` (hostile round 12: pooling repeats as if independent made an
/// unbiased configuration's mean-error z spread 2.16 instead of 1 against a
/// 16-spp reference with 8 repeats, and 15% of such studies read "biased").
/// Identical estimates (`identical`: a deterministic configuration's
/// repeats) are one estimate: the mean of `se`.
pub fn pooled_se(se: &[f64], common: f64, identical: bool) -> f64 {
    // A repeat whose error is not judged (fewer than MIN_SPREAD_PIXELS
    // pixels with a spread) leaves the pool not judged: `NaN.max(0.0)` below
    // would make it the reference's part alone (hostile round 20 F05: a
    // 5 x 5 study judged an unbiased configuration "biased" at z 7.4).
    if se.iter().any(|s| s.is_nan()) {
        return f64::NAN;
    }
    let k = se.len() as f64;
    if identical {
        return se.iter().sum::<f64>() / k;
    }
    let common2 = if common.is_finite() {
        common * common
    } else {
        0.0
    };
    let indep = (se.iter().map(|s| s * s).sum::<f64>() - k * common2).max(0.0);
    (indep / (k * k) + common2).sqrt()
}

impl Metrics {
    /// `bias2 / bias2_se` (0 when both are 0, infinite when only the error is).
    pub fn bias_z(&self) -> f64 {
        z_of(self.bias2, self.bias2_se)
    }

    /// `rel_bias2 / rel_bias2_se` (as [`Self::bias_z`]).
    pub fn rel_bias_z(&self) -> f64 {
        z_of(self.rel_bias2, self.rel_bias2_se)
    }

    /// `mean_error / mean_error_se` (signed; 0 when both are 0).
    pub fn mean_error_z(&self) -> f64 {
        z_of(self.mean_error, self.mean_error_se)
    }
}

/// A z-score `x / se`, 0 for `0 / 0`; `NaN` (not judged) for a `NaN`
/// standard error.
pub fn z_of(x: f64, se: f64) -> f64 {
    if se.is_nan() {
        f64::NAN
    } else if se > 0.0 {
        x / se
    } else if x == 0.0 {
        0.0
    } else {
        x.signum() * f64::INFINITY
    }
}

fn same_size(a: &Image, b: &Image) -> Result<(), String> {
    a.check()?;
    b.check()?;
    if (a.width, a.height) != (b.width, b.height) {
        return Err(format!(
            "image is {}x{} but the reference is {}x{}",
            a.width, a.height, b.width, b.height
        ));
    }
    if a.is_empty() {
        return Err("images have no pixels".into());
    }
    Ok(())
}

/// The unit roundoff of `f32`, `2^-24`: an image's stored values (pixel
/// means and variances) are each within this relative error of what was
/// computed ([`metrics`]'s rounding terms).
const F32_UNIT_ROUNDOFF: f64 = 1.0 / (1u32 << 24) as f64;

/// Fewest pixels from whose spread a standard error is taken: over fewer,
/// `mean / se` is a Student t with few degrees of freedom and the normal
/// thresholds of the tests are far too lax (hostile round 9: 16% of unbiased
/// configurations "biased" on a 2-pixel image, all of them on one pixel,
/// whose spread is 0). A spread of exactly 0 (every pixel off by the same
/// amount, as in a deterministic image) is kept: no noise at all.
pub const MIN_SPREAD_PIXELS: usize = 32;

/// Mean and standard error of the mean of `xs` (Welford); the error is
/// `NaN` over fewer than [`MIN_SPREAD_PIXELS`] values unless their spread
/// is exactly zero (and over fewer than 2 always).
fn mean_se(xs: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut n, mut mean, mut m2) = (0.0f64, 0.0f64, 0.0f64);
    for x in xs {
        n += 1.0;
        let d = x - mean;
        mean += d / n;
        m2 += d * (x - mean);
    }
    if n == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    if n < 2.0 || (n < MIN_SPREAD_PIXELS as f64 && m2 > 0.0) {
        return (mean, f64::NAN);
    }
    (mean, (m2 / (n - 1.0) / n).sqrt())
}

/// The metrics of `test` against `reference` (see the module docs); `eps` is
/// the relative-MSE offset. `test_exact`: the test image is deterministic (a
/// ray-marched one): its variance layer, if any, is the spread of its
/// sub-pixel grid, not noise, so `v_x = 0` in every pixel, one-sample pixels
/// included (hostile round 12: four sub-pixels' spread, subtracted as noise,
/// gave `bias2 = -0.0234` against an MSE of 1.6e-8). Errors if the sizes
/// differ.
pub fn metrics(
    test: &Image,
    reference: &Image,
    eps: f64,
    test_exact: bool,
) -> Result<Metrics, String> {
    same_size(test, reference)?;
    let n = (test.len() * 3) as f64;
    let (mut se2, mut rel, mut abs, mut sum, mut max) = (0.0, 0.0, 0.0, 0.0, 0.0f64);
    for (x, r) in test.mean.iter().zip(&reference.mean) {
        for c in 0..3 {
            let (xv, rv) = (x[c] as f64, r[c] as f64);
            let e = xv - rv;
            se2 += e * e;
            rel += e * e / (rv * rv + eps);
            abs += e.abs();
            sum += e;
            max = max.max(e.abs());
        }
    }
    // One term per pixel (channels averaged: they share random numbers, so
    // they are not independent); pixels with exactly one sample have no
    // variance estimate and are left out.
    // Per pixel and channel: (e, v_x, v_r, r) in f64.
    let judged = |i: usize| {
        let (x, r, vx, vr) = (
            test.mean[i],
            reference.mean[i],
            if test_exact {
                [0.0; 3]
            } else {
                test.variance[i]
            },
            reference.variance[i],
        );
        (0..3).map(move |c| {
            let rv = r[c] as f64;
            (x[c] as f64 - rv, vx[c] as f64, vr[c] as f64, rv)
        })
    };
    let pixels_judged = || (0..test.len()).filter(|&i| test_exact || test.samples[i] != 1);
    let terms =
        pixels_judged().map(|i| judged(i).map(|(e, vx, vr, _)| e * e - vx - vr).sum::<f64>() / 3.0);
    let (bias2, bias2_se) = mean_se(terms);
    let rel_terms = pixels_judged().map(|i| {
        judged(i)
            .map(|(e, vx, vr, r)| {
                let (w, w2) = relative_weight(r, eps);
                (e * e - vx - vr) * w - vr * vr * w2
            })
            .sum::<f64>()
            / 3.0
    });
    let (rel_bias2, rel_bias2_se) = mean_se(rel_terms);
    let (_, mean_error_se) = mean_se(
        test.mean
            .iter()
            .zip(&reference.mean)
            .map(|(x, r)| (0..3).map(|c| x[c] as f64 - r[c] as f64).sum::<f64>() / 3.0),
    );
    // The inputs' own rounding to f32 (module docs, "Rounding"): bounds on
    // each term's error, averaged, added to the standard errors.
    let u = F32_UNIT_ROUNDOFF;
    let mean_of = |xs: &mut dyn Iterator<Item = f64>| {
        let (mut n, mut sum) = (0.0f64, 0.0f64);
        for x in xs {
            n += 1.0;
            sum += x;
        }
        if n > 0.0 { sum / n } else { 0.0 }
    };
    let bias2_rounding = mean_of(&mut pixels_judged().map(|i| {
        judged(i)
            .map(|(e, vx, vr, r)| u * (2.0 * e.abs() * ((e + r).abs() + r.abs()) + vx + vr))
            .sum::<f64>()
            / 3.0
    }));
    let rel_bias2_rounding = mean_of(&mut pixels_judged().map(|i| {
        judged(i)
            .map(|(e, vx, vr, r)| {
                let (w, w2) = relative_weight(r, eps);
                let term = u * (2.0 * e.abs() * ((e + r).abs() + r.abs()) + vx + vr);
                // w's own dependence on r: |w'(r)| u |r| = 2 r^2 w^2 u <= 2 w u.
                term * w + 2.0 * w * u * (e * e - vx - vr).abs() + 2.0 * u * vr * vr * w2.abs()
            })
            .sum::<f64>()
            / 3.0
    }));
    let mean_error_rounding = mean_of(&mut test.mean.iter().zip(&reference.mean).map(|(x, r)| {
        (0..3)
            .map(|c| u * ((x[c] as f64).abs() + (r[c] as f64).abs()))
            .sum::<f64>()
            / 3.0
    }));
    let with_rounding = |se: f64, rounding: f64| {
        if se.is_nan() { se } else { se.hypot(rounding) }
    };
    let bias2_se = with_rounding(bias2_se, bias2_rounding);
    let rel_bias2_se = with_rounding(rel_bias2_se, rel_bias2_rounding);
    let mean_error_se = with_rounding(mean_error_se, mean_error_rounding);
    let mse = se2 / n;
    let pixels = test.len() as f64;
    let vr_mean = |i: usize| {
        reference.variance[i]
            .iter()
            .map(|&v| f64::from(v).max(0.0))
            .sum::<f64>()
            / 3.0
    };
    let ref_mean_error_se = (0..test.len()).map(vr_mean).sum::<f64>().sqrt() / pixels;
    let ref_bias2_se = (0..test.len())
        .map(|i| 2.0 * vr_mean(i).powi(2))
        .sum::<f64>()
        .sqrt()
        / pixels;
    let ref_rel_bias2_se = (0..test.len())
        .map(|i| {
            let m = (0..3)
                .map(|c| {
                    let v = f64::from(reference.variance[i][c]).max(0.0);
                    v * relative_weight(reference.mean[i][c] as f64, eps).0
                })
                .sum::<f64>()
                / 3.0;
            2.0 * m * m
        })
        .sum::<f64>()
        .sqrt()
        / pixels;
    Ok(Metrics {
        mse,
        rmse: mse.sqrt(),
        rel_mse: rel / n,
        mae: abs / n,
        mean_error: sum / n,
        mean_error_se,
        max_abs_error: max,
        bias2,
        bias2_se,
        rel_bias2,
        rel_bias2_se,
        ref_mean_error_se,
        ref_bias2_se,
        ref_rel_bias2_se,
        bias2_rounding,
        rel_bias2_rounding,
    })
}

/// The relative MSE's weight `w(r) = 1 / (r^2 + eps)` of a reference value
/// `r` and its second derivative `w''(r) = (6 r^2 - 2 eps) / (r^2 + eps)^3`.
fn relative_weight(r: f64, eps: f64) -> (f64, f64) {
    let d = r * r + eps;
    let w = 1.0 / d;
    (w, (6.0 * r * r - 2.0 * eps) * w * w * w)
}

/// Per-pixel relative error `sqrt(mean_c e^2 / (r^2 + eps))`, row-major (the
/// per-pixel root of the relative MSE).
pub fn relative_error_map(test: &Image, reference: &Image, eps: f64) -> Result<Vec<f64>, String> {
    same_size(test, reference)?;
    Ok(test
        .mean
        .iter()
        .zip(&reference.mean)
        .map(|(x, r)| {
            let s: f64 = (0..3)
                .map(|c| {
                    let (xv, rv) = (x[c] as f64, r[c] as f64);
                    (xv - rv).powi(2) / (rv * rv + eps)
                })
                .sum();
            (s / 3.0).sqrt()
        })
        .collect())
}

/// Per-pixel variance of the pixel mean, averaged over channels and over
/// `images` (their variance layers), row-major.
pub fn variance_map(images: &[&Image]) -> Vec<f64> {
    let Some(first) = images.first() else {
        return Vec::new();
    };
    let k = images.len() as f64;
    (0..first.len())
        .map(|i| {
            images
                .iter()
                .map(|im| im.variance[i].iter().map(|&v| v as f64).sum::<f64>() / 3.0)
                .sum::<f64>()
                / k
        })
        .collect()
}

/// Bias and variance of an estimator from `R` independent repeats.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RepeatStats {
    /// Number of repeats.
    pub repeats: usize,
    /// Mean over pixels and channels of the bias estimate `xbar - r`.
    pub mean_bias: f64,
    /// Squared-bias estimate `mean((xbar - r)^2 - s^2 / R - v_r)`, `v_r` the
    /// reference's own variance of the mean (its variance layer; 0 for an
    /// analytic or plain-RGB reference); `NaN` if `R < 2`.
    pub bias2: f64,
    /// Mean over pixels and channels of the across-repeat variance `s^2` of
    /// one render; `NaN` if `R < 2`.
    pub variance: f64,
    /// Relative squared-bias estimate with leave-one-out weights and its
    /// standard error ([`leave_one_out_rel_bias2`]); `NaN` if `R < 2`.
    pub rel_bias2: (f64, f64),
}

/// Across-repeat statistics of `repeats` (same size as `reference`); `eps`
/// and `test_exact` as for [`metrics`].
pub fn repeat_stats(
    repeats: &[&Image],
    reference: &Image,
    eps: f64,
    test_exact: bool,
) -> Result<RepeatStats, String> {
    if repeats.is_empty() {
        return Err("no repeats".into());
    }
    for im in repeats {
        same_size(im, reference)?;
    }
    let r = repeats.len() as f64;
    let (mut bias, mut bias2, mut var) = (0.0, 0.0, 0.0);
    let n = (reference.len() * 3) as f64;
    for (i, rf) in reference.mean.iter().enumerate() {
        for (c, &rc) in rf.iter().enumerate() {
            let vals = repeats.iter().map(|im| im.mean[i][c] as f64);
            let mean = vals.clone().sum::<f64>() / r;
            let s2 = if repeats.len() > 1 {
                vals.map(|v| (v - mean).powi(2)).sum::<f64>() / (r - 1.0)
            } else {
                f64::NAN
            };
            let b = mean - rc as f64;
            bias += b;
            // E[(xbar - r)^2] = bias^2 + s^2 / R + v_r: the reference's
            // noise is not bias (it was left in: a study against a 256-spp
            // reference reported its v_r, 5.7e-5, as 99% of a "bias^2").
            bias2 += b * b - s2 / r - reference.variance[i][c] as f64;
            var += s2;
        }
    }
    Ok(RepeatStats {
        repeats: repeats.len(),
        mean_bias: bias / n,
        bias2: bias2 / n,
        variance: var / n,
        rel_bias2: leave_one_out_rel_bias2(repeats, reference, eps, test_exact),
    })
}

/// The relative squared bias of `R >= 2` repeats `x_j` against `reference`,
/// weighted by the other repeats: per pixel `u = mean_j mean_c (e_j^2 - v_xj
/// - v_r) w(xbar_-j)`, `w(y) = 1 / (y^2 + eps)`, `xbar_-j` the mean of the
/// repeats but `j`; returns the mean of `u` over pixels and its standard
/// error from their spread (`NaN`, `NaN` for `R < 2`).
///
/// The weight of each term is independent of both images in it, so the
/// estimate is exactly unbiased, `E = mean(B^2 E[w])`, whatever the
/// reference's noise (the reference's own weight `w(r)` correlates with its
/// error: [`Metrics::rel_bias2`] corrects that to second order, which
/// overshoots for a reference of a few samples, a mean z of -0.8 against a
/// 16-spp reference). Each pixel's `u` holds its reference's error once, so
/// the spread over pixels counts the shared reference once (hostile round
/// 12: 60 unbiased studies, 8 repeats against a 16-spp reference, z spread
/// 0.90, none above 1.5; the reference-weighted estimate pooled with its
/// analytic reference part spread 2.6). Pixels with one sample in a repeat
/// (no variance estimate) are left out unless `test_exact`.
pub fn leave_one_out_rel_bias2(
    repeats: &[&Image],
    reference: &Image,
    eps: f64,
    test_exact: bool,
) -> (f64, f64) {
    let k = repeats.len();
    if k < 2 {
        return (f64::NAN, f64::NAN);
    }
    let kf = k as f64;
    let terms = (0..reference.len())
        .filter(|&i| test_exact || repeats.iter().all(|im| im.samples[i] != 1))
        .map(|i| {
            let mut u = 0.0;
            for c in 0..3 {
                let r = reference.mean[i][c] as f64;
                let vr = reference.variance[i][c] as f64;
                let total: f64 = repeats.iter().map(|im| im.mean[i][c] as f64).sum();
                for im in repeats {
                    let x = im.mean[i][c] as f64;
                    let vx = if test_exact {
                        0.0
                    } else {
                        im.variance[i][c] as f64
                    };
                    let others = (total - x) / (kf - 1.0);
                    let e = x - r;
                    u += (e * e - vx - vr) * relative_weight(others, eps).0;
                }
            }
            u / (3.0 * kf)
        });
    mean_se(terms)
}

/// Least-squares slope of `ln y` against `ln x` over the pairs with both
/// positive and finite; `None` with fewer than two such pairs or one `x`.
pub fn log_log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    (sxx > 0.0).then_some(sxy / sxx)
}

/// How a time to reach a target error was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reach {
    /// Interpolated (log-log) between two measured budget points.
    Interpolated,
    /// Extrapolated with the fitted power law beyond the measured points.
    Extrapolated,
    /// Already reached at the smallest budget, whose time is given.
    Measured,
}

impl Reach {
    /// `interpolated` or `extrapolated`.
    pub fn name(self) -> &'static str {
        match self {
            Reach::Interpolated => "interpolated",
            Reach::Extrapolated => "extrapolated",
            Reach::Measured => "measured",
        }
    }
}

/// The time at which the error curve `points` (time, error), sorted by
/// budget, first reaches `target`: the first point's time if it is already
/// there; log-log interpolation between the first pair of consecutive points
/// that brackets it; otherwise extrapolation with the least-squares power law
/// over all points, if its slope is negative and the time is at most
/// [`MAX_EXTRAPOLATION`] times the largest measured one. `None` otherwise (a
/// flat or rising curve, or a target far beyond the measured budgets).
///
/// An error of exactly 0 (a configuration that equals the reference) is
/// there: at the first point, or at the first point of error 0 after one
/// above the target, which has no log to interpolate (hostile round 20 F06:
/// such a configuration was "not reached").
pub fn time_to_target(points: &[(f64, f64)], target: f64) -> Option<(f64, Reach)> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(t, e)| *t > 0.0 && *e >= 0.0 && t.is_finite() && e.is_finite())
        .collect();
    if p.is_empty() || target.is_nan() || target <= 0.0 {
        return None;
    }
    if p[0].1 <= target {
        // Already there at the smallest budget.
        return Some((p[0].0, Reach::Measured));
    }
    for w in p.windows(2) {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if e0 > target && e1 == 0.0 {
            return Some((t1, Reach::Measured));
        }
        if e0 > target && e1 <= target {
            let f = (target.ln() - e0.ln()) / (e1.ln() - e0.ln());
            let t = (t0.ln() + f * (t1.ln() - t0.ln())).exp();
            return Some((t, Reach::Interpolated));
        }
    }
    // Past the last point the curve is fitted (no error is 0 here: a 0 is
    // below any target, so it was found above).
    let t_max = p.iter().map(|q| q.0).fold(0.0f64, f64::max);
    match fit(&p) {
        Some((a, b)) if b < 0.0 => {
            let t = ((target.ln() - a) / b).exp();
            (t.is_finite() && t <= MAX_EXTRAPOLATION * t_max).then_some((t, Reach::Extrapolated))
        }
        _ => None,
    }
}

/// How far beyond the largest measured time [`time_to_target`] extrapolates.
pub const MAX_EXTRAPOLATION: f64 = 10.0;

/// Least-squares `ln e = a + b ln t`; `None` if every error is the same
/// (a deterministic configuration: no trend to extrapolate).
fn fit(p: &[(f64, f64)]) -> Option<(f64, f64)> {
    let (lo, hi) = p.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), q| {
        (lo.min(q.1), hi.max(q.1))
    });
    if hi - lo <= 1e-9 * hi {
        return None;
    }
    let b = log_log_slope(p)?;
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0.ln()).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1.ln()).sum::<f64>() / n;
    Some((my - b * mx, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(usize) -> [f32; 3]) -> Image {
        let mut im = Image::new(w, h);
        for i in 0..im.len() {
            im.mean[i] = f(i);
        }
        im
    }

    /// Normal deviates (Box-Muller) from a fixed seed.
    fn normals(seed: u64) -> impl FnMut() -> f64 {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        move || {
            let (u, v): (f64, f64) = (rng.random(), rng.random());
            (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// The pooled mean-error z of `repeats` unbiased renders against one
    /// shared noisy reference (per-pixel variance of the mean `v` in both),
    /// over `trials` independent studies: its spread, which is 1 for an
    /// honest standard error. `common` chooses whether the reference's part
    /// is counted once ([`pooled_se`]) or, as before hostile round 12, as if
    /// the repeats' errors were independent.
    fn pooled_z_spread(trials: usize, repeats: usize, common: bool) -> f64 {
        let (w, h, v) = (8u32, 8u32, 0.01f64);
        let mut z = Vec::new();
        let mut normal = normals(12);
        for _ in 0..trials {
            let noisy = |normal: &mut dyn FnMut() -> f64| {
                let mut im = image(w, h, |_| [0.0; 3]);
                for p in im.mean.iter_mut() {
                    let e = (normal() * v.sqrt()) as f32;
                    *p = [1.0 + e; 3];
                }
                im.variance = vec![[v as f32; 3]; (w * h) as usize];
                im.samples = vec![16; (w * h) as usize];
                im
            };
            let reference = noisy(&mut normal);
            let ms: Vec<Metrics> = (0..repeats)
                .map(|_| metrics(&noisy(&mut normal), &reference, 0.01, false).unwrap())
                .collect();
            let mean = ms.iter().map(|m| m.mean_error).sum::<f64>() / repeats as f64;
            let se: Vec<f64> = ms.iter().map(|m| m.mean_error_se).collect();
            let c = if common { ms[0].ref_mean_error_se } else { 0.0 };
            z.push(mean / pooled_se(&se, c, false));
        }
        let m = z.iter().sum::<f64>() / z.len() as f64;
        (z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt()
    }

    /// Hostile round 12 (F1): repeats measured against one reference share
    /// its noise; pooled as independent, an unbiased configuration's z had a
    /// spread of 2.16 (8 repeats, reference as noisy as a render) and 15% of
    /// studies read "biased". Counted once, the spread is 1: within 4 of its
    /// standard errors, `1 / sqrt(2 (n - 1))` over `n` trials. The harness
    /// rejects the old pooling (its spread about `sqrt((1/8 + 1) / (2/8))`
    /// = 2.1).
    #[test]
    fn pooled_standard_errors_count_the_shared_reference_once() {
        let trials = 400;
        let tol = 4.0 / (2.0 * (trials as f64 - 1.0)).sqrt();
        let honest = pooled_z_spread(trials, 8, true);
        assert!(
            (honest - 1.0).abs() <= tol,
            "spread {honest} (tolerance {tol})"
        );
        let old = pooled_z_spread(trials, 8, false);
        assert!(
            old - 1.0 > tol,
            "the independent pooling is not rejected: spread {old}"
        );
    }

    /// Pooled relative squared-bias z-scores of `trials` simulated studies:
    /// 24 x 24 pixels of values log-uniform in [0.01, 1] (the same in the
    /// three channels), a reference with relative noise `sr` per pixel, 4
    /// repeats with relative noise 0.03 and a relative bias `dark_bias` in
    /// the pixels below 0.1. `corrected = false` adds back the estimate's
    /// `v_r^2 w''(r)` term (the harness's wrong input). Returns the pooled
    /// z of [`Metrics::rel_bias2`] and of [`leave_one_out_rel_bias2`].
    fn pooled_rel_z(trials: usize, sr: f64, dark_bias: f64, corrected: bool) -> Vec<(f64, f64)> {
        use rand::{RngExt, SeedableRng};
        let (w, h, repeats, eps) = (24u32, 24u32, 4usize, 0.01);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(21);
        let mut normal = normals(22);
        (0..trials)
            .map(|_| {
                let truth: Vec<f64> = (0..w * h)
                    .map(|_| 10f64.powf(rng.random_range(-2.0..0.0)))
                    .collect();
                let mut noisy = |bias: f64, rel_sd: f64| {
                    let mut im = image(w, h, |_| [0.0; 3]);
                    for (i, &t) in truth.iter().enumerate() {
                        let m = if t < 0.1 { t * (1.0 + bias) } else { t };
                        im.mean[i] = [(m + normal() * rel_sd * t) as f32; 3];
                        im.variance[i] = [((rel_sd * t).powi(2)) as f32; 3];
                    }
                    im.samples = vec![64; (w * h) as usize];
                    im
                };
                let reference = noisy(0.0, sr);
                let tests: Vec<Image> = (0..repeats).map(|_| noisy(dark_bias, 0.03)).collect();
                let ms: Vec<Metrics> = tests
                    .iter()
                    .map(|t| metrics(t, &reference, eps, false).unwrap())
                    .collect();
                let refs: Vec<&Image> = tests.iter().collect();
                let (loo, loo_se) = leave_one_out_rel_bias2(&refs, &reference, eps, false);
                let uncorrection = if corrected {
                    0.0
                } else {
                    reference
                        .mean
                        .iter()
                        .zip(&reference.variance)
                        .map(|(r, v)| (v[0] as f64).powi(2) * relative_weight(r[0] as f64, eps).1)
                        .sum::<f64>()
                        / (w * h) as f64
                };
                let mean =
                    ms.iter().map(|m| m.rel_bias2).sum::<f64>() / repeats as f64 + uncorrection;
                let se: Vec<f64> = ms.iter().map(|m| m.rel_bias2_se).collect();
                (
                    mean / pooled_se(&se, ms[0].ref_rel_bias2_se, false),
                    loo / loo_se,
                )
            })
            .collect()
    }

    fn mean_and_se(z: &[f64]) -> (f64, f64) {
        let (m, sd) = mean_and_sd(z);
        (m, sd / (z.len() as f64).sqrt())
    }

    fn mean_and_sd(z: &[f64]) -> (f64, f64) {
        let n = z.len() as f64;
        let m = z.iter().sum::<f64>() / n;
        let var = z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        (m, var.sqrt())
    }

    /// Hostile round 12 (F12): a bias confined to the dark pixels (fixed-step
    /// transmittance 6% dark there, a relative bias floor above the target)
    /// read bias2 z -1.2, "not biased". The relative squared bias sees it;
    /// on unbiased studies against a reference with 15% relative noise per
    /// pixel its z has mean 0 (within 4 standard errors over 300 studies),
    /// and the harness rejects the estimate without its second-order term
    /// (whose mean z is about 1.2 there).
    #[test]
    fn the_relative_squared_bias_sees_a_bias_in_the_dark_pixels() {
        let unbiased = pooled_rel_z(300, 0.15, 0.0, true);
        let z: Vec<f64> = unbiased.iter().map(|z| z.0).collect();
        let (m, se) = mean_and_se(&z);
        assert!(m.abs() <= 4.0 * se, "unbiased: mean z {m} +- {se}");
        let z_old: Vec<f64> = pooled_rel_z(300, 0.15, 0.0, false)
            .iter()
            .map(|z| z.0)
            .collect();
        let (m_old, se_old) = mean_and_se(&z_old);
        assert!(
            m_old > 4.0 * se_old,
            "the uncorrected estimate is not rejected: mean z {m_old} +- {se_old}"
        );
        // Leave-one-out weights: mean 0 and spread 1, each within 4 of its
        // standard errors (`1 / sqrt(2 (n - 1))` for the spread).
        let loo: Vec<f64> = unbiased.iter().map(|z| z.1).collect();
        let (m, sd) = mean_and_sd(&loo);
        let n = loo.len() as f64;
        assert!(m.abs() <= 4.0 * sd / n.sqrt(), "leave-one-out: mean z {m}");
        let tol = 4.0 / (2.0 * (n - 1.0)).sqrt();
        assert!((sd - 1.0).abs() <= tol, "leave-one-out: spread {sd}");
        let biased = pooled_rel_z(20, 0.02, -0.06, true);
        assert!(
            biased.iter().all(|&(a, b)| a > 4.0 && b > 4.0),
            "a 6% bias in the dark pixels: z {biased:?}"
        );
    }

    /// Hostile round 12 (F9): a deterministic (ray-marched) image's
    /// variance layer is its sub-pixel spread, not noise; with `test_exact`
    /// it is not subtracted, and an exact test image against a noisy
    /// reference reads no bias (without: `bias2` about minus the spread).
    #[test]
    fn an_exact_test_image_has_no_noise_to_subtract() {
        let (w, h) = (16u32, 16u32);
        let mut normal = normals(5);
        let mut reference = image(w, h, |_| [0.0; 3]);
        for p in reference.mean.iter_mut() {
            *p = [1.0 + (normal() * 0.01) as f32; 3];
        }
        reference.variance = vec![[1e-4; 3]; (w * h) as usize];
        reference.samples = vec![64; (w * h) as usize];
        let mut exact = image(w, h, |_| [1.0; 3]);
        exact.variance = vec![[0.02; 3]; (w * h) as usize];
        exact.samples = vec![1; (w * h) as usize];
        let m = metrics(&exact, &reference, 0.01, true).unwrap();
        assert!(m.bias_z().abs() < 4.0, "{m:?}");
        assert!(m.ref_mean_error_se > 0.0 && m.ref_bias2_se > 0.0);
        // Taken as noise (and with its one-sample pixels left out, nothing
        // is left to test).
        assert!(
            metrics(&exact, &reference, 0.01, false)
                .unwrap()
                .bias2
                .is_nan()
        );
    }

    #[test]
    fn known_errors_of_a_constant_offset() {
        let r = image(4, 2, |_| [1.0, 2.0, 3.0]);
        let x = image(4, 2, |_| [1.5, 2.5, 3.5]);
        let m = metrics(&x, &r, 0.0, false).unwrap();
        assert!((m.mse - 0.25).abs() < 1e-12);
        assert!((m.rmse - 0.5).abs() < 1e-12);
        assert!((m.mae - 0.5).abs() < 1e-12);
        assert!((m.mean_error - 0.5).abs() < 1e-12);
        assert!((m.max_abs_error - 0.5).abs() < 1e-12);
        let rel = (0.25 / 1.0 + 0.25 / 4.0 + 0.25 / 9.0) / 3.0;
        assert!((m.rel_mse - rel).abs() < 1e-12);
        // No variance layers: the whole error is bias, with zero spread
        // but for the inputs' rounding (about 2^-24 of the values).
        assert!((m.bias2 - 0.25).abs() < 1e-12);
        assert!(m.bias2_se > 0.0 && m.bias2_se < 1e-6, "{}", m.bias2_se);
        assert!(m.bias_z() > 1e5, "{}", m.bias_z());
        let same = metrics(&r, &r, 0.01, false).unwrap();
        assert_eq!((same.mse, same.rel_mse, same.bias_z()), (0.0, 0.0, 0.0));
    }

    /// Hostile round 20 F05: a repeat whose standard error is not judged
    /// (`NaN`: under 32 pixels with a spread) made the pool the reference's
    /// part alone, `NaN.max(0.0) = 0`, and an unbiased configuration on a
    /// 5 x 5 image read z 7.4, "biased". The pool is not judged either.
    #[test]
    fn a_pool_with_an_unjudged_repeat_is_not_judged() {
        assert!(pooled_se(&[f64::NAN], 7e-4, false).is_nan());
        assert!(pooled_se(&[1e-3, f64::NAN], 7e-4, false).is_nan());
        assert!(pooled_se(&[f64::NAN, f64::NAN], 0.0, true).is_nan());
        let se = pooled_se(&[1e-3, 1e-3], 0.0, false);
        assert!((se - 1e-3 / 2f64.sqrt()).abs() < 1e-15, "{se}");
        // A 5 x 5 image's metrics: each standard error not judged.
        let r = image(5, 5, |i| [0.5 + 0.01 * i as f32; 3]);
        let mut x = image(5, 5, |i| [0.5 + 0.011 * i as f32; 3]);
        x.variance.fill([1e-6; 3]);
        x.samples.fill(4);
        let m = metrics(&x, &r, 0.01, false).unwrap();
        assert!(m.bias2_se.is_nan() && m.mean_error_se.is_nan(), "{m:?}");
        assert!(pooled_se(&[m.bias2_se], m.ref_bias2_se, false).is_nan());
    }

    /// Hostile round 19 F03: terms without spread left the inputs' f32
    /// rounding as the whole "signal": `(0.51 - 0.5)^2 - 1e-4` in f32 is
    /// -1.9e-10, which read bias^2 z = -inf. And two exact images one ulp
    /// apart are not biased at any z.
    #[test]
    fn the_inputs_rounding_is_not_a_verdict() {
        let r = image(8, 8, |_| [0.5; 3]);
        let mut x = image(8, 8, |_| [0.51; 3]);
        x.variance.fill([1e-4; 3]);
        x.samples.fill(16);
        let m = metrics(&x, &r, 0.01, false).unwrap();
        assert!(m.bias2 < 0.0 && m.bias2 > -1e-9, "{}", m.bias2);
        assert!(m.bias_z().is_finite() && m.bias_z().abs() < 1.0, "{m:?}");
        assert!(
            m.rel_bias_z().is_finite() && m.rel_bias_z().abs() < 1.0,
            "{m:?}"
        );
        let ulp = image(8, 8, |_| [f32::from_bits(0.5f32.to_bits() + 1); 3]);
        let m = metrics(&ulp, &r, 0.01, true).unwrap();
        assert!(m.bias_z().abs() < 1.0, "{m:?}");
        assert!(m.mean_error_z().abs() < 2.0, "{m:?}");
        // A real difference between exact images stays a certain one.
        let far = image(8, 8, |_| [0.5001; 3]);
        let m = metrics(&far, &r, 0.01, true).unwrap();
        assert!(m.bias_z() > 100.0 && m.mean_error_z() > 100.0, "{m:?}");
    }

    /// A bias of one sign in every pixel, a fifteenth of the per-pixel noise:
    /// the squared-bias z cannot see it at 10^4 pixels, the mean-error z
    /// does; and without the bias neither fires.
    #[test]
    fn a_uniform_bias_below_the_noise_is_seen_by_the_mean_error() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let (sd, n) = (0.03f32, 10_000usize);
        let mut noise = || {
            let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
            ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32 * sd
        };
        let reference = image(100, 100, |_| [0.5; 3]);
        for (b, flagged) in [(0.0f32, false), (sd / 15.0, true)] {
            let mut x = image(100, 100, |_| [0.5; 3]);
            for i in 0..n {
                let e = noise();
                x.mean[i] = [0.5 + b + e; 3];
                x.variance[i] = [sd * sd; 3];
            }
            let m = metrics(&x, &reference, 0.01, false).unwrap();
            assert!(m.bias_z() < 3.0, "b {b}: bias2 z {}", m.bias_z());
            assert_eq!(
                m.mean_error_z().abs() > 4.0,
                flagged,
                "b {b}: z {}",
                m.mean_error_z()
            );
        }
    }

    /// Over fewer than 32 pixels the spread gives no standard error: both
    /// z-scores are `NaN` (not judged), where one pixel read an infinite z
    /// and two a Student t judged by normal thresholds (hostile round 9).
    #[test]
    fn few_pixels_are_not_judged() {
        for (w, judged) in [(1u32, false), (2, false), (31, false), (32, true)] {
            let reference = image(w, 1, |_| [0.5; 3]);
            let mut x = image(w, 1, |i| [0.5 + 0.01 * ((i % 3) as f32 - 0.7); 3]);
            x.variance.fill([1e-4; 3]);
            x.samples.fill(64);
            let m = metrics(&x, &reference, 0.01, false).unwrap();
            assert_eq!(!m.mean_error_z().is_nan(), judged, "{w} pixels");
            assert_eq!(!m.bias_z().is_nan(), judged, "{w} pixels");
        }
    }

    #[test]
    fn mixed_signs_and_epsilon() {
        // Errors +1 and -1 alternate: MSE 1, mean error 0, relMSE 1/(0 + eps).
        let r = image(2, 1, |_| [0.0; 3]);
        let x = image(2, 1, |i| [if i == 0 { 1.0 } else { -1.0 }; 3]);
        let m = metrics(&x, &r, 0.5, false).unwrap();
        assert_eq!((m.mse, m.mean_error, m.rel_mse), (1.0, 0.0, 2.0));
        let map = relative_error_map(&x, &r, 0.5).unwrap();
        assert_eq!(map, vec![2f64.sqrt(); 2]);
        assert!(metrics(&Image::new(2, 2), &r, 0.1, false).is_err());
    }

    #[test]
    fn variance_layers_cancel_in_the_bias_estimate() {
        // e^2 = 0.04 everywhere and the variance layers say 0.03 + 0.01.
        let r = {
            let mut r = image(3, 3, |_| [1.0; 3]);
            r.variance = vec![[0.01; 3]; 9];
            r
        };
        let mut x = image(3, 3, |_| [1.2; 3]);
        x.variance = vec![[0.03; 3]; 9];
        let m = metrics(&x, &r, 0.01, false).unwrap();
        assert!(m.bias2.abs() < 1e-7, "{}", m.bias2);
        assert_eq!(
            variance_map(&[&x, &r]),
            vec![(0.03f32 as f64 + 0.01f32 as f64) / 2.0; 9]
        );
    }

    #[test]
    fn repeat_statistics_of_known_values() {
        let r = image(1, 1, |_| [0.0; 3]);
        let a = image(1, 1, |_| [1.0; 3]);
        let b = image(1, 1, |_| [3.0; 3]);
        let s = repeat_stats(&[&a, &b], &r, 0.01, false).unwrap();
        // mean 2, s^2 = 2, bias^2 = 4 - 2/2 = 3.
        assert_eq!((s.mean_bias, s.variance, s.bias2), (2.0, 2.0, 3.0));
        assert!(
            repeat_stats(&[&a], &r, 0.01, false)
                .unwrap()
                .variance
                .is_nan()
        );
        // A noisy reference (variance of its mean 0.5) at the same mean:
        // its noise is not bias, 3 - 0.5.
        let mut noisy = r.clone();
        noisy.variance[0] = [0.5; 3];
        assert_eq!(
            repeat_stats(&[&a, &b], &noisy, 0.01, false).unwrap().bias2,
            2.5
        );
    }

    #[test]
    fn slopes_of_power_laws() {
        let p: Vec<(f64, f64)> = [1.0, 4.0, 16.0, 64.0]
            .iter()
            .map(|&n: &f64| (n, 3.0 * n.powf(-0.5)))
            .collect();
        assert!((log_log_slope(&p).unwrap() + 0.5).abs() < 1e-12);
        assert!(log_log_slope(&p[..1]).is_none());
        assert!(log_log_slope(&[(2.0, 1.0), (2.0, 3.0)]).is_none());
    }

    #[test]
    fn time_to_target_interpolates_extrapolates_or_gives_up() {
        // e = 1 / t.
        let p = [(1.0, 1.0), (10.0, 0.1), (100.0, 0.01)];
        let (t, how) = time_to_target(&p, 0.05).unwrap();
        assert!((t - 20.0).abs() < 1e-9 && how == Reach::Interpolated, "{t}");
        assert!(
            time_to_target(&p, 0.0001).is_none(),
            "beyond 10x the largest time"
        );
        let (t, how) = time_to_target(&p, 0.002).unwrap();
        assert!(
            (t - 500.0).abs() < 1e-6 && how == Reach::Extrapolated,
            "{t}"
        );
        assert_eq!(time_to_target(&p, 10.0), Some((1.0, Reach::Measured)));
        // A flat (biased) curve never gets there.
        assert!(time_to_target(&[(1.0, 0.5), (10.0, 0.5)], 0.1).is_none());
        let flat = [(1.0, 0.5), (1.1, 0.5 * (1.0 + 1e-15)), (0.9, 0.5)];
        assert!(time_to_target(&flat, 0.1).is_none());
        // An error of exactly 0 is there (hostile round 20 F06: "not
        // reached"): at the first point, or at the first zero after a point
        // above the target.
        assert_eq!(
            time_to_target(&[(0.5, 0.0), (1.0, 0.0)], 0.01),
            Some((0.5, Reach::Measured))
        );
        assert_eq!(
            time_to_target(&[(0.5, 0.3), (1.0, 0.0)], 0.01),
            Some((1.0, Reach::Measured))
        );
    }
}
