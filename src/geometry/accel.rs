//! The ray-triangle acceleration structure. This is the only file of voltrace
//! that names obvhs types, so the BVH library can be swapped here alone.
//!
//! The tree is obvhs's compressed wide BVH (CWBVH, Ylitie, Karras and Laine
//! 2017, "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide
//! BVHs"), built with obvhs's PLOC builder. Triangles are tested with the
//! watertight algorithm of Woop, Benthin and Wald 2013, "Watertight
//! Ray/Triangle Intersection" (JCGT 2(1)), including its double-precision
//! fallback for edge functions that are exactly zero: a ray through a shared
//! edge or vertex of a closed mesh always hits at least one of the triangles
//! that share it, so rays cannot leak through closed (medium) boundaries.
//!
//! ## Range semantics
//!
//! A hit at parameter `t` is reported iff `t_min < t < t_max` (both strict)
//! and the triangle's plane is certainly in front of the origin. `t` is in
//! units of the ray direction's length (a distance when it is unit). Whether
//! the ray passes through a triangle is decided by the f32 watertight edge
//! test; `t` itself is the distance to the triangle's plane computed in f64
//! with an error bound ([`plane_crossing`]), so it is accurate to about
//! 1e-15 of the coordinates whatever the size of the triangle: a ray that
//! starts any representable distance off a surface finds it (issue 9: with
//! the f32 `t` of the watertight paper and its conservative error bound,
//! rays starting within ~1e-6 of a large triangle's size from it, at more
//! than 45 degrees from its normal, missed it). Rays that leave a surface
//! start at [`super::SurfaceHit::spawn_origin`] (the hit point moved off the
//! plane by more than its rounding error) with `t_min = 0`; the surface they
//! leave is then behind them. A ray started exactly on a plane sees `t = 0`
//! within rounding there, which is never reported.
//!
//! Degenerate triangles (zero or non-finite area) are left out of the tree and
//! are never hit. An empty triangle list gives an accelerator that never hits.
//!
//! ## Traversal
//!
//! obvhs builds the tree and provides the traversal loop (`traverse!`); the
//! ray-box test is this file's own (`NodeRay::node_hits`), which is
//! conservative under rounding (obvhs's is not, and it also culls boxes closer
//! than 1e-4, which would lose hits near ray origins).

use std::time::Duration;

// `UVec2` must be in scope for the `obvhs::traverse!` expansion.
use glam::{DVec3, UVec2, Vec3, Vec3A, Vec3Swizzles, Vec4, Vec4Swizzles};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::node::{CwBvhNode, extract_byte64};
use obvhs::triangle::Triangle;
use wide::{CmpGt, f32x8, i32x8};

use crate::math::Ray;

mod flat;

use flat::TrianglePack;

/// Up to this many (non-degenerate) triangles, [`Accel::new`] builds no tree
/// and tests every triangle eight at a time (`accel/flat.rs`); above it, the wide
/// BVH. Measured on the peer scenes' rays (docs/BENCHMARKS.md, "Few
/// triangles, no tree").
pub const FLAT_MAX: usize = 40;

/// How an [`Accel`] finds the triangles a ray may hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// obvhs's compressed wide BVH.
    Tree,
    /// No tree: every triangle tested, eight at a time.
    Flat,
}

/// A ray-triangle hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit, `t_min < t < t_max`: the f64 distance to
    /// the triangle's plane ([`plane_crossing`]) rounded to f32.
    pub t: f32,
    /// Index of the triangle in the list the accelerator was built from.
    pub prim: u32,
    /// Barycentric coordinate of vertex 1: the hit point is
    /// `(1 - b1 - b2) v0 + b1 v1 + b2 v2`.
    pub b1: f32,
    /// Barycentric coordinate of vertex 2.
    pub b2: f32,
}

/// `2^-22`: how close beyond a pass-through hit, relative to the scale
/// `|p|_inf + t` of the hit point `p = o + t d` and its distance, an opaque
/// hit must be to count as the same place ([`Closest`]). Coplanar
/// triangles' distances differ by an f32 rounding of `t` or of the
/// coordinates near `p` (each is its own plane's f64 distance rounded to
/// f32); this is 4 roundings. It is measured at the hit, not at the ray's
/// origin: a window of `2^-20 (|o|_inf + t)` (the first version) swallowed a
/// 1e-3 coat seen from 1000 units away, or a 0.005 gap in a scene
/// translated by 1e4 (hostile round 7). A layer thinner than the window
/// (`2.4e-7 (|p| + t)`: a 1e-3 coat seen from beyond about 4000 units) is
/// still merged with the surface under it.
pub const COINCIDENT_BOUND: f32 = 1.0 / (1u32 << 22) as f32;

/// The kinds of triangle a closest-hit query ranks at coincident hits
/// ([`Closest`]): an emitter, another opaque triangle, one rays pass
/// through.
pub(crate) const EMITTER: u8 = 0;
/// See [`EMITTER`].
pub(crate) const OPAQUE: u8 = 1;
/// See [`EMITTER`].
pub(crate) const PASSES: u8 = 2;

