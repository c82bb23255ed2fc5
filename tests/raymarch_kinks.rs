//! The ray marcher at the kinks of a density (hostile round 16 F01): along a
//! ray, a trilinear grid is a cubic polynomial only inside one interpolation
//! cell (between the planes through voxel centres, plus the clamped half
//! cells at the faces), and a ramp is linear only between its clamp planes;
//! at those planes the density's derivative jumps. A step straddling such a
//! kink has an error of first order in the step, with a coefficient that
//! depends erratically on where the kink falls in the step, so the error
//! did not fall like `step^2`, and the error estimate (whose premise is that
//! halving the step at least halves the error) read 1.4 times too low.
//!
//! The marcher now cuts each medium segment at the kinks first
//! (`raymarch.align_kinks`, default true; also in marched shadow rays) and
//! the estimate's coarse companion marches unaligned at twice the step.
//! Each test fails with `align_kinks = false` (the old march): what it read
//! then is in its comment.
//!
//! The scenes are those of /tmp/h16/findings/F01: an orthographic camera
//! looks straight down (`-y`) through a slab `y` in `[0, 1]` of absorbing
//! (and, in some, emitting) medium at an emissive floor of radiance `c`, so
//! every pixel is `L = L_e (1 - T) + c T`, `T = exp(-sigma_a tau)`, with
//! `tau` the integral of the density across the slab, computed here by hand.

mod common;

use voltrace::render::RenderOutput;
use voltrace::scene::Overrides;

/// The floor's radiance.
const FLOOR: [f64; 3] = [0.3, 1.0, 2.0];

/// The F01 grid: 1 x 8 x 1 over `y` in `[0, 1]`.
const GRID: &str =
    "{ type = \"grid\", resolution = [1, 8, 1], data = [0.0, 0.0, 5.0, 0.0, 0.0, 20.0, 0.0, 0.0] }";

/// `tau` of [`GRID`] along a vertical ray: the interpolant is linear
/// between voxel centres and constant in the half cells at the faces, so
/// the integral over `[0, 1]` is the mean of the samples (each centre
/// carries half a cell on either side): `25 / 8`.
const GRID_TAU: f64 = 25.0 / 8.0;

/// A ramp whose clamp planes (`y = 0.333` and `y = 0.771`) lie inside the
/// slab, away from the step boundaries of a march from `y = 1` down.
const RAMP: &str = "{ type = \"ramp\", start = [0.0, 0.333, 0.0], end = [0.0, 0.771, 0.0], start_value = 1.0, end_value = 12.0 }";

/// `tau` of [`RAMP`] along a vertical ray: 1 below the start, the mean
/// value between the planes, 12 above the end.
const RAMP_TAU: f64 = 1.0 * 0.333 + 0.5 * (1.0 + 12.0) * (0.771 - 0.333) + 12.0 * (1.0 - 0.771);

/// The F01 scene with the density `density`, coefficients `sigma_a` and
/// emission `emission` (TOML values) and `[raymarch]` keys `keys`.
fn scene(density: &str, sigma_a: &str, emission: &str, keys: &str) -> String {
    format!(
        r#"
[render]
width = 4
height = 4
max_depth = 1
integrator = "raymarch"
[raymarch]
{keys}
[camera]
type = "orthographic"
from = [0.0, 3.0, 0.0]
at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
width = 2.0
[materials.floor]
type = "emissive"
radiance = [{}, {}, {}]
[media.g]
type = "heterogeneous"
density = {density}
bounds = {{ min = [-5.0, 0.0, -5.0], max = [5.0, 1.0, 5.0] }}
sigma_a = {sigma_a}
sigma_s = 0.0
emission = {emission}
[[meshes]]
shape = {{ type = "box", min = [-5.0, 0.0, -5.0], max = [5.0, 1.0, 5.0] }}
material = "null"
interior = "g"
[[meshes]]
shape = {{ type = "quad", corner = [-4.0, -1.0, -4.0], u = [0.0, 0.0, 8.0], v = [8.0, 0.0, 0.0] }}
material = "floor"
"#,
        FLOOR[0], FLOOR[1], FLOOR[2]
    )
}

/// The exact pixel value per channel: `L_e (1 - T) + c T`.
fn truth(tau: f64, sigma_a: [f64; 3], emission: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| {
        let t = (-sigma_a[k] * tau).exp();
        emission[k] * (1.0 - t) + FLOOR[k] * t
    })
}

