//! Valid scenes at the edges of `f32` (found by hostile testing, 2026-12-22):
//! each test failed before its fix, with a wrong number or a panic.
//!
//! - A heterogeneous slab 1000 units deep with a density of 1e14: the world
//!   ray used to be moved into the medium's unit cube before the slab clip,
//!   where a point 1e-14 under the face (below `2^-53` of the cube) read as on
//!   it; shadow rays saw no medium and the slab shone twice as bright as
//!   Seeliger's law.
//! - The ray marcher on a medium that emits and scatters: it leaves out the
//!   emission scattered once, so it is refused instead of giving a wrong
//!   reference.
//! - A medium whose mean free path is near the `f32` spacing of the
//!   coordinates of the surfaces it touches: ray origins moved off those
//!   surfaces skipped a sliver of it (a slab with its face at y = 1000 and
//!   `sigma_t` = 1000 rendered 19% dark; a floor under a dense layer there
//!   14% bright, in the ray marcher too). Medium segments are now measured
//!   from the surface point to the exact end (`SurfaceStart`), which keeps
//!   rays leaving through a perpendicular face exact; what is left,
//!   collisions next to the face placed on the `f32` grid, is second order
//!   and warned about.
//! - A directional light written as a huge vector, a camera far out, a ramp
//!   whose ends are closer than `f32` squares resolve: `f32` normalisations
//!   and squared lengths overflowed or underflowed (a light that added
//!   nothing, a misleading error, a panic).
//! - A rotated emissive box full of fog far from the origin (2026-12-25,
//!   round 12a F5): a collision rounded onto the box's face, then a ray from
//!   it that found the face at distance 0, gave the emission's MIS weight
//!   `0 / 0` (the light's solid-angle density at its own point); 348 of
//!   16,384 samples were dropped as non-finite and the furnace read 2% dark.

mod common;

use std::path::Path;

use voltrace::scene::{Overrides, build};

/// Seeliger's law for the slab scenes below: directional light of
/// irradiance 1 travelling along `(0.5, -sqrt(3)/2, 0)`, orthographic camera
/// looking along `(0, -sqrt(3)/2, -1/2)`, albedo 0.8, HG g = 0.5, single
/// scattering. Both cosines to the normal are `sqrt(3)/2`; the angle between
/// the light's and the scattered light's directions of travel has cosine
/// `-3/4`. `L = E w p mu_i / (mu_i + mu_o)` (REFERENCE section 6).
fn seeliger() -> f64 {
    let (g, w, cos) = (0.5f64, 0.8f64, -0.75f64);
    let p = (1.0 - g * g) / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * cos).powf(1.5));
    w * p * 0.5
}

/// A slab `[-500, 500] x [-1000, 0] x [-500, 500]` of the medium table `medium`.
fn slab(medium: &str) -> String {
    format!(
        r#"
[render]
width = 4
height = 4
spp = 1024
max_depth = 1
seed = 5
[camera]
type = "orthographic"
from = [0.0, 4.330127, 2.5]
at = [0.0, 0.0, 0.0]
width = 1.0
[media.slab]
{medium}
albedo = 0.8
phase = {{ type = "hg", g = 0.5 }}
[[meshes]]
shape = {{ type = "box", min = [-500.0, -1000.0, -500.0], max = [500.0, 0.0, 500.0] }}
material = "null"
interior = "slab"
[[lights]]
type = "directional"
direction = [0.5, -0.8660254037844386, 0.0]
irradiance = 1.0
"#
    )
}

/// Asserts that `(mean, se)` resolves `truth` (a standard error below
/// `max_rel_se` of it) and lies within 4 standard errors of it.
fn assert_within_4_se(label: &str, (mean, se): (f64, f64), truth: f64, max_rel_se: f64) {
    assert!(se > 0.0 && se < max_rel_se * truth, "{label}: se {se}");
    assert!(
        (mean - truth).abs() <= 4.0 * se,
        "{label}: {mean} +- {se} against {truth}"
    );
}

