//! Variance breakdown by scattering depth (issue 12): which part of the
//! estimator the pixel variance comes from.
//!
//! Every sample's radiance estimate `L = sum_d L_d` is split by the number
//! `d` of real scattering events of the path that made each contribution
//! (0: emission seen directly; `d`: next-event estimate at the `d`-th vertex
//! or emission found after `d` events; [`volpath::RadianceSink`]), in
//! [`BUCKETS`] buckets 0, 1, 2 and 3+. Per pixel and channel the sample
//! covariances `Cov(L_d, L)` are estimated from the same samples; since
//! `sum_d Cov(L_d, L) = Var(L)`, the *variance share* of bucket `d`,
//! `sum_pixels,channels Cov(L_d, L) / sum_pixels,channels Var(L)`, adds up
//! to 1 over the buckets (a bucket's share can be negative when its
//! contributions anticorrelate with the others', e.g. two MIS strategies).
//! The bucket's own variance `Var(L_d) / Var(L)` and its share of the mean
//! radiance are reported too.
//!
//! The split runs in a study-only pass ([`measure`]): normal renders use
//! [`volpath::NoSink`], which compiles to nothing. The samples are those of
//! the normal render with the same seed (same streams per pixel and sample),
//! accumulated per pixel in sample order and summed over pixels in order, so
//! the result does not depend on the thread count.

use crate::integrator::volpath::{self, RadianceSink};
use crate::integrator::{Counters, IntegratorKind};
use crate::math::{Rgb, Vec2};
use crate::sampling::Sampler;
use crate::scene::Scene;
use rayon::prelude::*;

/// Number of depth buckets: 0, 1, 2, and 3 or more scattering events.
pub const BUCKETS: usize = 4;

/// Bucket labels for tables.
pub const BUCKET_NAMES: [&str; BUCKETS] = ["0", "1", "2", "3+"];

/// The variance breakdown of one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthBreakdown {
    /// Samples per pixel of the pass.
    pub spp: u32,
    /// Mean radiance of each bucket, summed over pixels and channels.
    pub mean: [f64; BUCKETS],
    /// `Var(L_d)` of one sample, summed over pixels and channels.
    pub variance: [f64; BUCKETS],
    /// `Cov(L_d, L)` of one sample, summed over pixels and channels.
    pub covariance: [f64; BUCKETS],
    /// `Var(L)` of one sample, summed over pixels and channels.
    pub total_variance: f64,
    /// Samples dropped as non-finite.
    pub nonfinite: u64,
}

impl DepthBreakdown {
    /// `Cov(L_d, L) / Var(L)`: the buckets' shares of the variance (sum 1).
    pub fn variance_share(&self) -> [f64; BUCKETS] {
        self.covariance.map(|c| ratio(c, self.total_variance))
    }

    /// `Var(L_d) / Var(L)`: each bucket's own variance.
    pub fn own_variance_share(&self) -> [f64; BUCKETS] {
        self.variance.map(|v| ratio(v, self.total_variance))
    }

    /// The buckets' shares of the mean radiance (sum 1).
    pub fn mean_share(&self) -> [f64; BUCKETS] {
        let total: f64 = self.mean.iter().sum();
        self.mean.map(|m| ratio(m, total))
    }
}

fn ratio(a: f64, b: f64) -> f64 {
    if b != 0.0 { a / b } else { 0.0 }
}

/// One sample's contributions per bucket.
#[derive(Default)]
struct Split([Rgb; BUCKETS]);

impl RadianceSink for Split {
    #[inline]
    fn add(&mut self, scattering_events: u32, l: Rgb) {
        self.0[(scattering_events as usize).min(BUCKETS - 1)] += l;
    }
}

/// Per-channel sums over the samples of one pixel.
#[derive(Clone, Copy, Default)]
struct Sums {
    n: u64,
    nonfinite: u64,
    l: [f64; 3],
    ll: [f64; 3],
    b: [[f64; 3]; BUCKETS],
    bb: [[f64; 3]; BUCKETS],
    bl: [[f64; 3]; BUCKETS],
}

impl Sums {
    /// One sample; its total is the buckets' sum in `f64` (equal to the
    /// integrator's `f32` sum up to rounding), so that the covariances add
    /// up to the variance.
    fn add(&mut self, split: &Split) {
        self.n += 1;
        for c in 0..3 {
            let lc: f64 = split.0.iter().map(|x| x[c] as f64).sum();
            self.l[c] += lc;
            self.ll[c] += lc * lc;
            for (k, x) in split.0.iter().enumerate() {
                let x = x[c] as f64;
                self.b[k][c] += x;
                self.bb[k][c] += x * x;
                self.bl[k][c] += x * lc;
            }
        }
    }

    /// Adds this pixel's sample moments (n - 1 normalisation) into `out`.
    fn fold_into(&self, out: &mut DepthBreakdown) {
        out.nonfinite += self.nonfinite;
        if self.n < 2 {
            return;
        }
        let n = self.n as f64;
        for c in 0..3 {
            let ml = self.l[c] / n;
            out.total_variance += (self.ll[c] - self.l[c] * ml) / (n - 1.0);
            for k in 0..BUCKETS {
                let mb = self.b[k][c] / n;
                out.mean[k] += mb;
                out.variance[k] += (self.bb[k][c] - self.b[k][c] * mb) / (n - 1.0);
                out.covariance[k] += (self.bl[k][c] - self.b[k][c] * ml) / (n - 1.0);
            }
        }
    }
}