/// The bookkeeping of a closest-hit query that lets an opaque surface win
/// over a pass-through one (a medium boundary, an invisible mesh) hit at
/// the same place: a fog box resting on a floor, a room-sized medium box
/// whose faces lie on the walls, a lamp on a box's face. Without it the
/// tie went to whichever triangle came first or rounded shorter; at a
/// boundary the ray was then started past the plane and the surface in it
/// was never seen (hostile round 6: floors under a box read 0, a fogged
/// room's walls 13-93% dark, `tests/coincident_surfaces.rs`).
///
/// The rule: the closest hit, unless it passes through and an opaque hit
/// lies within `room(t) = (|o + t d|_inf + t) COINCIDENT_BOUND` beyond it; then
/// the closest such opaque hit. Likewise an emitter (an area light's
/// triangle) within `room` beyond an opaque hit outranks it: a lamp lying on
/// a floor or flush with a ceiling, which next-event estimation reaches
/// (its shadow rays stop short of the lamp's plane, so the floor in that
/// plane never occludes it), is what camera and reflected rays see too
/// (hostile round 13b: the lamp listed after the floor was invisible, and
/// the two MIS modes disagreed by 1.3-2%). Kept as the minimum of a key,
/// `t - room(t)` for an emitter, `t` for another opaque hit and `t +
/// room(t)` for a pass-through one (ties to the lower kind, then to the
/// first offered: the flat layout's list order), which orders every pair as
/// the rule does, so the answer does not depend on the order hits are found
/// in; the search's limit is `room` beyond the best key.
pub(crate) struct Closest {
    /// The best hit so far (`prim` = `u32::MAX` while there is none).
    best: Hit,
    /// Its key: infinite while there is none.
    key: f32,
    kind: u8,
    /// Where a hit can still win: at least `room` beyond `key` (an
    /// emitter's key is its `t - room`).
    limit: f32,
    /// `|o|_inf` of the ray.
    o_inf: f32,
    o: Vec3,
    d: Vec3,
    t_max: f32,
}

impl Closest {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray, t_max: f32) -> Self {
        Self {
            best: Hit {
                t: t_max,
                prim: u32::MAX,
                b1: 0.0,
                b2: 0.0,
            },
            key: f32::INFINITY,
            kind: OPAQUE,
            limit: f32::INFINITY,
            o_inf: ray.o.abs().max_element(),
            o: ray.o,
            d: ray.d,
            t_max,
        }
    }

    /// Records a hit of `kind` ([`EMITTER`], [`OPAQUE`], [`PASSES`]) found
    /// below the last limit returned (or `t_max`); the limit for the rest of
    /// the search.
    #[inline(always)]
    pub(crate) fn offer(&mut self, hit: Hit, kind: u8) -> f32 {
        let key = if kind == OPAQUE {
            hit.t
        } else {
            let p = self.o + hit.t * self.d;
            let room = (p.abs().max_element() + hit.t) * COINCIDENT_BOUND;
            if kind == PASSES {
                hit.t + room
            } else {
                hit.t - room
            }
        };
        if key < self.key || (key == self.key && kind < self.kind) {
            self.best = hit;
            self.key = key;
            self.kind = kind;
            // An emitter can still win up to `room` beyond the best key:
            // bounded by `(|o|_inf + 2 key) COINCIDENT_BOUND` (`|d| = 1`),
            // which offers a few more hits to be ranked by their keys.
            self.limit = key + (self.o_inf + 2.0 * key) * COINCIDENT_BOUND;
        }
        self.limit.min(self.t_max)
    }

    /// The hit the rule chooses.
    #[inline(always)]
    pub(crate) fn finish(self) -> Option<Hit> {
        (self.best.prim != u32::MAX).then_some(self.best)
    }
}

/// One triangle crossed by a ray ([`Accel::crossings`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Crossing {
    /// Ray parameter of the crossing, as [`Hit::t`].
    pub t: f32,
    /// Index of the triangle in the list the accelerator was built from.
    pub prim: u32,
}

/// What [`Accel::crossings`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Crossings {
    /// This many crossings, the first entries of the buffer, unsorted.
    Found(usize),
    /// A triangle for which the `blocks` test was true (the others found so
    /// far are in the buffer, but the list is incomplete).
    Blocked,
    /// More crossings than the buffer holds (the list is incomplete).
    Overflow,
}

/// The crossings found so far by [`Accel::crossings`], in its buffer.
struct CrossingList<'a, F> {
    out: &'a mut [Crossing],
    n: usize,
    blocks: F,
}

impl<F: FnMut(u32) -> bool> CrossingList<'_, F> {
    /// Adds the crossing of triangle `prim` at `t`, or says why the query
    /// stops: a blocker, or a full buffer.
    #[inline(always)]
    fn record(&mut self, prim: u32, t: f32) -> Result<(), Crossings> {
        if (self.blocks)(prim) {
            return Err(Crossings::Blocked);
        }
        let slot = self.out.get_mut(self.n).ok_or(Crossings::Overflow)?;
        *slot = Crossing { t, prim };
        self.n += 1;
        Ok(())
    }
}

/// A BVH over a fixed list of triangles, answering closest-hit and any-hit
/// (occlusion) queries. Immutable after construction and `Sync`: one instance
/// serves every render thread.
pub struct Accel {
    /// The tree, or the packs of the flat layout (`tris` is then empty).
    search: Search,
    /// Triangles in BVH leaf order.
    tris: Vec<TriangleSoa>,
    /// The f64 plane of each triangle, in BVH leaf order (flat: in the
    /// order of the packs' lanes).
    planes: Vec<TrianglePlane>,
    /// Original index of each triangle of `planes`.
    prims: Vec<u32>,
    /// Per triangle of `planes`: its kind at coincident hits ([`Closest`]):
    /// [`PASSES`] for a `null` surface (a medium boundary or an invisible
    /// mesh), which an opaque triangle hit at the same place outranks,
    /// [`EMITTER`] for an area light's, which outranks other opaque ones
    /// ([`Accel::intersect`]). All [`OPAQUE`] until
    /// [`Accel::set_pass_through`] and [`Accel::set_emitters`].
    kind: Vec<u8>,
    /// Number of triangles given (including degenerate ones).
    len: usize,
}

/// The two layouts' data.
enum Search {
    Tree(CwBvh),
    Flat(Vec<TrianglePack>),
}

impl std::fmt::Debug for Accel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("Accel");
        d.field("triangles", &self.len)
            .field("searched", &self.prims.len());
        match &self.search {
            Search::Tree(bvh) => d.field("nodes", &bvh.nodes.len()),
            Search::Flat(packs) => d.field("packs", &packs.len()),
        };
        d.finish()
    }
}

