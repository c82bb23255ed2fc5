//! Few triangles, no tree: every triangle tested, eight at a time.
//!
//! Most media sit in a box of 12 triangles over a floor and under a lamp.
//! On such scenes the wide BVH's fixed cost per ray (the node tests with
//! their conservative slab distances, the traversal stack) is most of a
//! query, and the triangles it culls are few. Here the triangles are stored
//! eight to a [`TrianglePack`], by vertex and coordinate in `wide::f32x8`
//! (one AVX register on x86-64-v3), and each pack is tested in two
//! eight-wide steps:
//!
//! 1. [`pack_ahead`]: a conservative f32 plane distance leaves out the lanes
//!    whose plane the ray certainly crosses behind its origin or beyond
//!    `t_max` (a pack with none left costs nothing more: the bounded queries
//!    of homogeneous media mostly end here);
//! 2. [`PackEdges`]: the edge functions of the watertight test (Woop,
//!    Benthin and Wald 2013, "Watertight Ray/Triangle Intersection", JCGT
//!    2(1)) for the eight lanes at once.
//!
//! Only the lanes left with edge functions of one sign (the line passes
//! through the triangle) go on, one at a time, to the f64 plane distance
//! ([`TrianglePlane::hit_distance`]); a lane with an edge function exactly
//! zero goes to the whole scalar test ([`Shear::intersect`], with its f64
//! fallback).
//!
//! The numbers are those of the scalar test: each sheared coordinate is
//! `p[kx] - sx p[kz]` with `p = v - o`, the same one product and one rounded
//! difference as the scalar row's dot product (whose third term is an exact
//! zero; only the sign of an exact-zero coordinate can differ, which never
//! changes a decision: a zero edge function goes to the scalar test either
//! way), and the edge functions are the same products and differences. So a
//! triangle is hit here iff [`Shear::intersect`] hits it, at the same `t`
//! and barycentrics; of two triangles hit at the same `t`, the first in the
//! list is reported, as [`super::Accel::intersect_brute_force`] does
//! (`tests/bvh.rs` checks both, bit for bit).

use std::ops::ControlFlow;

use glam::Vec3;
use wide::{CmpGt, CmpLt, f32x8};

use super::{
    Accel, Closest, Crossing, CrossingList, Crossings, EMITTER, Hit, OPAQUE, PASSES, Shear,
    TrianglePlane, TriangleSoa,
};
use crate::math::Ray;

/// Triangles per pack.
pub(super) const LANES: usize = 8;

/// Eight triangles: `v[i][c]` is coordinate `c` (x, y, z) of vertex `i` of
/// each lane's triangle; `n`, `offset` and `offset_bound` their planes in f32
/// for [`pack_ahead`]. 416 bytes.
#[derive(Clone, Copy, Debug)]
pub(super) struct TrianglePack {
    v: [[f32x8; 3]; 3],
    /// The f64 normal `(v1 - v0) x (v2 - v0)` of each lane's
    /// [`TrianglePlane`], rounded to f32, by component.
    n: [f32x8; 3],
    /// `n . v0`, computed in f64 from that normal, rounded to f32.
    offset: f32x8,
    /// `|n| . |v0|`, rounded up: the scale of `offset`'s rounding.
    offset_bound: f32x8,
    /// Bit `l` is set iff lane `l` holds a triangle (the last pack may be
    /// partly empty; its empty lanes hold zeros and are never reported).
    lanes: u32,
    /// Lanes [`pack_ahead`] may leave out: those whose f32 normal is the f64
    /// one to a relative `u` per component (each component zero, or normal
    /// and finite in f32). A component in f32's subnormal range is rounded
    /// by an absolute `2^-150` instead, which the relative bound does not
    /// cover; such a triangle (area below about `1e-38`) is always tested.
    cullable: u32,
    /// Bit `l` is set iff rays pass through lane `l`'s triangle
    /// ([`Accel::set_pass_through`]).
    pass_through: u32,
    /// Bit `l` is set iff lane `l`'s triangle is an area light's
    /// ([`Accel::set_emitters`]).
    emits: u32,
}

