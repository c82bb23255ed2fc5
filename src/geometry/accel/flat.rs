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

use super::{Accel, Crossing, CrossingList, Crossings, Hit, Shear, TrianglePlane, TriangleSoa};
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
                }
                Self {
                    v: v.map(|vertex| vertex.map(f32x8::new)),
                    n: n.map(f32x8::new),
                    offset: f32x8::new(offset),
                    offset_bound: f32x8::new(offset_bound),
                    lanes: (1u32 << chunk.len()) - 1,
                }
            })
            .collect()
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
#[inline(always)]
fn pack_ahead(r: &RayPlanes, pack: &TrianglePack) -> u32 {
    let n = &pack.n;
    let n_abs = n.map(f32x8::abs);
    let dot = |a: &[f32x8; 3], b: &[f32x8; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let num = pack.offset - dot(n, &r.o);
    let err_num = (pack.offset_bound + dot(&n_abs, &r.o_abs) + num.abs()) * PLANE_BOUND;
    let den = dot(n, &r.d);
    let den_abs = den.abs();
    let err_den = dot(&n_abs, &r.d_abs) * PLANE_BOUND;
    let num_signed = num.flip_signs(den);
    let sure = den_abs.cmp_gt(err_den);
    let behind = num_signed.cmp_lt(-err_num);
    let beyond = (num_signed - err_num).cmp_gt(r.t_max * (den_abs + err_den));
    !bits(sure & (behind | beyond)) & pack.lanes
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

impl PackEdges {
    /// The edge functions of the lanes of `pack`, reporting only lanes of
    /// `ahead`.
    #[inline(always)]
    fn new(shear: &Shear, pack: &TrianglePack, ahead: u32) -> Self {
        let [kx, ky, kz] = shear.axes;
        let (fx, fy) = (f32x8::splat(shear.shear[0]), f32x8::splat(shear.shear[1]));
        let (ox, oy, oz) = (
            f32x8::splat(shear.o[kx]),
            f32x8::splat(shear.o[ky]),
            f32x8::splat(shear.o[kz]),
        );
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
    /// `on_hit(prim, (t, b1, b2))`, which gives the `limit` for the rest
    /// (the closest-hit query shrinks it) or stops the search.
    #[inline(always)]
    fn flat_hits<B>(
        &self,
        packs: &[TrianglePack],
        ray: &Ray,
        t_min: f32,
        mut limit: f32,
        mut on_hit: impl FnMut(u32, (f32, f32, f32)) -> ControlFlow<B, f32>,
    ) -> ControlFlow<B> {
        // The cull uses the first limit (a later, smaller one is applied by
        // the plane distance); the shear (two divisions) waits for a pack
        // with a plane ahead.
        let planes = RayPlanes::new(ray, limit);
        let mut shear: Option<Shear> = None;
        for (p, pack) in packs.iter().enumerate() {
            let ahead = pack_ahead(&planes, pack);
            if ahead == 0 {
                continue;
            }
            let shear = shear.get_or_insert_with(|| Shear::new(ray));
            let edges = PackEdges::new(shear, pack, ahead);
            for l in lanes_of(edges.inside | edges.on_edge) {
                if let Some(hit) = self.lane_hit(shear, pack, &edges, p, l, t_min, limit) {
                    limit = on_hit(self.prims[p * LANES + l], hit)?;
                }
            }
        }
        ControlFlow::Continue(())
    }

    /// [`Accel::intersect`] over the packs: the closest hit, the first
    /// triangle in list order among equal `t`.
    pub(super) fn intersect_flat(
        &self,
        packs: &[TrianglePack],
        ray: &Ray,
        t_min: f32,
        t_max: f32,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let _ = self.flat_hits::<()>(packs, ray, t_min, t_max, |prim, (t, b1, b2)| {
            best = Some(Hit { t, prim, b1, b2 });
            ControlFlow::Continue(t)
        });
        best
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
        let found = self.flat_hits(packs, ray, t_min, t_max, |prim, (t, _, _)| {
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
