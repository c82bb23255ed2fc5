//! The creases of a scene's surfaces: for each triangle, the triangles that
//! share its edges, so that a new ray's origin near an inside corner can be
//! kept on the room's side of the adjacent wall ([`Creases::keep_inside`]).
//!
//! **Why.** A ray leaving a surface starts a few f32 spacings off it
//! ([`super::offset_ray_origin`]). Near an edge where another wall meets the
//! surface at an inside (concave) corner, those few spacings can carry the
//! origin onto the other wall's plane or past it, and the ray then passes
//! that wall: light leaks into a closed room along its edges. Moving along
//! the normal cannot cross a wall at 90 degrees, but a wall at an acute angle
//! is crossed by the normal move itself (it has a component `cos` of the
//! angle toward that wall), the move along the ray can reach it, and on a room
//! that is not aligned with the axes the rounding of each coordinate can.
//! A closed room with 18-degree corners 1e4 from the origin let in 2.1e-4 of
//! the sky, a rotated cube at 1e6 1.5e-4 (hostile round 11). No bound on the
//! offset avoids it, since the other wall can be any distance away; instead
//! the origin is checked, in f64, against the planes of the triangles across
//! the edges it is near, and moved back into the corner where it is not on
//! the right side of one.
//!
//! Neighbours are found by the bit patterns of the edges' end points (with
//! `-0.0 == 0.0`), across meshes, so a room of separate quads that share
//! their corners is covered as a welded mesh is. An edge used by more than
//! two triangles (non-manifold) has no neighbour here, nor does a surface
//! that only touches another without sharing vertices (a box standing on a
//! floor), nor a wall that meets the triangle at a vertex only (other than
//! across a coplanar neighbour's far edges). A version that took every
//! triangle around each vertex as a wall (to cover polygon caps fanned from
//! one corner) was tried and dropped: the planes of nearly coplanar
//! neighbours that meet at a vertex only, folded by the rounding of their
//! corners, cross the triangle's within the wall, and moving origins out of
//! them moved some by units (a rotated L room at 1e5 read 0.26 of the sky).

use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// No neighbour across this edge.
const NONE: u32 = u32::MAX;

/// Two neighbours whose unit normals' cross product is shorter than this
/// (2^-30) are coplanar (within the f64 rounding of the normals): the offset
/// along the normal keeps an origin off both, and there is no corner.
const COPLANAR_SIN: f64 = 1.0 / (1u64 << 30) as f64;

/// The edge neighbours of every triangle and the sharpest crease it makes
/// with them.
#[derive(Clone, Debug, Default)]
pub struct Creases {
    /// Per triangle, per edge `k` (from vertex `k` to vertex `k + 1 mod 3`),
    /// the triangle across it, or [`NONE`].
    neighbours: Vec<[u32; 3]>,
    /// Per triangle, for its front (the side its geometric normal points to)
    /// and its back, the least `sin` of the angle between its normal and the
    /// normal of a wall that rises on that side ([`Creases::walls`]: so the
    /// distance from a point at distance `r` from the edges to such a wall's
    /// plane is at least `r` times this); infinity for a side without such
    /// walls (the outside of a convex mesh, a flat quad).
    sharpness: Vec<[f32; 2]>,
}

impl Creases {
    /// Finds the edge neighbours of `tris` by their end points' bit patterns
    /// (two sorts: the corners, then the edges; no hashing, so the result is
    /// deterministic).
    pub fn new(tris: &[[Vec3; 3]]) -> Self {
        let mut neighbours = vec![[NONE; 3]; tris.len()];
        // Corner numbers are u32 (beyond 1.4e9 triangles: no neighbours).
        if tris.len() < (u32::MAX / 3) as usize {
            Self::find_neighbours(tris, &mut neighbours);
        }
        let mut creases = Self {
            neighbours,
            sharpness: Vec::new(),
        };
        let units: Vec<DVec3> = tris
            .par_iter()
            .map(|&t| normal64(t).normalize_or_zero())
            .collect();
        let unit = |j: u32| units[j as usize];
        creases.sharpness = (0..tris.len() as u32)
            .into_par_iter()
            .map(|i| {
                let t = tris[i as usize].map(|v| v.as_dvec3());
                let n = unit(i);
                let mut least = [f32::INFINITY; 2];
                creases.walls(unit, i, |_, _, w| {
                    let s = n.cross(unit(w)).length();
                    let rise = n.dot(far_vertex(n, t[0], tris[w as usize]) - t[0]);
                    // A wall in the plane (rise 0) rises on neither side.
                    for (side, sign) in [(0, 1.0), (1, -1.0)] {
                        if rise * sign > 0.0 || s.is_nan() {
                            least[side] = least[side].min((s * (1.0 - 1e-6)) as f32);
                        }
                    }
                });
                least
            })
            .collect();
        creases
    }