impl TrianglePack {
    /// Packs `tris` (with their `planes`), eight at a time, in their order:
    /// triangle `i` is lane `i % 8` of pack `i / 8`.
    pub(super) fn pack(tris: &[[Vec3; 3]], planes: &[TrianglePlane]) -> Vec<Self> {
        tris.chunks(LANES)
            .zip(planes.chunks(LANES))
            .map(|(chunk, planes)| {
                let mut v = [[[0.0; LANES]; 3]; 3];
                let mut n = [[0.0; LANES]; 3];
                let mut offset = [0.0; LANES];
                let mut offset_bound = [0.0; LANES];
                let mut cullable = 0u32;
                for (lane, (tri, plane)) in chunk.iter().zip(planes).enumerate() {
                    for (i, vertex) in tri.iter().enumerate() {
                        for c in 0..3 {
                            v[i][c][lane] = vertex[c];
                        }
                    }
                    let v0 = tri[0].as_dvec3();
                    for (c, n) in n.iter_mut().enumerate() {
                        n[lane] = plane.n[c] as f32;
                    }
                    offset[lane] = plane.n.dot(v0) as f32;
                    offset_bound[lane] = (plane.n.abs().dot(v0.abs()) * (1.0 + 1e-6)) as f32;
                    let relative = |x: f64| {
                        x == 0.0 || (x.abs() >= f32::MIN_POSITIVE as f64 && (x as f32).is_finite())
                    };
                    if plane.n.to_array().into_iter().all(relative) {
                        cullable |= 1 << lane;
                    }
                }
                Self {
                    v: v.map(|vertex| vertex.map(f32x8::new)),
                    n: n.map(f32x8::new),
                    offset: f32x8::new(offset),
                    offset_bound: f32x8::new(offset_bound),
                    lanes: (1u32 << chunk.len()) - 1,
                    cullable,
                    pass_through: 0,
                    emits: 0,
                }
            })
            .collect()
    }

    /// Sets the packs' pass-through and emitter bits from one kind per
    /// triangle ([`super::Closest`]), in the packs' order.
    pub(super) fn set_kinds(packs: &mut [Self], kinds: &[u8]) {
        for (pack, kinds) in packs.iter_mut().zip(kinds.chunks(LANES)) {
            let bits = |kind: u8| {
                kinds
                    .iter()
                    .enumerate()
                    .fold(0, |bits, (l, &k)| bits | (u32::from(k == kind) << l))
            };
            pack.pass_through = bits(PASSES);
            pack.emits = bits(EMITTER);
        }
    }

    /// The kind of lane `l`'s triangle ([`super::Closest`]).
    #[inline(always)]
    fn kind(&self, l: usize) -> u8 {
        if self.pass_through & (1 << l) != 0 {
            PASSES
        } else if self.emits & (1 << l) != 0 {
            EMITTER
        } else {
            OPAQUE
        }
    }

    /// Coordinate `c` of vertex `i` of lane `l`.
    #[inline(always)]
    fn coord(&self, i: usize, c: usize, l: usize) -> f32 {
        self.v[i][c].as_array_ref()[l]
    }

    /// Lane `l`'s triangle.
    #[inline(always)]
    fn triangle(&self, l: usize) -> [Vec3; 3] {
        [0, 1, 2].map(|i| {
            Vec3::new(
                self.coord(i, 0, l),
                self.coord(i, 1, l),
                self.coord(i, 2, l),
            )
        })
    }
}

/// The lanes of a comparison's mask, as bits.
#[inline(always)]
fn bits(mask: f32x8) -> u32 {
    mask.move_mask() as u32
}

/// `2^-20 = 16 u` (`u = 2^-24`, the f32 unit roundoff): the relative bound
/// [`pack_ahead`] puts on its f32 plane distances.
const PLANE_BOUND: f32 = 1.0 / (1u32 << 20) as f32;