fn render(text: &str) -> RenderOutput {
    common::render_str(text, &Overrides::default()).1
}

/// The true error of `out` in the two metrics of the estimate
/// (`raymarch_error` module docs): `sum |fine - truth| / sum |fine|` over
/// pixels and channels, and the largest `|fine - truth| / max(|fine|,
/// image mean)`; and the largest relative error of a pixel channel.
fn true_error(out: &RenderOutput, t: [f64; 3]) -> (f64, f64, f64) {
    let img = &out.image;
    let n = img.mean.len() as f64 * 3.0;
    let mean = img.mean.iter().flatten().map(|&v| v as f64).sum::<f64>() / n;
    let (mut diff, mut abs, mut max, mut rel) = (0.0, 0.0, 0.0f64, 0.0f64);
    for p in &img.mean {
        for k in 0..3 {
            let v = p[k] as f64;
            diff += (v - t[k]).abs();
            abs += v.abs();
            max = max.max((v - t[k]).abs() / v.abs().max(mean));
            rel = rel.max((v / t[k] - 1.0).abs());
        }
    }
    (diff / abs, max, rel)
}

/// The per-channel relative error of the image's mean pixel.
fn channel_errors(out: &RenderOutput, t: [f64; 3]) -> [f64; 3] {
    let n = out.image.mean.len() as f64;
    std::array::from_fn(|k| {
        let m = out.image.mean.iter().map(|p| p[k] as f64).sum::<f64>() / n;
        m / t[k] - 1.0
    })
}

