//! The chromatic slab of issue 9, item 4, and the statistical harness that
//! judges its renders (shared by tests/chromatic_mis.rs and
//! tests/chromatic_mis_weights.rs).
//!
//! **The scene.** A slab `0 <= z <= 1`, 100 x 100 wide, of an isotropic medium
//! of albedo 0.9 whose `sigma_t` is [`SIGMA`] (10, 1, 0.1 per unit length: a
//! 100x ratio between the thick red and the thin blue channel), behind null
//! boundaries, under a uniform environment of radiance 1, seen through an
//! orthographic camera looking down the z axis. Every pixel sees the same
//! laterally invariant slab, so every sample of every pixel is an
//! independent draw of the same estimator: the pixels are replicates.
//!
//! **Why the image mean.** With replicate pixels, the image mean is the mean
//! of all `N` paths and its standard error `sqrt(sum_i var_i) / P` (per-pixel
//! variance-of-the-mean layers) is that of `N` samples: one z-test per
//! channel has all the power there is, where a per-pixel test would test
//! `P` noisy means of `N / P` samples each. The per-pixel sample variances
//! are replicates too, which gives the sampling distribution of the variance
//! estimate that the standard-error test needs (below).

#![allow(dead_code)]

use voltrace::film::Image;

/// Extinction per channel, 1/scene-units (thick red, thin blue).
pub const SIGMA: [f32; 3] = [10.0, 1.0, 0.1];

/// Single-scattering albedo, every channel.
pub const ALBEDO: f32 = 0.9;

/// z threshold of the mean comparisons: "within 4 standard errors", two-sided
/// p = 6.3e-5 per test (family-wise about 1e-3 over the 12 tests of
/// tests/chromatic_mis.rs).
pub const Z_MAX: f64 = 4.0;

/// The slab scene with extinction `sigma_t` (one value per channel);
/// `heterogeneous` makes it a constant-density grid with the same
/// coefficients instead of a homogeneous medium.
pub fn slab(sigma_t: [f32; 3], heterogeneous: bool, render: &str) -> String {
    let st = format!("[{}, {}, {}]", sigma_t[0], sigma_t[1], sigma_t[2]);
    let medium = if heterogeneous {
        format!(
            "type = \"heterogeneous\"\ndensity = {{ type = \"constant\", value = 1.0 }}\n\
             bounds = {{ min = [-50.0, -50.0, 0.0], max = [50.0, 50.0, 1.0] }}\n\
             sigma_t = {st}\nalbedo = {ALBEDO}\nphase = {{ type = \"isotropic\" }}\n"
        )
    } else {
        format!(
            "type = \"homogeneous\"\nsigma_t = {st}\nalbedo = {ALBEDO}\n\
             phase = {{ type = \"isotropic\" }}\n"
        )
    };
    format!(
        r#"
[render]
width = 64
height = 64
spp = 16
max_depth = "unlimited"
rr_depth = 5
{render}
[camera]
type = "orthographic"
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
width = 1.0
[media.m]
{medium}
[[meshes]]
shape = {{ type = "box", min = [-50.0, -50.0, 0.0], max = [50.0, 50.0, 1.0] }}
material = "null"
interior = "m"
[[lights]]
type = "environment"
radiance = 1.0
"#
    )
}

/// One channel of an image of replicate pixels.
#[derive(Clone, Copy, Debug)]
pub struct ChannelEstimate {
    /// Image mean.
    pub mean: f64,
    /// Its standard error.
    pub stderr: f64,
    /// Pooled per-sample variance: the mean over pixels of each pixel's
    /// sample variance.
    pub sample_variance: f64,
    /// Standard error of `sample_variance`, from its spread over the
    /// replicate pixels.
    pub sample_variance_se: f64,
    /// Share of the image's sum carried by its brightest 1% of pixels.
    pub top1_share: f64,
    /// Paths.
    pub paths: u64,
}

/// The estimate of channel `c` of `img`.
pub fn estimate(img: &Image, c: usize) -> ChannelEstimate {
    let p = img.mean.len() as f64;
    let mean = img.mean.iter().map(|m| m[c] as f64).sum::<f64>() / p;
    let stderr = img.variance.iter().map(|v| v[c] as f64).sum::<f64>().sqrt() / p;
    let per_pixel: Vec<f64> = img
        .variance
        .iter()
        .zip(&img.samples)
        .map(|(v, &n)| v[c] as f64 * n as f64)
        .collect();
    let sample_variance = per_pixel.iter().sum::<f64>() / p;
    let spread = per_pixel
        .iter()
        .map(|v| (v - sample_variance).powi(2))
        .sum::<f64>()
        / (p - 1.0);
    let mut sorted: Vec<f64> = img.mean.iter().map(|m| m[c] as f64).collect();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let k = (sorted.len() / 100).max(1);
    let top1_share = sorted[..k].iter().sum::<f64>() / sorted.iter().sum::<f64>();
    ChannelEstimate {
        mean,
        stderr,
        sample_variance,
        sample_variance_se: (spread / p).sqrt(),
        top1_share,
        paths: img.samples.iter().map(|&n| n as u64).sum(),
    }
}

/// `(test - reference) / sqrt(se_test^2 + se_reference^2)`.
pub fn z(test: &ChannelEstimate, reference: &ChannelEstimate) -> f64 {
    (test.mean - reference.mean) / (test.stderr.powi(2) + reference.stderr.powi(2)).sqrt()
}

/// The standard-error test: does the standard error at `4N` paths come out
/// at about half that at `N`?
///
/// `ratio = se(4N) / se(N) = sqrt(v_4N / (4 v_N))` for the pooled per-sample
/// variances `v`; if the estimator has a finite variance that the samples
/// resolve, `v_4N / v_N` is 1 up to the sampling error of the two variance
/// estimates, whose relative standard errors `d_N`, `d_4N` come from the
/// spread of the replicate pixels' variances (a fourth-moment estimate).
/// By the delta method `ln(ratio / 0.5)` has standard deviation
/// `s = sqrt(d_N^2 + d_4N^2) / 2`, so the test accepts when
/// `|ln(ratio / 0.5)| <= 4 s` **and** that band lies within "about half",
/// `[0.4, 0.6]` (`4 s <= ln 1.2`): an experiment whose own variance
/// estimates are too unstable to tell 0.5 from 0.6 says nothing, and that
/// instability is itself the symptom of a heavy-tailed estimator (the
/// pooled variance of an infinite-variance estimator grows with `N`, and
/// its pixel-to-pixel spread is dominated by a few pixels).
#[derive(Clone, Copy, Debug)]
pub struct StderrRatio {
    /// `se(4N) / se(N)`.
    pub ratio: f64,
    /// Half-width of the accepted band in `ln(ratio)`, `4 s`.
    pub band: f64,
    /// Whether the band is inside `[0.4, 0.6]` and holds the ratio.
    pub passed: bool,
}

/// See [`StderrRatio`].
pub fn stderr_ratio(n: &ChannelEstimate, n4: &ChannelEstimate) -> StderrRatio {
    let ratio = n4.stderr / n.stderr;
    let d1 = n.sample_variance_se / n.sample_variance;
    let d4 = n4.sample_variance_se / n4.sample_variance;
    let band = 4.0 * 0.5 * (d1 * d1 + d4 * d4).sqrt();
    let dev = (ratio / 0.5).ln().abs();
    let passed = band <= 1.2f64.ln() && dev <= band && ratio.is_finite();
    StderrRatio {
        ratio,
        band,
        passed,
    }
}
