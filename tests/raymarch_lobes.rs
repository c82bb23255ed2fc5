//! The ray marcher under sharp phase lobes (hostile round 6, 2026-12-24).
//! Its environment light was a fixed spherical Fibonacci set of directions
//! and its area lights fixed points, weighted by the phase function: a lobe
//! narrower than their spacing fell between them, and single scattering
//! under HG 0.999 read 50% low, while the coarse companion behind
//! `voltrace.raymarch_error` missed the lobe the same way and reported 0.5%.
//! The environment is now integrated over the scattering function's own
//! directions (a lattice mapped through its exact inverse-CDF sampling), and
//! area lights by both rules combined with deterministic balance-heuristic
//! weights. Each test fails at the parent commit.

mod common;

use voltrace::scene::Overrides;

/// A slab `z in [-1, 0]` (`sigma_a` 0.5, `sigma_s` 1), wide enough to be
/// infinite for the camera's view, seen straight down by an orthographic
/// camera, single scattering; `light` is the TOML of the light(s).
fn slab(phase: &str, light: &str, width: f32) -> String {
    format!(
        r#"
[render]
width = 2
height = 2
spp = 4096
max_depth = 1
seed = 6
[camera]
type = "orthographic"
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
width = {width}
[media.m]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 1.0
phase = {phase}
[[meshes]]
shape = {{ type = "box", min = [-100.0, -100.0, -1.0], max = [100.0, 100.0, 0.0] }}
material = "null"
interior = "m"
{light}
"#
    )
}

/// HG's `cos theta` (between the directions of travel) at the inverse-CDF
/// variable `xi` (REFERENCE section 2, f64).
fn hg_cos(g: f64, xi: f64) -> f64 {
    if g.abs() < 1e-6 {
        return 1.0 - 2.0 * xi;
    }
    let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi);
    (1.0 + g * g - s * s) / (2.0 * g)
}

/// The slab under a constant environment of radiance 1, by independent
/// quadrature: `e^{-1.5}` seen straight through, plus `sigma_s int_0^1
/// e^{-1.5 s} E_phase[e^{-1.5 d(s, w)}] ds`, the phase expectation over
/// its inverse-CDF variable (midpoints; exact for any lobe width), `d` the
/// path from depth `s` to the slab's top or bottom face.
fn environment_truth(g: f64) -> f64 {
    let (n_s, n_xi) = (2000, 20000);
    let mut inscatter = 0.0;
    for i in 0..n_s {
        let s = (i as f64 + 0.5) / n_s as f64;
        let mut e = 0.0;
        for j in 0..n_xi {
            let mu = hg_cos(g, (j as f64 + 0.5) / n_xi as f64);
            // Travel along -z is `mu = 1`; w_z = -mu.
            let d = if mu < 0.0 {
                s / -mu
            } else {
                (1.0 - s) / mu.max(1e-300)
            };
            e += (-1.5 * d).exp();
        }
        inscatter += (-1.5 * s).exp() * e / n_xi as f64;
    }
    (-1.5f64).exp() + inscatter / n_s as f64
}

/// The ray-marched image's mean.
fn ray_march(text: &str) -> f64 {
    let ov = Overrides {
        integrator: Some("raymarch".into()),
        ..Default::default()
    };
    let (_, out) = common::render_str(text, &ov);
    common::image_mean_and_se(&out.image, 0).0
}

#[test]
fn the_ray_marcher_resolves_sharp_lobes_under_an_environment() {
    let env = "[[lights]]\ntype = \"environment\"\nradiance = 1.0\n";
    for g in [0.999f64, -0.99, 0.9, 0.0] {
        let truth = environment_truth(g);
        let phase = format!("{{ type = \"hg\", g = {g} }}");
        let got = ray_march(&slab(&phase, env, 0.2));
        // The marcher's own quadrature: 64 lattice directions mapped
        // through the phase function, a 0.01 step; 0.5% is far below the
        // 13% to 54% it was off.
        assert!(
            (got - truth).abs() <= 5e-3 * truth,
            "HG {g}: ray march {got}, truth {truth}"
        );
    }
}