/// Per-ray constants of the watertight test: the origin, the direction, and a
/// shear that maps the ray onto the +z axis (Woop et al. 2013, section 3), as
/// three row vectors so that the transformed coordinates are `rows . (v - o)`.
struct Shear {
    o: Vec3,
    d: Vec3,
    /// The origin's coordinates, each in every lane.
    o4: [Vec4; 3],
    /// The rows, by component.
    rx: [f32; 3],
    ry: [f32; 3],
    /// The axes `kx, ky, kz` (the direction's largest component is `kz`)
    /// and the shear factors `d[kx] / d[kz]`, `d[ky] / d[kz]`: row `x` is
    /// `e_kx - sx e_kz`, so a sheared coordinate is `p[kx] - sx p[kz]` (the
    /// form the eight-wide test of [`flat`] uses; the same number as the
    /// row's dot product, whose third term is an exact zero).
    axes: [usize; 3],
    shear: [f32; 2],
}

/// A triangle's vertices by coordinate (structure of arrays): lane `i` of
/// `x`, `y`, `z` is vertex `i`, lane 3 repeats vertex 0 (its edge function
/// is an exact 0 and is never read; a 0 there made lane 3 `-origin`, and a
/// tiny origin component then gave subnormal products). The watertight test transforms
/// the three vertices with one set of 4-wide operations instead of six
/// 3-wide dot products (each a multiply and two horizontal adds); 48 bytes,
/// as `[Vec3A; 3]`.
#[derive(Clone, Copy, Debug)]
struct TriangleSoa {
    x: Vec4,
    y: Vec4,
    z: Vec4,
}

impl TriangleSoa {
    #[inline]
    fn new(t: [Vec3; 3]) -> Self {
        Self {
            x: Vec4::new(t[0].x, t[1].x, t[2].x, t[0].x),
            y: Vec4::new(t[0].y, t[1].y, t[2].y, t[0].y),
            z: Vec4::new(t[0].z, t[1].z, t[2].z, t[0].z),
        }
    }

    /// Vertex 0.
    #[inline]
    fn v0(&self) -> Vec3 {
        Vec3::new(self.x.x, self.y.x, self.z.x)
    }
}

/// Whether a triangle goes into the accelerator: finite vertices and a
/// non-zero, finite area (degenerate triangles are never hit). In f64: the
/// squared area overflowed f32 for edges above 4.3e9, and such triangles were
/// left out as degenerate without a word (hostile round 10).
fn searched(t: &[Vec3; 3]) -> bool {
    let [a, b, c] = t.map(|v| v.as_dvec3());
    let area2 = (b - a).cross(c - a).length_squared();
    area2 > 0.0 && area2.is_finite() && t.iter().all(|v| v.is_finite())
}

/// `n u / (1 - n u)` with `u = 2^-53`: the bound on the relative error of `n`
/// successive f64 roundings (Higham 2002, "Accuracy and Stability of
/// Numerical Algorithms", lemma 3.1).
#[inline]
fn gamma64(n: u32) -> f64 {
    let nu = n as f64 * (0.5 * f64::EPSILON);
    nu / (1.0 - nu)
}

/// Where a ray meets the plane of a triangle: `Some((t, err))` with the ray
/// parameter `t` of the crossing and a bound `err` on its rounding error
/// (the exact crossing of the f32 ray with the exact plane through the three
/// f32 vertices lies in `[t - err, t + err]`), or `None` if the ray is
/// parallel to the plane within rounding.
///
/// Computed in f64 as `t = n . (v0 - o) / n . d` with `n = (v1 - v0) x (v2 -
/// v0)`. The f32 form of the watertight test, `t = (u az + v bz + w cz) /
/// det`, is a weighted mean of the vertices' sheared depths: its error
/// scales with the size of the triangle and its distance from the origin,
/// so a ray starting close to a large triangle cannot tell, in f32, whether
/// it is in front of or behind it (issue 9). In f64 the error bound below is
/// about `1e-15 (|v0 - o| + t) / cos` (`cos` between the ray and the normal;
/// more for slivers), far below the f32 spacing of any coordinate, so the
/// sign of `t` is known for every origin that is not on the plane itself.
///
/// The bound follows the standard model of floating-point error (Higham,
/// ch. 3): with `N_i = |e1_j e2_k| + |e1_k e2_j|`, the normal's components
/// are within `gamma(4) N_i`, the numerator within `gamma(8) sum N_i |w_i|`,
/// the denominator within `gamma(7) sum N_i |d_i|`, and the quotient adds
/// one rounding.
#[inline]
pub fn plane_crossing(tri: [Vec3; 3], o: Vec3, d: Vec3) -> Option<(f64, f64)> {
    TrianglePlane::new(tri).crossing(tri[0], o, d)
}

/// The f64 plane of a triangle as [`plane_crossing`] uses it: the normal
/// `n = (v1 - v0) x (v2 - v0)` and the bound `N` on the rounding of each of
/// its components, computed once per triangle when the accelerator is built
/// (in BVH leaf order, 48 bytes per triangle), so that a ray test computes
/// only the two dot products and the quotient.
#[derive(Clone, Copy, Debug)]
struct TrianglePlane {
    n: DVec3,
    big_n: DVec3,
}

/// The terms of a ray's crossing with a [`TrianglePlane`] ([`TrianglePlane::terms`]).
struct Terms {
    w: DVec3,
    num: f64,
    den: f64,
    den_err: f64,
}

impl TrianglePlane {
    #[inline]
    fn new(tri: [Vec3; 3]) -> Self {
        let v0 = tri[0].as_dvec3();
        let e1 = tri[1].as_dvec3() - v0;
        let e2 = tri[2].as_dvec3() - v0;
        Self {
            n: e1.cross(e2),
            big_n: (e1.yzx() * e2.zxy()).abs() + (e1.zxy() * e2.yzx()).abs(),
        }
    }

