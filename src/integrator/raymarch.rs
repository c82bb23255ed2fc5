//! The deterministic ray marcher (`raymarch`): the ground truth for single
//! scattering.
//!
//! No random numbers are used. Each pixel is the mean over an `n x n` grid
//! of sub-pixel cells (`raymarch.subpixels`), each valued as the section
//! "Pixels" below says. Along a
//! camera ray, each medium segment is cut at the kinks of the medium's
//! density and each piece into equal steps no longer than `raymarch.step`
//! (section "Steps"), and the in-scattered and emitted radiance
//! `T(t) (sigma_s(t) L_s(t) + sigma_a(t) L_e)` is integrated with the chosen
//! rule; the camera transmittance `T` is advanced with `exp(-sigma_t h)` per
//! step (never the lecture's `1 - sigma_t h`, which goes negative):
//!
//! - `left`: integrand and extinction at the start of each step (first order);
//! - `midpoint`: integrand at the step's middle, with `T` advanced by half a
//!   step to get there (second order);
//! - `trapezoid`: mean of the integrand at both ends, `T` advanced with the
//!   mean extinction (second order).
//!
//! `L_s(t)` is the direct light at `t`: a sum over lights of phase function x
//! transmittance toward the light x light radiance. Point and directional
//! lights are exact; area lights are integrated with a fixed rule (each
//! triangle cut into `k^2` similar sub-triangles, evaluated at their
//! centroids); the constant environment with a spherical Fibonacci set of
//! directions. Transmittance toward lights is either exact (the medium's
//! deterministic optical depth: closed forms, or Simpson's rule per voxel for
//! trilinear grids) or marched with the same step and rule. Opaque surfaces
//! hit by the camera ray are lit directly the same way and attenuated;
//! emitters and the environment seen directly are attenuated.
//!
//! This computes exactly the single-scattering quantity of
//! [`super::volpath`] with `max_depth = 1` for media that do not both emit
//! and scatter: a medium's emission scattered once is not integrated (it
//! would need a sphere of directions at every step), so the scene loader
//! refuses the marcher for such media (`refuse_scattered_emission` in
//! `scene::build`) instead of returning the directly seen emission alone.
//!
//! ## Steps
//!
//! The rules' second order holds where the integrand is smooth inside each
//! step. Along a ray a trilinear grid is a cubic polynomial only inside one
//! interpolation cell (between the planes through voxel centres, plus the
//! clamped half cells at the faces), and a `ramp` is linear only between
//! its start and end planes, where it is clamped: at those planes the
//! density's derivative jumps (a kink), and a step that straddles one has a
//! first-order error whose size and sign depend on where the kink falls in
//! the step, so halving the step did not steadily reduce the error (hostile
//! round 16 F01: a 1 x 8 x 1 grid with empty voxels, absorbing only, read
//! +3.25e-3 at the default step, the error estimate said 2.31e-3, and the
//! error went -3.65e-3, -1.78e-3, +6.9e-5, -1.4e-5 at steps 0.04 to
//! 0.005). So with `raymarch.align_kinks` (default true) a medium segment
//! is first cut at its kinks ([`Medium::kinks`]): for a grid the ray's
//! crossings of the interpolation-cell planes, from the same walk
//! (`Dda` in the grid's unit-cube space) as the grid's optical depth, whose
//! parameter is the world distance, and where the ray enters and leaves
//! the medium's cube (inside the segment only for a rotated placement:
//! there the density jumps to 0); for a ramp the crossings of its two
//! planes (and the cube's, likewise); none for blobs, noise, constant
//! densities and homogeneous media (noise clamped at 0 kinks where it
//! crosses 0; those kinks are not found). Cuts closer than `step / 1024`
//! ([`KINK_MERGE`]) to the previous one or to the segment's end are
//! dropped (such a kink costs at most `1024^-2` of a straddled kink's
//! error). Each piece then gets its own `ceil(len / step)` equal steps (at
//! least 1) from the ray's step budget, and the sub-steps of thick steps
//! (below) stay inside each step. A piecewise-linear density is then
//! marched exactly by the midpoint and trapezoid rules where only
//! absorption matters (F01's case: relative error 3e-8), and with
//! emission or in-scattering the error falls like `step^2` in the step
//! actually taken (`tests/raymarch_kinks.rs`). The cost is up to one step
//! more per kink: a grid finer than the step gets one step per
//! interpolation cell crossed (smoke at 64 x 64: docs/BENCHMARKS.md). The
//! same cuts are made in the marched shadow-ray transmittance
//! (`light_transmittance = "march"`). The error estimate's coarse
//! companion marches unaligned ([`super::raymarch_error`], "Why it is
//! honest").
//!
//! ## Pixels
//!
//! The marcher's pixel is the area average of the radiance over the pixel
//! (a box filter), the quantity Monte Carlo with jittered sub-pixel
//! positions estimates, as a pbrt or Mitsuba user comparing against it
//! expects. A fixed grid of cell centres is a second-order rule where the
//! radiance is smooth across the pixel, but only first order where it jumps
//! (a silhouette, a surface edge, an emitter's border, a sharp shadow): a
//! 2 x 2 grid read edge pixels of a medium box 5.6% off Monte Carlo (z =
//! +106, hostile round 14b) while the error estimate, which used the same
//! grid in both its renders, said 3.5 times less. So each cell is probed at
//! its centre and corners for a [`Signature`] of what the ray sees (the
//! surfaces it crosses up to the first opaque one, that surface's flat
//! normal, and which point and directional lights are blocked there: the
//! things across which the radiance jumps; media are left out, since the
//! integral along a ray is continuous in the ray), and where: probes that
//! cross the same meshes agree only if each crossing lies on the other
//! probe's hit plane to within the spacing of the two rays
//! ([`CONTINUITY`]), so a depth jump inside one mesh (a step between
//! parallel faces, one object in front of another in the same OBJ, smooth
//! or flat) splits the cell as a jump between meshes does, while a flat or
//! smooth tessellated surface is not refined at its interior triangle
//! edges (hostile round 15 F01: the image depended on how the geometry was
//! split into files, 7.3% low at a step in one mesh). A cell whose probes
//! agree is valued by its centre ray; one whose probes disagree is split
//! 2 x 2 and each quarter is valued the same way, down to
//! `raymarch.edge_levels` splits (default 4: cells of `1 / (16 n)` pixel at
//! edges), adaptive quadrature in the spirit of Whitted's adaptive
//! supersampling (Whitted 1980, "An improved illumination model for shaded
//! display", CACM 23(6)), here on what the rays see rather than their
//! colours, which keeps it deterministic and free of a colour tolerance. It
//! depends only on the pixel and cell, not on threads or passes. At an edge
//! the rule stays first order in the leaf size (each level roughly halves
//! the error, erratically with the edge's position against the leaves): the
//! error estimate's coarse companion has leaves twice as large (half the
//! grid, or one level less for a grid of one cell), so the estimate
//! includes the pixel-integration error at edges
//! ([`super::raymarch_error`]). Along an edge parallel to the leaf grid
//! every leaf it crosses is valued by its centre, so the image puts the edge
//! at the nearest boundary of its leaves (an error of up to half a leaf:
//! the lamp's edge in `cornell` at 24 x 24 covers 0.2376 of its pixels and
//! reads 0.25, 5.2% high); the companion's leaves, twice as large, would put
//! it at the same boundary for half the edge positions, and the estimate
//! was 0 there however large the error (hostile round 15 F04). So the
//! companion values each leaf whose corner probes disagree at a point
//! hashed from the leaf's position ([`RayMarchSettings::offset_edge_leaves`]):
//! its expected reading is the leaf's coverage, and the estimate summed
//! along an edge is at least the image's error there in expectation, equal
//! to it in that worst case (tests/raymarch_edges.rs: 0.96 of it, where it
//! was 0.011). The image keeps the centres. Not detected: a feature that
//! falls between the probes of a cell (thinner than `1 / n` pixel at the base level), and
//! the smooth part's second-order error; neither is in the estimate. A cell
//! costs five probes (closest-hit walks, plus a shadow ray per point or
//! directional light) besides its march, and an edge cell four more per
//! split and a march per quarter.
//!
//! ## Termination
//!
//! Every camera ray ends after a bounded amount of work, whatever the
//! medium and `cutoff_transmittance` (0 included):
//!
//! - The **scene bounds** `B` (the box around every triangle, point light and
//!   bounded medium,
//!   [`RayMarchSettings::scene_bounds`], filled in by [`resolve`] at load) cut
//!   a camera ray that leaves the geometry inside an unbounded (homogeneous)
//!   medium. Beyond `B` nothing can be hit, so the rest of the ray,
//!   `[t_B, inf)`, is integrated in closed form or by a finite rule, not
//!   dropped and not marched forever:
//!   - emission: `T(t_B) sigma_a L_e / sigma_t`, exactly (per channel; 0 where
//!     `sigma_t = 0`, since then `sigma_a = 0`);
//!   - directional and environment light: exactly 0 (their light travels
//!     through the infinite medium: `T = exp(-sigma_t inf) = 0`, and channels
//!     with `sigma_t = 0` have `sigma_s = 0`);
//!   - point and area lights (inside `B`): the march goes on to `t_B + R`,
//!     `R` the distance from `ray(t_B)` to the farthest corner of `B` (so
//!     past the ray's closest approach to every light), and beyond, where
//!     the light falls off like `1 / t^2`, the midpoint rule in
//!     `x = s / (s + R)`, `s = t - t_B - R`, on `ceil(R / step)` nodes
//!     (`dt = R dx / (1 - x)^2`: steps of `step` at first, growing with the
//!     distance; the integrand in `x` tends to a constant as `x -> 1`, so the
//!     rule is second order there too);
//!   - the transmittance left for the environment seen through the rest is
//!     `T(t_B)` where `sigma_t = 0` and exactly 0 elsewhere.
//! - A camera ray takes at most [`RayMarchSettings::max_steps`] steps (plus
//!   one per medium segment, at most 256 segments: once the budget is spent,
//!   the rest of a segment, kinks and all, is one step). [`resolve`] refuses
//!   at load a step so small that a ray across `B` and its tail would need
//!   more (`3 D / step + K > max_steps`, `D` the diagonal of `B` and the
//!   camera position, `K` the most kinks a line can cross in the scene's
//!   media with `align_kinks`: `nx + ny + nz + 2` per grid, 4 per ramp, since
//!   a line's pieces take at most its length over the step plus one step
//!   each); since a ray's medium segments lie on one line inside `B`, the
//!   cap does not lengthen the steps of a render it accepted (except for an
//!   orthographic camera's ray origins, up to half its view width away).
//! - The camera transmittance cut-off (`cutoff_transmittance`, which may be
//!   0) only saves work: a ray stops once its transmittance falls below it,
//!   dropping less than that fraction of what lies behind.
//! - Steps are counted in [`Counters::march_steps`].
//!
//! ## Optically thick steps
//!
//! A step of optical depth `sigma_t h >> 1` puts its one or two quadrature
//! points behind nearly all of its in-scatter and emission (the midpoint rule
//! weighs a step of depth 20 by `e^-10`: a dense channel of a chromatic
//! medium read 1e-9 of Seeliger's exact slab, and its emission 0.1% of `1 -
//! e^-sigma_a`, hostile round 10), and a coarse companion at twice the step
//! is as wrong, so the error estimate did not see it. A step whose
//! extinction at its middle times its length exceeds
//! [`RayMarchSettings::max_step_depth`] (0.1 by default) in a channel whose
//! camera transmittance is still above the cut-off is therefore cut into
//! sub-steps, each integrated by the rule, chosen one at a time: the longest
//! (within a factor 2) whose depth, the extinction at its own middle in the
//! channels still live times its length, is at most `max_step_depth`
//! ([`sub_step_length`]), so once a dense channel is cut off the rest of the
//! step is one sub-step (a channel of 1e7 per unit asked for 2e6 sub-steps
//! per step, took the ray's whole budget and left every later segment black;
//! hostile round 11), and empty space beside a dense voxel is not cut by the
//! voxel's extinction (sized by the step's middle, a voxel of 1e14 made the
//! empty start of its step crawl until the budget was spent, and the image
//! read 0 for a truth of 1; round 13). Sub-steps count against the ray's
//! `max_steps` like steps; with the budget spent a step is not cut further.
//! A sub-step still thicker than `max_step_depth` in some channel (cut off,
//! budget spent, or below the `f64` spacing) is integrated exactly with the
//! rule's source and extinction ([`thick_or`]): the rule's own weight of it
//! grew with its depth (the left rule read 183 for a truth of 1 in a channel
//! of 1e10 once cut off; round 13). The coarse companion doubles
//! `max_step_depth` with the step.
//!
//! ## Its own error
//!
//! [`super::raymarch_error`] estimates the quadrature error of a ray-marched
//! image from a coarse companion render (twice the step, a quarter of the
//! environment directions, half the area-light points per edge).

