//! The ray marcher at edges (hostile round 14b F1): a pixel straddling a
//! medium box's silhouette is the area average of its footprint, as Monte
//! Carlo with a box filter estimates it, and the marcher's error estimate
//! covers what its pixel integration misses there.
//!
//! The scene is built so that the edge pixels are known exactly: an
//! orthographic camera looks straight at an axis-aligned box of medium whose
//! silhouette edges fall at assorted fractions of a pixel, in front of a lit
//! diffuse wall; the fraction of each pixel the silhouette covers is computed
//! analytically.

mod common;

use voltrace::film::Image;
use voltrace::scene::Overrides;

/// Image size (square).
const N: u32 = 32;
/// Orthographic view width (scene units); the view is `[-1, 1]^2`.
const VIEW: f64 = 2.0;
/// The box's projected rectangle `x0, x1, y0, y1` (world units, y up).
const RECT: [f64; 4] = [-0.53, 0.44, -0.37, 0.59];

/// The scene with `[render]` keys `render` and `[raymarch]` keys `raymarch`.
fn scene(render: &str, raymarch: &str) -> String {
    let [x0, x1, y0, y1] = RECT;
    format!(
        r#"
[render]
width = {N}
height = {N}
{render}
[raymarch]
{raymarch}
[camera]
type = "orthographic"
from = [0.0, 0.0, 3.0]
at = [0.0, 0.0, 0.0]
width = {VIEW}
[materials.wall]
type = "diffuse"
albedo = 0.8
[media.m]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 2.0
phase = {{ type = "hg", g = 0.3 }}
[[meshes]]
shape = {{ type = "box", min = [{x0}, {y0}, -0.5], max = [{x1}, {y1}, 0.5] }}
material = "null"
interior = "m"
[[meshes]]
shape = {{ type = "quad", corner = [-3.0, -3.0, -1.0], u = [6.0, 0.0, 0.0], v = [0.0, 6.0, 0.0] }}
material = "wall"
[[lights]]
type = "directional"
direction = [0.35, -0.45, -1.0]
irradiance = 3.0
"#
    )
}

/// The fraction of pixel `(i, j)` (film coordinates, `y` down) inside the
/// box's projected rectangle.
fn coverage(i: u32, j: u32) -> f64 {
    let p = VIEW / N as f64;
    let (px0, px1) = (-1.0 + i as f64 * p, -1.0 + (i + 1) as f64 * p);
    let (py1, py0) = (1.0 - j as f64 * p, 1.0 - (j + 1) as f64 * p);
    let [x0, x1, y0, y1] = RECT;
    let ox = (px1.min(x1) - px0.max(x0)).max(0.0);
    let oy = (py1.min(y1) - py0.max(y0)).max(0.0);
    ox * oy / (p * p)
}

fn is_edge(i: u32, j: u32) -> bool {
    let c = coverage(i, j);
    c > 0.0 && c < 1.0
}

fn monte_carlo(spp: u32) -> Image {
    let text = scene(
        &format!("integrator = \"volpath\"\nmax_depth = 1\nspp = {spp}\nseed = 7"),
        "",
    );
    common::render_str(&text, &Overrides::default()).1.image
}

fn marcher(keys: &str) -> voltrace::render::RenderOutput {
    let text = scene("integrator = \"raymarch\"", keys);
    common::render_str(&text, &Overrides::default()).1
}

/// `(sum of differences, sum of MC variances of the mean, count, max |z|)`
/// over the pixels `pick` selects, channel 0 (the scene is grey).
fn agreement(rm: &Image, mc: &Image, pick: impl Fn(u32, u32) -> bool) -> (f64, f64, usize, f64) {
    let (mut d, mut v, mut n, mut zmax) = (0.0, 0.0, 0, 0.0f64);
    for j in 0..N {
        for i in 0..N {
            if !pick(i, j) {
                continue;
            }
            let k = (j * N + i) as usize;
            let diff = rm.mean[k][0] as f64 - mc.mean[k][0] as f64;
            let var = mc.variance[k][0] as f64;
            d += diff;
            v += var;
            n += 1;
            zmax = zmax.max(diff.abs() / var.sqrt());
        }
    }
    (d, v, n, zmax)
}

#[test]
fn the_coverage_matches_the_image() {
    // The analytic edge pixels are where the image has its silhouette: the
    // marcher's fully covered pixels differ from the bare wall's.
    let rm = marcher("").image;
    let wall = rm.mean[0][0];
    for j in 0..N {
        for i in 0..N {
            let inside = (rm.mean[(j * N + i) as usize][0] - wall).abs() > 1e-3 * wall;
            if coverage(i, j) == 1.0 {
                assert!(
                    inside,
                    "pixel ({i}, {j}) is covered but looks like the wall"
                );
            }
        }
    }
}

/// The sum over the pixels `pick` selects of the marcher's own error
/// estimate `|fine - coarse|` (channel 0), from its coarse companion.
fn estimated(text: &str, fine: &Image, pick: impl Fn(u32, u32) -> bool) -> f64 {
    let scene = common::scene_from_str(text, &Overrides::default());
    let (coarse, _) = voltrace::integrator::raymarch_error::companion(&scene, N, N);
    let mut sum = 0.0;
    for j in 0..N {
        for i in 0..N {
            let k = (j * N + i) as usize;
            if pick(i, j) {
                sum += (fine.mean[k][0] as f64 - coarse[k][0]).abs();
            }
        }
    }
    sum
}

