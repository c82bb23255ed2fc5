//! The ray marcher as ground truth (issue 9, items 9 and 11): its estimate
//! of its own quadrature error is honest against much finer renders and
//! analytic values, shrinks with the step, reaches the summary and the EXR
//! header; the march ends (bounded step count, counted) with the camera in
//! an unbounded, barely attenuating medium and `cutoff_transmittance = 0`,
//! adding the exact tail rather than dropping it; settings that could not
//! finish are refused at load with the key and the value.
//!
//! `measure_defaults` (ignored; `cargo test --release --test
//! raymarch_ground_truth -- --ignored --nocapture`) prints the table of
//! docs/SCENES.md.

mod common;

use std::path::Path;
use voltrace::film::Image;
use voltrace::integrator::RayMarchSettings;
use voltrace::integrator::raymarch_error::compare;
use voltrace::render::RenderOutput;
use voltrace::scene::{Overrides, Scene};

fn raymarch() -> Overrides {
    Overrides {
        integrator: Some("raymarch".into()),
        ..Default::default()
    }
}

/// Appends keys to the `[raymarch]` table of `text` (creating it).
fn with_raymarch(text: &str, keys: &str) -> String {
    if text.contains("[raymarch]") {
        text.replace("[raymarch]", &format!("[raymarch]\n{keys}"))
    } else {
        format!("{text}\n[raymarch]\n{keys}\n")
    }
}

/// A shipped scene with its `[raymarch]` table replaced by `keys`.
fn shipped(name: &str) -> String {
    std::fs::read_to_string(common::scenes_dir().join(format!("{name}.toml"))).unwrap()
}

fn render(text: &str, ov: &Overrides) -> (Scene, RenderOutput) {
    common::render_str(text, ov)
}

/// The image as f64 pixel means (for [`compare`]).
fn means(image: &Image) -> Vec<[f64; 3]> {
    image
        .mean
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect()
}

/// A reference much finer than the settings `(step, directions, points)` of
/// `scene`: step / 4, directions x 16, light points x 3 per edge. At the
/// nominal rates (step^2, N^-0.75, k^-2) its error is at most 1/8 of the
/// fine render's (1/16, 1/8, 1/9), so it moves a measured error by at most
/// 12.5%.
fn reference_keys(step: f32, directions: u32, points: u32) -> String {
    format!(
        "step = {}\nenvironment_directions = {}\nlight_points = {}\nerror_estimate = false\n\
         max_steps = 1000000000",
        step / 4.0,
        directions * 16,
        points * 3
    )
}

/// The settings used and (estimated mean, estimated max, measured mean,
/// measured max, fine time, estimate time) of `text` rendered at `ov` against
/// its fine reference.
fn honesty(text: &str, ov: &Overrides) -> (RayMarchSettings, (f64, f64, f64, f64, f64, f64)) {
    let (scene, fine) = render(text, ov);
    let rm = scene.settings.raymarch;
    let est = fine.raymarch_error.expect("estimate");
    let fine_text = with_raymarch(
        text,
        &reference_keys(rm.step, rm.environment_directions, rm.light_points),
    );
    // the reference keys must win over the scene's own
    let fine_text = dedupe_raymarch(&fine_text);
    let (_, reference) = render(&fine_text, ov);
    let (mean, max, _) = compare(&fine.image, &means(&reference.image));
    (
        rm,
        (
            est.mean_relative,
            est.max_relative,
            mean,
            max,
            fine.render_time_s,
            est.time_s,
        ),
    )
}

/// Keeps the first occurrence of each key inside `[raymarch]`.
fn dedupe_raymarch(text: &str) -> String {
    let mut out = Vec::new();
    let mut in_rm = false;
    let mut seen = std::collections::BTreeSet::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            in_rm = t == "[raymarch]";
        } else if in_rm
            && let Some((k, _)) = t.split_once('=')
            && !seen.insert(k.trim().to_string())
        {
            continue;
        }
        out.push(line);
    }
    out.join("\n")
}

fn small(w: u32, h: u32) -> Overrides {
    Overrides {
        resolution: Some((w, h)),
        ..raymarch()
    }
}

