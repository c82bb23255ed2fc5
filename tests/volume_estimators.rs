//! Full multiple scattering: every unbiased estimator renders statistically
//! the same image; the fixed-step marcher's bias shrinks with its step; a grid
//! of constant density renders what the equivalent homogeneous medium renders,
//! grey and chromatic; and the ray marcher converges at its rule's order.

mod common;

use voltrace::film::Image;
use voltrace::scene::Overrides;
use voltrace::stats::z_test;

const ALPHA: f64 = 0.01;

fn scene(medium: &str, spp: u32) -> String {
    format!(
        r#"
[render]
width = 10
height = 10
spp = {spp}
max_depth = "unlimited"
rr_depth = 3
[camera]
from = [0.2, 0.5, 3.0]
at = [0.0, 0.0, 0.0]
fov = 35.0
[materials.floor]
type = "diffuse"
albedo = 0.5
[materials.lamp]
type = "emissive"
radiance = 5.0
[media.m]
{medium}
[[meshes]]
shape = {{ type = "box", min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }}
material = "null"
interior = "m"
[[meshes]]
shape = {{ type = "quad", corner = [-3.0, -0.6, -3.0], u = [0.0, 0.0, 6.0], v = [6.0, 0.0, 0.0] }}
material = "floor"
[[meshes]]
shape = {{ type = "quad", corner = [-0.5, 1.3, -0.5], u = [1.0, 0.0, 0.0], v = [0.0, 0.0, 1.0] }}
material = "lamp"
[[lights]]
type = "environment"
radiance = 0.2
"#
    )
}

const GRID: &str = "type = \"heterogeneous\"\ndensity = { type = \"vol\", file = \"smoke.vol\" }\n\
density_scale = 4.0\nbounds = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }\n\
sigma_a = 0.1\nsigma_s = 0.9\nphase = { type = \"hg\", g = 0.5 }\n";

fn with(ff: &str, tr: &str) -> Overrides {
    Overrides {
        free_flight: Some(ff.into()),
        transmittance: Some(tr.into()),
        ..Default::default()
    }
}

fn mean_abs_diff(a: &Image, b: &Image) -> f64 {
    let mut s = 0.0;
    for (x, y) in a.mean.iter().zip(&b.mean) {
        for c in 0..3 {
            s += (x[c] as f64 - y[c] as f64).abs();
        }
    }
    s / (3 * a.mean.len()) as f64
}

fn mean_signed_diff(a: &Image, b: &Image) -> f64 {
    let mut s = 0.0;
    for (x, y) in a.mean.iter().zip(&b.mean) {
        for c in 0..3 {
            s += x[c] as f64 - y[c] as f64;
        }
    }
    s / (3 * a.mean.len()) as f64
}

#[test]
fn every_unbiased_estimator_renders_the_same_image() {
    let (_, reference) = common::render_str(&scene(GRID, 1024), &with("delta", "ratio"));
    for ff in ["delta", "spectral"] {
        for tr in [
            "closed-form",
            "delta",
            "ratio",
            "residual-ratio",
            "unbiased-ray-march",
        ] {
            let mut ov = with(ff, tr);
            ov.seed = Some(17);
            let (_, test) = common::render_str(&scene(GRID, 256), &ov);
            let z = z_test(&test.image, &reference.image, ALPHA, 0.0);
            eprintln!(
                "{ff}/{tr}: worst |z| {:.2} of {} (threshold {:.2})",
                z.worst_z.abs(),
                z.tested,
                z.threshold
            );
            assert!(z.passed, "{ff}/{tr}: {z:?}");
        }
    }
}

#[test]
fn fixed_step_marching_bias_shrinks_with_the_step() {
    let (_, reference) = common::render_str(&scene(GRID, 512), &with("delta", "ratio"));
    let mut biases = Vec::new();
    for step in [0.4, 0.2, 0.1] {
        let mut ov = with("delta", "ray-march");
        ov.march_step = Some(step);
        ov.seed = Some(5);
        let (_, test) = common::render_str(&scene(GRID, 512), &ov);
        let bias = mean_signed_diff(&test.image, &reference.image);
        eprintln!(
            "ray-march step {step}: mean bias {bias:.5}, mean |diff| {:.5}",
            mean_abs_diff(&test.image, &reference.image)
        );
        biases.push(bias.abs());
    }
    assert!(biases[0] > biases[2], "bias did not shrink: {biases:?}");
}

