//! A scene scaled as a whole renders the same image (issue 9, item 1).
//!
//! One scene (a diffuse floor, optionally a null-boundary box of homogeneous
//! medium, one light) is written at the scales 1e-4, 1e-2, 1, 1e2 and 1e4,
//! every length multiplied by the scale `k`:
//!
//! - mesh positions, the camera position and look-at point, light positions
//!   and area-light geometry, the ray marcher's step: times `k`;
//! - extinction coefficients (`sigma_a`, `sigma_s`, inverse length): times
//!   `1 / k`, which keeps every optical depth;
//! - radiance (area lights, environment) is invariant: an emitter that
//!   subtends the same solid angle gives the same irradiance;
//! - a directional light's irradiance is invariant (no length in it);
//! - a point light's radiant intensity `I` (power per steradian) gives the
//!   irradiance `I cos / r^2`; every `r` scales by `k`, so `I` is multiplied
//!   by `k^2`.
//!
//! The camera's field of view is an angle and is unchanged; radiance along
//! every camera ray is then the same at every scale. Each scale's image is
//! rendered with the same seed and compared with the image at scale 1 by a
//! per-pixel, per-channel z-test using both images' variance layers,
//! Sidak-corrected over every channel of every comparison in the test, at
//! family-wise significance 0.01. The same seed makes the images positively
//! correlated, which only makes the test conservative (the variance of the
//! difference is below the sum of the variances).
//!
//! The deterministic ray marcher has no variance: its images are compared
//! with a tolerance derived from its own discretisation error (see
//! [`raymarch_is_scale_invariant`]).

mod common;

use voltrace::film::Image;
use voltrace::scene::Overrides;
use voltrace::stats::{sidak_z_threshold, z_test};

const SCALES: [f64; 5] = [1e-4, 1e-2, 1.0, 1e2, 1e4];
const ALPHA: f64 = 0.01;

#[derive(Clone, Copy, Debug, PartialEq)]
enum LightKind {
    Area,
    Point,
    Directional,
}

/// The ray marcher's step at scale 1.
const STEP: f64 = 0.02;

/// The test scene at scale `k`. `dim` multiplies the light's emission (1 for
/// the true scene); `step` is the ray marcher's step at scale 1; `render`
/// goes into the `[render]` table.
fn scene(k: f64, light: LightKind, medium: bool, dim: f64, step: f64, render: &str) -> String {
    let l = |x: f64| format!("{:e}", x * k);
    let v = |a: [f64; 3]| format!("[{}, {}, {}]", l(a[0]), l(a[1]), l(a[2]));
    let light = match light {
        LightKind::Area => format!(
            r#"
[materials.lamp]
type = "emissive"
radiance = {:e}
[[meshes]]
shape = {{ type = "quad", corner = {}, u = {}, v = {} }}
material = "lamp"
"#,
            6.0 * dim,
            v([-0.4, 1.2, -0.4]),
            v([0.8, 0.0, 0.0]),
            v([0.0, 0.0, 0.8])
        ),
        LightKind::Point => format!(
            r#"
[[lights]]
type = "point"
position = {}
intensity = {:e}
"#,
            v([0.3, 1.4, 0.4]),
            4.0 * dim * k * k
        ),
        LightKind::Directional => format!(
            r#"
[[lights]]
type = "directional"
direction = [0.4, -1.0, -0.3]
irradiance = {:e}
"#,
            2.0 * dim
        ),
    };
    let medium = if medium {
        format!(
            r#"
[media.fog]
type = "homogeneous"
sigma_a = {:e}
sigma_s = {:e}
phase = {{ type = "hg", g = 0.5 }}
[[meshes]]
shape = {{ type = "box", min = {}, max = {} }}
material = "null"
interior = "fog"
"#,
            0.3 / k,
            1.2 / k,
            v([-0.5, -0.5, -0.5]),
            v([0.5, 0.5, 0.5])
        )
    } else {
        String::new()
    };
    format!(
        r#"
[render]
width = 8
height = 8
seed = 5
{render}
[raymarch]
step = {}
rule = "midpoint"
subpixels = 2
light_points = 3
[camera]
from = {}
at = {}
fov = 38.0
[materials.floor]
type = "diffuse"
albedo = 0.6
[[meshes]]
shape = {{ type = "quad", corner = {}, u = {}, v = {} }}
material = "floor"
{medium}
{light}
"#,
        l(step),
        v([0.3, 0.5, 3.0]),
        v([0.0, -0.2, 0.0]),
        v([-3.0, -0.6, -3.0]),
        v([0.0, 0.0, 6.0]),
        v([6.0, 0.0, 0.0]),
    )
}