use super::segment::MediumSegment;
use super::transport::{ShadowEnd, walk_transmittance};
use super::{Counters, QuadratureRule, RayMarchSettings};
use crate::error::KeyError;
use crate::geometry::{Geometry, RayStart, SurfaceHit, SurfaceStart};
use crate::light::Light;
use crate::material::Material;
use crate::math::{DVec3, Ray, Rgb, Vec2, Vec3, max_component};
use crate::medium::Medium;
use crate::phase::PhaseFunction;
use crate::sampling::rng::mix64;
use crate::scene::Scene;
use std::f32::consts::PI;

/// Fills in [`RayMarchSettings::scene_bounds`] from the built geometry and
/// lights and refuses settings under which a camera ray could not finish
/// within [`RayMarchSettings::max_steps`]: a step that is not a finite
/// positive number, or one so small that a ray across the scene bounds and
/// its tail would need more steps (`3 D / step`, `D` the diagonal of the
/// bounds and the camera position, plus, with [`RayMarchSettings::align_kinks`],
/// the most kinks a line can cross in the scene's media). Errors name the
/// key and the value.
///
/// The step is checked only when the ray marcher is the integrator
/// (`step_key`: the step's name as the user gave it, `raymarch.step` or
/// `--step`): a volpath scene many times larger than the default step is not
/// refused over a setting it never reads.
pub fn resolve(
    mut rm: RayMarchSettings,
    step_key: Option<&str>,
    geometry: &Geometry,
    lights: &[Light],
    media: &[Medium],
    camera_position: Vec3,
) -> Result<RayMarchSettings, KeyError> {
    let used = step_key.is_some();
    let key = step_key.unwrap_or("raymarch.step");
    if used && !(rm.step.is_finite() && rm.step > 0.0) {
        return Err(KeyError::new(key, rm.step, "must be a finite number > 0"));
    }
    let mut bounds = geometry.bounds();
    let mut include = |lo: Vec3, hi: Vec3| {
        bounds = Some(match bounds {
            Some((a, b)) => (a.min(lo), b.max(hi)),
            None => (lo, hi),
        });
    };
    for light in lights {
        if let Light::Point { position, .. } = light {
            include(*position, *position);
        }
    }
    for m in media {
        if let Some((lo, hi)) = m.bounds() {
            include(lo, hi);
        }
    }
    rm.scene_bounds = bounds;
    let diag = bounds.map_or(0.0, |(lo, hi)| {
        (hi.max(camera_position) - lo.min(camera_position)).length() as f64
    });
    // Aligned to the kinks, a line's steps are at most its length over the
    // step plus one per piece: one more per kink along it (module docs,
    // "Steps"), at most `max_kinks` per medium.
    let kinks: u64 = if rm.align_kinks {
        media.iter().map(Medium::max_kinks).sum()
    } else {
        0
    };
    let needed = 3.0 * diag / rm.step as f64 + kinks as f64;
    if used && needed > rm.max_steps as f64 {
        return Err(KeyError::new(
            key,
            rm.step,
            format!(
                "too small for the scene: a camera ray across its bounds and the camera \
                 (diagonal {diag:.4}) and the tail beyond them would take {needed:.3e} \
                 steps{}, more than raymarch.max_steps = {}",
                if kinks > 0 {
                    format!(
                        " (with one more at each of up to {kinks} kinks of the media's densities)"
                    )
                } else {
                    String::new()
                },
                rm.max_steps
            ),
        ));
    }
    Ok(rm)
}

/// Sub-pixel sample `s` (of `subpixels^2`) of pixel `(x, y)`: the mean
/// radiance over cell `(s % n, s / n)` of the pixel's `n x n` grid, marched
/// with settings `rm`: the ray through the cell's centre, or, where the
/// cell's probes disagree on what they see, the mean of its four quarters,
/// each valued the same way, down to `rm.edge_levels` splits (module docs,
/// "Pixels").
pub fn pixel_sample(
    scene: &Scene,
    rm: &RayMarchSettings,
    x: u32,
    y: u32,
    s: u32,
    counters: &mut Counters,
) -> Rgb {
    // One path per sample, however many rays an edge cell marches.
    counters.paths += 1;
    let n = rm.subpixels;
    let (i, j) = (s % n, (s / n) % n);
    let size = 1.0 / n as f64;
    let (x0, y0) = (x as f64 + i as f64 * size, y as f64 + j as f64 * size);
    let cell = Cell { x0, y0, size };
    if rm.edge_levels == 0 {
        return radiance_with(scene, rm, cell.ray(scene, 0.5, 0.5), counters);
    }
    let mut probe = |u: f64, v: f64| signature(scene, cell.ray(scene, u, v), counters);
    let corners = [
        probe(0.0, 0.0),
        probe(1.0, 0.0),
        probe(0.0, 1.0),
        probe(1.0, 1.0),
    ];
    cell_mean(scene, rm, cell, corners, rm.edge_levels, counters).as_vec3()
}