#[test]
fn a_constant_grid_renders_like_the_homogeneous_medium() {
    for (sa, ss) in [("0.2", "1.5"), ("[0.1, 0.2, 0.3]", "[0.5, 1.5, 3.0]")] {
        let homo = format!(
            "type = \"homogeneous\"\nsigma_a = {sa}\nsigma_s = {ss}\nphase = {{ type = \"hg\", g = 0.4 }}\n"
        );
        let grid = format!(
            "type = \"heterogeneous\"\ndensity = {{ type = \"constant\", value = 1.0 }}\n\
             bounds = {{ min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }}\n\
             sigma_a = {sa}\nsigma_s = {ss}\nphase = {{ type = \"hg\", g = 0.4 }}\n"
        );
        let ff = if sa.starts_with('[') {
            "spectral"
        } else {
            "delta"
        };
        let (_, a) = common::render_str(&scene(&homo, 512), &with(ff, "ratio"));
        let mut ov = with(ff, "ratio");
        ov.seed = Some(3);
        let (_, b) = common::render_str(&scene(&grid, 512), &ov);
        let z = z_test(&b.image, &a.image, ALPHA, 0.0);
        eprintln!(
            "constant grid vs homogeneous ({ss}): worst |z| {:.2}",
            z.worst_z.abs()
        );
        assert!(z.passed, "sigma_s {ss}: {z:?}");
        // The two-sample harness sees a doubled sigma_s.
        let wrong = homo.replace(
            &format!("sigma_s = {ss}"),
            &format!("sigma_s = {}", scale(ss, 2.0)),
        );
        let (_, c) = common::render_str(&scene(&wrong, 512), &with(ff, "ratio"));
        assert!(
            !z_test(&b.image, &c.image, ALPHA, 0.0).passed,
            "doubling sigma_s went unnoticed"
        );
    }
}

fn scale(v: &str, k: f64) -> String {
    if let Some(inner) = v.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
        let parts: Vec<String> = inner
            .split(',')
            .map(|x| format!("{}", x.trim().parse::<f64>().unwrap() * k))
            .collect();
        format!("[{}]", parts.join(", "))
    } else {
        format!("{}", v.parse::<f64>().unwrap() * k)
    }
}

/// A smooth (C-infinity) procedural density, so that the quadrature error
/// is not dominated by the kinks of trilinear interpolation at voxel faces
/// while the step is comparable to the voxel size.
const BLOBS: &str = "type = \"heterogeneous\"\n\
density = { type = \"blobs\", blobs = [ { center = [0.0, 0.0, 0.0], radius = 0.3, amplitude = 3.0 }, \
{ center = [0.2, 0.1, 0.1], radius = 0.15, amplitude = 2.0 } ] }\n\
bounds = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }\n\
sigma_a = 0.1\nsigma_s = 0.9\nphase = { type = \"hg\", g = 0.5 }\n";

/// The ray marcher's error against a much finer run shrinks at its rule's
/// order as the step halves.
#[test]
fn raymarch_converges_at_the_rules_order() {
    let text = format!(
        "{}\n",
        // Without the environment light: its fixed quadrature directions make
        // the in-scattered light jump where the floor's edge starts to block a
        // direction, which would add a first-order error term.
        scene(BLOBS, 1)
            .replace("[[lights]]\ntype = \"environment\"\nradiance = 0.2\n", "")
            .replace("[render]", "[render]\njitter = false")
            // No sub-steps of thick steps (raymarch.max_step_depth): they
            // would refine the coarse steps more than the fine ones.
            .replace("[camera]", "[raymarch]\nsubpixels = 1\nedge_levels = 0\nlight_points = 2\nlight_transmittance = \"exact\"\nmax_step_depth = 1e30\n[camera]")
    );
    for (rule, order) in [("left", 1.0f64), ("midpoint", 2.0), ("trapezoid", 2.0)] {
        let render = |step: f64| {
            let ov = Overrides {
                integrator: Some("raymarch".into()),
                raymarch_step: Some(step),
                raymarch_rule: Some(rule.into()),
                resolution: Some((4, 4)),
                ..Default::default()
            };
            common::render_str(&text, &ov).1.image
        };
        let fine = render(0.004);
        let steps = [0.2, 0.1, 0.05];
        let errs: Vec<f64> = steps
            .iter()
            .map(|&s| mean_abs_diff(&render(s), &fine))
            .collect();
        // Least-squares slope of log error against log step.
        let xs: Vec<f64> = steps.iter().map(|s| s.ln()).collect();
        let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
        let mx = xs.iter().sum::<f64>() / 3.0;
        let my = ys.iter().sum::<f64>() / 3.0;
        let slope = xs
            .iter()
            .zip(&ys)
            .map(|(x, y)| (x - mx) * (y - my))
            .sum::<f64>()
            / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
        eprintln!("raymarch {rule}: errors {errs:?}, fitted order {slope:.2}");
        assert!(
            (slope - order).abs() < 0.35,
            "{rule}: order {slope:.2}, expected {order}"
        );
    }
}