    /// Fills `neighbours` (all [`NONE`] on entry) from the bit patterns of
    /// the corners: each corner welded to the least-numbered corner with the
    /// same position (one sort of `key << 32 | corner` in a `u128`), then
    /// every edge of two distinct welded corners as `lo << 96 | hi << 64 |
    /// 3 triangle + edge`, sorted, so that the uses of one edge are adjacent;
    /// an edge used exactly twice joins its two triangles. Sorting packed
    /// integers rather than tuples halves the time (0.33 s to about 0.15 s
    /// for 1M triangles on 2 threads).
    fn find_neighbours(tris: &[[Vec3; 3]], neighbours: &mut [[u32; 3]]) {
        let key = |p: Vec3| {
            let z = |x: f32| u128::from(if x == 0.0 { 0u32 } else { x.to_bits() });
            z(p.x) << 96 | z(p.y) << 64 | z(p.z) << 32
        };
        let mut corners: Vec<u128> = tris
            .par_iter()
            .enumerate()
            .flat_map_iter(|(i, t)| (0..3).map(move |k| key(t[k]) | (3 * i + k) as u128))
            .collect();
        corners.par_sort_unstable();
        let mut ids = vec![0u32; corners.len()];
        for group in corners.chunk_by(|a, b| a >> 32 == b >> 32) {
            let first = group[0] as u32;
            for &c in group {
                ids[c as u32 as usize] = first;
            }
        }
        drop(corners);
        let mut edges: Vec<u128> = ids
            .par_chunks_exact(3)
            .enumerate()
            .filter(|(_, v)| v[0] != v[1] && v[1] != v[2] && v[2] != v[0])
            .flat_map_iter(|(i, v)| {
                (0..3).map(move |k| {
                    let (a, b) = (v[k], v[(k + 1) % 3]);
                    let (lo, hi) = (u128::from(a.min(b)), u128::from(a.max(b)));
                    lo << 96 | hi << 64 | (3 * i + k) as u128
                })
            })
            .collect();
        drop(ids);
        edges.par_sort_unstable();
        for uses in edges.chunk_by(|a, b| a >> 64 == b >> 64) {
            if let [x, y] = uses {
                let (x, y) = (*x as u64, *y as u64);
                let (i, k) = ((x / 3) as usize, (x % 3) as usize);
                let (j, l) = ((y / 3) as usize, (y % 3) as usize);
                if i != j {
                    neighbours[i][k] = j as u32;
                    neighbours[j][l] = i as u32;
                }
            }
        }
    }

    /// Calls `f(t, k, w)` for every wall `w` that meets triangle `prim` at
    /// an edge: across edge `k` of `t`, where `t` is `prim` or a coplanar
    /// edge neighbour of it (the other half of a quad: the walls at its far
    /// corners touch `prim` at a vertex only), `w` not coplanar with them.
    /// `unit(j)` is triangle `j`'s unit normal in f64.
    fn walls(&self, unit: impl Fn(u32) -> DVec3, prim: u32, mut f: impl FnMut(u32, usize, u32)) {
        let n = unit(prim);
        let coplanar = |j: u32| {
            let m = unit(j);
            n.cross(m).length() < COPLANAR_SIN && n.dot(m) > 0.0
        };
        for (k, &j) in self.neighbours[prim as usize].iter().enumerate() {
            if j == NONE {
                continue;
            }
            if !coplanar(j) {
                f(prim, k, j);
                continue;
            }
            for (l, &w) in self.neighbours[j as usize].iter().enumerate() {
                if w != NONE && w != prim && !coplanar(w) {
                    f(j, l, w);
                }
            }
        }
    }

    /// The sharpest crease of triangle `prim` on its front (`[0]`) and back
    /// (`[1]`) ([`Creases::sharpness`]).
    #[inline]
    pub fn sharpness(&self, prim: u32) -> [f32; 2] {
        self.sharpness[prim as usize]
    }

