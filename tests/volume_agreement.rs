//! The volume path tracer against the ray-marched ground truth and the
//! analytic cases (issue 5). Every comparison is a per-pixel z-test using the
//! variance layers, Sidak-corrected over all pixel channels tested, at
//! family-wise significance 0.01. Each harness also shows it rejects a wrong
//! input.

mod common;

use voltrace::film::Image;
use voltrace::render::RenderOutput;
use voltrace::scene::Overrides;
use voltrace::stats::{ZTest, z_test};

const ALPHA: f64 = 0.01;

fn report(what: &str, z: &ZTest) {
    eprintln!(
        "{what}: worst |z| = {:.2} at {:?} over {} channels (threshold {:.2})",
        z.worst_z.abs(),
        z.worst_at,
        z.tested,
        z.threshold
    );
}

fn constant(w: u32, h: u32, v: [f32; 3]) -> Image {
    let n = (w * h) as usize;
    Image {
        width: w,
        height: h,
        mean: vec![v; n],
        variance: vec![[0.0; 3]; n],
        samples: vec![1; n],
        nonfinite: vec![0; n],
    }
}

/// A test medium in a unit box behind a null boundary, a diffuse floor
/// below it, and one light. `medium` is the body of `[media.m]`, `light`
/// either "area" or "directional".
fn box_scene(medium: &str, light: &str, extra_render: &str) -> String {
    let light = match light {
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
        _ => {
            r#"
[[lights]]
type = "directional"
direction = [0.4, -1.0, -0.3]
irradiance = 2.0
"#
        }
    };
    format!(
        r#"
[render]
width = 12
height = 12
spp = 384
jitter = false
{extra_render}
[raymarch]
step = 0.01
rule = "midpoint"
subpixels = 1
edge_levels = 0
light_points = 3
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

fn homogeneous(phase: &str) -> String {
    format!("type = \"homogeneous\"\nsigma_a = 0.3\nsigma_s = 1.2\nphase = {phase}\n")
}

fn heterogeneous(phase: &str) -> String {
    let grid = common::smooth_grid();
    format!(
        "type = \"heterogeneous\"\ndensity = {{ type = \"vol\", file = \"{}\" }}\n\
         density_scale = 1.5\nbounds = {{ min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }}\n\
         sigma_a = 0.2\nsigma_s = 0.8\nphase = {phase}\n",
        grid.display()
    )
}

const PHASES: [&str; 4] = [
    "{ type = \"hg\", g = 0.7 }",
    "{ type = \"hg\", g = -0.5 }",
    "{ type = \"schlick\", k = 0.6 }",
    "{ type = \"rayleigh\" }",
];

fn single(ff: &str, tr: &str) -> Overrides {
    Overrides {
        single_scattering: Some(true),
        free_flight: Some(ff.into()),
        transmittance: Some(tr.into()),
        ..Default::default()
    }
}

fn raymarch() -> Overrides {
    Overrides {
        integrator: Some("raymarch".into()),
        ..Default::default()
    }
}

/// Absolute standard-deviation floor for comparisons against the
/// deterministic reference: 1e-3 of the reference's largest value. A pixel
/// whose expected value is far below that (a rare event, such as a collision
/// in a nearly empty corner of a grid) can have every one of its samples
/// equal to zero, and so a sample variance of zero that says nothing.
fn floor(reference: &Image) -> f64 {
    let max = reference
        .mean
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f32, |a, &b| a.max(b));
    1e-3 * max as f64
}

fn agree(what: &str, text: &str, mc: &Overrides) -> (RenderOutput, RenderOutput) {
    let (_, reference) = common::render_str(text, &raymarch());
    let (_, test) = common::render_str(text, mc);
    let z = z_test(
        &test.image,
        &reference.image,
        ALPHA,
        floor(&reference.image),
    );
    report(what, &z);
    assert!(z.passed, "{what}: volpath and raymarch disagree: {z:?}");
    (test, reference)
}

#[test]
fn single_scattering_matches_raymarch_in_a_homogeneous_box() {
    for phase in PHASES {
        for light in ["area", "directional"] {
            let text = box_scene(&homogeneous(phase), light, "");
            agree(
                &format!("homogeneous {phase} {light}"),
                &text,
                &single("delta", "ratio"),
            );
        }
    }
}

#[test]
fn single_scattering_matches_raymarch_in_a_grid_for_every_phase_function() {
    for phase in PHASES {
        for light in ["area", "directional"] {
            let text = box_scene(&heterogeneous(phase), light, "");
            agree(
                &format!("grid {phase} {light}"),
                &text,
                &single("delta", "ratio"),
            );
        }
    }
}

#[test]
fn single_scattering_matches_raymarch_in_a_grid_for_every_estimator() {
    for light in ["area", "directional"] {
        let text = box_scene(&heterogeneous(PHASES[0]), light, "");
        let (_, reference) = common::render_str(&text, &raymarch());
        for ff in ["delta", "spectral"] {
            for tr in [
                "closed-form",
                "delta",
                "ratio",
                "residual-ratio",
                "unbiased-ray-march",
            ] {
                let (_, test) = common::render_str(&text, &single(ff, tr));
                let z = z_test(
                    &test.image,
                    &reference.image,
                    ALPHA,
                    floor(&reference.image),
                );
                report(&format!("grid {light} {ff}/{tr}"), &z);
                assert!(z.passed, "{light} {ff}/{tr}: {z:?}");
            }
        }
    }
}

#[test]
fn the_agreement_harness_rejects_a_wrong_medium() {
    // volpath with sigma_s 10% too high against raymarch of the true medium.
    let text = box_scene(&homogeneous(PHASES[0]), "directional", "");
    let wrong = text.replace("sigma_s = 1.2", "sigma_s = 1.32");
    let (_, reference) = common::render_str(&text, &raymarch());
    let (_, test) = common::render_str(&wrong, &single("delta", "ratio"));
    let z = z_test(
        &test.image,
        &reference.image,
        ALPHA,
        floor(&reference.image),
    );
    report("wrong medium", &z);
    assert!(!z.passed);
}

/// Seeliger's law for single scattering from a semi-infinite homogeneous
/// medium under a collimated beam: L = E w p(theta) mu_i / (mu_i + mu_o).
fn seeliger_scene(
    phase: &str,
    incidence_deg: f32,
    view_deg: f32,
    azimuth_deg: f32,
) -> (String, f32, [f32; 3], [f32; 3]) {
    let (ti, tv, az) = (
        incidence_deg.to_radians(),
        view_deg.to_radians(),
        azimuth_deg.to_radians(),
    );
    // Light travels down at angle ti from the normal (+y), in the x-y plane.
    let light = [ti.sin(), -ti.cos(), 0.0];
    // Camera 10 units away, view angle tv, at azimuth az from the light's plane.
    let eye = [
        10.0 * tv.sin() * az.cos(),
        10.0 * tv.cos(),
        10.0 * tv.sin() * az.sin(),
    ];
    let text = format!(
        r#"
[render]
width = 4
height = 4
spp = 2048
max_depth = 1
[camera]
type = "orthographic"
from = [{}, {}, {}]
at = [0.0, 0.0, 0.0]
up = [0.1, 0.0, 1.0]
width = 0.5
[media.slab]
type = "homogeneous"
sigma_a = 0.25
sigma_s = 0.75
phase = {phase}
[[meshes]]
file = "meshes/deep_slab.obj"
material = "null"
interior = "slab"
[[lights]]
type = "directional"
direction = [{}, {}, {}]
irradiance = 1.5
"#,
        eye[0], eye[1], eye[2], light[0], light[1], light[2]
    );
    (text, 1.5, light, eye)
}

fn hg(g: f32, mu: f32) -> f32 {
    (1.0 - g * g) / (4.0 * std::f32::consts::PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
}

#[test]
fn seeliger_law_holds_for_isotropic_and_hg_slabs() {
    let cases = [
        (0.0f32, 0.0f32, 0.0f32),
        (30.0, 45.0, 180.0),
        (60.0, 20.0, 90.0),
        (45.0, 70.0, 0.0),
        (75.0, 40.0, 150.0),
    ];
    let mut worst = 0.0f64;
    for (phase, g) in [
        ("{ type = \"isotropic\" }", 0.0f32),
        ("{ type = \"hg\", g = 0.6 }", 0.6),
    ] {
        for &(ti, tv, az) in &cases {
            let (text, e, light, eye) = seeliger_scene(phase, ti, tv, az);
            let (_, out) = common::render_str(&text, &Overrides::default());
            let mu_i = ti.to_radians().cos();
            let mu_o = tv.to_radians().cos();
            let to_eye = glam::Vec3::from(eye).normalize();
            let mu = glam::Vec3::from(light).dot(to_eye);
            let truth = e * 0.75 * hg(g, mu) * mu_i / (mu_i + mu_o);
            let z = z_test(&out.image, &constant(4, 4, [truth; 3]), ALPHA, 0.0);
            report(&format!("seeliger {phase} {ti}/{tv}/{az}"), &z);
            worst = worst.max(z.worst_z.abs());
            assert!(
                z.passed,
                "{phase} incidence {ti} view {tv}: truth {truth}: {z:?}"
            );
            // The same harness rejects a 10% error.
            let z = z_test(&out.image, &constant(4, 4, [1.10 * truth; 3]), ALPHA, 0.0);
            assert!(!z.passed, "a 10% error passed: {z:?}");
        }
    }
    eprintln!("seeliger worst |z| = {worst:.2}");
}

#[test]
fn white_furnace_renders_the_environment_everywhere() {
    let text = r#"
[render]
width = 10
height = 10
spp = 256
max_depth = "unlimited"
rr_depth = 2
[camera]
from = [0.0, 0.0, 3.0]
at = [0.0, 0.0, 0.0]
fov = 40.0
[media.cloud]
type = "heterogeneous"
density = { type = "blobs", blobs = [ { center = [0.0, 0.0, 0.0], radius = 0.35, amplitude = 1.0 }, { center = [0.3, 0.2, 0.1], radius = 0.2, amplitude = 0.7 } ] }
density_scale = 4.0
bounds = { min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
sigma_a = 0.0
sigma_s = 1.0
phase = { type = "hg", g = 0.8 }
[[meshes]]
shape = { type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
material = "null"
interior = "cloud"
[[lights]]
type = "environment"
radiance = 1.0
"#;
    let (_, out) = common::render_str(text, &Overrides::default());
    let z = z_test(&out.image, &constant(10, 10, [1.0; 3]), ALPHA, 0.0);
    report("white furnace", &z);
    assert!(z.passed, "{z:?}");
    // A depth cap loses energy, and the harness sees it.
    let capped = Overrides {
        max_depth: Some(Some(2)),
        ..Default::default()
    };
    let (_, out) = common::render_str(text, &capped);
    assert!(!z_test(&out.image, &constant(10, 10, [1.0; 3]), ALPHA, 0.0).passed);
}

#[test]
fn emission_absorption_slab_reads_le_one_minus_exp_plus_background() {
    let (sigma_a, le, bg, d) = (0.7f32, 2.0f32, 0.5f32, 1.5f32);
    let text = format!(
        r#"
[render]
width = 6
height = 6
spp = 1024
[camera]
type = "orthographic"
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
width = 1.0
[media.glow]
type = "homogeneous"
sigma_a = {sigma_a}
sigma_s = 0.0
emission = {le}
[[meshes]]
shape = {{ type = "box", min = [-5.0, -5.0, 0.0], max = [5.0, 5.0, {d}] }}
material = "null"
interior = "glow"
[[lights]]
type = "environment"
radiance = {bg}
"#
    );
    let (_, out) = common::render_str(&text, &Overrides::default());
    let t = (-sigma_a * d).exp();
    let truth = le * (1.0 - t) + bg * t;
    let z = z_test(&out.image, &constant(6, 6, [truth; 3]), ALPHA, 0.0);
    report("emission-absorption", &z);
    assert!(z.passed, "{z:?}");
    assert!(!z_test(&out.image, &constant(6, 6, [truth * 1.08; 3]), ALPHA, 0.0).passed);
}

/// The shipped fog-box scene (homogeneous HG g = 0.7 in the room, area
/// light, diffuse walls): single-scattering volpath against raymarch, both
/// through pixel centres.
#[test]
fn the_fog_box_scene_agrees_with_raymarch_in_single_scattering() {
    let text = std::fs::read_to_string(common::scenes_dir().join("fog-box.toml"))
        .unwrap()
        .replace("spp = 64\n", "spp = 2048\njitter = false\n")
        + "\n[raymarch]\nstep = 0.005\nsubpixels = 1\nedge_levels = 0\nlight_points = 6\n";
    let base = Overrides {
        resolution: Some((24, 24)),
        ..Default::default()
    };
    let rm = Overrides {
        integrator: Some("raymarch".into()),
        ..base.clone()
    };
    let mc = Overrides {
        single_scattering: Some(true),
        ..base
    };
    let (_, reference) = common::render_str(&text, &rm);
    let (_, test) = common::render_str(&text, &mc);
    // No floor: the lamp seen directly would make 1e-3 of the maximum larger
    // than the noise of the fog, and every pixel here sees a fog of closed-form
    // free flights (no rare events).
    let z = z_test(&test.image, &reference.image, ALPHA, 0.0);
    report("fog-box scene", &z);
    assert!(z.passed, "{z:?}");
}
