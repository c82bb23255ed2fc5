//! Shadow rays keep negative transmittance estimates (integrator/transport.rs,
//! `is_zero`): unbiased ray marching (Kettunen et al. 2021) is unbiased only
//! with its negative estimates, which a shadow walk that stopped on
//! `max(tr) <= 0` set to zero (hostile round 4: a thin dense wall under a
//! long shadow ray read +50% to ten times too bright).
//!
//! Scene: a heterogeneous slab `x in [-5, 5]` on a 1000-voxel grid along x
//! (voxels 0.01 wide) of density 0.01, but for one voxel of 100 at
//! `x in [1, 1.01]`. A shadow ray from `x = 0` along +x to distance 4.9
//! crosses the wall: `T = exp(-k (0.01 * 4.9 + (100 - 0.01) * 0.01))`. The
//! estimator's combs (a few hundred points, spaced wider than the wall)
//! often miss or hit it, so its single estimates are often negative.

mod common;

use voltrace::estimator::TransmittanceEstimator;
use voltrace::integrator::Counters;
use voltrace::integrator::transport::{ShadowEnd, shadow_transmittance};
use voltrace::math::Vec3;
use voltrace::sampling::Sampler;
use voltrace::scene::{Overrides, Scene};

const K: f64 = 0.5;

fn scene() -> Scene {
    let mut data = vec!["0.01"; 1000];
    data[600] = "100.0";
    let text = format!(
        r#"
[render]
width = 4
height = 4
spp = 1
[camera]
from = [0.0, 0.0, 20.0]
at = [0.0, 0.0, 0.0]
[media.wall]
type = "heterogeneous"
density = {{ type = "grid", resolution = [1000, 1, 1], data = [{}] }}
bounds = {{ min = [-5.0, -1.0, -1.0], max = [5.0, 1.0, 1.0] }}
sigma_t = {K}
albedo = 0.9
[[meshes]]
shape = {{ type = "box", min = [-5.0, -1.0, -1.0], max = [5.0, 1.0, 1.0] }}
material = "null"
interior = "wall"
[[lights]]
type = "point"
position = [4.9, 0.0, 0.0]
intensity = 1.0
"#,
        data.join(", ")
    );
    common::scene_from_str(&text, &Overrides::default())
}

fn truth() -> f64 {
    (-K * (0.01 * 4.9 + (100.0 - 0.01) * 0.01)).exp()
}

/// `n` shadow-ray estimates through the wall: their mean, standard error
/// and the fraction that is negative, after `map` (the identity, or a
/// deliberately wrong treatment of the estimates).
fn estimate(n: usize, map: impl Fn(f64) -> f64) -> (f64, f64, f64) {
    let scene = scene();
    let wall = scene.medium_names.iter().position(|m| m == "wall").unwrap() as u32;
    let mut sampler = Sampler::from_seed(11);
    let mut counters = Counters::new(scene.media.len());
    let (mut sum, mut sum2, mut negative) = (0.0f64, 0.0f64, 0usize);
    for _ in 0..n {
        let tr = shadow_transmittance(
            &scene,
            Vec3::ZERO,
            Vec3::X,
            ShadowEnd::Distance(4.9),
            Some(wall),
            TransmittanceEstimator::UnbiasedRayMarching,
            true,
            &mut sampler,
            &mut counters,
        );
        assert_eq!(tr.x, tr.z, "grey");
        let x = tr.x as f64;
        negative += (x < 0.0) as usize;
        let x = map(x);
        sum += x;
        sum2 += x * x;
    }
    let mean = sum / n as f64;
    let var = (sum2 / n as f64 - mean * mean).max(0.0) * n as f64 / (n - 1) as f64;
    (mean, (var / n as f64).sqrt(), negative as f64 / n as f64)
}

const N: usize = 100_000;

#[test]
fn shadow_rays_keep_negative_unbiased_ray_marching_estimates() {
    let (mean, se, negative) = estimate(N, |x| x);
    assert!(
        se > 0.0 && (mean - truth()).abs() <= 4.0 * se,
        "mean {mean} +- {se} ({negative} negative) against {}",
        truth()
    );
    assert!(negative > 0.01, "{negative}: the wall must make negatives");
}

#[test]
fn the_check_rejects_estimates_with_their_negative_part_dropped() {
    // What the walk did before: negatives set to zero.
    let (mean, se, _) = estimate(N, |x| x.max(0.0));
    assert!(
        (mean - truth()).abs() > 4.0 * se,
        "mean {mean} +- {se} should be far from {}",
        truth()
    );
}