/// A ray's constants for [`pack_ahead`], each component in every lane.
struct RayPlanes {
    o: [f32x8; 3],
    d: [f32x8; 3],
    o_abs: [f32x8; 3],
    d_abs: [f32x8; 3],
    /// The query's `t_max` times `1 + 2^-20`.
    t_max: f32x8,
}

impl RayPlanes {
    #[inline(always)]
    fn new(ray: &Ray, t_max: f32) -> Self {
        let splat = |v: Vec3| [f32x8::splat(v.x), f32x8::splat(v.y), f32x8::splat(v.z)];
        Self {
            o: splat(ray.o),
            d: splat(ray.d),
            o_abs: splat(ray.o.abs()),
            d_abs: splat(ray.d.abs()),
            t_max: f32x8::splat(t_max * (1.0 + PLANE_BOUND)),
        }
    }
}

/// The eight-wide cull of one pack by plane distance: the lanes left after
/// leaving out those whose plane the ray certainly crosses behind its origin
/// or beyond `t_max`, which [`TrianglePlane::hit_distance`] would reject.
///
/// In f32, `num = offset - n . o` and `den = n . d` (`n` the f32 rounding of
/// the f64 normal, `offset` of `n . v0`). They are within
/// `err_num = 2^-20 (|n| . |v0| + |n| . |o| + |num|)` and
/// `err_den = 2^-20 |n| . |d|` of the f64 values of the exact test. The terms
/// of the error: the rounding of the normal (one `u` per component), of
/// `offset` (one `u` of `|n . v0|`, and the f64 dot product's `3 u64` of
/// `|n| . |v0|`), of the f32 dot products (`3 u` of `|n| . |o|`, or of
/// `|n| . |d|`) and of the difference (one `u` of `|num|`): at most `5 u` of
/// each size, with the f64 test's own rounding (about `1e-16` of the same
/// sizes) and that of computing the bounds far inside the factor 16 (the
/// standard model of Higham 2002, "Accuracy and Stability of Numerical
/// Algorithms", ch. 3). A lane is left out only where the sign of `den` is
/// certain (`|den| > err_den`) and either
/// `num sign(den) < -err_num` (behind the origin: `t < 0`) or
/// `num sign(den) - err_num > t_max (1 + 2^-20) (|den| + err_den)` (beyond
/// `t_max` by more than the exact test's margin of `2^-30`). Everything
/// uncertain goes on. (`tests/bvh.rs` fails with the factor at `2^-24`, and
/// passes from `2^-23`.)
///
/// Underflow: both bounds also get an absolute `2^-126` (the smallest
/// normal f32), which covers the absolute `2^-150` rounding of any product
/// or sum that lands in f32's subnormal range (tiny origin or direction
/// components), and is below the resolution of any geometry the watertight
/// test itself handles (it needs scenes larger than about `1e-19`). A lane
/// whose f32 normal is not accurate to a relative `u` is never left out
/// ([`TrianglePack::cullable`]); overflow makes `inf` or NaN terms, for which
/// every comparison keeps the lane.
#[inline(always)]
fn pack_ahead(r: &RayPlanes, pack: &TrianglePack) -> u32 {
    let n = &pack.n;
    let n_abs = n.map(f32x8::abs);
    // Fused multiply-adds where the target has them: one rounding where the
    // bounds above allow two, so the bounds hold either way (and the cull
    // only decides which lanes the exact test sees, never its numbers).
    let dot = |a: &[f32x8; 3], b: &[f32x8; 3]| a[2].mul_add(b[2], a[1].mul_add(b[1], a[0] * b[0]));
    let num = pack.offset - dot(n, &r.o);
    let tiny = f32x8::splat(f32::MIN_POSITIVE);
    let bound = f32x8::splat(PLANE_BOUND);
    let err_num = (pack.offset_bound + dot(&n_abs, &r.o_abs) + num.abs()).mul_add(bound, tiny);
    let den = dot(n, &r.d);
    let den_abs = den.abs();
    let err_den = dot(&n_abs, &r.d_abs).mul_add(bound, tiny);
    let num_signed = num.flip_signs(den);
    let sure = den_abs.cmp_gt(err_den);
    let behind = num_signed.cmp_lt(-err_num);
    let beyond = (num_signed - err_num).cmp_gt(r.t_max * (den_abs + err_den));
    !(bits(sure & (behind | beyond)) & pack.cullable) & pack.lanes
}