/// The marcher at its default pixel settings against Monte Carlo single
/// scattering (4096 spp, fixed seed): over the silhouette pixels the summed
/// difference is within 4 standard errors of the Monte Carlo sum plus the
/// marcher's own estimated error there (its stated uncertainty); with more
/// edge levels its error is negligible and the plain 4-stderr test holds.
/// Before 2026-12-25 (hostile round 14b) the silhouette pixels were off by z = -28.6 (2 x 2 grid,
/// no refinement) with an estimate of 2e-6 of the image.
#[test]
fn silhouette_pixels_match_monte_carlo_single_scattering() {
    let mc = monte_carlo(4096);
    let keys = "step = 0.005";
    let rm = marcher(keys).image;
    let (de, ve, ne, ze) = agreement(&rm, &mc, is_edge);
    let (di, vi, ni, zi) = agreement(&rm, &mc, |i, j| coverage(i, j) == 1.0);
    let est = estimated(&scene("integrator = \"raymarch\"", keys), &rm, is_edge);
    eprintln!(
        "edge pixels: {ne}, summed difference {de:.3e}, MC stderr {:.3e}, marcher's estimate \
         {est:.3e}, z {:.2}, max |z| {ze:.2}",
        ve.sqrt(),
        de / ve.sqrt()
    );
    eprintln!(
        "covered pixels: {ni}, z {:.2}, max |z| {zi:.2}",
        di / vi.sqrt()
    );
    assert!(
        (di / vi.sqrt()).abs() <= 4.0,
        "covered pixels: z = {:.2}",
        di / vi.sqrt()
    );
    assert!(
        de.abs() <= 4.0 * ve.sqrt() + est,
        "edge pixels: |{de:.3e}| > 4 x {:.3e} + {est:.3e}",
        ve.sqrt()
    );
    let fine = marcher("step = 0.005\nedge_levels = 7\nerror_estimate = false").image;
    let (d7, v7, _, z7) = agreement(&fine, &mc, is_edge);
    eprintln!(
        "edge pixels at 7 levels: z {:.2}, max |z| {z7:.2}",
        d7 / v7.sqrt()
    );
    assert!(
        (d7 / v7.sqrt()).abs() <= 4.0,
        "7 levels: z = {:.2}",
        d7 / v7.sqrt()
    );
}

/// The marcher's error estimate covers its error at the silhouette pixels,
/// measured against a much finer pixel integration (a 16 x 16 grid refined
/// 6 levels at edges: 1024 rays per pixel side there against 32): summed over
/// the edge pixels, `measured <= estimate`. Before 2026-12-25 (round 14b) the estimate left
/// the sub-pixel grid out (both of its renders used the same one).
#[test]
fn the_estimate_covers_the_pixel_integration_error_at_silhouettes() {
    let keys = "step = 0.02";
    let text = scene("integrator = \"raymarch\"", keys);
    let rm = marcher(keys).image;
    let reference =
        marcher("step = 0.02\nsubpixels = 16\nedge_levels = 6\nerror_estimate = false").image;
    let mut measured = 0.0;
    for j in 0..N {
        for i in 0..N {
            let k = (j * N + i) as usize;
            if is_edge(i, j) {
                measured += (rm.mean[k][0] as f64 - reference.mean[k][0] as f64).abs();
            }
        }
    }
    let est = estimated(&text, &rm, is_edge);
    eprintln!("edge pixels: measured {measured:.3e}, estimated {est:.3e}");
    assert!(
        measured <= est,
        "measured {measured:.3e} > estimated {est:.3e}"
    );
}

#[test]
#[ignore = "diagnostics"]
fn diagnose_edges() {
    let mc = monte_carlo(4096);
    let a = marcher("step = 0.005\nerror_estimate = false").image;
    let b = marcher("step = 0.005\nedge_levels = 7\nerror_estimate = false").image;
    let c = marcher("step = 0.005\nsubpixels = 16\nedge_levels = 0\nerror_estimate = false").image;
    for j in 0..N {
        for i in 0..N {
            if !is_edge(i, j) {
                continue;
            }
            let k = (j * N + i) as usize;
            let se = (mc.variance[k][0] as f64).sqrt();
            eprintln!(
                "({i:2},{j:2}) cov {:.3} L4 {:.5} L7 {:.5} g16 {:.5} mc {:.5} +- {:.5} z4 {:.2} z7 {:.2}",
                coverage(i, j),
                a.mean[k][0],
                b.mean[k][0],
                c.mean[k][0],
                mc.mean[k][0],
                se,
                (a.mean[k][0] - mc.mean[k][0]) as f64 / se,
                (b.mean[k][0] - mc.mean[k][0]) as f64 / se
            );
        }
    }
    let (d, v, n, z) = agreement(&b, &mc, is_edge);
    eprintln!(
        "L7: mean diff {:.3e} z {:.2} max {z:.2}",
        d / n as f64,
        d / v.sqrt()
    );
}