/// A square of the film, `[x0, x0 + size] x [y0, y0 + size]` in pixels.
#[derive(Clone, Copy)]
struct Cell {
    x0: f64,
    y0: f64,
    size: f64,
}

impl Cell {
    /// The camera ray through the point `(u, v)` of the cell (in `[0, 1]^2`).
    fn ray(&self, scene: &Scene, u: f64, v: f64) -> Ray {
        let film = Vec2::new(
            (self.x0 + u * self.size) as f32,
            (self.y0 + v * self.size) as f32,
        );
        scene.camera.ray(film)
    }

    /// A point of the cell, `(u, v)` in `(0, 1)^2`, fixed by the cell's
    /// position and size alone (so by no thread, pass or part), spread over
    /// the cell from one cell to the next: where the error estimate's
    /// companion values its edge leaves (module docs, "Pixels").
    fn hashed_point(&self) -> (f64, f64) {
        let h = mix64(
            self.x0.to_bits()
                ^ self.y0.to_bits().rotate_left(21)
                ^ self.size.to_bits().rotate_left(42),
        );
        let unit = |b: u64| ((b >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
        (unit(h), unit(mix64(h)))
    }

    /// Quarter `(a, b)` (each 0 or 1).
    fn quarter(&self, a: u32, b: u32) -> Cell {
        let half = 0.5 * self.size;
        Cell {
            x0: self.x0 + a as f64 * half,
            y0: self.y0 + b as f64 * half,
            size: half,
        }
    }
}

/// The mean radiance over `cell`, whose corner probes are `corners`
/// (`(0, 0), (1, 0), (0, 1), (1, 1)`): the centre ray's radiance if the
/// centre's probe agrees with all four (or no `levels` are left), else the
/// mean over the four quarters, each by this rule with one level less.
fn cell_mean(
    scene: &Scene,
    rm: &RayMarchSettings,
    cell: Cell,
    corners: [Signature; 4],
    levels: u32,
    counters: &mut Counters,
) -> DVec3 {
    let centre_ray = cell.ray(scene, 0.5, 0.5);
    if levels == 0 {
        let ray = if rm.offset_edge_leaves && !corners.iter().all(|k| k.agrees(&corners[0])) {
            let (u, v) = cell.hashed_point();
            cell.ray(scene, u, v)
        } else {
            centre_ray
        };
        return radiance_with(scene, rm, ray, counters).as_dvec3();
    }
    let c = signature(scene, centre_ray, counters);
    if corners.iter().all(|k| k.agrees(&c)) {
        return radiance_with(scene, rm, centre_ray, counters).as_dvec3();
    }
    let mut probe = |u: f64, v: f64| signature(scene, cell.ray(scene, u, v), counters);
    let (top, left, right, bottom) = (
        probe(0.5, 0.0),
        probe(0.0, 0.5),
        probe(1.0, 0.5),
        probe(0.5, 1.0),
    );
    let [c00, c10, c01, c11] = corners;
    let quarters = [
        (0, 0, [c00, top.clone(), left.clone(), c.clone()]),
        (1, 0, [top, c10, c.clone(), right.clone()]),
        (0, 1, [left, c.clone(), c01, bottom.clone()]),
        (1, 1, [c, right, bottom, c11]),
    ];
    let mut sum = DVec3::ZERO;
    for (a, b, k) in quarters {
        sum += cell_mean(scene, rm, cell.quarter(a, b), k, levels - 1, counters);
    }
    0.25 * sum
}

/// Largest `1 - dot` between the geometric normals of two flat-shaded hits
/// on one mesh that count as the same plane (about 0.08 degrees: the two
/// triangles of a quad agree, the faces of a box do not).
const SAME_PLANE: f32 = 1e-6;

/// Largest distance of one probe's crossing from the other probe's hit
/// plane, in units of the spacing of the two rays there, for the crossings
/// to count as one continuous surface ([`Signature::agrees`]).
///
/// Convention: for crossings `a`, `b` of two probes (same index along rays
/// that cross the same meshes), the heights of each hit over the other's
/// plane are `h_a = n_a . (p_b - p_a)` and `h_b = n_b . (p_a - p_b)`
/// (geometric normals, unit), and `l = max(dist(p_a, ray b), dist(p_b, ray
/// a))` is the lateral spacing of the rays at the hits. At the opaque hit
/// they are continuous if `max(|h_a|, |h_b|) <= CONTINUITY l +` the bound
/// on the hit points' rounding (`|n| . (p_error_a + p_error_b)`). Both sides
/// scale with the scene, so the test is scale-invariant (no absolute
/// epsilon; the tests render a step at scales 1e-4 and 1e4).
///
/// Why 1: on a plane (any number of coplanar triangles, at any angle to the
/// rays) the heights are rounding only. On a smooth surface of curvature
/// radius `R` seen at angle `theta` from its normal, the hits are `s = l /
/// cos(theta)` apart and `h ~ s^2 / 2R`, so `h / l ~ l / (2 R cos^2
/// theta)`; on a smooth-shaded tessellation whose facets turn by `phi`, a
/// kink between the probes gives `h <~ s phi`, `h / l <~ phi / cos(theta)`.
/// Both are far below 1 over the interior (a sphere of 32 rings: `phi` =
/// 0.1 rad), and reach 1 only in a thin band at the silhouette (`cos(theta)
/// < phi`, or `cos^2(theta) < l / 2R`), next to an edge the probes split
/// anyway; a grazing hit's plane predicts its neighbour poorly, which only
/// refines more (the larger height counts). A jump of depth `d` between
/// faces of one mesh gives a height of about `d cos(theta)` at the spacing
/// `l`: it is seen once `d` exceeds about the spacing, and each level halves
/// `l`. Not seen: a step shallower than the probe spacing (its radiance jump
/// is of the order of that depth over the distances to the lights, or the
/// medium's extinction times it).
///
/// Through null boundaries only the medium's segment matters, and its
/// length is continuous across a crease (it only kinks there), where each
/// hit lies on the same side of the other's plane (`h_a h_b >= 0`, convex or
/// concave), however far from it; a jump (a step between parallel faces of
/// one boundary) puts them on opposite sides. So there the crossings are
/// continuous unless the heights have opposite signs and both exceed the
/// bound: creases of a null box are not refined (fog-box's image and cost
/// are unchanged).
const CONTINUITY: f64 = 1.0;

/// Where a probe crosses a surface: the hit point with its rounding bound
/// and the geometric normal (the hit triangle's plane).
#[derive(Clone, Copy, Debug)]
struct HitPlane {
    p: DVec3,
    p_error: DVec3,
    n: DVec3,
    /// A null boundary (else the opaque hit).
    null: bool,
}

impl HitPlane {
    fn of(hit: &SurfaceHit, null: bool) -> HitPlane {
        HitPlane {
            p: hit.p.as_dvec3(),
            p_error: hit.p_error.as_dvec3(),
            n: hit.ng.as_dvec3(),
            null,
        }
    }
}

/// Distance from `p` to the line through `o` along `d`.
fn distance_to_line(p: DVec3, o: DVec3, d: DVec3) -> f64 {
    let v = p - o;
    let dd = d.length_squared();
    if dd == 0.0 {
        return v.length();
    }
    (v - d * (v.dot(d) / dd)).length()
}

/// What a camera ray sees, as far as it decides where the marched radiance
/// may jump from one ray to the next: the surfaces it crosses (mesh and
/// side, through null boundaries) up to the first opaque one or its escape,
/// and where it crosses them (their hit planes, so that a jump in depth
/// within one mesh is seen, [`CONTINUITY`]); at that surface, which point and
/// directional lights are blocked (their shadows are sharp), and the
/// geometric normal where the mesh has no shading normals (a crease between
/// flat faces). The media along the way are not part of it: the integral
/// along a ray changes continuously as the ray moves, also across shadow
/// volumes and density edges.
#[derive(Clone, Debug)]
struct Signature {
    /// A hash of the crossings and blocked lights.
    path: u64,
    /// The opaque hit's geometric normal, where it is flat-shaded.
    flat_normal: Option<Vec3>,
    /// The camera ray's origin and direction.
    origin: DVec3,
    direction: DVec3,
    /// The crossings in order, the opaque hit last (none for an escape).
    planes: Vec<HitPlane>,
}

impl Signature {
    fn agrees(&self, other: &Signature) -> bool {
        self.path == other.path
            && match (self.flat_normal, other.flat_normal) {
                (None, None) => true,
                (Some(a), Some(b)) => a.dot(b) >= 1.0 - SAME_PLANE,
                _ => false,
            }
            && self.planes.len() == other.planes.len()
            && self
                .planes
                .iter()
                .zip(&other.planes)
                .all(|(a, b)| self.continuous(a, other, b))
    }

    /// Whether crossing `a` of this probe and crossing `b` of probe `other`
    /// lie on one continuous surface ([`CONTINUITY`]).
    fn continuous(&self, a: &HitPlane, other: &Signature, b: &HitPlane) -> bool {
        let chord = b.p - a.p;
        // Heights of each hit over the other's plane.
        let (over_a, over_b) = (a.n.dot(chord), -b.n.dot(chord));
        let spacing = distance_to_line(a.p, other.origin, other.direction).max(distance_to_line(
            b.p,
            self.origin,
            self.direction,
        ));
        let error = a.p_error + b.p_error;
        let bound = CONTINUITY * spacing + a.n.abs().dot(error).max(b.n.abs().dot(error));
        if a.null && b.null {
            over_a * over_b >= 0.0 || over_a.abs().min(over_b.abs()) <= bound
        } else {
            over_a.abs().max(over_b.abs()) <= bound
        }
    }
}

/// One step of the hash of a [`Signature`] (FNV-1a's prime on whole words).
fn mix(h: u64, v: u64) -> u64 {
    (h ^ v).wrapping_mul(0x0000_0100_0000_01b3).rotate_left(17)
}

/// The [`Signature`] of a camera ray: the geometry of [`radiance_with`]'s
/// walk (same crossings, same spawn points) without its marching.
fn signature(scene: &Scene, mut ray: Ray, counters: &mut Counters) -> Signature {
    let (origin, direction) = (ray.o.as_dvec3(), ray.d.as_dvec3());
    let mut planes = Vec::new();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut medium = scene.camera_medium;
    let mut mismatches = 0;
    for _ in 0..256 {
        counters.rays += 1;
        let Some(hit) = scene.geometry.intersect(&ray, 0.0, f32::INFINITY) else {
            return Signature {
                path: mix(h, u64::MAX),
                flat_normal: None,
                origin,
                direction,
                planes,
            };
        };
        let null = scene.surfaces[hit.mesh as usize].material == Material::Null;
        planes.push(HitPlane::of(&hit, null));
        let back = ray.d.dot(hit.ng) > 0.0;
        h = mix(h, ((hit.mesh as u64) << 1) | back as u64);
        if null {
            medium = scene.medium_after(&hit, ray.d, medium, &mut mismatches);
            ray = Ray::new(scene.spawn(&hit, ray.d, medium).o, ray.d);
            continue;
        }
        for (k, light) in scene.lights.iter().enumerate() {
            let (d, end) = match light {
                Light::Point { position, .. } => {
                    let to = *position - hit.p;
                    let dist = to.length();
                    if dist == 0.0 {
                        continue;
                    }
                    (to / dist, None)
                }
                Light::Directional { direction, .. } => (-*direction, Some(f32::INFINITY)),
                _ => continue,
            };
            let o = scene.spawn(&hit, d, medium);
            let end = match (end, light) {
                (None, Light::Point { position, .. }) => ShadowEnd::Point {
                    dist: (*position - o.o).dot(d),
                    at: *position,
                },
                _ => ShadowEnd::Distance(f32::INFINITY),
            };
            let through = |_: u32, _: &Ray, _: f32, _: &mut Counters| Rgb::ONE;
            let t = walk_transmittance(scene, o, d, end, medium, counters, through);
            h = mix(h, ((k as u64) << 1) | (t == Rgb::ZERO) as u64);
        }
        return Signature {
            path: h,
            flat_normal: (hit.ns == hit.ng).then_some(hit.ng),
            origin,
            direction,
            planes,
        };
    }
    Signature {
        path: mix(h, u64::MAX - 1),
        flat_normal: None,
        origin,
        direction,
        planes,
    }
}

/// Radiance along a camera ray, deterministically, with the scene's settings.
pub fn radiance(scene: &Scene, ray: Ray, counters: &mut Counters) -> Rgb {
    counters.paths += 1;
    radiance_with(scene, &scene.settings.raymarch, ray, counters)
}

/// Radiance along a camera ray with explicit ray-marcher settings (the error
/// estimate renders a coarse companion with the same scene).
pub fn radiance_with(
    scene: &Scene,
    rm: &RayMarchSettings,
    mut ray: Ray,
    counters: &mut Counters,
) -> Rgb {
    let mut budget = StepBudget {
        left: rm.max_steps as u64,
    };
    let mut l = Rgb::ZERO;
    let mut tr = Rgb::ONE;
    let mut medium = scene.camera_medium;
    // The surface point the ray left into a medium ([`MediumSegment`]).
    let mut left: Option<SurfaceStart> = None;
    for _ in 0..256 {
        counters.rays += 1;
        let hit = scene.geometry.intersect(&ray, 0.0, f32::INFINITY);
        let t_end = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
        if let Some(mid) = medium {
            let m = &scene.media[mid as usize];
            let seg = MediumSegment::new(&ray, left, t_end, || hit.as_ref().map(|h| h.ng));
            if let Some((t0, t1)) = extent(m, &seg.ray, seg.t_end) {
                l += march_camera_segment(
                    scene,
                    rm,
                    m,
                    medium,
                    &seg,
                    (t0, t1),
                    &mut tr,
                    &mut budget,
                    counters,
                );
            }
            if max_component(tr) < rm.cutoff_transmittance {
                return l;
            }
        }
        let Some(h) = hit else {
            if let Some(env) = scene.environment()
                && let Light::Environment { radiance } = scene.lights[env]
            {
                l += tr * radiance;
            }
            return l;
        };
        let surface = &scene.surfaces[h.mesh as usize];
        l += tr * surface.material.emitted(h.ng, ray.d);
        if surface.material == Material::Null {
            medium = scene.medium_after(&h, ray.d, medium, &mut counters.medium_mismatches);
            let start = scene.spawn(&h, ray.d, medium);
            (ray, left) = (Ray::new(start.o, ray.d), start.surface);
            continue;
        }
        let material = surface.material;
        let d_in = ray.d;
        let side = if d_in.dot(h.ng) < 0.0 { h.ng } else { -h.ng };
        let ns = h.ns;
        l += tr
            * direct_light(
                scene,
                rm,
                h.p,
                Some(&h),
                medium,
                Lobe::Surface {
                    material,
                    d_in,
                    ns,
                    side,
                },
                counters,
            );
        return l;
    }
    l
}

/// The part of `[0, t_end]` where medium `m` can be non-zero along `ray`.
fn extent(m: &Medium, ray: &Ray, t_end: f32) -> Option<(f32, f32)> {
    match m.bounds() {
        None => Some((0.0, t_end)),
        Some((lo, hi)) => {
            let inv = ray.d.recip();
            let a = (lo - ray.o) * inv;
            let b = (hi - ray.o) * inv;
            let tmin = a.min(b);
            let tmax = a.max(b);
            let t0 = tmin.x.max(tmin.y).max(tmin.z).max(0.0);
            let t1 = tmax.x.min(tmax.y).min(tmax.z).min(t_end);
            // NaN from 0 * inf (a ray in a slab face) fails both tests: skip it.
            if t0 < t1 { Some((t0, t1)) } else { None }
        }
    }
}

/// What is left of a camera ray's step allowance.
struct StepBudget {
    left: u64,
}

impl StepBudget {
    /// Steps for a piece of the ray that wants `wanted` (at least 1 each).
    fn take(&mut self, wanted: u64) -> u64 {
        let n = wanted.min(self.left).max(1);
        self.left = self.left.saturating_sub(n);
        n
    }
}

/// Integrates in-scattering and emission over `[t0, t1]` of a camera ray in
/// medium `m`, updating the camera transmittance `tr`. `t1` may be infinite
/// (an unbounded medium and no geometry ahead): then the ray is marched to
/// the scene bounds and the tail beyond is added as the module docs say.
#[allow(clippy::too_many_arguments)]
fn march_camera_segment(
    scene: &Scene,
    rm: &RayMarchSettings,
    m: &Medium,
    medium: Option<u32>,
    seg: &MediumSegment,
    (t0, t1): (f32, f32),
    tr: &mut Rgb,
    budget: &mut StepBudget,
    counters: &mut Counters,
) -> Rgb {
    let ray = &seg.ray;
    let phase = m.phase();
    let d_in = ray.d;
    let in_scattered = |p: Vec3, sigma_s: Rgb, counters: &mut Counters| -> Rgb {
        if max_component(sigma_s) > 0.0 {
            sigma_s
                * direct_light(
                    scene,
                    rm,
                    p,
                    None,
                    medium,
                    Lobe::Phase { phase, d_in },
                    counters,
                )
        } else {
            Rgb::ZERO
        }
    };
    // Distances along the ray are f64: at t = 400 (the sky scenes, in km) the
    // f32 spacing is 3e-5, 0.15% of a 0.02 step, and rounding each step's ends
    // in f32 jittered the step lengths by that much.
    let source = |t: f64, counters: &mut Counters| -> (Rgb, Rgb) {
        let p = seg.point_f64(&scene.geometry, t);
        let (sigma_a, sigma_s) = m.sigma_a_s(p);
        let mut s = in_scattered(p, sigma_s, counters);
        if m.has_emission() {
            s += sigma_a * m.emission();
        }
        (s, sigma_a + sigma_s)
    };
    // Radiance and optical depth are accumulated in f64, and the camera
    // transmittance is always exp(-accumulated depth): no drift from
    // multiplying hundreds of f32 factors.
    let tr0 = tr.as_dvec3();
    let mut tau = DVec3::ZERO;
    let mut l = DVec3::ZERO;
    let transmit = |tau: DVec3| tr0 * DVec3::new((-tau.x).exp(), (-tau.y).exp(), (-tau.z).exp());
    // An infinite segment is marched up to the scene bounds and a distance R
    // beyond; the tail after.
    let (t_march, tail_scale) = if t1.is_finite() {
        (t1, 0.0)
    } else {
        tail_start(rm, ray, t0)
    };
    // Pieces between the density's kinks (module docs, "Steps"), each cut
    // into its own equal steps; one piece where there are none.
    let mut cuts = Vec::new();
    if rm.align_kinks && t1.is_finite() {
        kink_cuts(m, ray, t0, t1, rm.step, &mut cuts);
    }
    let (t0, t_march) = (t0 as f64, t_march as f64);
    let mut cached: Option<(Rgb, Rgb)> = None;
    let mut cut = false;
    let cutoff = rm.cutoff_transmittance as f64;
    let max_depth = rm.max_step_depth as f64;
    let mut piece_start = t0;
    'pieces: for k in 0..=cuts.len() {
        // With the budget spent, the rest of the segment is one piece (one
        // step): at most one step past `max_steps` per segment, as before.
        let last_piece = k == cuts.len() || budget.left == 0;
        let piece_end = if last_piece { t_march } else { cuts[k] };
        let (pa, length) = (piece_start, piece_end - piece_start);
        piece_start = piece_end;
        let n = budget.take(((length / rm.step as f64).ceil() as u64).max(1));
        let h = length / n as f64;
        counters.march_steps += n;
        for i in 0..n {
            let a0 = pa + i as f64 * h;
            let b0 = if i + 1 < n {
                pa + (i + 1) as f64 * h
            } else {
                piece_end
            };
            // Sub-steps of an optically thick step (module docs), chosen one at
            // a time, each by the extinction at its own middle in the channels
            // not yet cut off: a dense channel stops shortening the sub-steps
            // once it is cut off (round 11: a channel of 1e7 cut every step into
            // 2e6 sub-steps, took the ray's whole budget and left the later
            // segments black), and empty space next to a dense voxel is not cut
            // by the voxel's extinction (round 13: the step's middle in a voxel
            // of 1e14 cut the empty start of the step into sub-steps of 1e-15
            // until the budget was spent). Each sub-step past the first takes
            // one from the ray's budget; with none left the rest of the step is
            // one sub-step.
            let mut a = a0;
            while a < b0 {
                let t_now = transmit(tau);
                let live = |st: DVec3, h: f64| {
                    let d = |s: f64, t: f64| if t > cutoff && t > 0.0 { s * h } else { 0.0 };
                    d(st.x, t_now.x).max(d(st.y, t_now.y)).max(d(st.z, t_now.z))
                };
                let mut b = b0;
                if budget.left > 0 {
                    let depth_of = |h: f64| {
                        let (sa, ss) = m.sigma_a_s(seg.point_f64(&scene.geometry, a + 0.5 * h));
                        live((sa + ss).as_dvec3(), h)
                    };
                    let h = sub_step_length(b0 - a, max_depth, depth_of);
                    if a + h > a && a + h < b0 {
                        b = a + h;
                        budget.left -= 1;
                        counters.march_steps += 1;
                    }
                }
                let hh = b - a;
                let t_a = transmit(tau);
                match rm.rule {
                    QuadratureRule::Left => {
                        let (s, st) = source(a, counters);
                        let (s, st) = (s.as_dvec3(), st.as_dvec3());
                        l += thick_or(t_a, s, st, hh, max_depth, t_a * s * hh);
                        tau += st * hh;
                    }
                    QuadratureRule::Midpoint => {
                        let (s, st) = source(0.5 * (a + b), counters);
                        let (s, st) = (s.as_dvec3(), st.as_dvec3());
                        let rule = transmit(tau + st * (0.5 * hh)) * s * hh;
                        l += thick_or(t_a, s, st, hh, max_depth, rule);
                        tau += st * hh;
                    }
                    QuadratureRule::Trapezoid => {
                        let (sa, sta) = match cached {
                            Some(c) => c,
                            None => source(a, counters),
                        };
                        let (sb, stb) = source(b, counters);
                        let (sa, sta, sb, stb) =
                            (sa.as_dvec3(), sta.as_dvec3(), sb.as_dvec3(), stb.as_dvec3());
                        let tau_b = tau + (sta + stb) * (0.5 * hh);
                        let rule = (t_a * sa + transmit(tau_b) * sb) * (0.5 * hh);
                        l += thick_or(t_a, 0.5 * (sa + sb), 0.5 * (sta + stb), hh, max_depth, rule);
                        tau = tau_b;
                        cached = Some((sb.as_vec3(), stb.as_vec3()));
                    }
                }
                if max_component(transmit(tau).as_vec3()) < rm.cutoff_transmittance {
                    cut = true;
                    break 'pieces;
                }
                a = b;
            }
        }
        if last_piece {
            break;
        }
    }
    if !t1.is_finite() && !cut {
        let t_b = transmit(tau);
        // Only homogeneous media are unbounded: constant coefficients.
        let (sigma_a, sigma_s) = m.sigma_a_s(ray.at(t_march as f32));
        let sigma_t = (sigma_a + sigma_s).as_dvec3();
        if m.has_emission() {
            let ratio = |a: f32, t: f64| if t > 0.0 { a as f64 / t } else { 0.0 };
            let sa = DVec3::new(
                ratio(sigma_a.x, sigma_t.x),
                ratio(sigma_a.y, sigma_t.y),
                ratio(sigma_a.z, sigma_t.z),
            );
            l += t_b * sa * m.emission().as_dvec3();
        }
        if tail_scale > 0.0 {
            l += t_b
                * tail_in_scattering(
                    rm,
                    ray,
                    (t_march, tail_scale),
                    sigma_t,
                    budget,
                    counters,
                    |p, c| in_scattered(p, sigma_s, c),
                );
        }
        // What reaches the environment: nothing through a channel with
        // sigma_t > 0 over an infinite path.
        let through = |t: f64, s: f64| if s > 0.0 { 0.0 } else { t };
        *tr = DVec3::new(
            through(t_b.x, sigma_t.x),
            through(t_b.y, sigma_t.y),
            through(t_b.z, sigma_t.z),
        )
        .as_vec3();
        return l.as_vec3();
    }
    *tr = transmit(tau).as_vec3();
    l.as_vec3()
}

/// Cuts closer than `step / KINK_MERGE` to the previous cut (or to an end of
/// the segment) are dropped: a kink that close to a step's end adds at most
/// `(1 / KINK_MERGE)^2` of the error of a kink in the step's middle.
const KINK_MERGE: f64 = 1024.0;

/// The cuts of the segment `[t0, t1]` of `ray` in medium `m` at the kinks
/// of its density ([`Medium::kinks`]), strictly inside and increasing,
/// written to `out` (cleared first): those closer than `step / KINK_MERGE`
/// to the previous cut or to an end are dropped.
fn kink_cuts(m: &Medium, ray: &Ray, t0: f32, t1: f32, step: f32, out: &mut Vec<f64>) {
    out.clear();
    m.kinks(ray, t0, t1, out);
    if out.is_empty() {
        return;
    }
    if !out.is_sorted() {
        out.sort_by(f64::total_cmp);
    }
    let tol = step as f64 / KINK_MERGE;
    let (t0, t1) = (t0 as f64, t1 as f64);
    let mut last = t0;
    out.retain(|&t| {
        let keep = t - last >= tol && t1 - t >= tol;
        if keep {
            last = t;
        }
        keep
    });
}

/// Most evaluations of the extinction that choose one sub-step.
const SUB_STEP_REFINEMENTS: u32 = 24;

/// The length of the next sub-step of a step whose `rest` is left: the
/// whole rest if its optical depth `depth_of(rest)` (the live channels'
/// extinction at the candidate's middle times its length) is at most
/// `max_depth`, else close to the longest candidate that is (within a
/// factor 2), found in a bracket: the first guess divides the rest by its
/// depth over `max_depth` (exact in a homogeneous medium), later ones take
/// the geometric mean of the longest accepted and the shortest refused
/// length. A guess from the extinction of the rest's middle alone, taken
/// as it came, made empty space beside a dense voxel crawl in sub-steps
/// sized for the voxel (hostile round 13). If no candidate is accepted
/// within [`SUB_STEP_REFINEMENTS`] evaluations, the shortest refused one,
/// a thick sub-step ([`thick_or`] integrates it).
fn sub_step_length(rest: f64, max_depth: f64, depth_of: impl Fn(f64) -> f64) -> f64 {
    let mut hi_depth = depth_of(rest);
    if hi_depth <= max_depth {
        return rest;
    }
    let (mut lo, mut hi) = (0.0f64, rest);
    for _ in 0..SUB_STEP_REFINEMENTS {
        let h = if lo > 0.0 {
            (lo * hi).sqrt()
        } else {
            hi / (hi_depth / max_depth).ceil()
        };
        if !(h > lo && h < hi) {
            break;
        }
        let d = depth_of(h);
        if d <= max_depth {
            lo = h;
            if hi <= 2.0 * lo || d >= 0.5 * max_depth {
                break;
            }
        } else {
            hi = h;
            hi_depth = d;
        }
    }
    if lo > 0.0 { lo } else { hi }
}

/// A sub-step's contribution per channel: `rule`, the quadrature rule's,
/// where the sub-step's optical depth `st h` is at most `max_depth`, and
/// where it is thicker (a channel cut off, whose sub-steps are no longer
/// shortened; the step budget spent; a sub-step shorter than the `f64`
/// spacing would be) the exact integral `t_a s (1 - e^(-st h)) / st` of the
/// source `s` and extinction `st` held at the rule's values from the
/// sub-step's start, of transmittance `t_a` (the exponential step of Max
/// 1995, "Optical models for direct volume rendering", IEEE TVCG 1(2)). The
/// rule's weight of a thick sub-step grows with its depth where the
/// contribution cannot exceed `t_a s / st` (hostile round 13: the left rule
/// read 183 for a truth of 1 in a channel of `sigma_a` 1e10 once cut off).
fn thick_or(t_a: DVec3, s: DVec3, st: DVec3, h: f64, max_depth: f64, rule: DVec3) -> DVec3 {
    let c = |t: f64, s: f64, st: f64, rule: f64| {
        let depth = st * h;
        if depth > max_depth {
            t * s * -(-depth).exp_m1() / st
        } else {
            rule
        }
    };
    DVec3::new(
        c(t_a.x, s.x, st.x, rule.x),
        c(t_a.y, s.y, st.y, rule.y),
        c(t_a.z, s.z, st.z, rule.z),
    )
}

/// Where the march of an infinite camera segment starting at `t0` ends and
/// the tail begins, and the tail's scale `R`: with `t_exit` where the ray
/// leaves the scene bounds (or `t0`), `R` is the distance from `ray(t_exit)`
/// to the farthest corner of the bounds (at least the distance to every light
/// and every closest approach of the ray to one, which so lies before
/// `t_exit + R`), and the march goes on to `t_exit + R`. `R = 0` (no tail)
/// without bounds.
fn tail_start(rm: &RayMarchSettings, ray: &Ray, t0: f32) -> (f32, f64) {
    let Some((lo, hi)) = rm.scene_bounds else {
        return (t0, 0.0);
    };
    let t_exit = exit_distance(rm.scene_bounds, ray).max(t0);
    let p = ray.at(t_exit);
    let far = (p - lo).abs().max((hi - p).abs()).length().max(rm.step);
    (t_exit + far, far as f64)
}

/// In-scattered radiance over `[t_b, inf)` of a camera ray in a homogeneous
/// medium of extinction `sigma_t`, relative to the transmittance at `t_b`:
/// the midpoint rule in `x = s / (s + R)`, `s = t - t_b`, on `ceil(R / step)`
/// nodes (`R` from [`tail_start`]; the integrand falls off like `1 / t^2`
/// beyond every light's closest approach, so in `x` it is smooth and tends to
/// a constant as `x -> 1`).
fn tail_in_scattering(
    rm: &RayMarchSettings,
    ray: &Ray,
    (t_b, r): (f64, f64),
    sigma_t: DVec3,
    budget: &mut StepBudget,
    counters: &mut Counters,
    in_scattered: impl Fn(Vec3, &mut Counters) -> Rgb,
) -> DVec3 {
    let n = budget.take((r / rm.step as f64).ceil() as u64);
    counters.march_steps += n;
    let mut l = DVec3::ZERO;
    for i in 0..n {
        let x = (i as f64 + 0.5) / n as f64;
        let s = r * x / (1.0 - x);
        let dt_dx = r / ((1.0 - x) * (1.0 - x));
        let t = t_b + s;
        let tr = DVec3::new(
            (-sigma_t.x * s).exp(),
            (-sigma_t.y * s).exp(),
            (-sigma_t.z * s).exp(),
        );
        if max_component(tr.as_vec3()) <= 0.0 {
            break;
        }
        let p = (ray.o.as_dvec3() + ray.d.as_dvec3() * t).as_vec3();
        l += tr * in_scattered(p, counters).as_dvec3() * (dt_dx / n as f64);
    }
    l
}

/// Distance along `ray` to where it leaves the box `bounds` (0 if it starts
/// outside and does not enter, or if there are no bounds).
fn exit_distance(bounds: Option<(Vec3, Vec3)>, ray: &Ray) -> f32 {
    let Some((lo, hi)) = bounds else {
        return 0.0;
    };
    let inv = ray.d.recip();
    let a = (lo - ray.o) * inv;
    let b = (hi - ray.o) * inv;
    let tmax = a.max(b);
    let tmin = a.min(b);
    let t1 = tmax.x.min(tmax.y).min(tmax.z);
    let t0 = tmin.x.max(tmin.y).max(tmin.z);
    // NaN (0 * inf in a face plane) or a miss: no distance inside.
    if t1 >= t0.max(0.0) { t1 } else { 0.0 }
}

#[inline]
fn exp_neg(x: Rgb) -> Rgb {
    Rgb::new((-x.x).exp(), (-x.y).exp(), (-x.z).exp())
}

/// The scattering function at a point the marcher lights: the phase function
/// (`d_in` the direction of travel) or a surface's BSDF times cosine (zero
/// on the far side of the geometric normal, `side` the normal on the side
/// the light arrives from).
#[derive(Clone, Copy)]
enum Lobe<'a> {
    Phase {
        phase: &'a PhaseFunction,
        d_in: Vec3,
    },
    Surface {
        material: Material,
        d_in: Vec3,
        ns: Vec3,
        side: Vec3,
    },
}

