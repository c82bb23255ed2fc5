//! Scenes and z-test helpers shared by the equiangular, decomposition and
//! null-scattering MIS tests (issue 12).
#![allow(dead_code)]

#[path = "../common/mod.rs"]
pub mod common;

use voltrace::film::Image;
use voltrace::render::RenderOutput;
use voltrace::scene::Overrides;
use voltrace::stats::{ZTest, z_test};

/// Family-wise significance of every render comparison.
pub const ALPHA: f64 = 0.01;

pub fn report(what: &str, z: &ZTest) {
    eprintln!(
        "{what}: worst |z| = {:.2} at {:?} over {} channels (threshold {:.2})",
        z.worst_z.abs(),
        z.worst_at,
        z.tested,
        z.threshold
    );
}

/// The lights of [`box_scene`].
pub fn light_block(light: &str) -> &'static str {
    match light {
        // A small quad lamp above the box.
        "area" => {
            r#"
[materials.lamp]
type = "emissive"
radiance = 6.0
[[meshes]]
shape = { type = "quad", corner = [-0.4, 1.2, -0.4], u = [0.8, 0.0, 0.0], v = [0.0, 0.0, 0.8] }
material = "lamp"
"#
        }
        // A point light just above the box's top face (y = 0.5).
        "point" => {
            r#"
[[lights]]
type = "point"
position = [0.1, 0.68, 0.15]
intensity = 0.6
"#
        }
        "directional" => {
            r#"
[[lights]]
type = "directional"
direction = [0.4, -1.0, -0.3]
irradiance = 2.0
"#
        }
        "environment" => {
            r#"
[[lights]]
type = "environment"
radiance = 1.0
"#
        }
        // Point light and environment together (an environment has no point:
        // the transmittance strategy keeps it).
        "point+environment" => {
            r#"
[[lights]]
type = "point"
position = [0.1, 0.68, 0.15]
intensity = 0.6
[[lights]]
type = "environment"
radiance = 0.3
"#
        }
        "area+environment" => {
            r#"
[materials.lamp]
type = "emissive"
radiance = 6.0
[[meshes]]
shape = { type = "quad", corner = [-0.4, 1.2, -0.4], u = [0.8, 0.0, 0.0], v = [0.0, 0.0, 0.8] }
material = "lamp"
[[lights]]
type = "environment"
radiance = 0.3
"#
        }
        other => panic!("unknown light {other}"),
    }
}

/// A medium in a unit box behind a null boundary, a diffuse floor below it
/// and the lights of `light` (as tests/volume_agreement.rs).
pub fn box_scene(medium: &str, light: &str, spp: u32, extra_render: &str) -> String {
    let light = light_block(light);
    format!(
        r#"
[render]
width = 12
height = 12
spp = {spp}
jitter = false
{extra_render}
[raymarch]
step = 0.005
rule = "midpoint"
subpixels = 1
edge_levels = 0
light_points = 4
[camera]
from = [0.3, 0.4, 3.0]
at = [0.0, -0.1, 0.0]
fov = 38.0
[materials.floor]
type = "diffuse"
albedo = 0.6
[media.m]
{medium}
[[meshes]]
shape = {{ type = "box", min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }}
material = "null"
interior = "m"
[[meshes]]
shape = {{ type = "quad", corner = [-3.0, -0.6, -3.0], u = [0.0, 0.0, 6.0], v = [6.0, 0.0, 0.0] }}
material = "floor"
{light}
"#
    )
}

pub fn homogeneous(sigma_a: &str, sigma_s: &str, phase: &str) -> String {
    format!("type = \"homogeneous\"\nsigma_a = {sigma_a}\nsigma_s = {sigma_s}\nphase = {phase}\n")
}

/// The smooth 16^3 grid of tests/common in the unit box.
pub fn grid(scale: f32, sigma_a: &str, sigma_s: &str, phase: &str, majorant: &str) -> String {
    let g = common::smooth_grid();
    format!(
        "type = \"heterogeneous\"\ndensity = {{ type = \"vol\", file = \"{}\" }}\n\
         density_scale = {scale}\nbounds = {{ min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }}\n\
         sigma_a = {sigma_a}\nsigma_s = {sigma_s}\nphase = {phase}\nmajorant = {majorant}\n",
        g.display()
    )
}

/// Overrides for a Monte Carlo render.
pub fn mc(ff: &str, distance: &str, nee: &str, single: bool) -> Overrides {
    Overrides {
        single_scattering: single.then_some(true),
        free_flight: Some(ff.into()),
        distance_sampling: Some(distance.into()),
        nee_mis: Some(nee.into()),
        ..Default::default()
    }
}

pub fn raymarch() -> Overrides {
    Overrides {
        integrator: Some("raymarch".into()),
        ..Default::default()
    }
}

/// Absolute standard-deviation floor against a deterministic reference
/// (as tests/volume_agreement.rs): 1e-3 of the reference's largest value.
pub fn floor(reference: &Image) -> f64 {
    let max = reference
        .mean
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f32, |a, &b| a.max(b));
    1e-3 * max as f64
}

/// Renders `text` with `ov` and z-tests it against `reference`.
pub fn agrees_with(
    what: &str,
    text: &str,
    ov: &Overrides,
    reference: &Image,
    fl: f64,
) -> (ZTest, RenderOutput) {
    let (_, test) = common::render_str(text, ov);
    let z = z_test(&test.image, reference, ALPHA, fl);
    report(what, &z);
    (z, test)
}

/// The whole image's z-score: `sum(test - reference)` over every pixel
/// channel, divided by its standard error. Far more sensitive to a small bias
/// spread over the image than the per-pixel test (a few percent at a few
/// hundred spp).
///
/// Pixels are independent, but a pixel's three channels are not: in a grey
/// scene they are the same number, so treating them as independent
/// (summing the three variances) understates the standard error of their
/// sum by sqrt(3) and inflates z by as much. The film keeps no covariances,
/// so each pixel's channel sum gets the Cauchy-Schwarz bound
/// `sd(a + b + c) <= sd(a) + sd(b) + sd(c)`, exact for fully correlated
/// channels and conservative (by at most sqrt(3)) for independent ones.
/// `floor` is added to each channel's reference standard deviation the same
/// way (a deterministic reference's error is as correlated as its channels).
pub fn image_z(test: &Image, reference: &Image, floor: f64) -> f64 {
    let (mut d, mut v) = (0.0f64, 0.0f64);
    for i in 0..test.mean.len() {
        let (mut sd_test, mut sd_reference) = (0.0f64, 0.0f64);
        for c in 0..3 {
            d += test.mean[i][c] as f64 - reference.mean[i][c] as f64;
            sd_test += (test.variance[i][c] as f64).sqrt();
            sd_reference += (reference.variance[i][c] as f64 + floor * floor).sqrt();
        }
        v += sd_test * sd_test + sd_reference * sd_reference;
    }
    if v > 0.0 {
        d / v.sqrt()
    } else if d == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

/// Two-sided threshold for `n` whole-image z-scores at family-wise `ALPHA`.
pub fn image_z_threshold(n: usize) -> f64 {
    voltrace::stats::sidak_z_threshold(ALPHA, n)
}