    /// The shared start of [`Self::crossing`] and [`Self::hit_distance`]:
    /// `w = v0 - o`, `num = n . w`, `den = n . d` and the bound on `den`'s
    /// rounding; `None` if the ray is parallel to the plane within that bound
    /// (a NaN direction fails too).
    #[inline(always)]
    fn terms(&self, v0: Vec3, o: Vec3, d: Vec3) -> Option<Terms> {
        let w = v0.as_dvec3() - o.as_dvec3();
        let d = d.as_dvec3();
        let num = self.n.dot(w);
        let den = self.n.dot(d);
        let den_err = gamma64(7) * self.big_n.dot(d.abs());
        if den.is_nan() || den.abs() <= den_err {
            return None;
        }
        Some(Terms {
            w,
            num,
            den,
            den_err,
        })
    }

    /// [`plane_crossing`] of this plane, whose triangle's first vertex is `v0`.
    #[inline]
    fn crossing(&self, v0: Vec3, o: Vec3, d: Vec3) -> Option<(f64, f64)> {
        let Terms {
            w,
            num,
            den,
            den_err,
        } = self.terms(v0, o, d)?;
        let t = num / den;
        let num_err = gamma64(8) * self.big_n.dot(w.abs());
        // The bound is itself rounded: a relative 2^-40 covers that.
        let err = ((num_err + t.abs() * den_err) / (den.abs() - den_err) + gamma64(1) * t.abs())
            * (1.0 + 2f64.powi(-40));
        Some((t, err))
    }

    /// The triangle test's distance: the f32 rounding of the crossing `t` if
    /// it lies in `(t_min, t_max)` and is certainly in front of the origin
    /// (`t > err` of [`TrianglePlane::crossing`]), else `None`.
    ///
    /// The same decision as `crossing` followed by those two checks, at one
    /// f64 division instead of two, and none for the crossings beyond `t_max`
    /// (most candidates of a closest-hit query once a hit is known; issue 11):
    /// - a crossing at or behind the origin (`num sign(den) <= 0`, the sign
    ///   of the quotient) is rejected before the division;
    /// - beyond `t_max` is decided by `num sign(den) >= t_max |den| (1 +
    ///   2^-30)`, a product instead of the quotient; it only rejects crossings
    ///   with `t >= t_max` (the margin covers the product's rounding), which
    ///   the f32 range check would reject too, since an f64 value at or above
    ///   the f32 `t_max` never rounds below it;
    /// - `t > err` is tested multiplied out by the positive `|den| - den_err`:
    ///   `t (1 - 2^-39) (|den| - den_err) > num_err + t den_err`. The factor
    ///   `1 - 2^-39` is below `1 / (1 + 2^-40) - gamma(1)` by more than the
    ///   few roundings of the products, so this is at least as strict as `t >
    ///   err` and differs from it only where `t / err` is within about 1e-12
    ///   of 1.
    #[inline(always)]
    fn hit_distance(&self, v0: Vec3, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        let Terms {
            w,
            num,
            den,
            den_err,
        } = self.terms(v0, o, d)?;
        let den_abs = den.abs();
        let num_signed = if den < 0.0 { -num } else { num };
        if num_signed <= 0.0 || num_signed >= t_max as f64 * den_abs * (1.0 + 2f64.powi(-30)) {
            return None;
        }
        let t = num / den;
        if t.is_nan() || t <= 0.0 {
            return None;
        }
        let t32 = t as f32;
        if !(t32 > t_min && t32 < t_max) {
            return None;
        }
        let num_err = gamma64(8) * self.big_n.dot(w.abs());
        let front = t * (1.0 - 2f64.powi(-39)) * (den_abs - den_err) > num_err + t * den_err;
        front.then_some(t32)
    }
}

impl Shear {
    #[inline]
    fn new(ray: &Ray) -> Self {
        let d = ray.d;
        let a = d.abs();
        let kz = if a.x > a.y {
            if a.x > a.z { 0 } else { 2 }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let unit = |k: usize| Vec3A::AXES[k];
        let dz = d[kz];
        let (sx, sy) = (d[kx] / dz, d[ky] / dz);
        let rx = unit(kx) - sx * unit(kz);
        let ry = unit(ky) - sy * unit(kz);
        Self {
            o: ray.o,
            d: ray.d,
            o4: [
                Vec4::splat(ray.o.x),
                Vec4::splat(ray.o.y),
                Vec4::splat(ray.o.z),
            ],
            rx: rx.to_array(),
            ry: ry.to_array(),
            axes: [kx, ky, kz],
            shear: [sx, sy],
        }
    }

    /// Watertight intersection: `(t, b1, b2)` if `t_min < t < t_max`.
    ///
    /// Whether the ray passes through the triangle is decided by the f32
    /// edge functions of Woop et al. (with their f64 fallback), which is what
    /// makes closed meshes watertight. The distance `t` is then the f64
    /// [`plane_crossing`], rounded to f32, and a hit is kept only if the
    /// crossing is certainly in front of the origin (`t > err`): a ray
    /// starting off a surface by any distance the f32 coordinates can
    /// represent finds it, and a ray whose origin was moved off the surface
    /// by [`super::offset_ray_origin`] cannot find it again behind itself.
    #[inline(always)]
    fn intersect(
        &self,
        tri: &TriangleSoa,
        plane: impl FnOnce() -> TrianglePlane,
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, f32, f32)> {
        // Lane i: vertex i relative to the origin, then sheared. Each sheared
        // coordinate is `v[k] - s v[kz]` (the rows are a unit vector minus a
        // multiple of another; the third term is an exact +-0), one product
        // and one sum rounded, in any order: the same numbers as the dot
        // products of the rows.
        let px = tri.x - self.o4[0];
        let py = tri.y - self.o4[1];
        let pz = tri.z - self.o4[2];
        let sx = px * self.rx[0] + py * self.rx[1] + pz * self.rx[2];
        let sy = px * self.ry[0] + py * self.ry[1] + pz * self.ry[2];
        // (u, v, w) = (cx by - cy bx, ax cy - ay cx, bx ay - by ax).
        let mut uvw = sx.zxyw() * sy.yzxw() - sy.zxyw() * sx.yzxw();
        if uvw.cmpeq(Vec4::ZERO).bitmask() & 0b111 != 0 {
            // Exact in f64: products of two f32 are exact, one rounding after.
            let ([ax, bx, cx, _], [ay, by, cy, _]) = (sx.to_array(), sy.to_array());
            let f = f64::from;
            uvw = Vec4::new(
                (f(cx) * f(by) - f(cy) * f(bx)) as f32,
                (f(ax) * f(cy) - f(ay) * f(cx)) as f32,
                (f(bx) * f(ay) - f(by) * f(ax)) as f32,
                0.0,
            );
        }
        let negative = uvw.cmplt(Vec4::ZERO).bitmask() & 0b111;
        let positive = uvw.cmpgt(Vec4::ZERO).bitmask() & 0b111;
        if negative != 0 && positive != 0 {
            return None;
        }
        let [u, v, w, _] = uvw.to_array();
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = plane().hit_distance(tri.v0(), self.o, self.d, t_min, t_max)?;
        let inv = 1.0 / det;
        Some((t, v * inv, w * inv))
    }
}

/// Per-ray constants of the node test.
struct NodeRay {
    o: Vec3A,
    /// Reciprocal direction; zero components map to +-1e30 with the sign that
    /// matches `neg` (so -0.0 gives +1e30).
    inv: Vec3A,
    /// Which direction components are negative (`d < 0`).
    neg: [bool; 3],
}

impl NodeRay {
    #[inline]
    fn new(ray: &Ray) -> Self {
        let inv = |x: f32| {
            if x.abs() < 1e-30 {
                if x < 0.0 { -1e30 } else { 1e30 }
            } else {
                1.0 / x
            }
        };
        Self {
            o: ray.o.into(),
            inv: Vec3A::new(inv(ray.d.x), inv(ray.d.y), inv(ray.d.z)),
            neg: [ray.d.x < 0.0, ray.d.y < 0.0, ray.d.z < 0.0],
        }
    }