#[test]
#[ignore = "prints the table of docs/SCENES.md; minutes of CPU"]
fn measure_defaults() {
    let scenes: [(&str, u32, u32); 9] = [
        ("fog-box", 16, 16),
        ("smoke", 12, 12),
        ("chromatic", 12, 12),
        ("room-null-box", 16, 16),
        ("cornell", 16, 16),
        ("sky-noon", 16, 9),
        ("sky-sunset", 16, 9),
        ("semi-infinite-slab", 8, 8),
        ("slab", 8, 8),
    ];
    let extra = std::env::var("RM_KEYS").unwrap_or_default();
    eprintln!("extra keys: {extra:?}");
    eprintln!(
        "| scene | step | directions | light points | estimated mean | estimated max | measured mean | measured max | time (s) | estimate time (s) |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|---|---|");
    let only = std::env::var("RM_SCENES").unwrap_or_default();
    for (name, w, h) in scenes {
        if !only.is_empty() && !only.split(',').any(|s| s == name) {
            continue;
        }
        let text = with_raymarch(
            &shipped(name),
            &format!("subpixels = 1\nedge_levels = 0\n{extra}"),
        );
        let text = dedupe_raymarch(&text);
        let ov = small(w, h);
        let (rm, (em, ex, mm, mx, t, te)) = honesty(&text, &ov);
        eprintln!(
            "| {name} | {} | {} | {} | {em:.2e} | {ex:.2e} | {mm:.2e} | {mx:.2e} | {t:.2} | {te:.2} |",
            rm.step, rm.environment_directions, rm.light_points
        );
    }
}

// ---- the estimate is honest ------------------------------------------------