/// An aligned march of an absorbing medium whose density is piecewise
/// linear along the rays is exact to rounding, and the estimate covers the
/// true error, at the default settings, for the three F01 scenes and a
/// ramp.
///
/// Why exact: the camera transmittance is `exp(-sum sigma_t(mid) h)` over
/// the (sub-)steps, and the midpoint rule integrates a linear function
/// exactly; with every step inside one linear piece (a grid's interpolation
/// cell is linear along these rays: the grid has one sample in x and z),
/// the only error is rounding. A bound: the sample points are `f32`, half an
/// ulp (`3e-8`) from the exact point in `y` (in `[0, 1]`), twice (world and
/// local), moving the density by at most its slope (`20 / 0.125 = 160` per
/// unit) times `6e-8`, `1e-5`; the trilinear lookup in `f32` adds a few ulps
/// of 20, `2.4e-6`. So `|d tau| <= 1.3e-5` per unit density over the unit
/// path, `|dT / T| <= sigma_a 1.3e-5`, at most 1.3e-5 for `sigma_a <= 1`,
/// plus the `f32` of the output: asserted `<= 2e-5`.
///
/// Before (unaligned steps of 0.02): grey read +3.25e-3 with an estimate of
/// 2.31e-3 (mean and max); noem 3.51e-3 / 4.09e-3 (true mean / max metric)
/// against an estimate of 2.51e-3 / 2.93e-3; ea 8.81e-4 / 1.62e-3 against
/// 6.85e-4 / 1.15e-3; the ramp 1.47e-3 / 1.84e-3 against 1.07e-3 / 1.34e-3
/// (read with `align_kinks = false`, which is the old march).
#[test]
fn aligned_march_is_exact_for_piecewise_linear_absorption_and_the_estimate_covers_it() {
    // (name, density, tau, sigma_a, emission, exact).
    type Case<'a> = (&'a str, &'a str, f64, [f64; 3], [f64; 3], bool);
    let cases: [Case; 4] = [
        ("grey", GRID, GRID_TAU, [0.3; 3], [0.0; 3], true),
        ("noem", GRID, GRID_TAU, [0.1, 0.3, 1.0], [0.0; 3], true),
        (
            "ea",
            GRID,
            GRID_TAU,
            [0.1, 0.3, 1.0],
            [2.0, 0.5, 1.0],
            false,
        ),
        ("ramp", RAMP, RAMP_TAU, [0.05, 0.15, 0.4], [0.0; 3], true),
    ];
    let v = |a: [f64; 3]| format!("[{}, {}, {}]", a[0], a[1], a[2]);
    let mut failures = Vec::new();
    for (name, density, tau, sigma_a, emission, exact) in cases {
        let out = render(&scene(density, &v(sigma_a), &v(emission), ""));
        let t = truth(tau, sigma_a, emission);
        let (mean, max, rel) = true_error(&out, t);
        let est = out.raymarch_error.expect("estimate");
        eprintln!(
            "{name}: true mean {mean:.3e} max {max:.3e} (largest relative {rel:.3e}); \
             estimate mean {:.3e} max {:.3e}",
            est.mean_relative, est.max_relative
        );
        if exact && rel > 2e-5 {
            failures.push(format!("{name}: relative error {rel:.3e} > 2e-5"));
        }
        if mean > est.mean_relative || max > est.max_relative {
            failures.push(format!(
                "{name}: true error mean {mean:.3e} / max {max:.3e} above the estimate {:.3e} / {:.3e}",
                est.mean_relative, est.max_relative
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The steps of the F01 ladder.
const LADDER: [f32; 3] = [0.04, 0.02, 0.01];

/// With emission the integrand `T(t) sigma_a(t) L_e` is not linear, and the
/// aligned march converges at the midpoint rule's order: on each piece the
/// integrand is smooth (the exponential of a quadratic times a linear
/// function), so the error is `C h^2 (1 + O(h))` in the step `h` actually
/// taken, and dividing `h` by `r` divides the error by `r^2` up to the
/// higher-order term. A piece of length `p` gets `ceil(p / step)` equal
/// steps: the grid's cells with a non-zero integrand are 0.125 long, so the
/// steps taken are 0.125 / 4, / 7, / 13, `r` = 1.75 and 1.86, `r^2` = 3.06
/// and 3.45; asserted: the error falls by at least `0.75 r^2` (2.3, 2.6)
/// in every channel ([`ladder`]). `max_step_depth = 1` keeps the sub-steps
/// out (the thickest step is `20 x 1.0 x 0.04 = 0.8` deep): they would make
/// the steps unequal and `r` depend on where they fall. The errors stay far
/// above rounding (the smallest, red at 0.01, is 4.6e-6; rounding, from
/// the test above, about 1e-7 here).
///
/// Before (unaligned, the same steps and `max_step_depth`) ea's red channel
/// read -3.11e-3, -1.80e-3, +5.49e-4 and green +1.16e-3, +8.06e-4,
/// -3.12e-4 (ratios 1.73 and 1.44 at the first halving; F01 had -3.65e-3,
/// -1.78e-3, +6.9e-5 for red at the default `max_step_depth`): a kink's
/// error is first order in the step, with a sign and size that depend on
/// where the kink falls.
#[test]
fn aligned_march_converges_at_second_order_with_emission() {
    ladder(
        "grid",
        GRID,
        GRID_TAU,
        [0.1, 0.3, 1.0],
        [2.0, 0.5, 1.0],
        &LADDER,
    );
}

/// The same on the ramp: its pieces along the ray are 0.229 (density 12),
/// 0.438 (the ramp) and 0.333 (density 1) long; the steps `0.229 / (3, 6,
/// 12)` (a little longer, so that rounding cannot add a step) cut the first
/// into 3, 6 and 12; the others get `ceil(len / step)` steps, and the ratio
/// asserted is `0.75 r^2` for the piece whose `r` is smallest ([`ladder`]).
///
/// Before (unaligned) the ramp's channels read -4.34e-4, -2.38e-5, -3.42e-3
/// at the first step, +3.89e-5, -8.58e-5, -9.84e-4 at the second (green
/// rose 3.6 times as the step halved).
#[test]
fn aligned_march_converges_at_second_order_on_a_clamped_ramp() {
    let steps = [0.229 / 3.0 + 1e-4, 0.229 / 6.0 + 1e-4, 0.229 / 12.0 + 1e-4];
    ladder(
        "ramp",
        RAMP,
        RAMP_TAU,
        [0.05, 0.15, 0.4],
        [2.0, 0.5, 1.0],
        &steps,
    );
}

/// Renders the emitting scene with `density` at each of `steps` (aligned,
/// `max_step_depth = 1`, no estimate) and asserts that each halving
/// divides every channel's error by at least 3/4 of the square of the
/// smallest ratio of the actual steps of its pieces.
fn ladder(
    name: &str,
    density: &str,
    tau: f64,
    sigma_a: [f64; 3],
    emission: [f64; 3],
    steps: &[f32],
) {
    let v = |a: [f64; 3]| format!("[{}, {}, {}]", a[0], a[1], a[2]);
    let t = truth(tau, sigma_a, emission);
    let errors: Vec<[f64; 3]> = steps
        .iter()
        .map(|s| {
            let keys = format!("step = {s}\nmax_step_depth = 1.0\nerror_estimate = false");
            channel_errors(
                &render(&scene(density, &v(sigma_a), &v(emission), &keys)),
                t,
            )
        })
        .collect();
    let shown: Vec<String> = errors
        .iter()
        .map(|e| format!("[{:+.3e}, {:+.3e}, {:+.3e}]", e[0], e[1], e[2]))
        .collect();
    eprintln!("{name}: steps {steps:?}, channel errors {shown:?}");
    let pieces = pieces_of(density);
    let mut failures = Vec::new();
    for i in 0..steps.len() - 1 {
        // The actual step of a piece of length `p` at step `s`.
        let h = |p: f64, s: f32| p / (p / s as f64).ceil();
        let ratio = pieces
            .iter()
            .map(|&p| h(p, steps[i]) / h(p, steps[i + 1]))
            .fold(f64::INFINITY, f64::min);
        let want = 0.75 * ratio * ratio;
        for (k, (e0, e1)) in errors[i].iter().zip(&errors[i + 1]).enumerate() {
            let r = e0.abs() / e1.abs();
            // NaN-safe: a NaN ratio fails too.
            if r.is_nan() || r < want {
                failures.push(format!(
                    "{name} channel {k}: step {} -> {}: error {:.3e} -> {:.3e}, ratio {r:.2} < {want:.2}",
                    steps[i],
                    steps[i + 1],
                    e0,
                    e1
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The lengths of the pieces of a vertical ray through the slab between the
/// kinks of [`GRID`] and [`RAMP`] where the integrand is not zero (the
/// grid's half cells and its cells between two zero samples have no
/// absorption, hence no emission and no change of `T`: no error).
fn pieces_of(density: &str) -> Vec<f64> {
    if density == GRID {
        // The cells between the centres 1..=2, 2..=3, 4..=5, 5..=6.
        vec![0.125]
    } else {
        vec![1.0 - 0.771, 0.771 - 0.333, 0.333]
    }
}

/// Voxels smaller than the step (a 1 x 64 x 1 grid, cells 1/64 = 0.0156
/// long, default step 0.02): every piece is one step. The estimate must
/// still see an error (its companion, unaligned at twice the step, differs
/// from the fine render) and cover the true one; and the aligned march's
/// error, second order in the cells' length, must be far below the
/// unaligned one's, which has a first-order term at each of the 63 kinks:
/// asserted 10 times below (measured: 9.1e-5 against 1.9e-2, 210 times).
/// With emission, so that the fine render is not exact. `tau` is the mean
/// of the samples (as for [`GRID`]).
///
/// Before (`align_kinks = false` in both renders) the two errors were the
/// same; the unaligned march at 0.02 read a true error of 1.92e-2 (mean) /
/// 3.62e-2 (max), with an estimate of 1.15e-1 / 1.85e-1.
#[test]
fn voxels_smaller_than_the_step_keep_an_honest_estimate() {
    let data: Vec<f64> = (0..64).map(|j| ((j * 7) % 5) as f64 * 2.0).collect();
    let tau = data.iter().sum::<f64>() / 64.0;
    let list = data
        .iter()
        .map(|d| format!("{d:.1}"))
        .collect::<Vec<_>>()
        .join(", ");
    let density = format!("{{ type = \"grid\", resolution = [1, 64, 1], data = [{list}] }}");
    let (sigma_a, emission) = ([0.1, 0.3, 1.0], [2.0, 0.5, 1.0]);
    let v = |a: [f64; 3]| format!("[{}, {}, {}]", a[0], a[1], a[2]);
    let t = truth(tau, sigma_a, emission);
    let out = render(&scene(&density, &v(sigma_a), &v(emission), ""));
    let (mean, max, _) = true_error(&out, t);
    let unaligned = render(&scene(
        &density,
        &v(sigma_a),
        &v(emission),
        "align_kinks = false\nerror_estimate = false",
    ));
    let (mean_u, _, _) = true_error(&unaligned, t);
    let est = out.raymarch_error.expect("estimate");
    eprintln!(
        "64 voxels: true mean {mean:.3e} max {max:.3e}; estimate mean {:.3e} max {:.3e}; \
         unaligned true mean {mean_u:.3e}",
        est.mean_relative, est.max_relative
    );
    assert!(
        est.mean_relative > 0.0,
        "the companion reads the same image"
    );
    assert!(
        mean <= est.mean_relative && max <= est.max_relative,
        "true error mean {mean:.3e} / max {max:.3e} above the estimate {:.3e} / {:.3e}",
        est.mean_relative,
        est.max_relative
    );
    assert!(
        mean <= 0.1 * mean_u,
        "aligned error {mean:.3e} not 10 times below the unaligned {mean_u:.3e}"
    );
}

/// The marched shadow-ray transmittance (`light_transmittance = "march"`)
/// is cut at the kinks too: the floor made diffuse (albedo 0.5) under a
/// directional light straight down (irradiance 3) reads `0.5 / pi x 3 x
/// T^2`, the camera ray and the shadow ray crossing the same slab; with
/// absorption only both marches are exact to rounding (the first test's
/// bound, twice: asserted `<= 4e-5`).
///
/// Before (`align_kinks = false`): relative error +1.75e-3, the camera
/// ray's +3.25e-3 and the shadow ray's, whose unaligned steps start at the
/// other face and so straddle the kinks elsewhere, about -1.5e-3.
#[test]
fn marched_shadow_rays_are_cut_at_the_kinks() {
    let text = scene(GRID, "0.3", "0.0", "light_transmittance = \"march\"").replace(
        "type = \"emissive\"\nradiance = [0.3, 1, 2]",
        "type = \"diffuse\"\nalbedo = 0.5",
    ) + "[[lights]]\ntype = \"directional\"\ndirection = [0.0, -1.0, 0.0]\nirradiance = 3.0\n";
    assert!(text.contains("albedo = 0.5"), "{text}");
    let out = render(&text);
    let t = (-0.3 * GRID_TAU).exp();
    let want = 0.5 / std::f64::consts::PI * 3.0 * t * t;
    let rel = channel_errors(&out, [want; 3]);
    eprintln!("marched shadow rays: relative errors {rel:?}");
    assert!(
        rel.iter().all(|e| e.abs() <= 4e-5),
        "relative errors {rel:?} above 4e-5"
    );
}

/// In an optically thick medium the error is the rule's on the sub-steps of
/// `max_step_depth` (0.1 here: `1 - h e^(-h/2) / (1 - e^(-h)) = 4.17e-4` for
/// the midpoint rule), second order in their depth; sub-steps are chosen
/// within a factor 2 of the longest allowed, so a companion with twice the
/// depth could take sub-steps as thin as the image's, and the estimate read
/// 0.22 of the error at `sigma_a = 1e4` (hostile round 18 F02; 0.55 at 3e4,
/// 0.96 at 3e3). With four times the depth its sub-steps are at least twice
/// as thick, so its error at least 4 times the image's and `|fine - coarse|
/// >= 3 x` the error. The camera sits inside the F01 grid, looking down
/// through emission of 2 per unit `sigma_a` into an opaque depth: `L = 2`.
#[test]
fn the_estimate_covers_thick_sub_steps() {
    for sigma_a in ["3000.0", "10000.0", "30000.0"] {
        let text = scene(GRID, sigma_a, "2.0", "step = 0.05\nmax_steps = 1000000")
            .replace("from = [0.0, 3.0, 0.0]", "from = [0.0, 0.6, 0.0]")
            .replace("width = 2.0\n", "width = 2.0\nmedium = \"g\"\n");
        assert!(text.contains("medium = \"g\""), "{text}");
        let out = render(&text);
        let (mean, max, _) = true_error(&out, [2.0; 3]);
        let est = out.raymarch_error.expect("an estimate");
        eprintln!(
            "sigma_a {sigma_a}: true {mean:.3e} / {max:.3e}, estimate {:.3e} / {:.3e}",
            est.mean_relative, est.max_relative
        );
        assert!(mean > 1e-4, "the sub-step error is there: {mean:.3e}");
        assert!(
            est.mean_relative >= mean && est.max_relative >= max,
            "sigma_a {sigma_a}: estimate {:.3e} / {:.3e} below the error {mean:.3e} / {max:.3e}",
            est.mean_relative,
            est.max_relative
        );
    }
}