    /// The `traverse!` hit mask of the children of `node` whose boxes the
    /// ray's segment `[t_min, t_max]` overlaps, conservatively.
    ///
    /// Slab distances are `q * A + B` with `A = extent / d` and
    /// `B = (p - o) / d` per axis; each is widened by a bound on its rounding
    /// error, `8 u (255 |A| + |B|)` with `u = 2^-24` (a few roundings, each relative to a term
    /// of at most that size), so that floating-point error can never cull a box
    /// the ray touches, in the spirit of Ize 2013, "Robust BVH Ray Traversal"
    /// (JCGT 2(2)). This is what makes traversal as watertight as the triangle
    /// test; obvhs's own node test is not conservative and also culls boxes
    /// closer than 1e-4.
    #[inline(always)]
    fn node_hits(&self, node: &CwBvhNode, t_min: f32, t_max: f32, oct_inv4: u32) -> u32 {
        let a = node.compute_extent() * self.inv;
        let b = (Vec3A::from(node.p) - self.o) * self.inv;
        let err = (a.abs() * 255.0 + b.abs()) * (8.0 * f32::EPSILON * 0.5);
        let (x0, x1) = if self.neg[0] {
            (&node.child_max_x, &node.child_min_x)
        } else {
            (&node.child_min_x, &node.child_max_x)
        };
        let (y0, y1) = if self.neg[1] {
            (&node.child_max_y, &node.child_min_y)
        } else {
            (&node.child_min_y, &node.child_max_y)
        };
        let (z0, z1) = if self.neg[2] {
            (&node.child_max_z, &node.child_min_z)
        } else {
            (&node.child_min_z, &node.child_max_z)
        };
        // All eight children at once (`f32x8`): the same products, sums and
        // differences per child as one child at a time, so the same slab
        // distances; `fast_max` / `fast_min` are `maxps` / `minps`, which
        // return the second operand when either is NaN, as glam's `Vec4` did.
        // A NaN distance (an infinite node extent over a near-zero direction
        // component) keeps the child: `!(lo > hi)`.
        let q = |v: &[u8; 8]| f32x8::from_i32x8(i32x8::new(v.map(i32::from)));
        let s = |x: f32| f32x8::splat(x);
        let tx0 = q(x0) * s(a.x) + s(b.x) - s(err.x);
        let ty0 = q(y0) * s(a.y) + s(b.y) - s(err.y);
        let tz0 = q(z0) * s(a.z) + s(b.z) - s(err.z);
        let tx1 = q(x1) * s(a.x) + s(b.x) + s(err.x);
        let ty1 = q(y1) * s(a.y) + s(b.y) + s(err.y);
        let tz1 = q(z1) * s(a.z) + s(b.z) + s(err.z);
        let lo = tx0.fast_max(ty0).fast_max(tz0).fast_max(s(t_min));
        let hi = tx1.fast_min(ty1).fast_min(tz1).fast_min(s(t_max));
        let mut hits = !lo.cmp_gt(hi).move_mask() as u32 & 0xff;
        let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
        let mut mask = 0;
        while hits != 0 {
            let c = hits.trailing_zeros() as usize;
            hits &= hits - 1;
            mask |= extract_byte64(child_bits8, c) << extract_byte64(bit_index8, c);
        }
        mask
    }
}

impl Accel {
    /// The accelerator over `triangles`: the flat layout for at most
    /// [`FLAT_MAX`] non-degenerate triangles, else the BVH.
    pub fn new(triangles: &[[Vec3; 3]]) -> Self {
        let kept = triangles.iter().filter(|t| searched(t)).count();
        let layout = if kept <= FLAT_MAX {
            Layout::Flat
        } else {
            Layout::Tree
        };
        Self::with_layout(triangles, layout)
    }