impl Lobe<'_> {
    /// `f(d)` and the solid-angle density with which [`Lobe::sample`]
    /// picks `d`.
    fn eval_pdf(&self, d: Vec3) -> (Rgb, f32) {
        match *self {
            Lobe::Phase { phase, d_in } => {
                let (v, pdf) = phase.eval_pdf(d_in, d);
                (Rgb::splat(v), pdf)
            }
            Lobe::Surface {
                material,
                d_in,
                ns,
                side,
            } => {
                if d.dot(side) <= 0.0 {
                    (Rgb::ZERO, 0.0)
                } else {
                    material.eval(d_in, d, ns)
                }
            }
        }
    }

    /// The direction the scattering function's exact sampling maps `u` to,
    /// with `f / pdf` there (`None` where `f` is zero).
    fn sample(&self, u: Vec2) -> Option<(Vec3, Rgb)> {
        match *self {
            Lobe::Phase { phase, d_in } => {
                let s = phase.sample(d_in, u);
                (s.pdf > 0.0).then(|| (s.d_out, Rgb::splat(s.value / s.pdf)))
            }
            Lobe::Surface {
                material,
                d_in,
                ns,
                side,
            } => {
                let s = material.sample(d_in, ns, u)?;
                (s.d_out.dot(side) > 0.0).then_some((s.d_out, s.weight))
            }
        }
    }
}

