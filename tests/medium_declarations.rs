//! Contradictory medium declarations (found by hostile testing,
//! 2026-12-22). A medium interface declares the medium on each side; a ray
//! that reaches one while in another medium means the scene contradicts
//! itself, and its image is wrong where such rays go. Two media boxes
//! sharing a face (the scene format gives an interface one `exterior`, so
//! the shared face cannot say "a on one side, b on the other"), a nested
//! box without its `exterior`, and an orthographic camera whose image plane
//! straddles a boundary all rendered silently wrong (the first by up to
//! 7x, depending on the meshes' order). The crossings are now counted
//! (`Counters::medium_mismatches`, a warning in the summary) and the
//! orthographic case is refused at load.

mod common;

use std::path::Path;

use voltrace::scene::{Overrides, build};

/// Two boxes of absorbing media in front of a lamp; `boxes` is the meshes.
fn two_media(boxes: &str) -> String {
    format!(
        r#"
[render]
width = 4
height = 4
spp = 1024
max_depth = 0
[camera]
type = "orthographic"
from = [-5.0, 0.0, 0.0]
at = [0.0, 0.0, 0.0]
width = 0.5
[materials.lamp]
type = "emissive"
radiance = 1.0
[media.a]
type = "homogeneous"
sigma_a = 0.5
[media.b]
type = "homogeneous"
sigma_a = 2.0
{boxes}
[[meshes]]
shape = {{ type = "quad", corner = [3.0, -20.0, -20.0], u = [0.0, 0.0, 40.0], v = [0.0, 40.0, 0.0] }}
material = "lamp"
"#
    )
}

const BOX_A: &str = r#"
[[meshes]]
shape = { type = "box", min = [0.0, -10.0, -10.0], max = [1.0, 10.0, 10.0] }
material = "null"
interior = "a"
"#;

const BOX_B_TOUCHING: &str = r#"
[[meshes]]
shape = { type = "box", min = [1.0, -10.0, -10.0], max = [2.0, 10.0, 10.0] }
material = "null"
interior = "b"
"#;

const BOX_B_APART: &str = r#"
[[meshes]]
shape = { type = "box", min = [1.5, -10.0, -10.0], max = [2.5, 10.0, 10.0] }
material = "null"
interior = "b"
"#;

/// Whether the image mean of channel 0 is within 4 standard errors (from
/// the pixels' variance layers) of `want`.
fn mean_within(out: &voltrace::render::RenderOutput, want: f64) -> bool {
    let (mean, se) = common::image_mean_and_se(&out.image, 0);
    eprintln!("{mean} +- {se} against {want}");
    se > 0.0 && (mean - want).abs() <= 4.0 * se
}

fn assert_mean(out: &voltrace::render::RenderOutput, want: f64) {
    assert!(mean_within(out, want));
}

fn mismatches(text: &str) -> u64 {
    common::render_str(text, &Overrides::default())
        .1
        .counters
        .medium_mismatches
}

#[test]
fn media_boxes_sharing_a_face_are_reported_in_either_order() {
    for boxes in [
        format!("{BOX_A}{BOX_B_TOUCHING}"),
        format!("{BOX_B_TOUCHING}{BOX_A}"),
    ] {
        assert!(mismatches(&two_media(&boxes)) > 0, "{boxes}");
    }
    // The harness rejects the wrong image: with A first, B was crossed as
    // vacuum (exp(-0.5) instead of exp(-2.5)).
    let (_, wrong) = common::render_str(
        &two_media(&format!("{BOX_A}{BOX_B_TOUCHING}")),
        &Overrides::default(),
    );
    assert!(!mean_within(&wrong, (-2.5f64).exp()));
    // Apart, the same media are consistent: no crossing contradicts them,
    // and the transmittance is exact, exp(-0.5 - 2).
    let (_, out) = common::render_str(
        &two_media(&format!("{BOX_A}{BOX_B_APART}")),
        &Overrides::default(),
    );
    assert_eq!(out.counters.medium_mismatches, 0);
    assert_mean(&out, (-2.5f64).exp());
}

#[test]
fn a_nested_box_without_its_exterior_is_reported() {
    let nested = |exterior: &str| {
        two_media(&format!(
            r#"
[[meshes]]
shape = {{ type = "box", min = [0.0, -10.0, -10.0], max = [3.0, 10.0, 10.0] }}
material = "null"
interior = "a"
[[meshes]]
shape = {{ type = "box", min = [1.0, -5.0, -5.0], max = [2.0, 5.0, 5.0] }}
material = "null"
interior = "b"
{exterior}
"#
        ))
        .replace("corner = [3.0,", "corner = [4.0,")
    };
    assert!(mismatches(&nested("")) > 0);
    let (_, out) = common::render_str(&nested("exterior = \"a\""), &Overrides::default());
    assert_eq!(out.counters.medium_mismatches, 0);
    // a over 2 units, b over 1: exp(-0.5 * 2 - 2).
    assert_mean(&out, (-3.0f64).exp());
}