    /// The accelerator over `triangles` in the layout given (the BVH with
    /// obvhs's `medium_build` preset). Both give the same answers; ties
    /// between triangles hit at the same `t` may go to either.
    pub fn with_layout(triangles: &[[Vec3; 3]], layout: Layout) -> Self {
        let mut kept = Vec::with_capacity(triangles.len());
        let mut kept_ids = Vec::with_capacity(triangles.len());
        for (i, t) in triangles.iter().enumerate() {
            if searched(t) {
                kept.push(Triangle {
                    v0: t[0].into(),
                    v1: t[1].into(),
                    v2: t[2].into(),
                });
                kept_ids.push(i as u32);
            }
        }
        if layout == Layout::Flat || kept.is_empty() {
            let in_order: Vec<[Vec3; 3]> = kept
                .iter()
                .map(|t| [t.v0.into(), t.v1.into(), t.v2.into()])
                .collect();
            let planes: Vec<TrianglePlane> =
                in_order.iter().map(|&t| TrianglePlane::new(t)).collect();
            return Self {
                search: Search::Flat(TrianglePack::pack(&in_order, &planes)),
                tris: Vec::new(),
                kind: vec![OPAQUE; planes.len()],
                planes,
                prims: kept_ids,
                len: triangles.len(),
            };
        }
        let bvh = build_cwbvh_from_tris(
            &kept,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let in_order: Vec<[Vec3; 3]> = bvh
            .primitive_indices
            .iter()
            .map(|&i| {
                let t = &kept[i as usize];
                [t.v0.into(), t.v1.into(), t.v2.into()]
            })
            .collect();
        let tris = in_order.iter().map(|&t| TriangleSoa::new(t)).collect();
        let planes = in_order.iter().map(|&t| TrianglePlane::new(t)).collect();
        let prims: Vec<u32> = bvh
            .primitive_indices
            .iter()
            .map(|&i| kept_ids[i as usize])
            .collect();
        Self {
            search: Search::Tree(bvh),
            tris,
            planes,
            kind: vec![OPAQUE; prims.len()],
            prims,
            len: triangles.len(),
        }
    }

    /// Marks the triangles rays pass through (`passes(prim)` with `prim` the
    /// index in the list the accelerator was built from): at coincident hits
    /// the closest-hit query prefers the others ([`Accel::intersect`]).
    pub fn set_pass_through(&mut self, passes: impl Fn(u32) -> bool) {
        self.set_kinds(PASSES, passes);
    }

    /// Marks the triangles of area lights (`emits(prim)` as for
    /// [`Accel::set_pass_through`]): at coincident hits the closest-hit
    /// query prefers them to other opaque triangles ([`Closest`]).
    pub fn set_emitters(&mut self, emits: impl Fn(u32) -> bool) {
        self.set_kinds(EMITTER, emits);
    }

    /// Gives the triangles `which` marks `kind`, the others [`OPAQUE`]
    /// unless they already have the other kind.
    fn set_kinds(&mut self, kind: u8, which: impl Fn(u32) -> bool) {
        for (k, &p) in self.kind.iter_mut().zip(&self.prims) {
            if which(p) {
                *k = kind;
            } else if *k == kind {
                *k = OPAQUE;
            }
        }
        if let Search::Flat(packs) = &mut self.search {
            TrianglePack::set_kinds(packs, &self.kind);
        }
    }

    /// The layout built ([`Accel::new`]: flat up to [`FLAT_MAX`] triangles).
    pub fn layout(&self) -> Layout {
        match self.search {
            Search::Tree(_) => Layout::Tree,
            Search::Flat(_) => Layout::Flat,
        }
    }

    /// Number of triangles the accelerator was built from (including
    /// degenerate ones, which are never hit).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if built from no triangles.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The closest hit with `t_min < t < t_max`, if any; but where it is a
    /// triangle rays pass through ([`Accel::set_pass_through`]) and an
    /// opaque one is hit at the same place (within [`COINCIDENT_BOUND`] of
    /// the coordinates' scale beyond it), the closest such opaque hit
    /// ([`Closest`]).
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        if self.prims.is_empty() || t_max.partial_cmp(&t_min) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let bvh = match &self.search {
            Search::Tree(bvh) => bvh,
            Search::Flat(packs) => return self.intersect_flat(packs, ray, t_min, t_max),
        };
        // The shear (two divisions) waits for the first leaf: the bounded
        // queries of homogeneous media (a free-flight length) mostly end at
        // the root's node test.
        let mut shear: Option<Shear> = None;
        let nray = NodeRay::new(ray);
        let mut closest = Closest::new(ray, t_max);
        let mut best_t = t_max;
        let mut state = bvh.new_traversal(ray.d.into());
        let mut node;
        obvhs::traverse!(
            bvh,
            node,
            state,
            nray.node_hits(node, t_min, best_t, state.oct_inv4),
            {
                let id = state.primitive_id as usize;
                let shear = shear.get_or_insert_with(|| Shear::new(ray));
                if let Some((t, b1, b2)) =
                    shear.intersect(&self.tris[id], || self.planes[id], t_min, best_t)
                {
                    let hit = Hit {
                        t,
                        prim: self.prims[id],
                        b1,
                        b2,
                    };
                    best_t = closest.offer(hit, self.kind[id]);
                }
            }
        );
        closest.finish()
    }

    /// True if any triangle is hit with `t_min < t < t_max`: the
    /// [`Accel::crossings`] query that stops at the first triangle.
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        self.crossings(ray, t_min, t_max, &mut [], |_| true) == Crossings::Blocked
    }