/// Mean over pixels and channels.
fn mean(img: &Image) -> f64 {
    img.mean.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * img.mean.len()) as f64
}

fn render(text: &str, ov: &Overrides) -> Image {
    common::render_str(text, ov).1.image
}

/// The render settings of the Monte Carlo comparisons: single scattering
/// (camera ray, one scattering event on the floor or in the medium with its
/// next-event estimate, and the sampled continuation that collects emission)
/// keeps the variance low; every kind of ray of the issue is traced (rays
/// leaving surfaces and medium points, shadow rays through the null box).
const VOLPATH: &str = "spp = 2048\nmax_depth = 1\n";

/// Absolute standard deviation added in quadrature in the z-tests: the f32
/// rounding of a sample, bounded as 1000 successive roundings (relative
/// `1000 * 2^-24 = 6e-5`, more operations than a single-scattering path
/// takes) of the brightest pixel. It matters only where both images have
/// zero variance (a floor lit by a directional light renders the same value
/// with every sample) and differ by rounding.
fn rounding_floor(reference: &Image) -> f64 {
    let max = reference
        .mean
        .iter()
        .flatten()
        .fold(0.0f32, |a, &b| a.max(b));
    1000.0 * 2f64.powi(-24) * max as f64
}

/// Worst |z| of `test` against `reference`.
fn worst_z(test: &Image, reference: &Image) -> f64 {
    z_test(test, reference, ALPHA, rounding_floor(reference))
        .worst_z
        .abs()
}

/// Number of z-tests (pixel channels) in one test function of
/// [`check_light`]: two media settings, four scales and one wrong input each.
const COMPARISONS: usize = 2 * (4 + 1);

/// Renders the scene of `light` with and without the medium at every scale
/// and compares each with scale 1; also checks that the same harness rejects
/// the scale-1 scene with the light dimmed by `dim_clear` (no medium) and
/// `dim_fog` (with the medium). Returns nothing; panics on failure.
fn check_light(light: LightKind, dim_clear: f64, dim_fog: f64) {
    let ov = Overrides::default();
    let mut failed = Vec::new();
    for medium in [false, true] {
        let reference = render(&scene(1.0, light, medium, 1.0, STEP, VOLPATH), &ov);
        let thr = sidak_z_threshold(ALPHA, COMPARISONS * reference.mean.len() * 3);
        eprintln!(
            "volpath {light:?} medium {medium}: scale-1 mean {:.4}, z threshold {thr:.2}",
            mean(&reference)
        );
        for k in SCALES.into_iter().filter(|&k| k != 1.0) {
            let img = render(&scene(k, light, medium, 1.0, STEP, VOLPATH), &ov);
            let z = worst_z(&img, &reference);
            eprintln!("  scale {k:e}: worst |z| {z:.2}, mean {:.4}", mean(&img));
            if z > thr {
                failed.push(format!(
                    "medium {medium} scale {k:e}: |z| {z:.2} > {thr:.2}"
                ));
            }
        }
        // The harness must see a deliberately wrong input: the same scene
        // with the light dimmer.
        let dim = if medium { dim_fog } else { dim_clear };
        let wrong = render(&scene(1.0, light, medium, 1.0 - dim, STEP, VOLPATH), &ov);
        let z = worst_z(&wrong, &reference);
        eprintln!("  light {}% dimmer: worst |z| {z:.2}", dim * 100.0);
        assert!(
            z > thr,
            "{light:?} medium {medium}: a light {dim} dimmer passed (|z| {z:.2})"
        );
    }
    assert!(
        failed.is_empty(),
        "{light:?}: scale changes the image: {failed:?}"
    );
}

