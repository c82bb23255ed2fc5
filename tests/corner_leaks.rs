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
    format!(
        r#"
[render]
width = 24
height = 24
spp = 64
max_depth = {max_depth}
[camera]
from = [{c}, {c}, {c}]
at = [{a}, {a}, {a}]
up = [0.0, 1.0, 0.0]
fov = {fov}
[materials.w]
type = "diffuse"
albedo = 0.9
[[meshes]]
shape = {{ type = "box", min = [{lo}, {lo}, {lo}], max = [{hi}, {hi}, {hi}] }}
material = "w"
[[lights]]
type = "environment"
radiance = 1.0
"#,
        a = c + 1.0,
        lo = c - 1.0,
        hi = c + 1.0
    )
}

#[test]
fn no_light_leaks_into_a_closed_room_far_from_the_origin() {
    for c in [0.0, 1e4, 1e5] {
        for (fov, depth) in [(2.0, 1), (120.0, 4)] {
            let (_, out) = common::render_str(&room(c, fov, depth), &Overrides::default());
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
            assert_eq!(
                lit, 0,
                "room at {c}, fov {fov}, depth {depth}: {lit} lit pixels, max {max}"
            );
        }
    }
}