/// Point `i` of the Fibonacci lattice of `n` points in the unit square:
/// `((i + 1/2) / n, frac((i + 1/2) / phi))`, the points the scattering
/// function's sampling maps to the directions of [`direct_light`]'s lobe
/// rules. Both coordinates are offset by half a point: with `frac(i / phi)`
/// point 0 lay on the square's edge, which the cosine hemisphere's
/// concentric map takes to the horizon, where it was dropped (a diffuse
/// surface under an environment read `1 - 1/n` of its value; hostile
/// round 7).
fn lattice(i: u32, n: u32) -> Vec2 {
    let inv_phi = 0.618_033_988_749_894_9_f64;
    Vec2::new(
        ((i as f64 + 0.5) / n as f64) as f32,
        ((i as f64 + 0.5) * inv_phi).fract() as f32,
    )
}

/// Whether the scattering function is broad enough for the spherical
/// Fibonacci directions: the [`RESOLVING_DIRECTIONS`] of them integrate its
/// density to 1 within [`FIBONACCI_RESOLVES`]. Where they do (diffuse
/// surfaces, HG up to about g = 0.6), the environment is integrated over
/// the Fibonacci directions weighted by `f`, which converges faster for
/// smooth lobes than the lattice mapped through the sampling, and area
/// lights over their centroids alone; where they do not, a lobe can fall
/// between fixed points, and the rules that follow the lobe take over. The
/// choice depends on the lobe alone, not on `environment_directions`, so
/// the error estimate's coarse render makes the same one.
fn fibonacci_resolves(lobe: &Lobe) -> bool {
    let n = RESOLVING_DIRECTIONS;
    let w = 4.0 * std::f64::consts::PI / n as f64;
    // A narrow peak of small weight (0.009 of HG -0.99999 in a mixture)
    // barely moves the integral but can carry most of the light from a
    // small lamp (hostile round 7: -76%): no peak may be denser than one
    // Fibonacci cell's share.
    if let Lobe::Phase { phase, .. } = lobe {
        let peak = phase.eval_mu(1.0).max(phase.eval_mu(-1.0)) as f64;
        if peak.is_nan() || peak * w > 1.0 {
            return false;
        }
    }
    let total: f64 = (0..n)
        .map(|i| lobe.eval_pdf(fibonacci_sphere(i, n)).1 as f64 * w)
        .sum();
    (total - 1.0).abs() <= FIBONACCI_RESOLVES
}