// The wrong inputs: 2% dimmer without the medium; with it the pixels'
// relative standard errors are 1-2% at this sample count (the fog's
// free-flight sampling), so a 10% dimmer light is what the harness resolves
// there. Before the fix of issue 9 these comparisons gave |z| of 90 to 295
// for the area light at the scales 1e-4 and 1e-2, and 23 to 94 with the
// medium at 1e-4 for every light; point and directional lights without the
// medium, and the scales 1e2 and 1e4, were unaffected.

#[test]
fn area_light_is_scale_invariant() {
    check_light(LightKind::Area, 0.02, 0.10);
}

#[test]
fn point_light_is_scale_invariant() {
    check_light(LightKind::Point, 0.02, 0.10);
}

#[test]
fn directional_light_is_scale_invariant() {
    check_light(LightKind::Directional, 0.02, 0.10);
}

/// The ray marcher at step `h` and `h / 2` (midpoint rule, second order):
/// the error of the `h` image is about `(4/3) |R_h - R_{h/2}|` per pixel
/// channel (Richardson). A scaled render may take a different number of
/// steps where a segment's length over the step rounds across an integer,
/// which changes its result by at most about twice that error; anything
/// beyond `2 e + rounding` is a change of the image.
#[test]
fn raymarch_is_scale_invariant() {
    let rm = Overrides {
        integrator: Some("raymarch".into()),
        ..Default::default()
    };
    let mut failed = Vec::new();
    for light in [LightKind::Area, LightKind::Point, LightKind::Directional] {
        for medium in [false, true] {
            let reference = render(&scene(1.0, light, medium, 1.0, STEP, ""), &rm);
            let half = render(&scene(1.0, light, medium, 1.0, 0.5 * STEP, ""), &rm);
            let floor = rounding_floor(&reference);
            let tolerance = |i: usize, c: usize| {
                2.0 * (4.0 / 3.0) * (reference.mean[i][c] as f64 - half.mean[i][c] as f64).abs()
                    + floor
            };
            // The harness must see a wrong input: 2% dimmer.
            let wrong = render(&scene(1.0, light, medium, 0.98, STEP, ""), &rm);
            let worst = |img: &Image| {
                let mut w = 0.0f64;
                for i in 0..img.mean.len() {
                    for c in 0..3 {
                        let d = (img.mean[i][c] as f64 - reference.mean[i][c] as f64).abs();
                        w = w.max(d / tolerance(i, c));
                    }
                }
                w
            };
            let w = worst(&wrong);
            eprintln!(
                "raymarch {light:?} medium {medium}: mean {:.4}; 2% dimmer: {w:.1} x tolerance",
                mean(&reference)
            );
            assert!(
                w > 1.0,
                "{light:?} medium {medium}: a 2% dimmer light passed"
            );
            for k in SCALES.into_iter().filter(|&k| k != 1.0) {
                let img = render(&scene(k, light, medium, 1.0, STEP, ""), &rm);
                let w = worst(&img);
                eprintln!("  scale {k:e}: {w:.3} x tolerance, mean {:.4}", mean(&img));
                if w > 1.0 {
                    failed.push(format!(
                        "{light:?} medium {medium} scale {k:e}: {w:.2} x tolerance"
                    ));
                }
            }
        }
    }
    assert!(
        failed.is_empty(),
        "scale changes the ray-marched image: {failed:?}"
    );
}
