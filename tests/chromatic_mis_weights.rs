//! Path weights under path-level spectral MIS (issue 9, item 4).
//!
//! - Pointwise: at every scattering vertex of every path of the chromatic slab
//!   (`chromatic_support`), homogeneous and as a constant grid, every
//!   channel's throughput `beta_c` is at most 3 (the channel count) times the
//!   weight of the estimator that samples the whole path with channel c's own
//!   technique, here `albedo^n` after `n` isotropic scattering events without
//!   Russian roulette (the derivation is in the docs of
//!   `voltrace::integrator::volpath`); and the pdf ratios `r` keep mean 1.
//! - The harness rejects deliberately wrong accountings: a random walk in the
//!   same slab built from the public free-flight interface, carrying the
//!   weights (a) as the integrator does, (b) divided by the hero's pdf only,
//!   (c) by the per-segment average of the channel pdfs (the code before this
//!   change). (a) passes the bound, the mean and the standard-error tests;
//!   (b) and (c) break the bound, and (c), the estimator, fails the
//!   standard-error test.

mod common;
#[path = "chromatic_support/mod.rs"]
mod support;

use support::*;
use voltrace::estimator::{
    FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, sample_free_flight,
};
use voltrace::film::Film;
use voltrace::integrator::Counters;
use voltrace::integrator::volpath::{PathThroughput, radiance_observed};
use voltrace::math::{Ray, Rgb, Vec2, Vec3};
use voltrace::medium::{Homogeneous, Medium, MediumParams};
use voltrace::sampling::Sampler;
use voltrace::sampling::warp::uniform_sphere;
use voltrace::scene::Overrides;

/// Relative float slack of the pointwise bound (f32 products over a path).
const SLACK: f32 = 1e-4;

/// Scattering events per path in these tests (see `worst_weight`).
const MAX_EVENTS: u32 = 500;

/// The largest `beta_c / (3 albedo^n)` over every vertex of `paths` camera
/// paths, and the largest `|mean(r) - 1|`.
fn worst_weight(heterogeneous: bool, ff: &str, paths: u64) -> (f32, f32) {
    // Without Russian roulette (its 1 / q factors are common to all channels
    // but not part of the analog weight), and at most 500 events (0.9^500 =
    // 1.3e-23: deeper throughputs would turn denormal and lose the relative
    // precision the check needs; what they carry is negligible).
    let text = slab(SIGMA, heterogeneous, "").replace("rr_depth = 5", "rr_depth = 100000");
    let ov = Overrides {
        free_flight: Some(ff.into()),
        max_depth: Some(Some(MAX_EVENTS)),
        ..Default::default()
    };
    let scene = common::scene_from_str(&text, &ov);
    let mut counters = Counters::new(scene.media.len());
    let (mut worst, mut worst_mean) = (0.0f32, 0.0f32);
    for i in 0..paths {
        let mut sampler = Sampler::for_sample(7, i, 0);
        let ray = scene.camera.ray(Vec2::new(32.0, 32.0) + sampler.next_2d());
        radiance_observed(&scene, ray, true, &mut sampler, &mut counters, |v| {
            let own = ALBEDO.powi(v.depth as i32);
            let ratio = v.throughput.beta.max_element() / (3.0 * own);
            worst = worst.max(ratio);
            worst_mean = worst_mean.max((v.throughput.r.element_sum() / 3.0 - 1.0).abs());
        });
    }
    (worst, worst_mean)
}

#[test]
fn every_channel_weight_is_at_most_three_times_its_own_techniques() {
    for (het, ff) in [(false, "delta"), (true, "delta")] {
        let (worst, mean_err) = worst_weight(het, ff, 20_000);
        eprintln!(
            "{} {ff}: max beta_c / (3 albedo^n) = {worst:.4}, max |mean(r) - 1| = {mean_err:.2e}",
            if het { "grid" } else { "homogeneous" }
        );
        assert!(
            worst <= 1.0 + SLACK,
            "{het} {ff}: weight bound broken: {worst}"
        );
        assert!(
            mean_err <= 1e-4,
            "{het} {ff}: r lost its normalisation: {mean_err}"
        );
    }
    // Spectral tracking has no whole-path bound (estimator::spectral docs);
    // report what it does here.
    let (worst, _) = worst_weight(true, "spectral", 20_000);
    eprintln!("grid spectral: max beta_c / (3 albedo^n) = {worst:.4} (no bound claimed)");
}

/// How a simulated walk combines a free flight into its throughput.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Accounting {
    /// As the integrator: path-level MIS.
    PathMis,
    /// `beta *= weight`: divide by the hero's pdf only.
    HeroOnly,
    /// `beta *= weight / mean(pdf_ratio)` with a channel drawn afresh for
    /// every flight: the per-segment balance heuristic (the estimator before
    /// this change).
    PerSegment,
}

