//! A closed room far from the origin lets no light in (hostile round 10,
//! 2026-12-24): new rays near an inside corner started beyond the adjacent
//! wall (moved along their direction past it, or from a hit point that f32
//! rounding put on that wall's plane), and the sky leaked in along every
//! edge: 0.4% of it at 1e4 from the origin, 4% at 1e5, up to 0.40 in a
//! pixel of a corner's close-up. Fails at the parent commit.

mod common;

use voltrace::scene::Overrides;

/// A closed diffuse box `[c - 1, c + 1]^3` under a sky of radiance 1, the
/// camera at its centre looking into a corner (`fov` degrees).
fn room(c: f64, fov: f64, max_depth: u32) -> String {
    let (lo, hi) = (c - 1.0, c + 1.0);
    let mesh =
        format!("shape = {{ type = \"box\", min = [{lo}, {lo}, {lo}], max = [{hi}, {hi}, {hi}] }}");
    closed_room([c; 3], [hi; 3], fov, max_depth, &mesh)
}

#[test]
fn no_light_leaks_into_a_closed_room_far_from_the_origin() {
    for c in [0.0, 1e4, 1e5] {
        for (fov, depth) in [(2.0, 1), (120.0, 4)] {
            let (_, out) = common::render_str(&room(c, fov, depth), &Overrides::default());
            let (lit, max) = lit_pixels(&out);
            assert_eq!(
                lit, 0,
                "room at {c}, fov {fov}, depth {depth}: {lit} lit pixels, max {max}"
            );
        }
    }
}

/// The lit pixels and the largest value of a render of `text` (its OBJ paths
/// relative to `dir`).
fn lit(text: &str, dir: &std::path::Path) -> (usize, f32) {
    let scene = voltrace::scene::build::from_str(
        text,
        dir,
        std::path::Path::new("<test scene>"),
        &Overrides::default(),
    )
    .unwrap_or_else(|e| panic!("scene failed to build: {e}"));
    lit_pixels(&common::render(&scene))
}

/// The pixels of a render that are not black, and its largest value.
fn lit_pixels(out: &voltrace::render::RenderOutput) -> (usize, f32) {
    let lit = out
        .image
        .mean
        .iter()
        .filter(|p| p.iter().any(|&x| x != 0.0))
        .count();
    let max = out
        .image
        .mean
        .iter()
        .flatten()
        .fold(0.0f32, |m, &x| m.max(x));
    (lit, max)
}

/// A closed diffuse room under a sky of radiance 1 seen from `from` toward
/// `at` (`fov` degrees, paths of `max_depth` bounces): `mesh` is its
/// `[[meshes]]` entry.
fn closed_room(from: [f64; 3], at: [f64; 3], fov: f64, max_depth: u32, mesh: &str) -> String {
    format!(
        r#"
[render]
width = 24
height = 24
spp = 64
max_depth = {max_depth}
[camera]
from = {from:?}
at = {at:?}
up = [0.0, 1.0, 0.0]
fov = {fov}
[materials.w]
type = "diffuse"
albedo = 0.9
[[meshes]]
{mesh}
material = "w"
[[lights]]
type = "environment"
radiance = 1.0
"#
    )
}

/// Rooms whose corners are not right angles, or whose walls are not aligned
/// with the axes, leaked too (hostile round 11, F1): the normal move off a
/// wall at an acute corner heads toward the other wall, and off a rotated
/// wall each coordinate's rounding can cross it. A parallelepiped sheared
/// so that two corners are 18 degrees (and one 45) at 1e4 and 1e5 from the
/// origin, and a rotated cube at 1e6: 13 to 81 lit pixels at the parent
/// commit (up to 0.11 against 0).
#[test]
fn no_light_leaks_into_rooms_with_acute_or_rotated_corners() {
    let dir = common::tmp_dir("corner_leaks_acute");
    for (c, shear) in [(1e4, 3.0), (1e5, 3.0), (1e5, 1.0)] {
        // Bottom y = c - 1 over x in [c - 2 - shear, c - shear] ... the top
        // shifted by 2 shear: the side walls meet the floor and ceiling at
        // atan(1 / shear).
        let v = |x: f64, y: f64, z: f64| format!("v {} {} {}\n", c + x, c + y, c + z);
        let mut obj = String::new();
        for (x, y) in [(-1.0 - shear, -1.0), (1.0 - shear, -1.0)] {
            for z in [-1.0, 1.0] {
                obj += &v(x, y, z);
                obj += &v(x + 2.0 * shear, y + 2.0, z);
            }
        }
        // Vertices: 1 (x0, bottom, -z) 2 (top, -z) 3 (bottom, +z) 4 (top,
        // +z), then 5..8 the same for the second side.
        obj += "f 1 3 4 2\nf 5 6 8 7\nf 1 5 7 3\nf 2 4 8 6\nf 1 2 6 5\nf 3 7 8 4\n";
        let name = format!("sheared_{c}_{shear}.obj");
        std::fs::write(dir.join(&name), obj).unwrap();
        let mesh = format!("file = \"{name}\"");
        let text = closed_room([c; 3], [c + 1.0, c - 1.0, c + 1.0], 120.0, 4, &mesh);
        let (n, max) = lit(&text, &dir);
        assert_eq!(
            n, 0,
            "sheared room (shear {shear}) at {c}: {n} lit pixels, max {max}"
        );
    }
    let c = 1e6;
    let mesh = format!(
        "shape = {{ type = \"box\", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}\n\
         transform = {{ rotate = [23.0, 41.0, 17.0], translate = [{c}, {c}, {c}] }}"
    );
    let text = closed_room([c; 3], [c + 0.6, c + 1.3, c + 0.9], 120.0, 4, &mesh);
    let (n, max) = lit(&text, &dir);
    assert_eq!(n, 0, "rotated cube at {c}: {n} lit pixels, max {max}");
}