    /// Every triangle crossed with `t_min < t < t_max`, in no particular
    /// order, written to `out` (a shadow ray's null interfaces, gathered in
    /// one traversal instead of one closest-hit query per interface).
    /// Stops at the first triangle for which `blocks(prim)` is true
    /// ([`Crossings::Blocked`]: an opaque occluder, after which the others do
    /// not matter), or when `out` is full and one more is found
    /// ([`Crossings::Overflow`]). The same triangle test as
    /// [`Accel::intersect`], so a triangle is in the list iff a closest-hit
    /// query over a range holding only its crossing would report it.
    pub fn crossings(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        out: &mut [Crossing],
        blocks: impl FnMut(u32) -> bool,
    ) -> Crossings {
        if self.prims.is_empty() || t_max.partial_cmp(&t_min) != Some(std::cmp::Ordering::Greater) {
            return Crossings::Found(0);
        }
        let bvh = match &self.search {
            Search::Tree(bvh) => bvh,
            Search::Flat(packs) => {
                return self.crossings_flat(packs, ray, t_min, t_max, out, blocks);
            }
        };
        let mut shear: Option<Shear> = None;
        let nray = NodeRay::new(ray);
        let mut list = CrossingList { out, n: 0, blocks };
        let mut result = None;
        let mut state = bvh.new_traversal(ray.d.into());
        let mut node;
        'search: {
            obvhs::traverse!(
                bvh,
                node,
                state,
                nray.node_hits(node, t_min, t_max, state.oct_inv4),
                {
                    let id = state.primitive_id as usize;
                    if let Some((t, _, _)) = shear.get_or_insert_with(|| Shear::new(ray)).intersect(
                        &self.tris[id],
                        || self.planes[id],
                        t_min,
                        t_max,
                    ) {
                        if let Err(stop) = list.record(self.prims[id], t) {
                            result = Some(stop);
                            break 'search;
                        }
                    }
                }
            );
        }
        result.unwrap_or(Crossings::Found(list.n))
    }

    /// Brute force over all triangles, without the tree: the test oracle for
    /// [`Accel::intersect`] (same triangle test, same tie-breaking by
    /// smallest `t`, then smallest `prim`).
    pub fn intersect_brute_force(
        triangles: &[[Vec3; 3]],
        ray: &Ray,
        t_min: f32,
        t_max: f32,
    ) -> Option<Hit> {
        Self::intersect_brute_force_passing(triangles, ray, t_min, t_max, |_| false)
    }

    /// [`Accel::intersect_brute_force`] with the triangles `passes` marks as
    /// passed through ([`Accel::set_pass_through`]).
    pub fn intersect_brute_force_passing(
        triangles: &[[Vec3; 3]],
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        passes: impl Fn(u32) -> bool,
    ) -> Option<Hit> {
        let shear = Shear::new(ray);
        let mut closest = Closest::new(ray, t_max);
        let mut limit = t_max;
        for (i, t) in triangles.iter().enumerate() {
            let tri = TriangleSoa::new(*t);
            let plane = || TrianglePlane::new(*t);
            if let Some((t, b1, b2)) = shear.intersect(&tri, plane, t_min, limit) {
                let hit = Hit {
                    t,
                    prim: i as u32,
                    b1,
                    b2,
                };
                limit = closest.offer(hit, if passes(i as u32) { PASSES } else { OPAQUE });
            }
        }
        closest.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`TrianglePlane::hit_distance`] makes the same decision as
    /// [`TrianglePlane::crossing`] followed by the checks it replaced (`t >
    /// err`, then the f32 range), over random triangles at scales 1e-4..1e4,
    /// origins near and far, and ranges that end just before, at and just
    /// after the crossing. (Checked to fail with the beyond-`t_max` margin
    /// `1 + 2^-30` changed to `1 - 2^-20`.)
    #[test]
    fn hit_distance_agrees_with_crossing_and_range_checks() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32 - 0.5
        };
        let (mut hits, mut cases) = (0, 0);
        for i in 0..200_000 {
            let scale = 10f32.powi(i % 9 - 4);
            let v = |n: &mut dyn FnMut() -> f32| Vec3::new(n(), n(), n()) * scale;
            let tri = [v(&mut next), v(&mut next), v(&mut next)];
            let o = match i % 4 {
                0 => v(&mut next) * 1e-3,
                // Near the plane: the f32 rounding of a point off it by
                // 1e-17..1e-9 of the scale. (An f32 origin is almost never
                // within a few error bounds of the plane, so the front test
                // `t > err` is in effect the sign of `t`; its factor is
                // argued in `hit_distance`'s comment, not tested here.)
                1 => {
                    let [a, b, c] = tri.map(|p| p.as_dvec3());
                    let n = (b - a).cross(c - a).normalize_or_zero();
                    let off = (scale as f64) * 10f64.powf(-9.0 - 8.0 * (next() as f64 + 0.5));
                    ((a + b + c) / 3.0 + n * off * (next() as f64).signum()).as_vec3()
                }
                _ => v(&mut next) * 2.0,
            };
            let d = Vec3::new(next(), next(), next()).normalize();
            let plane = TrianglePlane::new(tri);
            let Some((t, err)) = plane.crossing(tri[0], o, d) else {
                assert_eq!(plane.hit_distance(tri[0], o, d, 0.0, f32::INFINITY), None);
                continue;
            };
            let t32 = t as f32;
            for t_max in [
                f32::INFINITY,
                t32.abs() * 2.0,
                next_up(t32),
                t32,
                next_down(t32),
                t32.abs() * 0.5,
            ] {
                for t_min in [0.0, next_down(t32), -1.0] {
                    cases += 1;
                    let expected =
                        (!t.is_nan() && t > err && t32 > t_min && t32 < t_max).then_some(t32);
                    let got = plane.hit_distance(tri[0], o, d, t_min, t_max);
                    assert_eq!(got, expected, "{tri:?} {o:?} {d:?} [{t_min}, {t_max}]");
                    hits += got.is_some() as u32;
                }
            }
        }
        assert!(hits > 10_000 && cases > 1_000_000, "{hits} of {cases}");
    }

    fn next_up(x: f32) -> f32 {
        crate::geometry::next_float(x, 1.0)
    }

    fn next_down(x: f32) -> f32 {
        crate::geometry::next_float(x, -1.0)
    }

    fn tri() -> [Vec3; 3] {
        [Vec3::ZERO, Vec3::X, Vec3::Y]
    }

    #[test]
    fn empty_and_degenerate_never_hit() {
        let ray = Ray::new(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z);
        let a = Accel::new(&[]);
        assert!(a.is_empty());
        assert!(a.intersect(&ray, 0.0, f32::INFINITY).is_none());
        assert!(!a.occluded(&ray, 0.0, f32::INFINITY));
        let a = Accel::new(&[[Vec3::ZERO, Vec3::X, Vec3::X * 2.0]]);
        assert!(a.intersect(&ray, 0.0, f32::INFINITY).is_none());
    }

    #[test]
    fn single_triangle_hit_barycentrics_and_range() {
        let a = Accel::new(&[tri()]);
        let ray = Ray::new(Vec3::new(0.25, 0.5, 2.0), -Vec3::Z);
        let h = a.intersect(&ray, 0.0, f32::INFINITY).unwrap();
        assert_eq!(h.prim, 0);
        assert!((h.t - 2.0).abs() < 1e-6);
        assert!((h.b1 - 0.25).abs() < 1e-6 && (h.b2 - 0.5).abs() < 1e-6);
        // Strict range on both ends.
        assert!(a.intersect(&ray, 0.0, 2.0).is_none());
        assert!(a.intersect(&ray, 2.0, 3.0).is_none());
        assert!(a.occluded(&ray, 0.0, 2.5));
        assert!(!a.occluded(&ray, 0.0, 1.5));
        // Back side hits too (no culling), and behind the origin does not.
        let up = Ray::new(Vec3::new(0.25, 0.5, -1.0), Vec3::Z);
        assert!((a.intersect(&up, 0.0, f32::INFINITY).unwrap().t - 1.0).abs() < 1e-6);
        let away = Ray::new(Vec3::new(0.25, 0.5, 1.0), Vec3::Z);
        assert!(a.intersect(&away, 0.0, f32::INFINITY).is_none());
    }

    #[test]
    fn shared_edge_is_watertight() {
        // Two triangles sharing the diagonal of the unit square; rays aimed
        // exactly at points of the diagonal must hit one of them.
        let tris = [
            [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)],
            [Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
        ];
        let a = Accel::new(&tris);
        for k in 1..100 {
            let s = k as f32 / 100.0;
            let target = Vec3::new(s, s, 0.0);
            let o = Vec3::new(0.3, -0.7, 1.3);
            let ray = Ray::new(o, (target - o).normalize());
            assert!(
                a.intersect(&ray, 0.0, f32::INFINITY).is_some(),
                "leak at {s}"
            );
        }
    }

    #[test]
    fn plane_crossing_is_accurate_and_its_bound_holds() {
        // A plane z = c: the exact crossing (c - o.z) / d.z is computed in
        // f64 with one rounding; the bound must contain it and be tiny
        // compared with the coordinates, for triangles of any size.
        let mut worst = 0.0f64;
        for size in [1e-3f32, 1.0, 2000.0, 1e6] {
            for c in [0.0f32, 0.37, -1234.5] {
                let tri = [
                    Vec3::new(-size, -size, c),
                    Vec3::new(size, -size, c),
                    Vec3::new(0.0, size, c),
                ];
                for (o, d) in [
                    (
                        Vec3::new(0.1, 0.2, c + 1e-3),
                        Vec3::new(0.7, 0.1, -0.7).normalize(),
                    ),
                    (
                        Vec3::new(-300.0, 5.0, c - 2.0),
                        Vec3::new(-0.3, 0.2, 0.9).normalize(),
                    ),
                    (
                        Vec3::new(1e3, 1e3, c + 1e-6 * c.abs().max(1.0)),
                        Vec3::new(0.99, 0.0, -0.01).normalize(),
                    ),
                ] {
                    let (t, err) = plane_crossing(tri, o, d).unwrap();
                    let exact = (c as f64 - o.z as f64) / d.z as f64;
                    assert!(
                        (t - exact).abs() <= err + 1e-16 * exact.abs(),
                        "{t} {exact} {err}"
                    );
                    assert!(t > err, "the sign of {t} +- {err} is not known");
                    let scale = (o.length() + size + t as f32) as f64 / (d.z as f64).abs();
                    worst = worst.max(err / scale);
                }
            }
        }
        assert!(worst < 1e-14, "bound {worst:e} of the coordinates");
        // Parallel to the plane: no crossing.
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        assert!(plane_crossing(tri, Vec3::Z, Vec3::X).is_none());
    }

    #[test]
    fn large_triangles_are_hit_from_tiny_distances_at_grazing_angles() {
        // The case of issue 9: a 2000-unit triangle, origins 1e-6 above it,
        // rays at 46..89 degrees from the normal (the f32 distance and its
        // error bound rejected every one of these).
        let a = Accel::new(&[[
            Vec3::new(-1000.0, 0.0, -1000.0),
            Vec3::new(1000.0, 0.0, -1000.0),
            Vec3::new(0.0, 0.0, 1000.0),
        ]]);
        for deg in [46.0f32, 60.0, 80.0, 89.0] {
            let (s, c) = deg.to_radians().sin_cos();
            let ray = Ray::new(Vec3::new(3.0, 1e-6, 7.0), Vec3::new(s, -c, 0.0));
            let h = a.intersect(&ray, 0.0, f32::INFINITY);
            assert!(
                h.is_some_and(|h| (h.t - 1e-6 / c).abs() < 1e-6 * h.t),
                "{deg}: {h:?}"
            );
        }
    }

    #[test]
    fn axis_aligned_and_tiny_distance_rays() {
        let a = Accel::new(&[tri()]);
        // Exactly axis-aligned direction, with negative-zero components, and a
        // hit far closer than obvhs's own 1e-4 node cull.
        let ray = Ray::new(Vec3::new(0.1, 0.1, 1e-6), -Vec3::Z);
        assert!(ray.d.x.is_sign_negative());
        let h = a.intersect(&ray, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 1e-6).abs() < 1e-9);
    }
}
