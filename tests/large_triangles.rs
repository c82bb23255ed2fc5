//! Triangles far larger than their distance to the camera (hostile round
//! 10, 2026-12-24): a "practically infinite" ground quad is a common
//! modelling habit (the shipped sky scenes have an 800 km ground under a
//! camera 2 m up). The hit point was placed from the f32 barycentrics, off
//! within the plane by about 2^-24 of the triangle's edges however close the
//! camera: a point-lit floor 1e5 across read 3% off, 1e6 across 23%, and
//! rays passing through a large null quad were shifted as much. Each test
//! fails at the parent commit.

mod common;

use voltrace::scene::Overrides;

/// An orthographic camera 5 above a diffuse floor (albedo 0.5) at y = 0,
/// a point light 1 above it; `floor` is the floor's quad (half size), and
/// `null` an optional null quad of that half size at y = 2 in between. The
/// image is deterministic (no jitter, a point light, nothing for a bounce
/// to reach).
fn scene(floor: f64, null: Option<f64>) -> String {
    let quad = |h: f64, y: f64| {
        format!(
            "shape = {{ type = \"quad\", corner = [{}, {y}, {}], u = [0.0, 0.0, {}], v = [{}, 0.0, 0.0] }}",
            -h,
            -h,
            2.0 * h,
            2.0 * h
        )
    };
    let mut s = format!(
        r#"
[render]
width = 32
height = 24
spp = 1
jitter = false
[camera]
type = "orthographic"
from = [0.0, 5.0, 0.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
width = 2.0
[materials.w]
type = "diffuse"
albedo = 0.5
[[meshes]]
{}
material = "w"
[[lights]]
type = "point"
position = [0.3, 1.0, 0.2]
intensity = 2.0
"#,
        quad(floor, 0.0)
    );
    if let Some(h) = null {
        s.push_str(&format!(
            "[[meshes]]\n{}\nmaterial = \"null\"\n",
            quad(h, 2.0)
        ));
    }
    s
}

/// The largest relative difference of two images' red channel.
fn max_rel_diff(a: &voltrace::film::Image, b: &voltrace::film::Image) -> f64 {
    a.mean
        .iter()
        .zip(&b.mean)
        .map(|(x, y)| ((x[0] as f64 - y[0] as f64) / y[0] as f64).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_floor_far_larger_than_the_view_is_shaded_as_a_small_one() {
    let (_, small) = common::render_str(&scene(1.5, None), &Overrides::default());
    assert!(small.image.mean.iter().all(|p| p[0] > 0.0));
    for half in [1e3, 1e5, 1e6, 1e7] {
        let (_, big) = common::render_str(&scene(half, None), &Overrides::default());
        // The two placements of the hit point differ by f32 roundings of
        // coordinates of size 5 at most (relative 1e-7 of the shading).
        let d = max_rel_diff(&big.image, &small.image);
        assert!(
            d < 1e-5,
            "floor of half size {half}: max relative difference {d:.3e}"
        );
    }
}

#[test]
fn rays_through_a_large_null_quad_are_not_shifted() {
    let (_, clear) = common::render_str(&scene(1.5, None), &Overrides::default());
    for half in [1e5, 1e6] {
        let (_, through) = common::render_str(&scene(1.5, Some(half)), &Overrides::default());
        let d = max_rel_diff(&through.image, &clear.image);
        assert!(
            d < 1e-5,
            "null quad of half size {half}: max relative difference {d:.3e}"
        );
    }
}

/// A scene whose only light is an emissive quad `corner`, `u`, `v` (in
/// the scene file's syntax), seen from above; the built scene.
fn lone_emitter(corner: &str, u: &str, v: &str) -> voltrace::scene::Scene {
    let text = format!(
        r#"
[render]
width = 4
height = 4
spp = 1
[camera]
from = [0.0, 3.0, 0.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
[materials.e]
type = "emissive"
radiance = 1.0
[[meshes]]
shape = {{ type = "quad", corner = {corner}, u = {u}, v = {v} }}
material = "e"
"#
    );
    common::scene_from_str(&text, &Overrides::default())
}

/// Hostile round 13b (2026-12-25): an emissive strip 2 long and 2e-6 wide,
/// rotated (a sliver quad: its triangles' edges nearly parallel). Its area,
/// and so the power next-event estimation gives it, came from the f32 cross
/// product of the edges, which cancels: 1.8% low, and the floor under it
/// read 1.7-1.9% dark (z -8). The light's area is now the f64 area of the
/// triangles as loaded.
#[test]
fn a_sliver_emitter_has_the_area_of_its_triangles() {
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let scene = lone_emitter(
        &format!("[{}, 0.5, {}]", -c, s),
        &format!("[{}, 0.0, {}]", 2.0 * c, -2.0 * s),
        &format!("[{}, 0.0, {}]", 2e-6 * s, 2e-6 * c),
    );
    let voltrace::light::Light::Area(light) = &scene.lights[0] else {
        panic!("the strip is an area light");
    };
    let exact: f64 = scene
        .geometry
        .mesh_prims(light.mesh)
        .map(|prim| {
            let [a, b, c] = scene.geometry.triangle(prim).map(|v| v.as_dvec3());
            0.5 * (b - a).cross(c - a).length()
        })
        .sum();
    let rel = (light.area as f64 - exact).abs() / exact;
    assert!(
        rel < 1e-6,
        "area {} against {exact} ({rel:.2e})",
        light.area
    );
}

/// Hostile round 13b: an emissive triangle with legs of 1e-12 (area 5e-25)
/// was dropped as having "zero area" (the f32 cross product's squared
/// components underflow), and legs of 1e-11 lost 1% of their light. Its area
/// is now the f64 one: the light exists and its area is 5e-25.
#[test]
fn a_tiny_emitter_keeps_its_area() {
    let scene = lone_emitter("[0.0, 1.5, 0.0]", "[1e-12, 0.0, 0.0]", "[0.0, 0.0, -1e-12]");
    let Some(voltrace::light::Light::Area(light)) = scene.lights.first() else {
        panic!("the tiny quad is an area light");
    };
    let rel = (light.area as f64 - 1e-24).abs() / 1e-24;
    assert!(rel < 1e-6, "area {}", light.area);
}
