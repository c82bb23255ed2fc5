//! `max_depth = "unlimited"` terminates without bias (issue 9, item 10).
//!
//! - A closed white box (albedo-1 walls, an albedo-1 medium inside, a point
//!   light) never loses throughput, so Russian roulette on `max(beta)` alone
//!   never fired and its paths never ended. With the survival schedule of
//!   `voltrace::integrator::volpath` (docs: "Russian roulette and
//!   termination"), a path has at most `2 D + 1` scattering events in
//!   expectation, `D = max(rr_depth, ROULETTE_SCHEDULE_DEPTH)`, and each event
//!   casts at most one shadow ray and one continuation ray, the last event
//!   none, after the camera ray: at most `2 N` rays for `N` events, so at most
//!   `2 (2 D + 1)` rays per path in expectation. The test asserts the sample
//!   mean of rays per path against that bound plus 4 standard errors.
//! - The hard safety cap ends paths that Russian roulette does not, counts
//!   them and says so in the render summary.
//! - A dense white furnace (albedo 1, optical thickness 20, uniform
//!   environment of radiance 1), whose paths often outlive `D`, still renders
//!   exactly 1 (per-pixel z-test, Sidak-corrected), and the harness sees the
//!   energy a depth cap at `D` loses.

mod common;

use voltrace::film::Image;
use voltrace::integrator::Counters;
use voltrace::integrator::volpath::{MAX_PATH_DEPTH, ROULETTE_SCHEDULE_DEPTH, radiance};
use voltrace::math::Vec2;
use voltrace::render::summary;
use voltrace::sampling::Sampler;
use voltrace::scene::Overrides;
use voltrace::stats::z_test;

fn white_box(rr_depth: u32) -> String {
    format!(
        r#"
[render]
width = 2
height = 2
spp = 1
max_depth = "unlimited"
rr_depth = {rr_depth}
[camera]
from = [0.0, 0.0, 0.5]
at = [0.0, 0.0, -1.0]
fov = 60.0
medium = "fog"
[materials.white]
type = "diffuse"
albedo = 1.0
[media.fog]
type = "homogeneous"
sigma_a = 0.0
sigma_s = 0.8
phase = {{ type = "hg", g = 0.3 }}
[[meshes]]
shape = {{ type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
material = "white"
[[lights]]
type = "point"
position = [0.3, 0.4, 0.2]
intensity = 1.0
"#
    )
}

#[test]
fn closed_white_box_paths_end_within_the_expected_length() {
    let rr_depth = 5;
    let scene = common::scene_from_str(&white_box(rr_depth), &Overrides::default());
    let d = rr_depth.max(ROULETTE_SCHEDULE_DEPTH) as f64;
    let bound = 2.0 * (2.0 * d + 1.0);
    let paths = 8192u64;
    let mut counters = Counters::new(scene.media.len());
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for i in 0..paths {
        let mut sampler = Sampler::for_sample(3, i, 0);
        let ray = scene
            .camera
            .ray(Vec2::new(1.0, 1.0) + sampler.next_2d() - 0.5);
        let before = counters.rays;
        let l = radiance(&scene, ray, true, &mut sampler, &mut counters);
        assert!(l.is_finite(), "{l}");
        let rays = (counters.rays - before) as f64;
        sum += rays;
        sum2 += rays * rays;
    }
    let n = paths as f64;
    let mean = sum / n;
    let se = ((sum2 / n - mean * mean) / (n - 1.0)).sqrt();
    eprintln!(
        "white box: {mean:.1} +- {se:.1} rays/path (bound 2 (2 D + 1) = {bound}, D = {d}); \
         {} paths capped",
        counters.depth_capped_paths
    );
    assert!(
        mean <= bound + 4.0 * se,
        "{mean} rays/path against the bound {bound} (se {se})"
    );
    assert_eq!(counters.paths, paths);
}

#[test]
fn the_hard_depth_cap_is_counted_and_reported() {
    // Roulette that never starts: every path of the white box runs into the cap.
    let (scene, mut out) = common::render_str(&white_box(u32::MAX), &Overrides::default());
    assert_eq!(out.counters.depth_capped_paths, 4);
    assert!(out.counters.rays >= 4 * MAX_PATH_DEPTH as u64);
    let text = summary(&scene, &out);
    eprintln!("{text}");
    assert!(text.contains("4 paths were cut at the hard cap"), "{text}");
    out.counters.depth_capped_paths = 0;
    assert!(!summary(&scene, &out).contains("hard cap"));
}

fn constant(w: u32, h: u32, v: f32) -> Image {
    let n = (w * h) as usize;
    Image {
        width: w,
        height: h,
        mean: vec![[v; 3]; n],
        variance: vec![[0.0; 3]; n],
        samples: vec![1; n],
        nonfinite: vec![0; n],
    }
}

const DENSE_FURNACE: &str = r#"
[render]
width = 8
height = 8
spp = 256
max_depth = "unlimited"
[camera]
from = [0.0, 0.0, 4.0]
at = [0.0, 0.0, 0.0]
fov = 30.0
[media.cloud]
type = "homogeneous"
sigma_a = 0.0
sigma_s = 10.0
phase = { type = "hg", g = 0.5 }
[[meshes]]
shape = { type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
material = "null"
interior = "cloud"
[[lights]]
type = "environment"
radiance = 1.0
"#;

#[test]
fn dense_white_furnace_renders_one_with_unlimited_depth() {
    let (_, out) = common::render_str(DENSE_FURNACE, &Overrides::default());
    let z = z_test(&out.image, &constant(8, 8, 1.0), 0.01, 0.0);
    eprintln!(
        "dense furnace: worst |z| {:.2} (threshold {:.2}), {:.1} rays/path",
        z.worst_z.abs(),
        z.threshold,
        out.counters.rays as f64 / out.counters.paths as f64
    );
    assert!(z.passed, "{z:?}");
    assert_eq!(out.counters.depth_capped_paths, 0);
    // Paths beyond the schedule's start carry energy the harness can see.
    let capped = Overrides {
        max_depth: Some(Some(ROULETTE_SCHEDULE_DEPTH)),
        ..Default::default()
    };
    let (_, out) = common::render_str(DENSE_FURNACE, &capped);
    let z = z_test(&out.image, &constant(8, 8, 1.0), 0.01, 0.0);
    eprintln!(
        "dense furnace capped at depth {ROULETTE_SCHEDULE_DEPTH}: worst |z| {:.2}",
        z.worst_z.abs()
    );
    assert!(!z.passed, "a depth cap went unnoticed");
}
