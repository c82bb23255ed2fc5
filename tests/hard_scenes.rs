//! Hard but valid scenes (tests/fixtures/hard/, made by
//! `make_hard_scenes.py` there): extreme scales (1e-4, 1e4), huge and tiny
//! densities, g = +-0.999, grazing cameras, a 2000-unit null slab, a 100x
//! chromatic sigma ratio, an albedo-1 closed box at unlimited depth,
//! residual ratio tracking with a global majorant on a dense grid, the ray
//! marcher in an unbounded medium, ...
//!
//! Each renders a few pixels at a few samples and must finish with bounded
//! work and no non-finite sample: every path traced, zero non-finite
//! samples, finite pixels, no stuck path, no majorant violation, and rays
//! and density lookups per path below generous bounds (counters, never wall
//! time). One test per scene, so that a failure names its scene.

mod common;

use std::path::{Path, PathBuf};
use voltrace::render::{RenderOutput, samples_per_pixel};
use voltrace::scene::{Overrides, Scene, build};

/// Rays cast per camera path above which a scene counts as runaway. The
/// ray marcher casts a shadow ray per light per step (about 1.5e4 per path in
/// the unbounded-medium scene); volpath stays below a few hundred.
const MAX_RAYS_PER_PATH: f64 = 1e5;
/// Density lookups per path above which a scene counts as runaway.
const MAX_LOOKUPS_PER_PATH: f64 = 1e6;
/// The fixtures are tiny: at most this many samples per image.
const MAX_SAMPLES: u64 = 4096;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hard")
}

/// Renders the fixture `name` and checks that it finished cleanly.
fn check(name: &str) {
    let path = fixtures().join(format!("{name}.toml"));
    let scene = build::load(&path, &Overrides::default())
        .unwrap_or_else(|e| panic!("{name}: does not build: {e}"));
    let samples = samples(&scene);
    assert!(
        samples <= MAX_SAMPLES,
        "{name}: {samples} samples: keep fixtures tiny"
    );
    let out = common::render(&scene);
    let problems = problems(&scene, &out);
    assert!(problems.is_empty(), "{name}: {}", problems.join("; "));
}

fn samples(scene: &Scene) -> u64 {
    let s = &scene.settings;
    s.width as u64 * s.height as u64 * samples_per_pixel(scene) as u64
}

/// What is wrong with a finished render (empty if nothing).
fn problems(scene: &Scene, out: &RenderOutput) -> Vec<String> {
    let mut p = Vec::new();
    let c = &out.counters;
    let spp = samples_per_pixel(scene) as u64;
    if out.nonfinite != 0 {
        p.push(format!("{} non-finite samples", out.nonfinite));
    }
    if c.paths != samples(scene) {
        p.push(format!("{} paths for {} samples", c.paths, samples(scene)));
    }
    if c.stuck_paths != 0 {
        p.push(format!("{} stuck paths", c.stuck_paths));
    }
    if let Some((i, px)) = out
        .image
        .mean
        .iter()
        .enumerate()
        .find(|(_, px)| !px.iter().all(|v| v.is_finite()))
    {
        p.push(format!("pixel {i} = {px:?}"));
    }
    if out.image.samples.iter().any(|&n| n as u64 != spp) {
        p.push("a pixel lost samples".into());
    }
    let paths = c.paths.max(1) as f64;
    let rays = c.rays as f64 / paths;
    if rays > MAX_RAYS_PER_PATH {
        p.push(format!("{rays} rays per path"));
    }
    for (m, stats) in scene.medium_names.iter().zip(&c.media) {
        let lookups = stats.density_lookups as f64 / paths;
        if lookups > MAX_LOOKUPS_PER_PATH {
            p.push(format!("medium {m}: {lookups} density lookups per path"));
        }
        if stats.majorant_violations != 0 {
            p.push(format!(
                "medium {m}: {} majorant violations",
                stats.majorant_violations
            ));
        }
    }
    p
}

macro_rules! hard_scenes {
    ($($(#[$attr:meta])* $test:ident => $file:literal,)*) => {
        $(
            #[test]
            $(#[$attr])*
            fn $test() {
                check($file);
            }
        )*
        /// Every fixture name, to check that none lacks a test.
        const ALL: &[&str] = &[$($file),*];
    };
}

hard_scenes! {
    absorber_only_heterogeneous => "absorber-only-heterogeneous",
    camera_inside_medium => "camera-inside-medium",
    camera_up_near_limit => "camera-up-near-limit",
    chromatic_100x => "chromatic-100x",
    chromatic_100x_heterogeneous => "chromatic-100x-heterogeneous",
    dense_fog => "dense-fog",
    dense_scattering_unlimited => "dense-scattering-unlimited",
    double_hg_extremes => "double-hg-extremes",
    emission_only_medium => "emission-only-medium",
    far_camera_narrow_fov => "far-camera-narrow-fov",
    grazing_camera => "grazing-camera",
    hg_minus_0999 => "hg-minus-0999",
    hg_plus_0999 => "hg-plus-0999",
    max_depth_0 => "max-depth-0",
    mixture_many_lobes => "mixture-many-lobes",
    nested_null_spheres => "nested-null-spheres",
    null_slab_2000 => "null-slab-2000",
    orthographic_grazing => "orthographic-grazing",
    point_light_in_medium => "point-light-in-medium",
    ray_march_transmittance_fine_step => "ray-march-transmittance-fine-step",
    rayleigh => "rayleigh",
    raymarch_unbounded_medium => "raymarch-unbounded-medium",
    raymarch_unbounded_medium_no_cutoff => "raymarch-unbounded-medium-no-cutoff",
    residual_ratio_global_dense_grid => "residual-ratio-global-dense-grid",
    scale_1e_minus_4 => "scale-1e-4",
    scale_1e4 => "scale-1e4",
    schlick_0999 => "schlick-0999",
    single_voxel_grid => "single-voxel-grid",
    sparse_spike_global_majorant => "sparse-spike-global-majorant",
    thin_dense_slab => "thin-dense-slab",
    thin_fog => "thin-fog",
    tiny_two_sided_lamp => "tiny-two-sided-lamp",
    unbiased_ray_march_dense_grid => "unbiased-ray-march-dense-grid",
    volpath_unbounded_medium => "volpath-unbounded-medium",
    white_furnace_box => "white-furnace-box",
    zero_density_grid => "zero-density-grid",
    zero_density_homogeneous => "zero-density-homogeneous",
}

#[test]
fn every_fixture_has_a_test() {
    let mut files: Vec<String> = std::fs::read_dir(fixtures())
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml")
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    files.sort();
    let mut listed: Vec<String> = ALL.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
    assert!(files.len() >= 30, "{} hard scenes", files.len());
}

/// The harness can fail: a render with a non-finite sample, a NaN pixel,
/// missing paths and a runaway ray count is reported on each count.
#[test]
fn the_harness_rejects_a_broken_render() {
    let scene = build::load(&fixtures().join("max-depth-0.toml"), &Overrides::default()).unwrap();
    let mut out = common::render(&scene);
    assert!(problems(&scene, &out).is_empty());
    out.nonfinite = 1;
    out.image.mean[3][1] = f32::NAN;
    out.counters.paths -= 1;
    out.counters.rays = (MAX_RAYS_PER_PATH as u64 + 1) * out.counters.paths;
    let p = problems(&scene, &out);
    assert_eq!(p.len(), 4, "{p:?}");
}