/// The breakdown of `scene` at `spp` samples per pixel with the scene's
/// seed (module docs); `None` for the ray-march integrator (no paths).
pub fn measure(scene: &Scene, spp: u32) -> Option<DepthBreakdown> {
    let settings = &scene.settings;
    if settings.integrator == IntegratorKind::RayMarch {
        return None;
    }
    let use_media = settings.integrator == IntegratorKind::VolPath;
    let (w, h) = (settings.width, settings.height);
    let rows: Vec<DepthBreakdown> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut counters = Counters::new(scene.media.len());
            let mut row = empty(spp);
            for x in 0..w {
                let pixel = y as u64 * w as u64 + x as u64;
                let mut sums = Sums::default();
                for s in 0..spp {
                    let mut sampler = Sampler::for_sample(settings.seed, pixel, s as u64);
                    let offset = if settings.jitter {
                        sampler.next_2d()
                    } else {
                        Vec2::splat(0.5)
                    };
                    let ray = scene.camera.ray(Vec2::new(x as f32, y as f32) + offset);
                    let mut split = Split::default();
                    let l = volpath::radiance_split(
                        scene,
                        ray,
                        use_media,
                        &mut sampler,
                        &mut counters,
                        |_| {},
                        &mut split,
                    );
                    if l.is_finite() {
                        sums.add(&split);
                    } else {
                        sums.nonfinite += 1;
                    }
                }
                sums.fold_into(&mut row);
            }
            row
        })
        .collect();
    let mut out = empty(spp);
    for r in &rows {
        for k in 0..BUCKETS {
            out.mean[k] += r.mean[k];
            out.variance[k] += r.variance[k];
            out.covariance[k] += r.covariance[k];
        }
        out.total_variance += r.total_variance;
        out.nonfinite += r.nonfinite;
    }
    Some(out)
}

fn empty(spp: u32) -> DepthBreakdown {
    DepthBreakdown {
        spp,
        mean: [0.0; BUCKETS],
        variance: [0.0; BUCKETS],
        covariance: [0.0; BUCKETS],
        total_variance: 0.0,
        nonfinite: 0,
    }
}

/// `breakdown.csv`: one row per configuration and bucket.
pub fn csv(rows: &[(String, DepthBreakdown)]) -> String {
    let mut s = String::from(
        "config,spp,scattering_events,mean_share,variance_share,own_variance_share,mean,variance,covariance,total_variance\n",
    );
    for (name, b) in rows {
        let (ms, vs, os) = (b.mean_share(), b.variance_share(), b.own_variance_share());
        for k in 0..BUCKETS {
            s.push_str(&format!(
                "{name},{},{},{},{},{},{},{},{},{}\n",
                b.spp,
                BUCKET_NAMES[k],
                ms[k],
                vs[k],
                os[k],
                b.mean[k],
                b.variance[k],
                b.covariance[k],
                b.total_variance
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Overrides, build};
    use std::path::Path;

    /// A point light in a 6x6-pixel homogeneous fog: no emission is seen
    /// directly, so bucket 0 is empty.
    fn fog(max_depth: &str) -> Scene {
        let text = format!(
            r#"
[render]
width = 6
height = 6
spp = 1
seed = 5
max_depth = {max_depth}
rr_depth = 2
[camera]
from = [0.0, 0.0, 4.0]
at = [0.0, 0.0, 0.0]
fov = 40.0
medium = "fog"
[media.fog]
type = "homogeneous"
sigma_a = 0.1
sigma_s = 0.8
phase = {{ type = "hg", g = 0.3 }}
[[lights]]
type = "point"
position = [0.2, 0.3, 0.0]
intensity = 1.0
"#
        );
        build::from_str(
            &text,
            Path::new("."),
            Path::new("t.toml"),
            &Overrides::default(),
        )
        .unwrap()
    }

    #[test]
    fn buckets_add_up_to_the_render_and_follow_the_depth_limit() {
        for (depth, filled) in [
            ("1", [false, true, false, false]),
            ("\"unlimited\"", [false, true, true, true]),
        ] {
            let mut scene = fog(depth);
            let b = measure(&scene, 16).unwrap();
            for (k, filled) in filled.iter().enumerate() {
                assert_eq!(
                    b.mean[k] != 0.0,
                    *filled,
                    "max_depth {depth}: bucket {k}: {b:?}"
                );
            }
            let shares: f64 = b.variance_share().iter().sum();
            assert!((shares - 1.0).abs() < 1e-9, "{shares}");
            // The same samples as the render with the same seed.
            scene.settings.spp = 16;
            let image = crate::render::render(&scene, &crate::render::NoProgress).image;
            let total: f64 = image
                .mean
                .iter()
                .flat_map(|m| (0..3).map(move |c| m[c] as f64))
                .sum();
            let split: f64 = b.mean.iter().sum();
            assert!(
                (split - total).abs() <= 1e-5 * total.abs(),
                "{split} vs {total}"
            );
        }
    }
}