/// The eight-wide part of the watertight test for one pack: the edge
/// functions of every lane, and which lanes may hit.
struct PackEdges {
    /// Edge functions u, v, w of each lane.
    uvw: [f32x8; 3],
    /// Lanes whose three edge functions are nonzero and of one sign: the
    /// line passes through the triangle, and what is left of the test is
    /// the plane distance ([`TrianglePlane::hit_distance`]).
    inside: u32,
    /// Lanes neither inside nor certainly outside (of mixed signs): an edge
    /// function exactly zero (or NaN), decided by the whole scalar test
    /// ([`Shear::intersect`], with its f64 fallback).
    on_edge: u32,
}

/// A ray's constants for [`PackEdges`]: the shear factors and the origin's
/// coordinates along the shear's axes, each in every lane. Built once per
/// ray (at the first pack with a lane ahead), not per pack.
struct PackShear {
    axes: [usize; 3],
    fx: f32x8,
    fy: f32x8,
    ox: f32x8,
    oy: f32x8,
    oz: f32x8,
}

impl PackShear {
    #[inline(always)]
    fn new(shear: &Shear) -> Self {
        let [kx, ky, kz] = shear.axes;
        Self {
            axes: shear.axes,
            fx: f32x8::splat(shear.shear[0]),
            fy: f32x8::splat(shear.shear[1]),
            ox: f32x8::splat(shear.o[kx]),
            oy: f32x8::splat(shear.o[ky]),
            oz: f32x8::splat(shear.o[kz]),
        }
    }
}

impl PackEdges {
    /// The edge functions of the lanes of `pack`, reporting only lanes of
    /// `ahead`.
    #[inline(always)]
    fn new(s: &PackShear, pack: &TrianglePack, ahead: u32) -> Self {
        let [kx, ky, kz] = s.axes;
        let PackShear {
            fx, fy, ox, oy, oz, ..
        } = *s;
        // Vertex i, sheared: (x - ox) - fx (z - oz), (y - oy) - fy (z - oz).
        let sheared = |i: usize| {
            let v = &pack.v[i];
            let pz = v[kz] - oz;
            ((v[kx] - ox) - fx * pz, (v[ky] - oy) - fy * pz)
        };
        let ((ax, ay), (bx, by), (cx, cy)) = (sheared(0), sheared(1), sheared(2));
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let zero = f32x8::ZERO;
        let (nu, nv, nw) = (u.cmp_lt(zero), v.cmp_lt(zero), w.cmp_lt(zero));
        let (pu, pv, pw) = (u.cmp_gt(zero), v.cmp_gt(zero), w.cmp_gt(zero));
        let one_sign = bits((nu & nv & nw) | (pu & pv & pw));
        let mixed = bits((nu | nv | nw) & (pu | pv | pw));
        Self {
            uvw: [u, v, w],
            inside: one_sign & ahead,
            on_edge: !one_sign & !mixed & ahead,
        }
    }

    /// `(b1, b2)` of lane `l`, as [`Shear::intersect`] computes them.
    #[inline(always)]
    fn barycentrics(&self, l: usize) -> (f32, f32) {
        let [u, v, w] = self.uvw.map(|e| e.as_array_ref()[l]);
        let inv = 1.0 / (u + v + w);
        (v * inv, w * inv)
    }
}

/// The lanes of `mask`, lowest first.
#[inline(always)]
fn lanes_of(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let l = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            l
        })
    })
}

