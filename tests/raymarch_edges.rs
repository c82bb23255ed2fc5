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
    scene_with(render, raymarch, RECT)
}

/// [`scene`] with the box's projected rectangle `rect` (as [`RECT`]).
fn scene_with(render: &str, raymarch: &str, rect: [f64; 4]) -> String {
    let [x0, x1, y0, y1] = rect;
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
    coverage_of(RECT, i, j)
}

/// [`coverage`] of the rectangle `rect`.
fn coverage_of(rect: [f64; 4], i: u32, j: u32) -> f64 {
    let p = VIEW / N as f64;
    let (px0, px1) = (-1.0 + i as f64 * p, -1.0 + (i + 1) as f64 * p);
    let (py1, py0) = (1.0 - j as f64 * p, 1.0 - (j + 1) as f64 * p);
    let [x0, x1, y0, y1] = rect;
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
    marcher_in(RECT, keys)
}

/// [`marcher`] with the box's projected rectangle `rect`.
fn marcher_in(rect: [f64; 4], keys: &str) -> voltrace::render::RenderOutput {
    let text = scene_with("integrator = \"raymarch\"", keys, rect);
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
/// The sum over the pixels `pick` selects of `|fine - reference|`
/// (channel 0): the measured counterpart of [`estimated`].
fn measured(fine: &Image, reference: &Image, pick: impl Fn(u32, u32) -> bool) -> f64 {
    let mut sum = 0.0;
    for j in 0..N {
        for i in 0..N {
            let k = (j * N + i) as usize;
            if pick(i, j) {
                sum += (fine.mean[k][0] as f64 - reference.mean[k][0] as f64).abs();
            }
        }
    }
    sum
}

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
    let measured = measured(&rm, &reference, is_edge);
    let est = estimated(&text, &rm, is_edge);
    eprintln!("edge pixels: measured {measured:.3e}, estimated {est:.3e}");
    assert!(
        measured <= est,
        "measured {measured:.3e} > estimated {est:.3e}"
    );
}

