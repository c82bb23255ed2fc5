//! Opaque surfaces in the plane of a medium boundary (hostile round 6,
//! 2026-12-24): a floor under a box of fog that rests on it, a lamp on a
//! box's face. A closest-hit query met the boundary's `null` triangle and
//! the opaque one at the same `t`; where the tie went to the boundary, the
//! ray was started past the plane and the opaque surface was never seen.
//! Which won depended on the order of the meshes in the file (flat layout)
//! or on the BVH (either order), silently: the floor read 0 in every
//! pixel, the lamp 0. Now an opaque hit at the same place outranks a
//! pass-through one (`geometry::accel::Closest`), so both orders and both
//! layouts give the analytic value. Each test fails at the parent commit.

mod common;

use voltrace::geometry::Layout;
use voltrace::scene::Overrides;

/// A far-away sphere, so that the scene has more than `FLAT_MAX` triangles
/// and uses the BVH.
const FAR_SPHERE: &str = r#"
[[meshes]]
shape = { type = "sphere", center = [10.0, 10.0, 10.0], radius = 0.5 }
material = "white"
"#;

/// An absorbing box `[-2, 2]^2 x [-1, 0]` (`sigma_a` 0.5) whose bottom face
/// lies on a diffuse floor at z = -1 (albedo 0.5), under a directional light
/// of irradiance pi along -z, seen from above by an orthographic camera:
/// single scattering off the floor through one unit of the layer each way,
/// `L = (0.5 / pi) pi e^{-0.5} e^{-0.5} = 0.5 e^{-1}` in every pixel.
fn floor_under_box(box_first: bool, bvh: bool, integrator: &str) -> String {
    let boxm = r#"
[[meshes]]
shape = { type = "box", min = [-2.0, -2.0, -1.0], max = [2.0, 2.0, 0.0] }
material = "null"
interior = "m"
"#;
    let floor = r#"
[[meshes]]
shape = { type = "quad", corner = [-3.0, -3.0, -1.0], u = [6.0, 0.0, 0.0], v = [0.0, 6.0, 0.0] }
material = "white"
"#;
    let (a, b) = if box_first {
        (boxm, floor)
    } else {
        (floor, boxm)
    };
    format!(
        r#"
[render]
width = 8
height = 8
spp = 256
max_depth = 1
seed = 3
integrator = "{integrator}"
[camera]
type = "orthographic"
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
width = 1.0
[media.m]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 0.0
[materials.white]
type = "diffuse"
albedo = 0.5
{a}{b}{sphere}
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = 3.14159265358979
"#,
        sphere = if bvh { FAR_SPHERE } else { "" }
    )
}

