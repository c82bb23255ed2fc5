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
//!   surfaces skip a sliver of it (a slab with its face at y = 1000 and
//!   `sigma_t` = 1000 rendered 19% dark, silently); it is now warned about.
//! - A directional light written as a huge vector, a camera far out, a ramp
//!   whose ends are closer than `f32` squares resolve: `f32` normalisations
//!   and squared lengths overflowed or underflowed (a light that added
//!   nothing, a misleading error, a panic).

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
        let (mean, se) = image_mean(&slab(medium));
        assert!(se > 0.0 && se < 0.02 * truth, "{medium}: se {se}");
        assert!(
            (mean - truth).abs() <= 4.0 * se,
            "{medium}: {mean} +- {se} against Seeliger's {truth}"
        );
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
    // A camera far out along its line of sight: `at - from` squared
    // overflows f32; the scene must load (it used to be refused as
    // "camera.at equals camera.from").
    let far = lit("[0.0, -1.0, 1.0]", "[0.0, 0.0, 1e20]", "[0.0, 1.0, 0.0]");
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

#[test]
fn a_medium_dense_at_the_scale_of_its_surfaces_f32_spacing_is_warned_about() {
    // The slab with its face at y = 1000: f32 spacing 6.1e-5 there, origins
    // moved 3 ulps (1.8e-4) off it; sigma_t = 1000 skips 0.18 mean free paths.
    let at_1000 = |sigma: &str| {
        slab(&format!("type = \"homogeneous\"\nsigma_t = {sigma}"))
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
    };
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
    // The same density with the slab's faces near the origin's scale is fine.
    let near = slab("type = \"homogeneous\"\nsigma_t = 1000.0")
        .replace("500.0", "0.5")
        .replace("-1000.0", "-1.0");
    assert!(warnings(&near).is_empty(), "{:?}", warnings(&near));
}