/// One walk through the homogeneous slab `0 <= z <= 1`, entering at the top
/// going down, scoring its throughput when it leaves (the environment's
/// radiance 1); no next-event estimation. Returns the score and the largest
/// `beta_c / (3 albedo^n)` seen.
fn walk(medium: &Medium, acc: Accounting, s: &mut Sampler, stats: &mut MediumStats) -> (Rgb, f32) {
    let mut p = Vec3::new(0.0, 0.0, 1.0);
    let mut d = -Vec3::Z;
    let mut path = PathThroughput::START;
    let mut hero = PathChannels::hero_from(s.next_f32());
    let mut worst = 0.0f32;
    for n in 0..MAX_EVENTS as i32 {
        let t_max = if d.z < 0.0 {
            p.z / -d.z
        } else if d.z > 0.0 {
            (1.0 - p.z) / d.z
        } else {
            f32::INFINITY
        };
        let ray = Ray::new(p, d);
        if acc == Accounting::PerSegment && n > 0 {
            hero = PathChannels::hero_from(s.next_f32());
        }
        let channels = PathChannels {
            hero,
            throughput: path.beta,
        };
        let ff = sample_free_flight(
            FreeFlightEstimator::DeltaTracking,
            medium,
            &ray,
            0.0,
            t_max,
            channels,
            s,
            stats,
        );
        let (weight, ratio) = match ff {
            FreeFlight::Collision {
                weight, pdf_ratio, ..
            }
            | FreeFlight::Escaped { weight, pdf_ratio } => (weight, pdf_ratio),
        };
        match acc {
            Accounting::PathMis => {
                path.add_flight(weight, ratio);
            }
            Accounting::HeroOnly => path.beta *= weight,
            Accounting::PerSegment => path.beta *= weight / (ratio.element_sum() / 3.0),
        }
        match ff {
            FreeFlight::Escaped { .. } => return (path.beta, worst),
            FreeFlight::Collision { t, .. } => {
                path.beta *= ALBEDO;
                worst = worst.max(path.beta.max_element() / (3.0 * ALBEDO.powi(n + 1)));
                p = ray.at(t);
                d = uniform_sphere(s.next_2d());
            }
        }
    }
    (path.beta, worst)
}

/// `pixels` replicate "pixels" of `spp` walks each, as an image, and the
/// largest bound ratio.
fn simulate(sigma: [f32; 3], acc: Accounting, spp: u32, seed: u64) -> (Vec<ChannelEstimate>, f32) {
    let s = Rgb::from(sigma);
    let medium = Medium::Homogeneous(Homogeneous::new(MediumParams::new(
        s * (1.0 - ALBEDO),
        s * ALBEDO,
    )));
    let (w, h) = (32u32, 32u32);
    let mut film = Film::new(w, h);
    let mut stats = MediumStats::default();
    let mut worst = 0.0f32;
    for y in 0..h {
        for x in 0..w {
            for i in 0..spp {
                let mut sampler = Sampler::for_sample(seed, (y * w + x) as u64, i as u64);
                let (score, wst) = walk(&medium, acc, &mut sampler, &mut stats);
                worst = worst.max(wst);
                film.add(x, y, score);
            }
        }
    }
    let img = film.to_image();
    ((0..3).map(|c| estimate(&img, c)).collect(), worst)
}

/// The harness's verdicts on one accounting: (mean within 4 se of the grey
/// walks for every channel, standard error halves for every channel, bound
/// holds).
fn verdicts(acc: Accounting) -> (bool, bool, bool) {
    let spp = 64;
    let truths: Vec<ChannelEstimate> = (0..3)
        .map(|c| simulate([SIGMA[c]; 3], Accounting::PathMis, 4 * spp, 50 + c as u64).0[0])
        .collect();
    let (n, w1) = simulate(SIGMA, acc, spp, 1);
    let (n4, w4) = simulate(SIGMA, acc, 4 * spp, 2);
    let (mut means, mut ratios) = (true, true);
    for c in 0..3 {
        let zc = z(&n4[c], &truths[c]);
        let r = stderr_ratio(&n[c], &n4[c]);
        eprintln!(
            "{acc:?} channel {c}: mean {:.5} +- {:.5} vs {:.5}, z {zc:.2}; se ratio {:.3} \
             (band x{:.3}, passed {}); top 1% {:.1}%",
            n4[c].mean,
            n4[c].stderr,
            truths[c].mean,
            r.ratio,
            r.band.exp(),
            r.passed,
            100.0 * n4[c].top1_share
        );
        means &= zc.abs() <= Z_MAX;
        ratios &= r.passed;
    }
    let worst = w1.max(w4);
    eprintln!("{acc:?}: max beta_c / (3 albedo^n) = {worst:.3}");
    (means, ratios, worst <= 1.0 + SLACK)
}

#[test]
fn the_walk_with_path_level_mis_passes_every_check() {
    let (means, ratios, bound) = verdicts(Accounting::PathMis);
    assert!(means && ratios && bound, "{means} {ratios} {bound}");
}

#[test]
fn the_harness_rejects_dividing_by_the_hero_pdf_only() {
    let (_, _, bound) = verdicts(Accounting::HeroOnly);
    assert!(!bound, "hero-only weights stayed within the bound");
}

#[test]
fn the_harness_rejects_per_segment_channel_averages() {
    let (_, ratios, bound) = verdicts(Accounting::PerSegment);
    assert!(!bound, "per-segment weights stayed within the bound");
    assert!(
        !ratios,
        "per-segment weights passed the standard-error test"
    );
}