/// A lamp (radiance 1, facing -z) on the top face z = 0 of a box
/// `[-2, 2]^2 x [-1, 0]` of medium (`sigma_t` 1, albedo 0.5), seen from
/// below through the box's one unit of depth with `max_depth` 0 (no
/// scattering): `L = e^{-1}`.
fn lamp_on_box(box_first: bool, bvh: bool) -> String {
    let boxm = r#"
[[meshes]]
shape = { type = "box", min = [-2.0, -2.0, -1.0], max = [2.0, 2.0, 0.0] }
material = "null"
interior = "m"
"#;
    let lamp = r#"
[[meshes]]
shape = { type = "quad", corner = [-0.5, -0.5, 0.0], u = [0.0, 1.0, 0.0], v = [1.0, 0.0, 0.0] }
material = "lamp"
"#;
    let (a, b) = if box_first {
        (boxm, lamp)
    } else {
        (lamp, boxm)
    };
    format!(
        r#"
[render]
width = 8
height = 8
spp = 64
max_depth = 0
seed = 4
[camera]
type = "orthographic"
from = [0.0, 0.0, -5.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
width = 0.5
[media.m]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 0.5
phase = {{ type = "isotropic" }}
[materials.white]
type = "diffuse"
albedo = 0.5
[materials.lamp]
type = "emissive"
radiance = 1.0
two_sided = false
{a}{b}{sphere}
"#,
        sphere = if bvh { FAR_SPHERE } else { "" }
    )
}

fn layout_of(bvh: bool) -> Layout {
    if bvh { Layout::Tree } else { Layout::Flat }
}

#[test]
fn a_floor_in_a_boundarys_plane_is_seen_in_either_order_and_layout() {
    let truth = 0.5 * (-1.0f64).exp();
    for bvh in [false, true] {
        for box_first in [true, false] {
            let text = floor_under_box(box_first, bvh, "volpath");
            let (scene, out) = common::render_str(&text, &Overrides::default());
            assert_eq!(scene.geometry.layout(), layout_of(bvh));
            let (mean, se) = common::image_mean_and_se(&out.image, 0);
            // The spread is that of the free flights through the layer
            // (absorbed or not); `1e-5` of the truth (f32 roundings) only
            // guards against a zero `se`, which would be a failure anyway.
            let tol = (4.0 * se).max(1e-5 * truth);
            assert!(
                (mean - truth).abs() <= tol,
                "volpath, bvh {bvh}, box first {box_first}: {mean} +- {se}, truth {truth}"
            );
        }
    }
}

#[test]
fn the_ray_marcher_sees_a_floor_in_a_boundarys_plane() {
    let truth = 0.5 * (-1.0f64).exp();
    for bvh in [false, true] {
        for box_first in [true, false] {
            let text = floor_under_box(box_first, bvh, "raymarch");
            let (_, out) = common::render_str(&text, &Overrides::default());
            let (mean, _) = common::image_mean_and_se(&out.image, 0);
            // Deterministic and exact for an absorbing layer (closed-form
            // transmittance): f32 roundings only.
            assert!(
                (mean - truth).abs() <= 1e-5 * truth,
                "raymarch, bvh {bvh}, box first {box_first}: {mean}, truth {truth}"
            );
        }
    }
}

#[test]
fn a_lamp_on_a_boundarys_face_is_seen_in_either_order_and_layout() {
    let truth = (-1.0f64).exp();
    for bvh in [false, true] {
        for box_first in [true, false] {
            let (scene, out) =
                common::render_str(&lamp_on_box(box_first, bvh), &Overrides::default());
            assert_eq!(scene.geometry.layout(), layout_of(bvh));
            let (mean, se) = common::image_mean_and_se(&out.image, 0);
            let tol = (4.0 * se).max(1e-5 * truth);
            assert!(
                (mean - truth).abs() <= tol,
                "bvh {bvh}, box first {box_first}: {mean} +- {se}, truth {truth}"
            );
        }
    }
}

/// Thin layers are not coincident surfaces (hostile round 7): the window is
/// measured at the hit, so a 1e-3 absorbing coat (optical depth 0.5) over a
/// floor seen from 1000 units away, and a plate 0.005 inside an absorbing
/// box translated by 1e4, keep their medium. With the window at the ray's
/// origin (`2^-20 (|o|_inf + t)`) both read as the bare floor (0.5).
#[test]
fn thin_layers_far_away_are_not_merged_with_the_surface_under_them() {
    let coat = r#"
[render]
width = 4
height = 4
spp = 256
max_depth = 1
seed = 9
[camera]
type = "orthographic"
width = 1.0
from = [0.0, 0.0, 1000.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
[media.coat]
type = "homogeneous"
sigma_a = 500.0
sigma_s = 0.0
[materials.white]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = { type = "quad", corner = [-3.0, -3.0, -0.001], u = [6.0, 0.0, 0.0], v = [0.0, 6.0, 0.0] }
material = "white"
[[meshes]]
shape = { type = "box", min = [-2.0, -2.0, -0.001], max = [2.0, 2.0, 0.0] }
material = "null"
interior = "coat"
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = 3.14159265358979
"#;
    let translated = r#"
[render]
width = 4
height = 4
spp = 256
max_depth = 1
seed = 10
[camera]
type = "orthographic"
from = [10000.0, 10000.0, 10005.0]
at = [10000.0, 10000.0, 10000.0]
up = [0.0, 1.0, 0.0]
width = 1.0
[media.m]
type = "homogeneous"
sigma_a = 20.0
sigma_s = 0.0
[materials.white]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = { type = "box", min = [9998.0, 9998.0, 9999.0], max = [10002.0, 10002.0, 10000.0] }
material = "null"
interior = "m"
[[meshes]]
shape = { type = "quad", corner = [9999.0, 9999.0, 9999.995], u = [2.0, 0.0, 0.0], v = [0.0, 2.0, 0.0] }
material = "white"
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = 3.14159265358979
"#;
    // 0.5 e^{-0.5} e^{-0.5} and 0.5 e^{-0.1} e^{-0.1} (the plate's depth,
    // 0.005, in f32 at 1e4: 0.0048828 or 0.0058594; the truth below uses
    // the depth the f32 coordinates give, 10000 - 9999.995 -> 0.0048828).
    let depth = (10000.0f32 - 9999.995f32) as f64;
    for (what, text, truth) in [
        ("coat seen from 1000", coat, 0.5 * (-1.0f64).exp()),
        (
            "plate translated by 1e4",
            translated,
            0.5 * (-40.0 * depth).exp(),
        ),
    ] {
        let (_, out) = common::render_str(text, &Overrides::default());
        let (mean, se) = common::image_mean_and_se(&out.image, 0);
        assert!(
            se > 0.0 && (mean - truth).abs() <= 4.0 * se,
            "{what}: {mean} +- {se}, truth {truth}"
        );
    }
}

/// A wall at z = -1 over a floor at y = 0, a point light at height `h`
/// above the floor, a camera that sees only the wall; `fog` fills the space
/// with a homogeneous medium (single scattering is then what the camera
/// sees in front of the wall too). The image is deterministic at depth 1
/// (pixel centres, a point light, nothing emissive for a bounce to find).
fn lamp_on_floor(h: f64, fog: bool) -> String {
    let mut s = format!(
        r#"
[render]
width = 24
height = 24
spp = 1
max_depth = 1
jitter = false
[raymarch]
subpixels = 1
edge_levels = 0
[camera]
from = [0.0, 1.5, 4.0]
at = [0.0, 1.5, -1.0]
fov = 20
[materials.w]
type = "diffuse"
albedo = 0.7
[[meshes]]
shape = {{ type = "quad", corner = [-3.0, 0.0, 3.0], u = [6.0, 0.0, 0.0], v = [0.0, 0.0, -6.0] }}
material = "w"
[[meshes]]
shape = {{ type = "quad", corner = [-3.0, 0.0, -1.0], u = [6.0, 0.0, 0.0], v = [0.0, 3.0, 0.0] }}
material = "w"
[[lights]]
type = "point"
position = [0.3, {h}, 0.2]
intensity = 2.0
"#
    );
    if fog {
        s = s.replace("fov = 20", "fov = 20\nmedium = \"fog\"")
            + "[media.fog]\ntype = \"homogeneous\"\nsigma_a = 0.05\nsigma_s = 0.2\n";
    }
    s
}

/// Hostile round 13b (2026-12-25): a point light exactly on a floor. The
/// shadow ray to it from the wall met the floor's plane at the light, and
/// the hit's rounding put it before or after the ray's end at random: 114
/// of 459 wall pixels black in the marcher, about 1 in 12 in `volpath`, the
/// wall 2.2% dark, and in fog the marcher 32% dark. An opaque surface whose
/// plane holds the light no longer occludes it: every pixel, with and
/// without fog, equals the light 1e-5 above the floor to 1e-4 (the physical
/// change is about 1e-5).
#[test]
fn a_point_light_on_a_floor_is_not_shadowed_by_it() {
    for fog in [false, true] {
        for integrator in ["raymarch", "volpath"] {
            let ov = Overrides {
                integrator: Some(integrator.into()),
                ..Default::default()
            };
            let (_, on) = common::render_str(&lamp_on_floor(0.0, fog), &ov);
            let (_, above) = common::render_str(&lamp_on_floor(1e-5, fog), &ov);
            let worst = on
                .image
                .mean
                .iter()
                .zip(&above.image.mean)
                .map(|(a, b)| ((a[0] - b[0]) / b[0]).abs())
                .fold(0.0f32, f32::max);
            assert!(
                worst < 1e-4,
                "{integrator}, fog {fog}: worst relative difference {worst}"
            );
        }
    }
}

/// A diffuse floor (albedo 0.5) at y = 0, 6 across.
const FLOOR: &str = r#"
[materials.white]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = { type = "quad", corner = [-3.0, 0.0, 3.0], u = [6.0, 0.0, 0.0], v = [0.0, 0.0, -6.0] }
material = "white"
"#;

/// A one-sided lamp (radiance 1) lying on a diffuse floor, listed after or
/// before it, in the flat and the tree layout; an orthographic camera looks
/// down at the lamp from above, seeing nothing else. `nee_mis` as given.
fn lamp_on_floor_quad(lamp_first: bool, bvh: bool, nee_mis: &str) -> String {
    let floor = FLOOR;
    let lamp = r#"
[[meshes]]
shape = { type = "quad", corner = [-0.5, 0.0, 0.5], u = [1.0, 0.0, 0.0], v = [0.0, 0.0, -1.0] }
material = "lamp"
"#;
    let (a, b) = if lamp_first {
        (lamp, floor)
    } else {
        (floor, lamp)
    };
    format!(
        r#"
[render]
width = 8
height = 8
spp = 4
max_depth = 1
nee_mis = "{nee_mis}"
[camera]
type = "orthographic"
from = [0.0, 5.0, 0.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
width = 0.5
[materials.lamp]
type = "emissive"
radiance = 1.0
albedo = 0.5
two_sided = false
{a}{b}{sphere}
"#,
        sphere = if bvh { FAR_SPHERE } else { "" }
    )
}

/// Hostile round 13b (2026-12-25): an area light coplanar with an opaque
/// surface (a lamp on a floor, flush with a ceiling) was seen by camera
/// and reflected rays only if listed first, while next-event estimation
/// always reached it: listed after the floor it read 0, and the two MIS
/// modes disagreed by 1.3-2% in the room around it. The emitter now
/// outranks the coincident opaque surface: the lamp reads its radiance, 1,
/// in every pixel, in either order and layout and under both MIS modes.
#[test]
fn a_lamp_lying_on_a_floor_is_seen_in_either_order_and_layout() {
    for bvh in [false, true] {
        for lamp_first in [true, false] {
            for nee_mis in ["direction", "null-scattering"] {
                let text = lamp_on_floor_quad(lamp_first, bvh, nee_mis);
                let (scene, out) = common::render_str(&text, &Overrides::default());
                assert_eq!(scene.geometry.layout(), layout_of(bvh));
                for p in &out.image.mean {
                    assert!(
                        (p[0] - 1.0).abs() < 1e-6,
                        "bvh {bvh}, lamp first {lamp_first}, {nee_mis}: pixel {p:?}"
                    );
                }
            }
        }
    }
}

/// A camera at height `h` over a floor, looking up 7 degrees under an
/// environment light.
fn camera_over_floor(h: f64) -> String {
    format!(
        r#"
[render]
width = 8
height = 8
spp = 4
[camera]
from = [0.2, {h}, 0.5]
at = [0.2, 0.12, -0.5]
fov = 60
{FLOOR}[[lights]]
type = "environment"
radiance = 1.0
"#
    )
}

/// Hostile round 13b (2026-12-25): a camera exactly on a floor saw the sky
/// below it (the image read 1.000 for 0.848), and one on a fog box's face
/// looking out read 0.005 for 0.468 whatever `camera.medium` said: rays
/// starting in a surface never meet it. Such a camera is refused, naming
/// `camera.from`; 1e-4 above the floor it loads.
#[test]
fn a_camera_on_a_surface_is_refused() {
    let err = voltrace::scene::build::from_str(
        &camera_over_floor(0.0),
        std::path::Path::new("."),
        std::path::Path::new("cam.toml"),
        &Overrides::default(),
    )
    .expect_err("a camera on the floor")
    .to_string();
    assert!(
        err.contains("camera.from") && err.contains("lies on a surface"),
        "{err}"
    );
    common::scene_from_str(&camera_over_floor(1e-4), &Overrides::default());
}