/// Hostile round 15 F04: along an edge parallel to the leaf grid every leaf
/// the edge crosses is valued at one point, so a rule puts the edge at the
/// nearest boundary of its leaves; where that is a boundary of the coarse
/// companion's leaves too, both read the same and the estimate was 0
/// however large the error. Here every silhouette edge lies `p / 100` inside
/// a boundary of the companion's leaves (`p / 16`: one sub-pixel, 4 levels;
/// the image's are `p / 32`: 2 x 2 sub-pixels, 4 levels; `p` the pixel), so
/// both rules round it away: each edge pixel is off by 1% of the contrast
/// across the edge. The companion now values such leaves at hashed points
/// (`offset_edge_leaves`), whose expected reading is the leaf's coverage, so
/// the estimate summed over the edge pixels is in expectation at least the
/// error there (`E |f - c| >= |f - E c|`, `E c` the leaf's coverage), with
/// equality in this worst case: each edge leaf of the companion reads the
/// far side with probability `q = d / (p / 16) = 0.16`, and over the `M ~
/// 900` such leaves along the edges the sum's relative spread is `sqrt((1 -
/// q) / (q M)) ~ 0.076`, so the estimate must reach `1 - 4 x 0.076 ~ 0.7`
/// of the measured error. The reference (16 x 16 sub-pixels, 6 levels:
/// leaves of `p / 1024`) rounds the edges by at most 0.02% of the contrast.
/// Before the fix: measured 2.149e-1, estimated 2.3e-3.
#[test]
fn the_estimate_sees_edges_on_the_companions_leaf_boundaries() {
    let p = VIEW / N as f64;
    let d = p / 100.0;
    let leaf = p / 16.0;
    let rect = [
        -1.0 + 8.0 * p + 5.0 * leaf + d,
        -1.0 + 22.0 * p + 11.0 * leaf - d,
        -1.0 + 9.0 * p + 3.0 * leaf + d,
        -1.0 + 24.0 * p + 13.0 * leaf - d,
    ];
    let edge = |i: u32, j: u32| {
        let c = coverage_of(rect, i, j);
        c > 0.0 && c < 1.0
    };
    let keys = "step = 0.02";
    let text = scene_with("integrator = \"raymarch\"", keys, rect);
    let rm = marcher_in(rect, keys).image;
    let reference = marcher_in(
        rect,
        "step = 0.02\nsubpixels = 16\nedge_levels = 6\nerror_estimate = false",
    )
    .image;
    let measured = measured(&rm, &reference, edge);
    let est = estimated(&text, &rm, edge);
    eprintln!("edges on leaf boundaries: measured {measured:.3e}, estimated {est:.3e}");
    assert!(
        est >= 0.7 * measured,
        "estimated {est:.3e} < 0.7 x measured {measured:.3e}"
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

// ---------------------------------------------------------------------------
// Depth jumps inside one mesh (hostile round 15 F01): the refinement saw a
// jump between meshes (the signature's path) but not one within a mesh (a
// step between parallel faces, one smooth object in front of another in the
// same OBJ), so the image depended on how the geometry was split into files.

/// Writes `objs` (file name, OBJ text) into a fresh scratch folder `dir`
/// and returns the paths, in order.
fn write_objs(dir: &str, objs: &[(&str, String)]) -> Vec<String> {
    let d = common::tmp_dir(dir);
    objs.iter()
        .map(|(name, text)| {
            let p = d.join(name);
            std::fs::write(&p, text).expect("write obj");
            p.to_string_lossy().into_owned()
        })
        .collect()
}

/// The quads of the step, scaled by `s`: the lower `z = 0` over `[-2, 2]^2`,
/// the upper `z = 1` over `[-2, 0.013] x [-2, 2]` (its edge inside pixel 8 of
/// the 16 x 4 view below), OBJ vertex and face lines (the upper's vertices
/// numbered from `upper_first`).
fn step_quads(s: f64, upper_first: usize) -> (String, String) {
    let lower = [
        [-2.0, -2.0, 0.0],
        [2.0, -2.0, 0.0],
        [2.0, 2.0, 0.0],
        [-2.0, 2.0, 0.0],
    ];
    let upper = [
        [-2.0, -2.0, 1.0],
        [0.013, -2.0, 1.0],
        [0.013, 2.0, 1.0],
        [-2.0, 2.0, 1.0],
    ];
    let quad = |q: [[f64; 3]; 4], k: usize| {
        let mut t = String::new();
        for v in q {
            t += &format!("v {} {} {}\n", v[0] * s, v[1] * s, v[2] * s);
        }
        t += &format!("f {} {} {}\nf {} {} {}\n", k, k + 1, k + 2, k, k + 2, k + 3);
        t
    };
    (quad(lower, 1), quad(upper, upper_first))
}

/// The step scene at scale `s` with meshes `files`: an orthographic camera
/// looking down at the step, a point light beside it (its intensity scaled
/// by `s^2`, so the image does not depend on `s`), `render` keys added.
fn step_scene(s: f64, files: &[String], render: &str) -> String {
    let mut t = format!(
        r#"
[render]
width = 16
height = 4
{render}
[raymarch]
step = {step}
[camera]
type = "orthographic"
from = [0.0, 0.0, {from}]
at = [0.0, 0.0, 0.0]
width = {s}
[materials.white]
type = "diffuse"
albedo = 0.8
[[lights]]
type = "point"
position = [{lx}, 0.0, {lz}]
intensity = {i}
"#,
        step = 0.02 * s,
        from = 5.0 * s,
        lx = 2.0 * s,
        lz = 3.0 * s,
        i = 10.0 * s * s,
    );
    for f in files {
        t += &format!("[[meshes]]\nfile = \"{f}\"\nmaterial = \"white\"\n");
    }
    t
}

/// The step in one OBJ and in two at scale `s`.
fn step_files(s: f64, dir: &str) -> (Vec<String>, Vec<String>) {
    let (lower, upper) = step_quads(s, 5);
    let one = write_objs(&format!("{dir}_one"), &[("step.obj", lower + &upper)]);
    let (lower, upper) = step_quads(s, 1);
    let two = write_objs(
        &format!("{dir}_two"),
        &[("lower.obj", lower), ("upper.obj", upper)],
    );
    (one, two)
}

/// Largest difference between two images' pixels (all channels), relative
/// to the brightest pixel of `a`.
fn max_relative_difference(a: &Image, b: &Image) -> f64 {
    let peak = a
        .mean
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f32, |m, v| m.max(*v)) as f64;
    let diff = a
        .mean
        .iter()
        .zip(&b.mean)
        .flat_map(|(p, q)| p.iter().zip(q).map(|(x, y)| (x - y).abs() as f64))
        .fold(0.0, f64::max);
    diff / peak
}

/// `|march - mc| <= 4 se + |march - coarse|` at pixel `(x, y)`, channel 0,
/// the coarse companion's value from the marcher's own error estimate.
fn assert_matches_mc(text_rm: &str, rm: &Image, mc: &Image, w: u32, h: u32, x: u32, y: u32) {
    let scene = common::scene_from_str(text_rm, &Overrides::default());
    let (coarse, _) = voltrace::integrator::raymarch_error::companion(&scene, w, h);
    let k = (y * w + x) as usize;
    let (m, c) = (rm.mean[k][0] as f64, mc.mean[k][0] as f64);
    let se = (mc.variance[k][0] as f64).sqrt();
    let est = (m - coarse[k][0]).abs();
    eprintln!("pixel ({x}, {y}): march {m:.5}, MC {c:.5} +- {se:.5}, estimate {est:.2e}");
    assert!(
        (m - c).abs() <= 4.0 * se + est,
        "pixel ({x}, {y}): march {m:.5}, MC {c:.5} +- {se:.5} (z = {:.1}), estimate {est:.2e}",
        (m - c) / se
    );
}

/// The step between two parallel faces of one mesh is refined like the
/// same faces as two meshes: the edge pixel (8, 1) matches Monte Carlo
/// single scattering, and the images agree. Before the fix the one-mesh
/// pixel read 0.16532 (no refinement: the 2 x 2 grid) against 0.17904 (two
/// meshes) and MC 0.1787 +- 0.0004 (z = -34; the finding's 8 levels gave
/// the same 0.16532).
#[test]
fn a_step_inside_one_mesh_is_refined_as_between_two_meshes() {
    let (one, two) = step_files(1.0, "step");
    let march = "integrator = \"raymarch\"";
    let a = common::render_str(&step_scene(1.0, &one, march), &Overrides::default()).1;
    let b = common::render_str(&step_scene(1.0, &two, march), &Overrides::default()).1;
    let mc_keys = "integrator = \"volpath\"\nmax_depth = 1\nspp = 4096\nseed = 11";
    let mc = common::render_str(&step_scene(1.0, &two, mc_keys), &Overrides::default()).1;
    let text = step_scene(1.0, &one, march);
    assert_matches_mc(&text, &a.image, &mc.image, 16, 4, 8, 1);
    let d = max_relative_difference(&b.image, &a.image);
    eprintln!("one mesh against two: max relative difference {d:.2e}");
    assert!(d <= 1e-5, "one mesh against two: {d:.2e}");
}

/// The refinement's continuity test has no absolute tolerance: the
/// one-mesh step scaled by 1e-4 and 1e4 (the light's intensity by the square)
/// gives the image of the two-mesh step at scale 1.
#[test]
fn the_step_is_refined_at_any_scale() {
    let (_, two) = step_files(1.0, "scale_ref");
    let march = "integrator = \"raymarch\"";
    let reference = common::render_str(&step_scene(1.0, &two, march), &Overrides::default()).1;
    for s in [1e-4, 1e4] {
        let (one, _) = step_files(s, &format!("scale_{s}"));
        let out = common::render_str(&step_scene(s, &one, march), &Overrides::default()).1;
        let d = max_relative_difference(&reference.image, &out.image);
        eprintln!("scale {s:e}: max relative difference {d:.2e}");
        assert!(d <= 1e-4, "scale {s:e}: {d:.2e}");
    }
}

/// OBJ text of a UV sphere with vertex normals (smooth-shaded), `rings`
/// rings and `2 rings` segments, vertex indices from `first`; returns the
/// text and the vertex count.
fn smooth_sphere(c: [f64; 3], r: f64, rings: usize, first: usize) -> (String, usize) {
    let segs = 2 * rings;
    let mut t = String::new();
    let mut n = 0;
    let mut vertex = |t: &mut String, d: [f64; 3]| {
        *t += &format!(
            "v {} {} {}\nvn {} {} {}\n",
            c[0] + r * d[0],
            c[1] + r * d[1],
            c[2] + r * d[2],
            d[0],
            d[1],
            d[2]
        );
        n += 1;
    };
    vertex(&mut t, [0.0, 0.0, 1.0]);
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = std::f64::consts::TAU * j as f64 / segs as f64;
            vertex(&mut t, [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
        }
    }
    vertex(&mut t, [0.0, 0.0, -1.0]);
    let ring = |i: usize, j: usize| first + 1 + (i - 1) * segs + j % segs;
    let (top, bottom) = (first, first + n - 1);
    let mut f = |a: usize, b: usize, c: usize| t += &format!("f {a}//{a} {b}//{b} {c}//{c}\n");
    for j in 0..segs {
        f(top, ring(1, j), ring(1, j + 1));
        for i in 1..rings - 1 {
            f(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
            f(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
        }
        f(ring(rings - 1, j), bottom, ring(rings - 1, j + 1));
    }
    (t, n)
}

/// Two smooth-shaded spheres, the nearer one's silhouette over the farther
/// one, in `files`, seen by an orthographic camera (16 x 4, view width 1.2).
fn spheres_scene(files: &[String], render: &str) -> String {
    let mut t = format!(
        r#"
[render]
width = 16
height = 4
{render}
[camera]
type = "orthographic"
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
width = 1.2
[materials.white]
type = "diffuse"
albedo = 0.8
[[lights]]
type = "point"
position = [3.0, 0.5, 4.0]
intensity = 20.0
"#
    );
    for f in files {
        t += &format!("[[meshes]]\nfile = \"{f}\"\nmaterial = \"white\"\n");
    }
    t
}

/// One smooth sphere in front of another in the same OBJ is refined at the
/// nearer one's silhouette as when they are two OBJs: the silhouette pixels
/// match Monte Carlo single scattering, and the images agree. Before the fix
/// the one-OBJ image missed the silhouette over the farther sphere.
#[test]
fn smooth_spheres_in_one_mesh_are_refined_at_their_silhouettes() {
    let (near, far) = (([-0.2, 0.0, 1.0], 0.33), ([0.25, 0.0, 0.0], 0.5));
    let (a, na) = smooth_sphere(near.0, near.1, 24, 1);
    let (b, _) = smooth_sphere(far.0, far.1, 24, 1 + na);
    let one = write_objs("spheres_one", &[("both.obj", a.clone() + &b)]);
    let (b1, _) = smooth_sphere(far.0, far.1, 24, 1);
    let two = write_objs("spheres_two", &[("near.obj", a), ("far.obj", b1)]);
    let march = "integrator = \"raymarch\"";
    let ra = common::render_str(&spheres_scene(&one, march), &Overrides::default()).1;
    let rb = common::render_str(&spheres_scene(&two, march), &Overrides::default()).1;
    let mc_keys = "integrator = \"volpath\"\nmax_depth = 1\nspp = 4096\nseed = 13";
    let mc = common::render_str(&spheres_scene(&two, mc_keys), &Overrides::default()).1;
    // The near sphere's right silhouette, x = 0.13 (pixel 9 of 16 across
    // [-0.6, 0.6], at 0.73 of its width), over the far sphere, in both
    // middle rows.
    let text = spheres_scene(&one, march);
    for y in [1, 2] {
        assert_matches_mc(&text, &ra.image, &mc.image, 16, 4, 9, y);
    }
    let d = max_relative_difference(&rb.image, &ra.image);
    eprintln!("one mesh against two: max relative difference {d:.2e}");
    assert!(d <= 1e-5, "one mesh against two: {d:.2e}");
}

/// The continuity test does not refine a tessellated plane at its interior
/// triangle edges: a plane of 16 x 16 quads (512 triangles, one mesh) costs
/// the rays of the same plane as one quad, and gives its image.
#[test]
fn a_tessellated_plane_is_not_refined_inside() {
    let n = 16;
    let mut grid = String::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, z) = (
                -2.0 + 4.0 * i as f64 / n as f64,
                -2.0 + 4.0 * j as f64 / n as f64,
            );
            grid += &format!("v {x} -0.5 {z}\n");
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let (b, c, d) = (a + 1, a + n + 2, a + n + 1);
            grid += &format!("f {a} {d} {c}\nf {a} {c} {b}\n");
        }
    }
    let quad = "v -2 -0.5 -2\nv 2 -0.5 -2\nv 2 -0.5 2\nv -2 -0.5 2\nf 1 4 3\nf 1 3 2\n".to_string();
    let files = write_objs("plane", &[("grid.obj", grid), ("quad.obj", quad)]);
    let scene = |f: &str| {
        format!(
            r#"
[render]
width = 16
height = 16
integrator = "raymarch"
[raymarch]
error_estimate = false
[camera]
from = [0.0, 0.6, 3.0]
at = [0.0, -0.5, 0.0]
fov = 40.0
[materials.white]
type = "diffuse"
albedo = 0.7
[[lights]]
type = "point"
position = [1.5, 2.0, 2.0]
intensity = 10.0
[[meshes]]
file = "{f}"
material = "white"
"#
        )
    };
    let g = common::render_str(&scene(&files[0]), &Overrides::default()).1;
    let q = common::render_str(&scene(&files[1]), &Overrides::default()).1;
    let d = max_relative_difference(&q.image, &g.image);
    eprintln!(
        "rays: grid {}, quad {}; max relative difference {d:.2e}",
        g.counters.rays, q.counters.rays
    );
    assert_eq!(g.counters.rays, q.counters.rays, "the grid was refined");
    assert!(d <= 1e-5, "grid against quad: {d:.2e}");
}