#[test]
fn the_ray_marcher_resolves_sharp_lobes_under_an_area_light() {
    // A quad lamp 2 units below the slab, facing up, seen through it.
    let lamp = r#"
[materials.lamp]
type = "emissive"
radiance = 1.0
[[meshes]]
shape = { type = "quad", corner = [-1.0, -1.0, -3.0], u = [2.0, 0.0, 0.0], v = [0.0, 2.0, 0.0] }
material = "lamp"
"#;
    for g in [0.999f64, 0.9] {
        let phase = format!("{{ type = \"hg\", g = {g} }}");
        let text = slab(&phase, lamp, 0.02);
        let got = ray_march(&text);
        let (_, mc) = common::render_str(&text, &Overrides::default());
        let (mean, se) = common::image_mean_and_se(&mc.image, 0);
        assert!(
            (got - mean).abs() <= 4.0 * se + 5e-3 * mean,
            "HG {g}: ray march {got}, volpath {mean} +- {se}"
        );
    }
}

/// A tilted diffuse floor (albedo 0.5) under a constant environment of
/// radiance 1 reads 0.5 at any orientation. At this one the Fibonacci
/// directions miss more than 1% of the cosine lobe and the lattice rule is
/// used; its point 0 lay on the square's edge, which the concentric map
/// takes to the horizon, and was dropped: 0.5 (1 - 1/64) (hostile round 7).
#[test]
fn a_tilted_diffuse_floor_under_an_environment_is_exact() {
    let text = r#"
[render]
width = 4
height = 4
spp = 1
max_depth = 1
[raymarch]
environment_directions = 64
[camera]
from = [-0.9979887212867422, 2.995778855199075, 0.3454382186825491]
at = [0.0, 0.0, 0.0]
up = [0.7680032509756316, 0.552251330049745, 0.32432926933773404]
fov = 0.5
[materials.white]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = { type = "quad", corner = [-5.0, -5.0, 0.0], u = [10.0, 0.0, 0.0], v = [0.0, 10.0, 0.0] }
material = "white"
transform = { rotate = [71.0, 5.0, 124.0] }
[[lights]]
type = "environment"
radiance = 1.0
"#;
    let got = ray_march(text);
    // f32 sums of 64 terms of 0.5 / 64: exact up to a few roundings.
    assert!((got - 0.5).abs() <= 1e-5, "{got}");
}

/// A phase mixture with a sharp part of small weight (0.991 isotropic +
/// 0.009 HG -0.99999) under a small lamp straight back along the camera
/// ray: the sharp part carries 94% of the in-scattered light. The mixture
/// fails the Fibonacci test, but its lattice, mapped through the mixture's
/// sampling, put 0.6 of its 64 points in the sharp part: the marcher read
/// +72% (0.00525 against 0.00305, hostile round 7), and with the older
/// integral-only test -76%. Each component now gets its own rules.
#[test]
fn the_ray_marcher_resolves_a_sharp_component_of_small_weight() {
    let text = r#"
[render]
width = 4
height = 4
spp = 16384
max_depth = 1
seed = 4
[camera]
type = "orthographic"
from = [0.0, 0.0, 0.5]
at = [0.0, 0.0, 0.0]
width = 0.02
[media.m]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 1.0
phase = { type = "mix", components = [{ weight = 0.991, type = "isotropic" }, { weight = 0.009, type = "hg", g = -0.99999 }] }
[materials.lamp]
type = "emissive"
radiance = 1.0
[[meshes]]
shape = { type = "box", min = [-100.0, -100.0, -1.0], max = [100.0, 100.0, 0.0] }
material = "null"
interior = "m"
[[meshes]]
shape = { type = "quad", corner = [-0.1, -0.1, 2.0], u = [0.0, 0.2, 0.0], v = [0.2, 0.0, 0.0] }
material = "lamp"
"#;
    let got = ray_march(text);
    let (_, mc) = common::render_str(text, &Overrides::default());
    let (mean, se) = common::image_mean_and_se(&mc.image, 0);
    assert!(
        (got - mean).abs() <= 4.0 * se + 5e-3 * mean,
        "ray march {got}, volpath {mean} +- {se}"
    );
}