#[test]
fn an_orthographic_camera_plane_across_a_boundary_is_refused() {
    let text = r#"
[render]
width = 8
height = 1
spp = 4
max_depth = 0
[camera]
type = "orthographic"
from = [0.0, 0.0, 0.5]
at = [0.0, 0.0, 0.0]
width = 0.5
medium = "a"
[materials.lamp]
type = "emissive"
radiance = 1.0
[media.a]
type = "homogeneous"
sigma_a = 0.5
[[meshes]]
shape = { type = "box", min = [-0.1, -10.0, -3.0], max = [10.0, 10.0, 1.0] }
material = "null"
interior = "a"
[[meshes]]
shape = { type = "quad", corner = [-20.0, -20.0, -4.0], u = [40.0, 0.0, 0.0], v = [0.0, 40.0, 0.0] }
material = "lamp"
"#;
    let err = build::from_str(
        text,
        Path::new("."),
        Path::new("o.toml"),
        &Overrides::default(),
    )
    .expect_err("the plane's left end is outside the box")
    .to_string();
    assert!(
        err.contains("camera.medium") && err.contains("straddles"),
        "{err}"
    );
    // Narrow enough to lie inside the box: accepted.
    let inside = text.replace("width = 0.5", "width = 0.1");
    build::from_str(
        &inside,
        Path::new("."),
        Path::new("o.toml"),
        &Overrides::default(),
    )
    .expect("the plane lies inside the box");
}

#[test]
fn the_shipped_scenes_declare_their_media_consistently() {
    let ov = Overrides {
        resolution: Some((24, 18)),
        spp: Some(2),
        ..Overrides::default()
    };
    let mut checked = 0;
    for entry in std::fs::read_dir(common::scenes_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let scene = build::load(&path, &ov).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let out = common::render(&scene);
        assert_eq!(out.counters.medium_mismatches, 0, "{}", path.display());
        checked += 1;
    }
    assert!(checked >= 10, "{checked} scenes");
}