/// A unit box of medium behind a null boundary over a diffuse floor, lit by
/// `light` ("area", "directional" or "environment"). One ray per pixel and
/// no edge refinement: these tests are of the quadrature along rays (the
/// pixel integration is tests/raymarch_edges.rs).
fn box_scene(medium: &str, light: &str) -> String {
    let light = match light {
        "area" => {
            "[materials.lamp]\ntype = \"emissive\"\nradiance = 6.0\n[[meshes]]\n\
             shape = { type = \"quad\", corner = [-0.4, 1.2, -0.4], u = [0.8, 0.0, 0.0], v = [0.0, 0.0, 0.8] }\n\
             material = \"lamp\"\n"
        }
        "environment" => "[[lights]]\ntype = \"environment\"\nradiance = 0.5\n",
        _ => {
            "[[lights]]\ntype = \"directional\"\ndirection = [0.4, -1.0, -0.3]\nirradiance = 2.0\n"
        }
    };
    format!(
        r#"
[render]
width = 8
height = 8
integrator = "raymarch"
[raymarch]
subpixels = 1
edge_levels = 0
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

const HOMOGENEOUS: &str =
    "type = \"homogeneous\"\nsigma_a = 0.3\nsigma_s = 1.2\nphase = { type = \"hg\", g = 0.7 }\n";

/// A smooth procedural density (no voxel kinks).
const BLOBS: &str = "type = \"heterogeneous\"\n\
density = { type = \"blobs\", blobs = [ { center = [0.0, 0.0, 0.0], radius = 0.3, amplitude = 3.0 }, \
{ center = [0.2, 0.1, 0.1], radius = 0.15, amplitude = 2.0 } ] }\n\
bounds = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }\n\
sigma_a = 0.1\nsigma_s = 0.9\nphase = { type = \"hg\", g = 0.5 }\n";

/// The estimate `|fine - coarse|` against the measured error `|fine - ref|`
/// ([`reference_keys`]: the reference's own error moves the measurement by
/// at most 12.5%).
///
/// Bounds, from the module docs of `raymarch_error`: if the coarse companion's
/// error is at least twice the fine one's (each refinement at least halves
/// its component), `measured <= estimate`; if it is at most 4 times it (no
/// component converges faster than second order in the refinement, and
/// `light_points` is even so that halving it is a factor 2), `estimate <= 5
/// measured`. With the reference's 12.5%: `measured <= 1.125 estimate` and
/// `estimate <= 5 / 0.875 = 5.72 measured`.
#[test]
fn the_estimate_is_honest_against_much_finer_renders() {
    let cases = [
        (
            "area light, homogeneous",
            box_scene(HOMOGENEOUS, "area"),
            "step = 0.05\nlight_points = 4",
        ),
        (
            "environment, homogeneous",
            box_scene(HOMOGENEOUS, "environment"),
            "step = 0.05\nenvironment_directions = 64",
        ),
        (
            "directional, blobs",
            box_scene(BLOBS, "directional"),
            "step = 0.1",
        ),
    ];
    for (what, text, keys) in cases {
        let text = dedupe_raymarch(&with_raymarch(&text, keys));
        let (_, (est, _, measured, _, _, _)) = honesty(&text, &raymarch());
        eprintln!(
            "{what}: estimated {est:.3e}, measured {measured:.3e}, ratio {:.2}",
            est / measured
        );
        assert!(
            measured <= 1.125 * est,
            "{what}: measured {measured:.3e} > estimate {est:.3e}"
        );
        assert!(
            est <= 5.72 * measured,
            "{what}: estimate {est:.3e} > 5.72 x measured {measured:.3e}"
        );
    }
}

#[test]
fn the_estimate_shrinks_when_the_step_halves() {
    // Directional light, exact light transmittance: only the camera step
    // errs, and the midpoint rule is second order (at least first order
    // gives a factor 2 per halving). No sub-steps (raymarch.max_step_depth),
    // which would refine the coarser steps more than the finer ones.
    let base = with_raymarch(&box_scene(BLOBS, "directional"), "max_step_depth = 1e30");
    let est = |step: f64| {
        let ov = Overrides {
            raymarch_step: Some(step),
            ..raymarch()
        };
        render(&base, &ov).1.raymarch_error.unwrap().mean_relative
    };
    let (a, b, c) = (est(0.2), est(0.1), est(0.05));
    eprintln!("estimates at step 0.2, 0.1, 0.05: {a:.3e} {b:.3e} {c:.3e}");
    assert!(b <= a / 2.0 && c <= b / 2.0, "{a:.3e} {b:.3e} {c:.3e}");
}

#[test]
fn the_estimate_reaches_the_summary_and_the_exr_header_and_is_thread_independent() {
    let text = box_scene(HOMOGENEOUS, "area");
    let scene = common::scene_from_str(&text, &raymarch());
    let one = voltrace::app::with_threads(Some(1), || common::render(&scene)).unwrap();
    let two = voltrace::app::with_threads(Some(2), || common::render(&scene)).unwrap();
    let (e1, e2) = (one.raymarch_error.unwrap(), two.raymarch_error.unwrap());
    assert_eq!(
        (
            e1.mean_relative,
            e1.max_relative,
            e1.worst_pixel,
            e1.march_steps
        ),
        (
            e2.mean_relative,
            e2.max_relative,
            e2.worst_pixel,
            e2.march_steps
        )
    );
    let summary = voltrace::render::summary(&scene, &one);
    assert!(summary.contains("raymarch quadrature error"), "{summary}");
    let meta = voltrace::app::metadata(&scene, &one);
    let dir = common::tmp_dir("raymarch_header");
    let path = dir.join("rm.exr");
    voltrace::output::write_exr(&path, &one.image, &meta).unwrap();
    let (_, attrs) = voltrace::output::read_exr(&path).unwrap();
    let value = attrs
        .iter()
        .find(|(k, _)| k == "voltrace.raymarch_error")
        .map(|(_, v)| v.clone())
        .unwrap_or_else(|| panic!("no raymarch_error attribute in {attrs:?}"));
    assert!(
        value.starts_with(&format!("mean={:.4e}", e1.mean_relative)),
        "{value}"
    );
    // off: no estimate, no attribute
    let off = dedupe_raymarch(&with_raymarch(&text, "error_estimate = false"));
    let (scene, out) = render(&off, &raymarch());
    assert!(out.raymarch_error.is_none());
    assert!(
        !voltrace::app::metadata(&scene, &out)
            .extra
            .iter()
            .any(|(k, _)| k == "raymarch_error")
    );
}

/// The companion coarsens the sub-pixel grid too: with a 2 x 2 grid it is
/// exactly the render of the coarse settings with one ray per pixel
/// (hostile round 15 F07: it kept the fine grid, so in point-fog at 16 x 16
/// the grid's error near the light's `1 / r^2` peak, -13.6% at a pixel and
/// 2% of the image, was invisible: estimated mean 2.3e-3; now 1.6e-2). At
/// the parent the companion is the 2 x 2 image and this fails.
#[test]
fn the_companion_coarsens_the_sub_pixel_grid() {
    let text = dedupe_raymarch(&with_raymarch(
        &box_scene(HOMOGENEOUS, "directional"),
        "subpixels = 2\nstep = 0.1\nmax_step_depth = 0.1",
    ));
    let scene = common::scene_from_str(&text, &raymarch());
    let (companion, _) = voltrace::integrator::raymarch_error::companion(&scene, 8, 8);
    let coarse = dedupe_raymarch(&with_raymarch(
        &text,
        "subpixels = 1\nstep = 0.2\nmax_step_depth = 0.4\nerror_estimate = false",
    ));
    let (_, by_hand) = render(&coarse, &raymarch());
    assert_eq!(companion, means(&by_hand.image));
    let (_, fine) = render(&text, &raymarch());
    assert_eq!(fine.raymarch_error.unwrap().coarse_subpixels, 1);
}

/// A quadrature at its coarsest has a companion no coarser: the estimate is
/// blind to its error and says so, in the summary and the header (round 15
/// F05: one environment direction, estimate 9.7e-3 for a measured 5.6e-2,
/// said nothing). Fails at the parent (no `blind`).
#[test]
fn quadratures_at_their_coarsest_are_reported_blind() {
    let env = box_scene(HOMOGENEOUS, "environment");
    let text = dedupe_raymarch(&with_raymarch(&env, "environment_directions = 1"));
    let scene = common::scene_from_str(&text, &raymarch());
    let out = common::render(&scene);
    let est = out.raymarch_error.unwrap();
    assert_eq!(
        est.blind.names(),
        ["raymarch.subpixels", "raymarch.environment_directions"]
    );
    assert!(
        est.header_value()
            .ends_with(" blind=raymarch.subpixels,raymarch.environment_directions"),
        "{}",
        est.header_value()
    );
    let summary = voltrace::render::summary(&scene, &out);
    assert!(
        summary
            .contains("blind to the error of raymarch.subpixels, raymarch.environment_directions"),
        "{summary}"
    );
    // Coarsenable settings (and no area light for light_points = 1): none.
    let text = dedupe_raymarch(&with_raymarch(
        &env,
        "subpixels = 2\nenvironment_directions = 4\nlight_points = 1",
    ));
    let (_, out) = render(&text, &raymarch());
    let est = out.raymarch_error.unwrap();
    assert!(!est.blind.any(), "{:?}", est.blind);
    assert!(!est.header_value().contains("blind"));
    // One point per edge on an area light is blind too.
    let text = dedupe_raymarch(&with_raymarch(
        &box_scene(HOMOGENEOUS, "area"),
        "subpixels = 2\nlight_points = 1",
    ));
    let (_, out) = render(&text, &raymarch());
    assert_eq!(
        out.raymarch_error.unwrap().blind.names(),
        ["raymarch.light_points"]
    );
}

// ---- termination -----------------------------------------------------------

/// A camera inside an unbounded medium of extinction `sigma` (isotropic,
/// `sigma_a = 0`), a point light and no geometry at all, marched with
/// `cutoff_transmittance = 0`.
fn thin_medium_scene(sigma: &str) -> String {
    format!(
        r#"
[render]
width = 6
height = 6
integrator = "raymarch"
[raymarch]
subpixels = 1
cutoff_transmittance = 0.0
step = 0.02
[camera]
from = [0.0, 0.0, -5.0]
at = [0.0, 0.0, 0.0]
fov = 20.0
medium = "thin"
[media.thin]
type = "homogeneous"
sigma_a = 0.0
sigma_s = {sigma}
[[lights]]
type = "point"
position = [0.3, 0.2, 0.0]
intensity = 1.0
"#
    )
}

#[test]
fn an_unbounded_barely_attenuating_medium_with_cutoff_zero_ends_and_adds_the_exact_tail() {
    // sigma = 1e-9: the old march ran until T < cutoff, i.e. forever at
    // cutoff 0 (and for 7e11 steps at 1e-6).
    let sigma = 1e-9f64;
    let (scene, out) = render(&thin_medium_scene("1e-9"), &raymarch());
    // Step count: per camera ray the march inside the bounds (the light and
    // the camera, diagonal D), R <= D beyond them and ceil(R / step) tail
    // nodes: at most 3 ceil(D / step) + 3.
    let light = glam::Vec3::new(0.3, 0.2, 0.0);
    let cam = glam::Vec3::new(0.0, 0.0, -5.0);
    let d = (light - cam).abs().length() as f64;
    let per_ray = 3.0 * (d / 0.02).ceil() + 3.0;
    let c = &out.counters;
    assert_eq!(c.paths, 36);
    assert!(
        c.march_steps as f64 <= c.paths as f64 * per_ray,
        "{} steps for {} rays (bound {per_ray} per ray)",
        c.march_steps,
        c.paths
    );
    // Analytic single scattering of a point light in a medium this thin
    // (transmittance 1 - O(1e-8)): sigma I / (4 pi) * int dt / r(t)^2 over
    // [0, inf) = sigma I / (4 pi b) (pi / 2 + atan(t_c / b)), b the ray's
    // distance of closest approach at t_c. Against it, the estimate holds.
    let mut truth = Vec::new();
    for y in 0..6 {
        for x in 0..6 {
            let ray = scene
                .camera
                .ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let (o, dir) = (ray.o.as_dvec3(), ray.d.as_dvec3());
            let t_c = (light.as_dvec3() - o).dot(dir);
            let b = (o + dir * t_c - light.as_dvec3()).length();
            let v = sigma / (4.0 * std::f64::consts::PI * b)
                * (std::f64::consts::FRAC_PI_2 + (t_c / b).atan());
            truth.push([v; 3]);
        }
    }
    let (measured, _, _) = compare(&out.image, &truth);
    let est = out.raymarch_error.unwrap().mean_relative;
    eprintln!(
        "thin medium: measured {measured:.3e} against the analytic value, estimated {est:.3e}"
    );
    assert!(
        measured <= 1e-3 && measured <= est,
        "measured {measured:.3e}, estimate {est:.3e}"
    );
}

#[test]
fn emission_and_the_environment_through_an_unbounded_medium_are_exact() {
    // An emitting, absorbing, unbounded medium around the camera; an
    // environment of radiance 1; a small quad off to the side only to give
    // the scene bounds. Along every ray that misses the quad:
    // L = L_e (1 - T(inf)) + 1 * T(inf) with T(inf) = 0 where sigma_t > 0 and
    // 1 where sigma_t = 0 (the red channel), at any cutoff.
    let text = r#"
[render]
width = 4
height = 4
integrator = "raymarch"
[raymarch]
subpixels = 1
cutoff_transmittance = 0.0
[camera]
from = [0.0, 0.0, 0.0]
at = [0.0, 0.0, 1.0]
fov = 10.0
medium = "glow"
[media.glow]
type = "homogeneous"
sigma_a = [0.0, 1e-4, 0.5]
sigma_s = 0.0
emission = 2.0
[materials.grey]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = { type = "quad", corner = [5.0, 5.0, -1.0], u = [0.1, 0.0, 0.0], v = [0.0, 0.1, 0.0] }
material = "grey"
[[lights]]
type = "environment"
radiance = 1.0
"#;
    let (_, out) = render(text, &raymarch());
    // The part marched (to the bounds and R beyond) is a midpoint rule, whose
    // relative error for exp(-sigma t) is (sigma h)^2 / 24 (1 + sigma h) per
    // step; the tail beyond is exact. Green (sigma = 1e-4) gets 99.9% of its
    // emission from the tail, blue (sigma = 0.5) all from the march.
    let h = 0.02f64;
    let tol = |sigma: f64| 2.0 * (sigma * h).powi(2) / 24.0 * (1.0 + sigma * h) + 1e-6;
    for p in &out.image.mean {
        // red: no extinction, no emission (sigma_a = 0): the environment
        assert!((p[0] - 1.0).abs() <= 1e-6, "{p:?}");
        // green, blue: all emission, no environment
        assert!((p[1] as f64 - 2.0).abs() <= tol(1e-4), "{p:?}");
        assert!((p[2] as f64 - 2.0).abs() <= tol(0.5), "{p:?}");
    }
    assert!(out.counters.march_steps > 0);
}

#[test]
fn settings_that_could_not_finish_are_refused_at_load() {
    let base = thin_medium_scene("1e-3");
    let load = |keys: &str| {
        let text = dedupe_raymarch(&with_raymarch(&base, keys));
        voltrace::scene::build::from_str(&text, Path::new("."), Path::new("bad.toml"), &raymarch())
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let e = load("step = 1e-7");
    assert!(
        e.contains("bad.toml")
            && e.contains("raymarch.step")
            && e.contains("step = 1e-7")
            && e.contains("max_steps"),
        "{e}"
    );
    for (keys, key) in [
        ("step = 0.0", "raymarch.step"),
        ("step = -1.0", "raymarch.step"),
        ("step = nan", "raymarch.step"),
        ("step = inf", "raymarch.step"),
        ("max_steps = 0", "raymarch.max_steps"),
        (
            "cutoff_transmittance = 1.0",
            "raymarch.cutoff_transmittance",
        ),
    ] {
        let e = load(keys);
        assert!(e.contains("bad.toml") && e.contains(key), "{keys}: {e}");
    }
    // A larger max_steps accepts the small step.
    let text = dedupe_raymarch(&with_raymarch(&base, "step = 1e-7\nmax_steps = 4000000000"));
    assert!(
        voltrace::scene::build::from_str(&text, Path::new("."), Path::new("ok.toml"), &raymarch())
            .is_ok()
    );
}

/// Why the error falls more slowly than step^2 under an environment light:
/// the step error alone (against the same direction set at step 0.003125),
/// at 64 and 1024 directions, and for a directional light as the control.
#[test]
#[ignore = "prints the convergence table of docs/SCENES.md; minutes of CPU"]
fn environment_step_convergence() {
    let ov = Overrides {
        resolution: Some((4, 4)),
        ..raymarch()
    };
    for (what, light, n) in [
        ("directional", "directional", 64u32),
        ("environment", "environment", 64),
        ("environment", "environment", 1024),
    ] {
        let text = box_scene(HOMOGENEOUS, light);
        let at = |step: f64| {
            let keys = format!(
                "step = {step}\nenvironment_directions = {n}\nerror_estimate = false\nmax_steps = 100000000"
            );
            let text = dedupe_raymarch(&with_raymarch(&text, &keys));
            render(&text, &ov).1.image
        };
        let reference = means(&at(0.003125));
        let steps = [0.1, 0.05, 0.025, 0.0125];
        let errs: Vec<f64> = steps
            .iter()
            .map(|&h| compare(&at(h), &reference).0)
            .collect();
        let slopes: Vec<String> = errs
            .windows(2)
            .map(|w| format!("{:.2}", (w[0] / w[1]).log2()))
            .collect();
        eprintln!(
            "{what} N = {n}: step error at h = {steps:?}: {} (order per halving: {})",
            errs.iter()
                .map(|e| format!("{e:.2e}"))
                .collect::<Vec<_>>()
                .join(", "),
            slopes.join(", ")
        );
    }
}

/// The defaults reach 1e-3 (mean relative, estimated, which bounds the
/// measured error: see the table in docs/SCENES.md) on the shipped scenes
/// whose error is largest, the area-lit rooms. With the old default
/// `light_points = 4` the fog box fails (1.6e-3 at this size; the Cornell box
/// was at 3.8e-3 at 24 x 24).
#[test]
fn the_defaults_reach_1e3_on_the_area_lit_shipped_scenes() {
    for name in ["fog-box", "cornell"] {
        let text = dedupe_raymarch(&with_raymarch(
            &shipped(name),
            "subpixels = 1\nedge_levels = 0",
        ));
        // The quadrature along rays (step, directions, light points); the
        // pixel integration at edges, which at 16 x 16 dominates the
        // estimate (a fifth of the pixels are edges), is tests/raymarch_edges.rs.
        let (_, out) = render(&text, &small(16, 16));
        let e = out.raymarch_error.unwrap();
        eprintln!(
            "{name}: estimated mean relative error {:.3e}",
            e.mean_relative
        );
        assert!(e.mean_relative <= 1e-3, "{name}: {e:?}");
    }
}

/// A dense channel beside thin ones (hostile round 10, 2026-12-24): at the
/// default step the midpoint of a step of optical depth 20 sat behind all of
/// its in-scatter, so the marcher read 7.8e-10 of Seeliger's 0.0094955 in
/// the channel with `sigma_t` 1000 and its estimate said 0.7%; an emitting
/// slab of `sigma_a` 1000 read 0.001 of `1 - e^-1000`. Thick steps are now
/// cut (`raymarch.max_step_depth`): every channel is within 1% of its
/// analytic value (the rule's error at sub-steps of depth 0.1, in the
/// combined attenuation toward camera and light, is about 0.2%), and the
/// error estimate is not below the measured error. Fails at the parent.
#[test]
fn optically_thick_steps_are_cut_so_a_dense_channel_keeps_its_light() {
    let seeliger = shipped("semi-infinite-slab")
        .replace(
            "sigma_a = 0.2\nsigma_s = 0.8",
            "sigma_t = [1000.0, 1.0, 10.0]\nalbedo = [0.9, 0.5, 0.2]",
        )
        .replace("irradiance = 1.0", "irradiance = [1.0, 2.0, 3.0]");
    assert!(seeliger.contains("[1000.0, 1.0, 10.0]") && seeliger.contains("[1.0, 2.0, 3.0]"));
    let (_, out) = render(&seeliger, &small(8, 8));
    // E w p(theta) mu_i / (mu_i + mu_o): HG g = 0.5 at cos theta = -0.75,
    // mu_i = mu_o = cos 30 degrees.
    let (g, mu) = (0.5f64, -0.75f64);
    let p = (1.0 - g * g) / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5));
    let truth = [1.0 * 0.9, 2.0 * 0.5, 3.0 * 0.2].map(|ew| ew * p * 0.5);
    let est = out.raymarch_error.expect("estimate");
    let mut worst = 0.0f64;
    for c in 0..3 {
        let mean = out.image.mean.iter().map(|x| x[c] as f64).sum::<f64>() / 64.0;
        let rel = (mean - truth[c]) / truth[c];
        worst = worst.max(rel.abs());
        assert!(
            rel.abs() < 0.01,
            "channel {c}: {mean} against {} ({rel:+.2e})",
            truth[c]
        );
    }
    assert!(
        est.max_relative >= worst,
        "estimate {} below the error {worst}",
        est.max_relative
    );
    // Emission through a slab of sigma_a [1000, 1, 0.1], one unit deep.
    let emitter = r#"
[render]
width = 4
height = 4
max_depth = 0
[raymarch]
subpixels = 1
[camera]
type = "orthographic"
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
width = 1.0
[media.m]
type = "homogeneous"
sigma_a = [1000.0, 1.0, 0.1]
emission = [1.0, 1.0, 1.0]
[[meshes]]
shape = { type = "box", min = [-2.0, -2.0, -0.5], max = [2.0, 2.0, 0.5] }
material = "null"
interior = "m"
"#;
    let (_, out) = render(emitter, &raymarch());
    for (c, s) in [1000.0f64, 1.0, 0.1].into_iter().enumerate() {
        let want = 1.0 - (-s).exp();
        let got = out.image.mean[5][c] as f64;
        assert!(
            ((got - want) / want).abs() < 0.01,
            "emission channel {c}: {got} against {want}"
        );
    }
}

/// A layer absorbing one channel at 1e7 per unit over Seeliger's slab
/// (hostile round 11): its steps asked for 2e6 sub-steps each, took the
/// camera ray's whole `max_steps` budget and left the slab below black in
/// every channel ([0, 0, 0], the estimate "0"). Sub-steps are now chosen one
/// at a time and stop once the dense channel is cut off: green and blue read
/// Seeliger's value within 1%.
#[test]
fn a_channel_dense_enough_to_take_the_step_budget_darkens_nothing_else() {
    let text = shipped("semi-infinite-slab").replace(
        "sigma_a = 0.2\nsigma_s = 0.8",
        "sigma_a = [0.2, 200.0, 0.2]\nsigma_s = [0.8, 800.0, 0.8]",
    ) + r#"
[media.layer]
type = "homogeneous"
sigma_a = [1e7, 0.0, 0.0]
sigma_s = 0.0
[[meshes]]
shape = { type = "box", min = [-500.0, 0.1, -500.0], max = [500.0, 0.12, 500.0] }
material = "null"
interior = "layer"
"#;
    assert!(text.contains("[0.2, 200.0, 0.2]"));
    let (_, out) = render(&text, &small(4, 4));
    let (g, mu) = (0.5f64, -0.75f64);
    let p = (1.0 - g * g) / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5));
    let truth = 0.8 * p * 0.5;
    for c in 1..3 {
        let mean = out.image.mean.iter().map(|x| x[c] as f64).sum::<f64>() / 16.0;
        assert!(
            ((mean - truth) / truth).abs() < 0.01,
            "channel {c}: {mean} against {truth}"
        );
    }
}