/// Mean over the image's pixels of channel 0 and its standard error.
fn image_mean(text: &str) -> (f64, f64) {
    let (_, out) = common::render_str(text, &Overrides::default());
    common::image_mean_and_se(&out.image, 0)
}

#[test]
fn a_slab_with_a_mean_free_path_of_1e_14_obeys_seeliger() {
    let truth = seeliger();
    for medium in [
        "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1.0 }\n\
         density_scale = 1e14\nbounds = { min = [-500.0, -1000.0, -500.0], max = [500.0, 0.0, 500.0] }\n\
         sigma_t = 1.0",
        "type = \"homogeneous\"\nsigma_t = 1e14",
        // The control: an ordinary density.
        "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1.0 }\n\
         bounds = { min = [-500.0, -1000.0, -500.0], max = [500.0, 0.0, 500.0] }\n\
         sigma_t = 3.0",
    ] {
        assert_within_4_se(medium, image_mean(&slab(medium)), truth, 0.02);
    }
}

#[test]
fn the_seeliger_harness_rejects_a_slab_of_the_wrong_albedo() {
    let (mean, se) = image_mean(
        &slab("type = \"homogeneous\"\nsigma_t = 2.0").replace("albedo = 0.8", "albedo = 0.76"),
    );
    assert!((mean - seeliger()).abs() > 4.0 * se, "{mean} +- {se}");
}

const EMITTING_FOG: &str = r#"
[render]
width = 2
height = 2
spp = 256
max_depth = 1
[camera]
from = [0.0, 0.0, 0.0]
at = [0.0, 0.0, -1.0]
fov = 30.0
medium = "fog"
[media.fog]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 1.5
emission = 2.0
phase = { type = "hg", g = 0.5 }
"#;

#[test]
fn volpath_single_scattering_of_an_emitting_fog_is_exact_and_raymarch_refuses_it() {
    // Infinite medium of albedo w = 0.75 around the camera: emission seen
    // directly (1 - w) L_e plus emission scattered once w (1 - w) L_e.
    let (mean, se) = image_mean(EMITTING_FOG);
    let truth = (1.0 - 0.75f64 * 0.75) * 2.0;
    assert!(
        (mean - truth).abs() <= 4.0 * se + 1e-6 * truth,
        "{mean} +- {se} against {truth}"
    );
    let ov = Overrides {
        integrator: Some("raymarch".into()),
        ..Overrides::default()
    };
    let err = build::from_str(EMITTING_FOG, Path::new("."), Path::new("fog.toml"), &ov)
        .expect_err("raymarch must refuse emission it cannot scatter")
        .to_string();
    assert!(
        err.contains("--integrator")
            && err.contains("media.fog")
            && err.contains("emits and scatters"),
        "{err}"
    );
    // A medium that emits but does not scatter is the marcher's to render.
    let absorbing = EMITTING_FOG.replace("sigma_s = 1.5", "sigma_s = 0.0");
    assert!(build::from_str(&absorbing, Path::new("."), Path::new("fog.toml"), &ov).is_ok());
}

/// A small lit scene with a directional light of the given direction.
fn lit(direction: &str, from: &str, up: &str) -> String {
    format!(
        r#"
[render]
width = 6
height = 4
spp = 2
[camera]
from = {from}
at = [0.0, 0.0, 0.0]
up = {up}
fov = 40.0
[materials.grey]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = {{ type = "quad", corner = [-2.0, 0.0, -2.0], u = [4.0, 0.0, 0.0], v = [0.0, 0.0, 4.0] }}
material = "grey"
[[lights]]
type = "directional"
direction = {direction}
irradiance = 1.0
"#
    )
}