/// Shadow rays from inside a medium box leaving exactly through its edges
/// (hostile round 4): the two faces' crossings of one exit can round to
/// `t` one ulp apart, and the second was counted as an exit from a medium
/// the ray had already left (a false warning; the image was unchanged).
#[test]
fn shadow_rays_through_a_box_edge_are_one_crossing() {
    use voltrace::integrator::Counters;
    use voltrace::integrator::transport::{ShadowEnd, shadow_transmittance, walk_one_by_one};
    use voltrace::math::Vec3;
    use voltrace::sampling::Sampler;
    let text = r#"
[render]
width = 4
height = 4
spp = 1
[camera]
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
[media.fog]
type = "homogeneous"
sigma_a = 0.1
sigma_s = 0.1
[[meshes]]
shape = { type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
material = "null"
interior = "fog"
[[lights]]
type = "environment"
radiance = 1.0
"#;
    let scene = common::scene_from_str(text, &Overrides::default());
    let mut counters = Counters::new(scene.media.len());
    let mut sampler = Sampler::from_seed(3);
    let (mut split, mut split_one_by_one) = (0, 0);
    let mut rng = Sampler::from_seed(4);
    for i in 0..20_000 {
        // An origin inside, a point on one of the box's twelve edges.
        let o = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 1.6 - 0.8;
        let s = rng.next_f32() * 2.0 - 1.0;
        let (a, b) = (
            if i % 2 == 0 { 1.0 } else { -1.0 },
            if (i / 2) % 2 == 0 { 1.0 } else { -1.0 },
        );
        let edge = match (i / 4) % 3 {
            0 => Vec3::new(s, a, b),
            1 => Vec3::new(a, s, b),
            _ => Vec3::new(a, b, s),
        };
        let d = (edge - o).normalize();
        let before = counters.medium_mismatches;
        let tr = shadow_transmittance(
            &scene,
            o,
            d,
            ShadowEnd::Distance(f32::INFINITY),
            Some(0),
            voltrace::estimator::TransmittanceEstimator::ClosedForm,
            true,
            &mut sampler,
            &mut counters,
        );
        assert!(tr.x > 0.0);
        split += (counters.medium_mismatches > before) as u32;
        // The walk by one closest-hit query per interface (the path
        // loop's way through interfaces): the second face is behind the
        // spawned origin.
        let before = counters.medium_mismatches;
        let tr = walk_one_by_one(
            &scene,
            o,
            d,
            ShadowEnd::Distance(f32::INFINITY),
            Some(0),
            &mut counters,
            &mut |_: u32, _: &voltrace::math::Ray, t: f32, _: &mut Counters| {
                voltrace::math::Rgb::splat((-0.2 * t).exp())
            },
        );
        assert!(tr.x > 0.0);
        split_one_by_one += (counters.medium_mismatches > before) as u32;
    }
    assert_eq!(split, 0, "{split} of 20000 edge exits counted as two");
    assert_eq!(
        split_one_by_one, 0,
        "{split_one_by_one} of 20000 edge exits counted as two, one query at a time"
    );
}

/// OBJ text of the axis-aligned box `[lo, hi]`, its faces wound outward or
/// inward, with vertex numbers starting after `first` earlier vertices.
fn box_obj(lo: [f32; 3], hi: [f32; 3], inward: bool, first: usize) -> String {
    let mut s = String::new();
    for k in 0..8 {
        let c = |a: usize| if k >> a & 1 == 1 { hi[a] } else { lo[a] };
        s.push_str(&format!("v {} {} {}\n", c(0), c(1), c(2)));
    }
    // Corner k has bit a set when coordinate a is at `hi`.
    let quads = [
        [0, 2, 3, 1], // z = lo
        [4, 5, 7, 6], // z = hi
        [0, 1, 5, 4], // y = lo
        [2, 6, 7, 3], // y = hi
        [0, 4, 6, 2], // x = lo
        [1, 3, 7, 5], // x = hi
    ];
    for q in quads {
        let q = q.map(|i| i + 1 + first);
        let (a, b) = if inward {
            ([q[0], q[2], q[1]], [q[0], q[3], q[2]])
        } else {
            ([q[0], q[1], q[2]], [q[0], q[2], q[3]])
        };
        s.push_str(&format!(
            "f {} {} {}\nf {} {} {}\n",
            a[0], a[1], a[2], b[0], b[1], b[2]
        ));
    }
    s
}

/// A medium boundary of several pieces in one OBJ (hostile round 13b F7):
/// a hollow shell (an outward box holding an inward one) is a consistent
/// boundary and renders its transmittance exactly; the same file with the
/// inner box facing outward, or with a separate inward box beside it (whose
/// summed volume is still positive, so the whole-mesh orientation test
/// passed it), is refused at load.
#[test]
fn a_medium_boundary_of_several_pieces_must_nest_consistently() {
    let dir = common::tmp_dir("nesting");
    let outer = box_obj([0.0, -10.0, -10.0], [3.0, 10.0, 10.0], false, 0);
    let scene = |obj: &str| {
        std::fs::write(dir.join("pieces.obj"), obj).unwrap();
        let text = two_media(
            r#"
[[meshes]]
file = "pieces.obj"
material = "null"
interior = "a"
"#,
        )
        .replace("corner = [3.0,", "corner = [4.0,");
        build::from_str(&text, &dir, Path::new("pieces.toml"), &Overrides::default())
    };
    // The shell: the ray crosses 2 units of a (sigma_a 0.5) around a
    // 1-unit cavity.
    let shell = scene(&format!(
        "{outer}{}",
        box_obj([1.0, -5.0, -5.0], [2.0, 5.0, 5.0], true, 8)
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let out = common::render(&shell);
    assert_eq!(out.counters.medium_mismatches, 0);
    assert_mean(&out, (-1.0f64).exp());
    // The harness rejects the wrong transmittance (no cavity: exp(-1.5)).
    assert!(!mean_within(&out, (-1.5f64).exp()));
    let nested = scene(&format!(
        "{outer}{}",
        box_obj([1.0, -5.0, -5.0], [2.0, 5.0, 5.0], false, 8)
    ))
    .expect_err("an outward box inside another is refused")
    .to_string();
    assert!(
        nested.contains("pieces.obj")
            && nested.contains("faces outward but lies inside another piece"),
        "{nested}"
    );
    let apart = scene(&format!(
        "{outer}{}",
        box_obj([3.5, -1.0, -1.0], [4.0, 1.0, 1.0], true, 8)
    ))
    .expect_err("a separate inside-out box is refused")
    .to_string();
    assert!(
        apart.contains("faces inward (a cavity) but lies outside"),
        "{apart}"
    );
    // Two separate outward boxes are consistent.
    scene(&format!(
        "{}{}",
        box_obj([0.0, -10.0, -10.0], [1.0, 10.0, 10.0], false, 0),
        box_obj([1.5, -10.0, -10.0], [2.5, 10.0, 10.0], false, 8)
    ))
    .unwrap_or_else(|e| panic!("{e}"));
}