/// The Fibonacci directions [`fibonacci_resolves`] integrates over (the
/// default `environment_directions`).
const RESOLVING_DIRECTIONS: u32 = 64;

/// The error of the Fibonacci directions' integral of the scattering
/// function's density up to which they count as resolving it (1%).
const FIBONACCI_RESOLVES: f64 = 1e-2;

/// The first surface along `d` from `start` that is not a `null`
/// interface (at most 256 interfaces are passed).
fn first_opaque(scene: &Scene, start: Vec3, d: Vec3) -> Option<SurfaceHit> {
    let mut o = start;
    for _ in 0..256 {
        let h = scene
            .geometry
            .intersect(&Ray::new(o, d), 0.0, f32::INFINITY)?;
        if scene.surfaces[h.mesh as usize].material != Material::Null {
            return Some(h);
        }
        o = scene.spawn(&h, d, None).o;
    }
    None
}

/// Deterministic direct light at `p`: sum over lights of
/// `f(d) * T(p -> light) * L`, where `f` is the scattering function
/// (`lobe`: the phase function, or the BSDF times cosine). `surface` is the
/// hit at a surface point `p` (shadow rays leave from [`Scene::spawn`] of
/// it), `None` for a point in a medium.
///
/// Point and directional lights are exact. The environment is integrated
/// over the `environment_directions` spherical Fibonacci directions
/// weighted by `f` where they resolve the scattering function
/// ([`fibonacci_resolves`]), else over its own directions: the points of a
/// Fibonacci lattice mapped through its exact sampling, each weighted
/// `f / pdf / n`, which integrates `f` exactly and resolves any lobe width.
/// An area light is integrated by its sub-triangle centroids alone where
/// the Fibonacci directions resolve the lobe, else by two rules combined
/// with deterministic balance-heuristic weights: its
/// sub-triangle centroids (density `dist^2 / (A cos)` per solid angle),
/// weighted `p_light / (p_light + p_f)`, and the same lattice directions
/// (density `p_f`) that reach it, weighted `p_f / (p_light + p_f)`. The
/// weights sum to 1 at every direction, so the sum is the integral in the
/// limit of both rules, and each rule handles what it resolves: a lobe
/// narrower than the centroids' spacing by the lattice, a small lamp under
/// a broad lobe by the centroids. (Before 2026-12-24 both lights used their
/// own fixed points weighted by `f` alone: under HG 0.999 single scattering
/// read 50% low, and the coarse companion behind `voltrace.raymarch_error`
/// missed the lobe alike; hostile round 6, `tests/raymarch_lobes.rs`.)
///
/// A phase mixture the Fibonacci directions do not resolve is integrated
/// component by component under the environment and area lights (`sum_k
/// w_k` of each component's own rules; point and directional lights take the
/// whole mixture): its lattice mapped through the mixture's sampling puts
/// `w_k n` points in component `k`, and a sharp component of small weight
/// carrying most of a small lamp's light got less than one (0.009 of HG
/// -0.99999 read +72%, its error estimate 96%; hostile round 7).
fn direct_light(
    scene: &Scene,
    rm: &RayMarchSettings,
    p: Vec3,
    surface: Option<&SurfaceHit>,
    medium: Option<u32>,
    lobe: Lobe,
    counters: &mut Counters,
) -> Rgb {
    if let Lobe::Phase {
        phase: PhaseFunction::Mixture(mixture),
        d_in,
    } = lobe
    {
        // Decided once here: a resolved mixture's rules below reuse it.
        if fibonacci_resolves(&lobe) {
            return lights_by_rules(
                scene,
                rm,
                p,
                surface,
                medium,
                lobe,
                LightKinds::All,
                Some(true),
                counters,
            );
        }
        let mut sum = lights_by_rules(
            scene,
            rm,
            p,
            surface,
            medium,
            lobe,
            LightKinds::Exact,
            Some(false),
            counters,
        );
        for (w, component) in mixture.components() {
            let phase = PhaseFunction::from(*component);
            let part = Lobe::Phase {
                phase: &phase,
                d_in,
            };
            sum += w * lights_by_rules(
                scene,
                rm,
                p,
                surface,
                medium,
                part,
                LightKinds::Quadrature,
                None,
                counters,
            );
        }
        return sum;
    }
    lights_by_rules(
        scene,
        rm,
        p,
        surface,
        medium,
        lobe,
        LightKinds::All,
        None,
        counters,
    )
}