#[test]
fn huge_and_tiny_vectors_mean_their_direction() {
    let render = |text: &str| common::render_str(text, &Overrides::default()).1.image.mean;
    let unit = render(&lit(
        "[0.0, -1.0, 1.0]",
        "[0.0, 2.0, 3.0]",
        "[0.0, 1.0, 0.0]",
    ));
    assert!(
        unit.iter().any(|p| p[0] > 0.0),
        "the light must reach the floor"
    );
    for direction in [
        "[0.0, -1e20, 1e20]",
        "[0.0, -1e-40, 1e-40]",
        "[0.0, -3e38, 3e38]",
    ] {
        assert_eq!(
            render(&lit(direction, "[0.0, 2.0, 3.0]", "[0.0, 1.0, 0.0]")),
            unit,
            "{direction}"
        );
    }
    // The camera's up vector given huge: the same image.
    let up = lit("[0.0, -1.0, 1.0]", "[0.0, 2.0, 3.0]", "[0.0, 1e20, 0.0]");
    assert_eq!(render(&up), unit);
    // A camera looking at a point far along its line of sight: `at - from`
    // squared overflows f32; the scene must load (it used to be refused as
    // "camera.at equals camera.from"). `camera.from` itself is limited to
    // 1e18 like every coordinate; `at` only gives a direction.
    let far = lit("[0.0, -1.0, 1.0]", "[0.0, 0.0, 1e18]", "[0.0, 1.0, 0.0]")
        .replace("at = [0.0, 0.0, 0.0]", "at = [0.0, 0.0, -3e38]");
    common::scene_from_str(&far, &Overrides::default());
}