    /// `o`, the origin of a ray leaving triangle `prim` (of `tris`) along
    /// `dir`, or a point a few f32 spacings from it that lies strictly on the
    /// room's side of every neighbour's plane that `o` is not: for each edge
    /// whose neighbour rises on `dir`'s side of the triangle (an inside
    /// corner), the side of its plane the triangle's third vertex is on.
    /// The move is within the triangle's plane, perpendicular to the edge,
    /// so the distance off the triangle is kept; every side is then checked
    /// again in f64 after the rounding to f32, with a larger move if needed
    /// (four tries; else `o`, which is no worse than before). `o` itself is
    /// returned, untouched, wherever it is already on the right side of
    /// every such plane.
    #[inline(never)]
    pub fn keep_inside(&self, tris: &[[Vec3; 3]], prim: u32, dir: Vec3, o: Vec3) -> Vec3 {
        let a = tris[prim as usize].map(|v| v.as_dvec3());
        let n_a = (a[1] - a[0]).cross(a[2] - a[0]);
        let toward = if n_a.dot(dir.as_dvec3()) < 0.0 {
            -1.0
        } else {
            1.0
        };
        // The walls at inside corners: (unit normal toward the room, a point
        // of the plane, unit move within this plane away from the edge,
        // its rate of approach to the plane's room side).
        let mut walls: [Option<(DVec3, DVec3, DVec3, f64)>; 9] = [None; 9];
        let mut count = 0;
        let unit = |j: u32| normal64(tris[j as usize]).normalize_or_zero();
        self.walls(unit, prim, |t, k, j| {
            let t = tris[t as usize].map(|v| v.as_dvec3());
            let (e0, e1, third) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            // The neighbour's vertex furthest from this plane: it rises on
            // `dir`'s side for an inside corner.
            let far = far_vertex(n_a, e0, tris[j as usize]);
            if n_a.dot(far - e0) * toward <= 0.0 {
                return;
            }
            let n_b = normal64(tris[j as usize]).normalize_or_zero();
            let side = n_b.dot(third - e0);
            if side == 0.0 || !side.is_finite() {
                return;
            }
            let n_b = if side < 0.0 { -n_b } else { n_b };
            let edge = (e1 - e0).normalize_or_zero();
            let w = third - e0;
            let away = (w - edge * edge.dot(w)).normalize_or_zero();
            let rate = n_b.dot(away);
            if rate > 0.0 && count < walls.len() {
                walls[count] = Some((n_b, e0, away, rate));
                count += 1;
            }
        });
        if walls.iter().all(Option::is_none) {
            return o;
        }
        let ahead_of_self = |q: DVec3| n_a.dot(q - a[0]) * toward > 0.0;
        // Strictly inside with room for the triangle test's f64 crossing:
        // 2^-40 of the coordinates, far below an f32 spacing.
        let inside = |q: DVec3, n: DVec3, at: DVec3| {
            n.dot(q - at) > (q - at).abs().max_element() * 2f64.powi(-40)
        };
        let all_inside = |q: DVec3| {
            walls
                .iter()
                .flatten()
                .all(|&(n, at, _, _)| inside(q, n, at))
        };
        let o64 = o.as_dvec3();
        if all_inside(o64) {
            return o;
        }
        // One f32 spacing of the largest coordinate (at least the smallest
        // normal float).
        let spacing =
            (f64::from(o.abs().max_element()) * 2f64.powi(-23)).max(f64::from(f32::MIN_POSITIVE));
        let mut margin = 1.0;
        for _ in 0..4 {
            let mut q = o64;
            // Only the walls `q` is not inside of are moved away from (one
            // it is inside of already, by less than the margin, is left: a
            // shallow one, such as the other half of a quad folded by the
            // rounding of its corners, would otherwise move it far).
            for &(n, at, away, rate) in walls.iter().flatten() {
                if !inside(q, n, at) {
                    let want = margin * spacing * n.abs().element_sum();
                    q += away * ((want - n.dot(q - at)) / rate);
                }
            }
            let mut r = q.as_vec3();
            if !ahead_of_self(r.as_dvec3()) {
                // The rounding undid the distance off this plane: one f32
                // step per coordinate toward `dir`'s side.
                let step = |x: f32, n: f64| {
                    if n == 0.0 {
                        x
                    } else {
                        super::next_float(x, n as f32)
                    }
                };
                let n = n_a * toward;
                r = Vec3::new(step(r.x, n.x), step(r.y, n.y), step(r.z, n.z));
            }
            let r64 = r.as_dvec3();
            if r.is_finite() && ahead_of_self(r64) && all_inside(r64) {
                return r;
            }
            margin *= 4.0;
        }
        o
    }
}

/// The vertex of `t` furthest from the plane through `at` with normal `n`
/// (in f64).
fn far_vertex(n: DVec3, at: DVec3, t: [Vec3; 3]) -> DVec3 {
    t.map(|v| v.as_dvec3())
        .into_iter()
        .max_by(|x, y| n.dot(*x - at).abs().total_cmp(&n.dot(*y - at).abs()))
        .unwrap_or(at)
}