/// Which of the lights [`lights_by_rules`] sums over.
#[derive(Clone, Copy, PartialEq, Eq)]
enum LightKinds {
    All,
    /// Point and directional lights (exact for any lobe).
    Exact,
    /// The environment and area lights (quadratures).
    Quadrature,
}

/// [`direct_light`] of the lights of `kinds` for one lobe, by the rules
/// described there; `resolved` is [`fibonacci_resolves`] of the lobe if the
/// caller already knows it.
#[allow(clippy::too_many_arguments)]
fn lights_by_rules(
    scene: &Scene,
    rm: &RayMarchSettings,
    p: Vec3,
    surface: Option<&SurfaceHit>,
    medium: Option<u32>,
    lobe: Lobe,
    kinds: LightKinds,
    resolved: Option<bool>,
    counters: &mut Counters,
) -> Rgb {
    let f = |d: Vec3| lobe.eval_pdf(d).0;
    // Whether the Fibonacci directions resolve the lobe: once per point,
    // and only for the lights that ask.
    let resolved = resolved.map_or_else(std::cell::OnceCell::new, std::cell::OnceCell::from);
    let resolves = || *resolved.get_or_init(|| fibonacci_resolves(&lobe));
    let mut sum = Rgb::ZERO;
    let origin_for = |d: Vec3| match surface {
        Some(h) => scene.spawn(h, d, medium),
        None => RayStart::from(p),
    };
    for light in &scene.lights {
        let exact = matches!(light, Light::Point { .. } | Light::Directional { .. });
        if (exact && kinds == LightKinds::Quadrature) || (!exact && kinds == LightKinds::Exact) {
            continue;
        }
        match light {
            Light::Point {
                position,
                intensity,
            } => {
                let to = *position - p;
                let dist = to.length();
                if dist == 0.0 {
                    continue;
                }
                let d = to / dist;
                let fv = f(d);
                if max_component(fv) <= 0.0 {
                    continue;
                }
                let o = origin_for(d);
                let end = ShadowEnd::Point {
                    dist: (*position - o.o).dot(d),
                    at: *position,
                };
                let t = transmittance(scene, rm, o, d, end, medium, counters);
                sum += fv * t * *intensity / (dist * dist);
            }
            Light::Directional {
                direction,
                irradiance,
            } => {
                let d = -*direction;
                let fv = f(d);
                if max_component(fv) <= 0.0 {
                    continue;
                }
                let end = ShadowEnd::Distance(f32::INFINITY);
                let t = transmittance(scene, rm, origin_for(d), d, end, medium, counters);
                sum += fv * t * *irradiance;
            }
            Light::Environment { radiance } => {
                let n = rm.environment_directions;
                if resolves() {
                    let w = 4.0 * PI / n as f32;
                    for i in 0..n {
                        let d = fibonacci_sphere(i, n);
                        let fv = f(d);
                        if max_component(fv) <= 0.0 {
                            continue;
                        }
                        let end = ShadowEnd::Distance(f32::INFINITY);
                        let t = transmittance(scene, rm, origin_for(d), d, end, medium, counters);
                        sum += fv * t * *radiance * w;
                    }
                    continue;
                }
                for i in 0..n {
                    let Some((d, w)) = lobe.sample(lattice(i, n)) else {
                        continue;
                    };
                    if max_component(w) <= 0.0 {
                        continue;
                    }
                    let end = ShadowEnd::Distance(f32::INFINITY);
                    let t = transmittance(scene, rm, origin_for(d), d, end, medium, counters);
                    sum += w * t * *radiance / n as f32;
                }
            }
            Light::Area(a) => {
                // A lobe the Fibonacci directions resolve is broad enough for
                // the centroids alone (the lattice would add its own coarse
                // quadrature error); a sharper one gets both rules.
                let both = !resolves();
                let k = rm.light_points;
                let prims = scene.geometry.mesh_prims(a.mesh);
                for prim in prims {
                    let [v0, v1, v2] = scene.geometry.triangle(prim);
                    // Area and normal in f64: a sliver's f32 cross product
                    // cancels (round 13).
                    let area = scene.geometry.triangle_area(prim);
                    if area == 0.0 {
                        continue;
                    }
                    let ng_l = scene.geometry.normal(prim);
                    let da = (area / (k * k) as f64) as f32;
                    for q in subtriangle_centroids(v0, v1, v2, k) {
                        let to = q - p;
                        let dist2 = to.length_squared();
                        if dist2 == 0.0 {
                            continue;
                        }
                        let dist = dist2.sqrt();
                        let d = to / dist;
                        let facing = ng_l.dot(d) < 0.0;
                        if !(a.two_sided || facing) {
                            continue;
                        }
                        let (fv, p_f) = lobe.eval_pdf(d);
                        if max_component(fv) <= 0.0 {
                            continue;
                        }
                        let cos_l = ng_l.dot(d).abs();
                        let p_light = (dist2 / (cos_l * a.area)) as f64;
                        // A grazing point (`cos_l` = 0, `p_light` infinite)
                        // adds nothing either way: weight 1 keeps it a 0.
                        let w = if both && p_light.is_finite() {
                            p_light / (p_light + p_f as f64)
                        } else {
                            1.0
                        };
                        if w.is_nan() || w <= 0.0 {
                            continue;
                        }
                        let o = origin_for(d);
                        let end = ShadowEnd::Surface(prim);
                        let t = transmittance(scene, rm, o, d, end, medium, counters);
                        sum += fv * t * a.radiance * (cos_l * da / dist2) * w as f32;
                    }
                }
                // The lattice directions that reach the lamp.
                let n = if both { rm.environment_directions } else { 0 };
                for i in 0..n {
                    let Some((d, wf)) = lobe.sample(lattice(i, n)) else {
                        continue;
                    };
                    let o = origin_for(d);
                    let Some(h) = first_opaque(scene, o.o, d) else {
                        continue;
                    };
                    if h.mesh != a.mesh || !(a.two_sided || h.ng.dot(d) < 0.0) {
                        continue;
                    }
                    let dist2 = (h.p - p).length_squared();
                    let cos_l = h.ng.dot(d).abs();
                    let p_f = lobe.eval_pdf(d).1 as f64;
                    let p_light = (dist2 / (cos_l * a.area)) as f64;
                    let w = p_f / (p_light + p_f);
                    if w.is_nan() || w <= 0.0 || w.is_infinite() {
                        continue;
                    }
                    let end = ShadowEnd::Surface(h.prim);
                    let t = transmittance(scene, rm, o, d, end, medium, counters);
                    sum += wf * t * a.radiance * (w as f32 / n as f32);
                }
            }
        }
    }
    sum
}