impl Accel {
    /// The test of lane `l` of pack `p` over `(t_min, t_max)`: `(t, b1, b2)`
    /// as [`Shear::intersect`] gives it.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn lane_hit(
        &self,
        shear: &Shear,
        pack: &TrianglePack,
        edges: &PackEdges,
        p: usize,
        l: usize,
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, f32, f32)> {
        let id = p * LANES + l;
        if edges.inside & (1 << l) != 0 {
            let v0 = Vec3::new(
                pack.coord(0, 0, l),
                pack.coord(0, 1, l),
                pack.coord(0, 2, l),
            );
            let t = self.planes[id].hit_distance(v0, shear.o, shear.d, t_min, t_max)?;
            let (b1, b2) = edges.barycentrics(l);
            Some((t, b1, b2))
        } else {
            let tri = TriangleSoa::new(pack.triangle(l));
            shear.intersect(&tri, || self.planes[id], t_min, t_max)
        }
    }

    /// Every hit of the packs in `(t_min, limit)`, in list order, passed to
    /// `on_hit(kind, prim, (t, b1, b2))` (`kind`: the triangle's at
    /// coincident hits, [`Closest`]; `prim` its index in the scene's list), which gives the `limit`
    /// for the rest (the closest-hit query shrinks it) or stops the search.
    #[inline(always)]
    fn flat_hits<B>(
        &self,
        packs: &[TrianglePack],
        ray: &Ray,
        t_min: f32,
        mut limit: f32,
        mut on_hit: impl FnMut(u8, u32, (f32, f32, f32)) -> ControlFlow<B, f32>,
    ) -> ControlFlow<B> {
        // The cull uses the first limit (a later, smaller one is applied by
        // the plane distance); the shear (two divisions) waits for a pack
        // with a plane ahead.
        let planes = RayPlanes::new(ray, limit);
        let mut shear: Option<(Shear, PackShear)> = None;
        for (p, pack) in packs.iter().enumerate() {
            let ahead = pack_ahead(&planes, pack);
            if ahead == 0 {
                continue;
            }
            let (shear, wide) = shear.get_or_insert_with(|| {
                let shear = Shear::new(ray);
                let wide = PackShear::new(&shear);
                (shear, wide)
            });
            let edges = PackEdges::new(wide, pack, ahead);
            for l in lanes_of(edges.inside | edges.on_edge) {
                if let Some(hit) = self.lane_hit(shear, pack, &edges, p, l, t_min, limit) {
                    limit = on_hit(pack.kind(l), self.prims[p * LANES + l], hit)?;
                }
            }
        }
        ControlFlow::Continue(())
    }

    /// [`Accel::intersect`] over the packs: the closest hit (with its
    /// preference for opaque triangles, [`Closest`]), the first triangle in
    /// list order among equal `t` of one kind.
    pub(super) fn intersect_flat(
        &self,
        packs: &[TrianglePack],
        ray: &Ray,
        t_min: f32,
        t_max: f32,
    ) -> Option<Hit> {
        let mut closest = Closest::new(ray, t_max);
        let _ = self.flat_hits::<()>(packs, ray, t_min, t_max, |kind, prim, (t, b1, b2)| {
            let hit = Hit { t, prim, b1, b2 };
            ControlFlow::Continue(closest.offer(hit, kind))
        });
        closest.finish()
    }

    /// [`Accel::crossings`] over the packs (same contract).
    pub(super) fn crossings_flat(
        &self,
        packs: &[TrianglePack],
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        out: &mut [Crossing],
        blocks: impl FnMut(u32) -> bool,
    ) -> Crossings {
        let mut list = CrossingList { out, n: 0, blocks };
        let found = self.flat_hits(packs, ray, t_min, t_max, |_, prim, (t, _, _)| {
            match list.record(prim, t) {
                Ok(()) => ControlFlow::Continue(t_max),
                Err(stop) => ControlFlow::Break(stop),
            }
        });
        match found {
            ControlFlow::Continue(()) => Crossings::Found(list.n),
            ControlFlow::Break(stop) => stop,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::accel::Layout;

    fn flat(tris: &[[Vec3; 3]]) -> Accel {
        let a = Accel::with_layout(tris, Layout::Flat);
        assert_eq!(a.layout(), Layout::Flat);
        a
    }

    fn same(a: &Accel, tris: &[[Vec3; 3]], ray: &Ray, t_min: f32, t_max: f32) {
        let bits =
            |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits()));
        assert_eq!(
            bits(a.intersect(ray, t_min, t_max)),
            bits(Accel::intersect_brute_force(tris, ray, t_min, t_max)),
            "{ray:?} ({t_min:e}, {t_max:e})"
        );
    }

    #[test]
    fn triangles_with_a_subnormal_normal_component_are_never_culled() {
        // n = (0, -eps, 1) with eps in f32's subnormal range: rounding it to
        // f32 is not accurate to a relative u, so the lane must stay.
        let eps = 1e-42f32;
        assert!(eps > 0.0 && !eps.is_normal());
        let tris = [
            [Vec3::ZERO, Vec3::X, Vec3::new(0.0, 1.0, eps)],
            [
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(0.0, 1.0, 1.0),
            ],
        ];
        let planes: Vec<TrianglePlane> = tris.iter().map(|&t| TrianglePlane::new(t)).collect();
        let pack = TrianglePack::pack(&tris, &planes)[0];
        assert_eq!(
            pack.cullable, 0b10,
            "only the second triangle may be culled"
        );
        // Culling by plane distance: a ray far behind the first triangle's
        // plane would have it left out, were it cullable.
        let ray = Ray::new(Vec3::new(0.25, 0.25, 3.0), Vec3::Z);
        let ahead = pack_ahead(&RayPlanes::new(&ray, f32::INFINITY), &pack);
        assert_eq!(ahead, 0b01);
        let a = flat(&tris);
        for (o, d) in [
            (Vec3::new(0.25, 0.25, 0.5), -Vec3::Z),
            (Vec3::new(0.25, 0.25, -0.5), Vec3::Z),
            (Vec3::new(0.25, 0.25, 3.0), -Vec3::Z),
        ] {
            let ray = Ray::new(o, d);
            for t_max in [f32::INFINITY, 0.5, 0.500_000_06, 2.0, 3.0] {
                same(&a, &tris, &ray, 0.0, t_max);
            }
        }
    }

    #[test]
    fn subnormal_origins_and_directions_agree_with_brute_force() {
        // A floor at z = 0 and a box face at x = 0: rays whose origin and
        // direction components are subnormal or just above, where the f32
        // products of the cull underflow. (The cull's absolute term is
        // argued in `pack_ahead`, not shown necessary here: these rays agree
        // without it too.)
        let tris = [
            [
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::new(1.0, -1.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
            ],
            [
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(-1.0, 1.0, 0.0),
            ],
            [
                Vec3::new(0.0, -1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
            ],
        ];
        let a = flat(&tris);
        let mut n = 0;
        for h in [1e-44f32, 1e-40, 1e-38, 1.2e-38, 1e-37, 1e-30] {
            for (o, d) in [
                (Vec3::new(0.25, 0.1, h), -Vec3::Z),
                (Vec3::new(0.25, 0.1, h), Vec3::new(1e-40, 0.0, -1.0)),
                (Vec3::new(h, 0.1, 0.5), -Vec3::X),
                (Vec3::new(-h, 0.1, 0.5), Vec3::new(1.0, -1e-39, 0.0)),
                (Vec3::new(0.25, h, 0.5), Vec3::new(0.0, 0.0, -1.0)),
            ] {
                let ray = Ray::new(o, d);
                let hit = Accel::intersect_brute_force(&tris, &ray, 0.0, f32::INFINITY);
                n += hit.is_some() as u32;
                let t = hit.map_or(1.0, |h| h.t);
                let up = f32::from_bits(t.to_bits() + 1);
                let down = f32::from_bits(t.to_bits() - 1);
                for t_max in [f32::INFINITY, up, t, down, 2.0 * t] {
                    same(&a, &tris, &ray, 0.0, t_max);
                }
            }
        }
        assert!(n >= 20, "{n} rays hit");
    }
}