/// The f64 normal of a triangle as wound (not unit).
fn normal64(t: [Vec3; 3]) -> DVec3 {
    let [a, b, c] = t.map(|v| v.as_dvec3());
    (b - a).cross(c - a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::{box_mesh, quad};

    fn flat(meshes: &[crate::geometry::Mesh]) -> Vec<[Vec3; 3]> {
        meshes
            .iter()
            .flat_map(|m| (0..m.triangle_count()).map(|i| m.triangle(i)))
            .collect()
    }

    #[test]
    fn a_box_has_three_neighbours_per_triangle_and_right_angles() {
        let tris = flat(&[box_mesh(Vec3::splat(-1.0), Vec3::splat(1.0))]);
        let c = Creases::new(&tris);
        for (i, ns) in c.neighbours.iter().enumerate() {
            assert!(
                ns.iter().all(|&j| j != NONE && j as usize != i),
                "{i}: {ns:?}"
            );
            // One of them is the other half of the face (coplanar), so the
            // sharpest crease is a right angle, and the walls rise inside
            // (behind the outward normals).
            let [front, back] = c.sharpness(i as u32);
            assert!(
                front == f32::INFINITY && (back - 1.0).abs() < 1e-5,
                "{i}: {front} {back}"
            );
        }
    }

    #[test]
    fn separate_quads_meeting_at_an_edge_are_neighbours() {
        let floor = quad(
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        );
        let wall = quad(
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        );
        let tris = flat(&[floor, wall]);
        let c = Creases::new(&tris);
        let across: usize = c
            .neighbours
            .iter()
            .flatten()
            .filter(|&&j| j != NONE)
            .count();
        // Each quad's diagonal (2 uses) and the shared edge (2 uses).
        assert_eq!(across, 6, "{:?}", c.neighbours);
        // Every triangle sees the other quad rise on one side at a right
        // angle: the two at the shared edge across it, the other two across
        // their quad's diagonal.
        for s in &c.sharpness {
            let finite: Vec<f32> = s.iter().copied().filter(|x| x.is_finite()).collect();
            assert!(
                finite.len() == 1 && (finite[0] - 1.0).abs() < 1e-5,
                "{:?}",
                c.sharpness
            );
        }
    }

    /// An origin rounded onto the plane of a wall at an 18-degree corner is
    /// moved strictly inside, along its own plane; one already inside is
    /// kept as it is.
    #[test]
    fn an_origin_on_the_adjacent_wall_is_moved_into_the_corner() {
        // Floor y = c - 1 from x = c - 3 .. c + 3, a wall rising from its
        // left edge at 18 degrees (x - 3 y = const), at c = 1e4.
        let c = 1e4f32;
        let floor = [
            Vec3::new(c - 3.0, c - 1.0, c - 1.0),
            Vec3::new(c - 3.0, c - 1.0, c + 1.0),
            Vec3::new(c + 3.0, c - 1.0, c + 1.0),
        ];
        let wall = [
            Vec3::new(c - 3.0, c - 1.0, c + 1.0),
            Vec3::new(c - 3.0, c - 1.0, c - 1.0),
            Vec3::new(c + 3.0, c + 1.0, c - 1.0),
        ];
        let tris = vec![floor, wall];
        let cr = Creases::new(&tris);
        assert_eq!(cr.neighbours[0][0], 1);
        // On the wall's plane (x - 3 y = (c - 3) - 3 (c - 1)), above the floor.
        let y = c - 1.0 + 2.0 * 2f32.powi(-10);
        let x = (c - 3.0) - 3.0 * (c - 1.0) + 3.0 * y;
        let o = Vec3::new(x, y, c);
        let dir = Vec3::new(-0.8, 0.3, 0.1).normalize();
        let q = cr.keep_inside(&tris, 0, dir, o);
        let n_wall = normal64(wall).normalize();
        let side = n_wall
            .dot(floor[2].as_dvec3() - wall[0].as_dvec3())
            .signum();
        assert!(
            n_wall.dot(q.as_dvec3() - wall[0].as_dvec3()) * side > 0.0,
            "{o:?} -> {q:?}"
        );
        assert!(q.y > floor[0].y, "still above the floor: {q:?}");
        assert!(
            (q - o).abs().max_element() <= 64.0 * 2f32.powi(-10),
            "{o:?} -> {q:?}"
        );
        let inside = Vec3::new(c, c - 0.5, c);
        assert_eq!(cr.keep_inside(&tris, 0, dir, inside), inside);
    }
}