#[test]
fn a_ramp_whose_ends_are_1e_30_apart_loads_and_1e_44_is_refused() {
    let scene = |end: &str| {
        format!(
            r#"
[render]
width = 4
height = 4
spp = 2
[camera]
from = [0.0, 0.0, 4.0]
at = [0.0, 0.0, 0.0]
fov = 30.0
[media.m]
type = "heterogeneous"
density = {{ type = "ramp", start = [0.0, 0.0, 0.0], end = [0.0, 0.0, {end}], start_value = 1.0, end_value = 2.0 }}
bounds = {{ min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
sigma_s = 1.0
[[meshes]]
shape = {{ type = "sphere", center = [0.0, 0.0, 0.0], radius = 1.0 }}
material = "null"
interior = "m"
[[lights]]
type = "point"
position = [0.0, 3.0, 0.0]
intensity = 1.0
"#
        )
    };
    // A step at z = 0 from density 1 to 2: the ramp's squared length
    // (1e-60) underflowed f32 and the majorant build panicked.
    let (_, out) = common::render_str(&scene("1e-30"), &Overrides::default());
    assert_eq!(out.nonfinite, 0);
    assert!(out.image.mean.iter().flatten().all(|v| v.is_finite()));
    let err = build::from_str(
        &scene("1e-44"),
        Path::new("."),
        Path::new("r.toml"),
        &Overrides::default(),
    )
    .expect_err("a gradient beyond f32 must be refused")
    .to_string();
    assert!(
        err.contains("media.m.density.end") && err.contains("too close"),
        "{err}"
    );
}

/// The Seeliger slab with its face at y = 1000 (`[-500, 500] x [0, 1000] x
/// [-500, 500]`) and the camera moved with it; `medium` as for [`slab`].
/// The f32 spacing there is 6.1e-5, and rays entering the slab start about
/// 3 ulps (1.8e-4) inside its face.
fn slab_at_1000(medium: &str) -> String {
    slab(medium)
        .replace("max = [500.0, 0.0, 500.0]", "max = [500.0, 1000.0, 500.0]")
        .replace(
            "min = [-500.0, -1000.0, -500.0]",
            "min = [-500.0, 0.0, -500.0]",
        )
        .replace(
            "from = [0.0, 4.330127, 2.5]",
            "from = [0.0, 1004.330127, 2.5]",
        )
        .replace("at = [0.0, 0.0, 0.0]", "at = [0.0, 1000.0, 0.0]")
}

#[test]
fn a_slab_one_mean_free_path_per_1000_f32_ulps_deep_obeys_seeliger() {
    // sigma_t = 1000 at the face y = 1000: the ray's origin 1.8e-4 inside
    // the face skipped 0.18 mean free paths per crossing (the image read
    // 6.78e-3 against 8.44e-3). The medium segment now starts at the face;
    // what is left (-0.45% +- 0.11% on 262144 paths, docs/MEDIA.md) is
    // below this test's resolution (4 standard errors, 1.8%).
    let truth = seeliger();
    let het = "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1.0 }\n\
         density_scale = 1000.0\nbounds = { min = [-500.0, 0.0, -500.0], max = [500.0, 1000.0, 500.0] }\n\
         sigma_t = 1.0";
    for (medium, render) in [
        ("type = \"homogeneous\"\nsigma_t = 1000.0", ""),
        (
            "type = \"homogeneous\"\nsigma_t = 1000.0",
            "distance_sampling = \"mis\"\nnee_mis = \"null-scattering\"\n",
        ),
        (het, ""),
        (het, "nee_mis = \"null-scattering\"\n"),
    ] {
        let text = slab_at_1000(medium).replace("[render]\n", &format!("[render]\n{render}"));
        assert_within_4_se(
            &format!("{medium} {render}"),
            image_mean(&text),
            truth,
            0.02,
        );
    }
}

#[test]
fn rays_entering_a_face_and_leaving_through_a_perpendicular_one_see_the_exact_depth() {
    // The top edge of an absorbing box at x = 500, y = 1000, seen along
    // (1, -1, 0) / sqrt 2 by an orthographic camera whose 1e-3 wide image
    // strip enters the top face at x = 500 - 1e-3 +- 7.1e-4 and leaves
    // through the side x = 500: the depth is sqrt(2) (500 - x) = sqrt(2) 1e-3
    // + 2 u for the image coordinate u, so the pixel's mean transmittance is
    // exp(-sigma sqrt(2) 1e-3) sinh(sigma w) / (sigma w). A segment measured
    // from the origin moved 1.8e-4 below the top face is exact here, one
    // extended back to the top face by delta / cos is 7.5% dark: the end's
    // orientation decides (`SurfaceStart::length_to`).
    let sigma = 300.0f64;
    let w = 1e-3f64;
    let text = format!(
        r#"
[render]
width = 1
height = 1
spp = 65536
max_depth = 0
[camera]
type = "orthographic"
from = [499.499, 1000.5, 0.0]
at = [499.999, 1000.0, 0.0]
up = [0.0, 0.0, 1.0]
width = {w}
[media.slab]
type = "homogeneous"
sigma_a = {sigma}
sigma_s = 0.0
[[meshes]]
shape = {{ type = "box", min = [-500.0, 0.0, -500.0], max = [500.0, 1000.0, 500.0] }}
material = "null"
interior = "slab"
[[lights]]
type = "environment"
radiance = 1.0
"#
    );
    let truth = (-sigma * 2f64.sqrt() * 1e-3).exp() * (sigma * w).sinh() / (sigma * w);
    assert_within_4_se("box edge", image_mean(&text), truth, 0.01);
}

/// A diffuse floor at y = 1000 under an absorbing layer `h` thick, seen by an
/// orthographic camera and lit by a directional light, both at 30 degrees
/// from the vertical: `L = (rho / pi) E cos30 exp(-sigma_a h (2 / cos30))`
/// exactly (no scattering in the layer, one bounce). The floor's shadow rays
/// leave the surface inside the layer.
fn floor_under_an_absorbing_layer(sigma_a: f32, integrator: &str) -> String {
    format!(
        r#"
[render]
width = 4
height = 4
spp = 4
max_depth = 1
integrator = "{integrator}"
[camera]
type = "orthographic"
from = [0.0, 1004.330127, 2.5]
at = [0.0, 1000.0, 0.0]
width = 1.0
[media.layer]
type = "homogeneous"
sigma_a = {sigma_a}
sigma_s = 0.0
[materials.floor]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = {{ type = "quad", corner = [-500.0, 1000.0, -500.0], u = [0.0, 0.0, 1000.0], v = [1000.0, 0.0, 0.0] }}
material = "floor"
[[meshes]]
shape = {{ type = "box", min = [-500.0, 999.0, -500.0], max = [500.0, 1000.002, 500.0] }}
material = "null"
interior = "layer"
[[lights]]
type = "directional"
direction = [0.5, -0.8660254037844386, 0.0]
irradiance = 1.0
"#
    )
}

/// Asserts that the scene `scene(integrator)` renders `truth` in every
/// pixel with the ray marcher (deterministic, and exact for constant
/// coefficients to f32 roundings: 1e-4 relative) and on average with volpath
/// at 4096 spp (its camera rays' absorption is sampled: within 4 standard
/// errors).
fn marcher_and_path_tracer_match(scene: impl Fn(&str) -> String, truth: f64) {
    let (_, out) = common::render_str(&scene("raymarch"), &Overrides::default());
    for p in &out.image.mean {
        let rel = (p[0] as f64 - truth).abs() / truth;
        assert!(rel < 1e-4, "raymarch: {} against {truth}", p[0]);
    }
    let volpath = image_mean(&scene("volpath").replace("spp = 4\n", "spp = 4096\n"));
    assert_within_4_se("volpath", volpath, truth, 0.02);
}

#[test]
fn shadow_rays_leaving_a_floor_in_a_dense_layer_far_from_the_origin_see_all_of_it() {
    let sigma_a = 300.0f32;
    let h = (1000.002f32 - 1000.0f32) as f64;
    let cos = 3f64.sqrt() / 2.0;
    let truth = 0.5 / std::f64::consts::PI * cos * (-(sigma_a as f64) * h * 2.0 / cos).exp();
    marcher_and_path_tracer_match(|i| floor_under_an_absorbing_layer(sigma_a, i), truth);
}

#[test]
fn shadow_rays_from_a_floor_in_a_dense_layer_to_a_point_light_in_it_see_all_of_it() {
    // The layer above, a point light of intensity 1 at (0, 1000.001, 0)
    // inside it, and a camera looking straight down at the floor point
    // q = (0.001, 1000, 0) through a view 1e-9 wide (the pixels' points then
    // differ by about one f32 spacing of 0.001, 1.2e-10, and their values by
    // 6e-7 relative; at 1e-6 they differed by 6.4e-4, which the barycentric
    // hit point, placed to 6e-5 on the 1000-wide floor, had hidden by
    // putting every pixel at q). The shadow ray ends at
    // the light, so its segment from the floor is the distance `r` itself:
    // L = (rho / pi) cos(theta) / r^2 exp(-sigma r) exp(-sigma h). A segment
    // from the shadow ray's origin, 1.8e-4 over the floor, was short by that
    // offset's projection on the ray: the image read +9.8%, in volpath and
    // in the ray marcher.
    let sigma_a = 300.0f32;
    let y_light = 1000.001f32;
    let view = |integrator: &str| {
        floor_under_an_absorbing_layer(sigma_a, integrator)
            .replace(
                "type = \"directional\"\ndirection = [0.5, -0.8660254037844386, 0.0]\nirradiance = 1.0",
                &format!("type = \"point\"\nposition = [0.0, {y_light}, 0.0]\nintensity = 1.0"),
            )
            .replace("from = [0.0, 1004.330127, 2.5]", "from = [0.001, 1004.0, 0.0]")
            .replace(
                "at = [0.0, 1000.0, 0.0]\nwidth = 1.0",
                "at = [0.001, 1000.0, 0.0]\nup = [0.0, 0.0, 1.0]\nwidth = 1e-9",
            )
    };
    let (dx, dy) = (0.001f32 as f64, (y_light - 1000.0) as f64);
    let r = (dx * dx + dy * dy).sqrt();
    let h = (1000.002f32 - 1000.0f32) as f64;
    let sigma = sigma_a as f64;
    let truth = 0.5 / std::f64::consts::PI * (dy / r) / (r * r) * (-sigma * (r + h)).exp();
    marcher_and_path_tracer_match(view, truth);
}

#[test]
fn collisions_next_to_the_far_face_of_a_thin_dense_layer_stay_inside_it() {
    // A homogeneous layer 2e-3 thick at y = 1000 (f32 spacing 6.1e-5 there),
    // sigma_t 1000, albedo 0.9, a directional light: collisions within
    // half an ulp of the bottom face used to round onto or past it, and
    // their paths went on in a phantom of the layer below it; their rays then
    // crossed the face from the wrong side (460 medium mismatches in this
    // render; the image -1.08% +- 0.17% against the layer at the origin on
    // 400000 paths). Collisions are now kept before the face the segment
    // ends on.
    let text = r#"
[render]
width = 8
height = 8
spp = 256
max_depth = 8
seed = 1
[camera]
type = "orthographic"
from = [0.0, 1004.330127, 2.5]
at = [0.0, 1000.0, 0.0]
width = 1.0
[media.layer]
type = "homogeneous"
sigma_a = 100.0
sigma_s = 900.0
phase = { type = "hg", g = 0.0 }
[[meshes]]
shape = { type = "box", min = [-500.0, 999.998, -500.0], max = [500.0, 1000.0, 500.0] }
material = "null"
interior = "layer"
[[lights]]
type = "directional"
direction = [0.5, -0.8660254037844386, 0.0]
irradiance = 1.0
"#;
    let (_, out) = common::render_str(text, &Overrides::default());
    assert_eq!(out.counters.medium_mismatches, 0);
}

#[test]
fn a_medium_dense_at_the_scale_of_its_surfaces_f32_spacing_is_warned_about() {
    let at_1000 = |sigma: &str| slab_at_1000(&format!("type = \"homogeneous\"\nsigma_t = {sigma}"));
    let warnings = |text: &str| {
        common::scene_from_str(text, &Overrides::default())
            .warnings
            .iter()
            .map(|w| w.to_string())
            .collect::<Vec<_>>()
    };
    let dense = warnings(&at_1000("1000.0"));
    assert!(
        dense
            .iter()
            .any(|w| w.contains("media.slab") && w.contains("so dense")),
        "{dense:?}"
    );
    assert!(warnings(&at_1000("1.0")).is_empty());
    // sigma_t delta = 0.018: an expected bias of 5e-5, not warned about.
    assert!(warnings(&at_1000("100.0")).is_empty());
    // Which media measure their segments from the surface point: those
    // whose sigma_t delta exceeds 1e-6 (here 1.8e-4 x sigma_t).
    let starts = |text: &str| common::scene_from_str(text, &Overrides::default()).surface_starts;
    assert_eq!(starts(&at_1000("1.0")), [true]);
    assert_eq!(starts(&at_1000("0.001")), [false]);
    // The same density with the slab's faces near the origin's scale is fine.
    let near = slab("type = \"homogeneous\"\nsigma_t = 1000.0")
        .replace("500.0", "0.5")
        .replace("-1000.0", "-1.0");
    assert!(warnings(&near).is_empty(), "{:?}", warnings(&near));
}

/// A furnace: a closed two-sided emissive box (radiance 1, albedo 0.5)
/// rotated and centred at `(c, c, c)`, filled with a non-absorbing fog of
/// `sigma_s` 5, the camera inside it; every pixel's truth is `1 / (1 - 0.5)
/// = 2` at unlimited depth.
fn fog_furnace(c: f64) -> String {
    format!(
        r#"
[render]
width = 16
height = 16
spp = 64
max_depth = "unlimited"
[camera]
from = [{x}, {c}, {c}]
at = [{a}, {a}, {a}]
up = [0.0, 1.0, 0.0]
fov = 90
medium = "fog"
[materials.e]
type = "emissive"
radiance = 1.0
albedo = 0.5
two_sided = true
[media.fog]
type = "homogeneous"
sigma_a = 0.0
sigma_s = 5.0
[[meshes]]
shape = {{ type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
transform = {{ rotate = [23.0, 41.0, 17.0], translate = [{c}, {c}, {c}] }}
material = "e"
interior = "fog"
"#,
        x = c + 0.1,
        a = c + 1.0,
    )
}

#[test]
fn a_fog_filled_furnace_far_from_the_origin_has_no_non_finite_samples() {
    for c in [0.0, 1e5] {
        let (_, out) = common::render_str(&fog_furnace(c), &Overrides::default());
        assert_eq!(out.nonfinite, 0, "centre {c}");
        let (mean, se) = common::image_mean_and_se(&out.image, 0);
        assert!(
            (mean - 2.0).abs() <= 4.0 * se,
            "centre {c}: {mean} +- {se}, truth 2"
        );
    }
}

/// A homogeneous medium around the camera with an extinction so small that
/// its free flights overflow f32 (1e-38: the image read 0.49, 1e-40: 0.98,
/// for a truth of 0, hostile round 14c F15) is refused, naming the medium;
/// one at the limit renders the documented 0 (the environment's light never
/// crosses an infinite medium).
#[test]
fn an_unbounded_medium_too_thin_for_f32_is_refused() {
    let scene = |sigma: &str| {
        format!(
            r#"
[render]
width = 4
height = 4
spp = 16
[camera]
from = [0, 0, 0]
at = [0, 0, -1]
fov = 40
medium = "air"
[media.air]
type = "homogeneous"
sigma_s = {sigma}
[[lights]]
type = "environment"
radiance = 1.0
"#
        )
    };
    // (Below f32's normal range, 1.2e-38, a coefficient is refused as such.)
    for sigma in ["2e-38", "1e-30", "[0.5, 1e-20, 0.5]"] {
        let e = voltrace::scene::build::from_str(
            &scene(sigma),
            &common::scenes_dir(),
            std::path::Path::new("thin.toml"),
            &Overrides::default(),
        )
        .map(|_| ())
        .expect_err("a medium too thin for f32 around the camera loads");
        let e = e.to_string();
        assert!(
            e.contains("media.air") && e.contains("camera.medium") && e.contains("vacuum"),
            "{e}"
        );
    }
    let (_, out) = common::render_str(&scene("1e-16"), &Overrides::default());
    let (mean, _) = common::image_mean_and_se(&out.image, 0);
    assert_eq!(mean, 0.0);
}

/// A scene smaller than f32 geometry handles is refused (hostile round 22
/// F04: cornell scaled by 1e-22 read 3.9x too bright with only "non-finite
/// samples dropped"; by 1e-25 black, "the camera sees nothing"). A scene
/// of extent 1e-17 builds.
#[test]
fn scenes_below_f32_geometry_are_refused() {
    let scene = |s: f64| {
        format!(
            "[render]\nwidth = 4\nheight = 4\n[camera]\nfrom = [0.0, 0.0, {}]\n\
             at = [0.0, 0.0, 0.0]\n[materials.lamp]\ntype = \"emissive\"\nradiance = 1.0\n\
             [[meshes]]\nshape = {{ type = \"quad\", corner = [{m}, {m}, 0.0], u = [{t}, 0.0, 0.0], \
             v = [0.0, {t}, 0.0] }}\nmaterial = \"lamp\"\n",
            3.0 * s,
            m = -s,
            t = 2.0 * s
        )
    };
    let build = |s: f64| {
        voltrace::scene::build::from_str(
            &scene(s),
            std::path::Path::new("."),
            std::path::Path::new("t.toml"),
            &voltrace::scene::Overrides::default(),
        )
    };
    for s in [1.0, 1e-17] {
        assert!(build(s).is_ok(), "scale {s}");
    }
    for s in [1e-19, 1e-22, 1e-30] {
        let e = build(s)
            .err()
            .unwrap_or_else(|| panic!("scale {s} accepted"))
            .to_string();
        assert!(
            e.contains("below 1e-18") && e.contains("scale the scene up"),
            "{e}"
        );
    }
}