/// A closed black box of emitted radiance 1, filled with `medium` (a medium
/// of emission 1 and no scattering), the camera inside: emission-absorption
/// equilibrium, every pixel 1 in every channel for any density.
fn equilibrium_box(medium: &str) -> String {
    format!(
        r#"
[render]
width = 8
height = 8
spp = 4
max_depth = "unlimited"
[camera]
from = [0.0, 0.0, 0.0]
at = [0.0, 0.0, -2.0]
fov = 90
medium = "m"
[materials.e]
type = "emissive"
radiance = 1.0
albedo = 0.0
two_sided = true
[media.m]
{medium}
emission = 1.0
[[meshes]]
shape = {{ type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
material = "e"
"#
    )
}

/// The worst `|pixel - 1|` over pixels and channels.
fn worst_from_one(out: &RenderOutput) -> f64 {
    out.image
        .mean
        .iter()
        .flatten()
        .map(|&v| (v as f64 - 1.0).abs())
        .fold(0.0, f64::max)
}

/// Hostile round 13 (F1): once a channel of `sigma_a` 1e10 fell below the
/// cut-off its sub-steps were no longer shortened, and the left and
/// trapezoid rules weighted the rest of the step, optical depth 2e8, by its
/// start's transmittance: [1, 1.007, 183] and [1, 1.00002, 92] for a truth
/// of 1. A sub-step thicker than `max_step_depth` is now integrated exactly
/// with the rule's source and extinction: every channel, every rule, is
/// within 6% of 1 (the left rule's first-order error over sub-steps of depth
/// 0.1 is 5%; the others are second order).
#[test]
fn a_channel_cut_off_adds_no_light_under_any_rule() {
    let text = equilibrium_box("type = \"homogeneous\"\nsigma_a = [0.0, 1.0, 1e10]\nsigma_s = 0.0");
    for rule in ["left", "midpoint", "trapezoid"] {
        let (_, out) = render(
            &with_raymarch(&text, &format!("rule = \"{rule}\"")),
            &raymarch(),
        );
        let worst = worst_from_one(&out);
        assert!(worst < 0.06, "rule {rule}: worst |L - 1| = {worst}");
    }
}

/// Hostile round 13 (F2): a grid of voxels up to 1e15 per unit (density 1e3
/// x scale 1e12) beside empty ones. Sub-steps were sized by the extinction
/// at the middle of the whole step: where that was inside a dense voxel, the
/// empty start of the step was cut into sub-steps of 1e-15 until the ray's
/// budget was spent, and the dense step then became one sample behind its
/// own extinction: the image read 0.50 (pixels at 0) for a truth of 1, and
/// 0 at a scale of 1e14. Each sub-step is now sized by the extinction at its
/// own middle: within 6% of 1 everywhere at both scales, under each rule.
#[test]
fn a_dense_voxel_beside_empty_ones_keeps_its_emission() {
    for scale in ["1e12", "1e14"] {
        let text = equilibrium_box(&format!(
            "type = \"heterogeneous\"\n\
             density = {{ type = \"grid\", resolution = [3, 3, 3], data = [0, 0, 0, 0, 5, 0, 0, 0, 0, 0, 1, 0, 1e3, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 9] }}\n\
             density_scale = {scale}\n\
             bounds = {{ min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}\n\
             sigma_a = 1.0"
        ));
        for rule in ["left", "midpoint", "trapezoid"] {
            let (_, out) = render(
                &with_raymarch(&text, &format!("rule = \"{rule}\"")),
                &raymarch(),
            );
            let worst = worst_from_one(&out);
            assert!(
                worst < 0.06,
                "scale {scale}, rule {rule}: worst |L - 1| = {worst}"
            );
        }
    }
}