/// Centroids of the `k^2` similar sub-triangles of a triangle (each of area
/// `area / k^2`).
fn subtriangle_centroids(v0: Vec3, v1: Vec3, v2: Vec3, k: u32) -> impl Iterator<Item = Vec3> {
    let kf = k as f32;
    let e1 = (v1 - v0) / kf;
    let e2 = (v2 - v0) / kf;
    (0..k).flat_map(move |i| {
        (0..k - i).flat_map(move |j| {
            let base = v0 + e1 * i as f32 + e2 * j as f32;
            let up = base + (e1 + e2) / 3.0;
            let down = if i + j + 1 < k {
                Some(base + (e1 + e2) * (2.0 / 3.0))
            } else {
                None
            };
            std::iter::once(up).chain(down)
        })
    })
}

/// Point `i` of the spherical Fibonacci set of `n` directions (equal areas
/// in z, golden-angle azimuths).
pub fn fibonacci_sphere(i: u32, n: u32) -> Vec3 {
    let golden = PI * (3.0 - 5.0f32.sqrt());
    let z = 1.0 - (2.0 * i as f32 + 1.0) / n as f32;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = golden * i as f32;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Deterministic transmittance through media and null interfaces; zero if an
/// opaque surface blocks the way.
fn transmittance(
    scene: &Scene,
    rm: &RayMarchSettings,
    origin: RayStart,
    d: Vec3,
    end: ShadowEnd,
    medium: Option<u32>,
    counters: &mut Counters,
) -> Rgb {
    walk_transmittance(
        scene,
        origin,
        d,
        end,
        medium,
        counters,
        |m, ray, t_end, _| {
            let m = &scene.media[m as usize];
            match extent(m, ray, t_end) {
                Some((t0, t1)) => exp_neg(if rm.exact_light_transmittance || m.is_homogeneous() {
                    m.optical_depth(ray, t0, t1)
                } else {
                    marched_optical_depth(m, ray, t0, t1, rm.step, rm.rule, rm.align_kinks)
                }),
                None => Rgb::ONE,
            }
        },
    )
}

/// Optical depth over `[t0, t1]` by the quadrature rule with steps no longer
/// than `step`. An unbounded segment in a homogeneous medium is handled by the
/// caller (closed form).
fn marched_optical_depth(
    m: &Medium,
    ray: &Ray,
    t0: f32,
    t1: f32,
    step: f32,
    rule: QuadratureRule,
    align_kinks: bool,
) -> Rgb {
    if !t1.is_finite() {
        return m.optical_depth(ray, t0, t1);
    }
    let sigma_t = |t: f32| {
        let (a, s) = m.sigma_a_s(ray.at(t));
        a + s
    };
    let piece = |t0: f32, t1: f32| {
        let n = (((t1 - t0) / step).ceil() as u64).max(1);
        let h = (t1 - t0) / n as f32;
        let mut tau = Rgb::ZERO;
        for i in 0..n {
            let a = t0 + i as f32 * h;
            tau += match rule {
                QuadratureRule::Left => sigma_t(a) * h,
                QuadratureRule::Midpoint => sigma_t(a + 0.5 * h) * h,
                QuadratureRule::Trapezoid => (sigma_t(a) + sigma_t(a + h)) * (0.5 * h),
            };
        }
        tau
    };
    let mut cuts = Vec::new();
    if align_kinks {
        kink_cuts(m, ray, t0, t1, step, &mut cuts);
    }
    if cuts.is_empty() {
        return piece(t0, t1);
    }
    // Each piece between kinks gets its own equal steps (module docs,
    // "Steps"); the cuts are rounded to `f32` like the ray's other distances
    // here, and rounding can only merge two of them.
    let mut tau = Rgb::ZERO;
    let mut a = t0;
    for &c in &cuts {
        let c = c as f32;
        if c > a {
            tau += piece(a, c);
            a = c;
        }
    }
    if t1 > a {
        tau += piece(a, t1);
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subtriangles_cover_the_triangle_with_k_squared_points() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        for k in 1..6 {
            let pts: Vec<Vec3> = subtriangle_centroids(a, b, c, k).collect();
            assert_eq!(pts.len() as u32, k * k);
            let mean = pts.iter().copied().sum::<Vec3>() / pts.len() as f32;
            assert!((mean - Vec3::new(1.0 / 3.0, 1.0 / 3.0, 0.0)).length() < 1e-5);
            assert!(
                pts.iter()
                    .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x + p.y <= 1.0)
            );
        }
    }

    #[test]
    fn fibonacci_directions_are_unit_and_balanced() {
        let n = 200;
        let mut s = Vec3::ZERO;
        for i in 0..n {
            let d = fibonacci_sphere(i, n);
            assert!((d.length() - 1.0).abs() < 1e-5);
            s += d;
        }
        assert!(s.length() / (n as f32) < 1e-2);
    }
}
