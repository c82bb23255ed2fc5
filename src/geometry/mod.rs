//! Scene geometry: triangle meshes, their placement, OBJ input, and the
//! scene-wide ray query structure [`Geometry`].
//!
//! Conventions: a triangle `(v0, v1, v2)` has the geometric normal
//! `normalize((v1 - v0) x (v2 - v0))` ("as wound"); closed meshes are wound so
//! that it points outward. Ray hits are reported for `t_min < t < t_max`
//! (see [`accel`]).
//!
//! ## Rounding, and no absolute distances
//!
//! Nothing here uses an absolute epsilon, so a scene renders the same image
//! at any scale (issue 9; `tests/scale_invariance.rs`):
//!
//! - the triangle test's distances are f64 plane crossings with an error
//!   bound ([`accel::plane_crossing`]), accurate to ~1e-15 of the
//!   coordinates, so a ray that starts any representable distance off a
//!   surface finds it (`tests/near_surface_rays.rs`);
//! - hit points are computed in f64 and carry a bound on their rounding
//!   error ([`SurfaceHit::p_error`], about half an f32 ulp);
//! - rays leaving a surface start at [`Geometry::spawn_origin`], the hit
//!   point moved off the surface by more than that bound (along the ray, so
//!   the ray stays on the line through the hit point), so the surface is
//!   behind them, and near an inside corner checked against the wall across
//!   the edge ([`Creases`]); rays into a medium also carry the surface point
//!   ([`Geometry::spawn_in`], [`SurfaceStart`]), so their medium segments
//!   are measured from the surface itself;
//! - shadow rays toward a point on an area light stop at
//!   [`Geometry::t_short_of`] its triangle, where the triangle test itself
//!   would find the light's plane, instead of at a shortened distance.

pub mod accel;
mod creases;
pub mod mesh;
pub mod obj;
pub mod shapes;
pub mod transform;

use std::ops::Range;

use glam::Vec3;

pub use accel::{Accel, Crossing, Crossings, FLAT_MAX, Hit, Layout, plane_crossing};
pub use creases::Creases;
pub use mesh::{Mesh, SignedVolume};
pub use obj::{load_obj, parse_obj, write_obj};
pub use transform::Transform;

use crate::math::Ray;

/// A surface hit, with everything shading needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Ray parameter (a distance for unit directions).
    pub t: f32,
    /// Hit point ([`hit_point`]): from the barycentric coordinates,
    /// `v0 + b1 (v1 - v0) + b2 (v2 - v0)` in f64, or along the ray, `o + t
    /// d` in f64, whichever is placed more accurately within the plane
    /// (the ray's on a triangle much larger than its distance), rounded to
    /// f32.
    pub p: Vec3,
    /// Bound on the error of each component of `p` across the triangle's
    /// plane, scene units: a point of the plane lies in `p +- p_error`.
    /// About half an f32 ulp of each coordinate. Rays leaving the surface
    /// start at [`Geometry::spawn_origin`], which is moved off the plane
    /// by more than this.
    pub p_error: Vec3,
    /// Geometric normal, unit, as wound: `normalize((v1 - v0) x (v2 - v0))`.
    /// Not flipped toward the ray: `dot(ng, ray.d) > 0` means the ray hit the
    /// back side (for a closed mesh: it is leaving it).
    pub ng: Vec3,
    /// Shading normal, unit: the interpolated vertex normals where the mesh has
    /// them (else `ng`), flipped if needed so that `dot(ns, ng) >= 0`.
    pub ns: Vec3,
    /// Index of the mesh (in the list [`Geometry::new`] was given).
    pub mesh: u32,
    /// Scene-wide triangle index (see [`Geometry::mesh_prims`]).
    pub prim: u32,
    /// Barycentric coordinate of vertex 1.
    pub b1: f32,
    /// Barycentric coordinate of vertex 2.
    pub b2: f32,
    /// A lower bound on the distance from `p` to the triangle's edges, scene
    /// units (0 on or near an edge): how far [`SurfaceHit::spawn_origin`] may
    /// move a new ray's origin sideways and stay over the triangle.
    pub edge_room: f32,
    /// Zero, or (for a point within two f32 spacings of an edge) the unit
    /// vector in the triangle's plane from `p` toward its centroid, along
    /// which [`SurfaceHit::spawn_origin`] pulls a new origin inside.
    pub inward: Vec3,
    /// For a ray leaving to the front (the side `ng` points to) and to the
    /// back: whether `p` may be close enough to an edge where another wall
    /// rises on that side that the new ray's origin could land on that
    /// wall's plane or beyond it; [`Geometry::spawn_origin`] then checks the
    /// origin against the walls across the edges ([`Creases::keep_inside`]).
    pub near_crease: [bool; 2],
}

/// All meshes of a scene, flattened into one triangle list (the triangles of
/// one mesh are contiguous, meshes in the given order) with one accelerator
/// over it ([`Accel`]: a BVH, or for at most [`FLAT_MAX`] triangles the flat
/// eight-wide layout).
///
/// Its `Debug` form is a digest, not the triangles (see
/// [`Geometry::content_hash`]).
pub struct Geometry {
    tris: Vec<[Vec3; 3]>,
    /// Unit geometric normal per triangle (zero for degenerate triangles).
    ng: Vec<Vec3>,
    /// Per triangle, the least of its three heights (twice its area over its
    /// longest edge; 0 for a degenerate one), for [`SurfaceHit::edge_room`].
    min_height: Vec<f32>,
    /// Vertex normals per triangle, for meshes that have them.
    vertex_normals: Vec<Option<[Vec3; 3]>>,
    /// Edge neighbours, for origins near inside corners.
    creases: Creases,
    /// Mesh index per triangle.
    mesh_of: Vec<u32>,
    /// First triangle of each mesh, plus the total at the end.
    mesh_start: Vec<u32>,
    names: Vec<String>,
    accel: Accel,
}

/// The counts, the mesh names and [`Geometry::content_hash`]: two geometries
/// print alike only if every triangle, normal and mesh assignment is bitwise
/// the same. (Printing each of a million triangles' coordinates took longer
/// than loading them; the render identity hashes this form.)
impl std::fmt::Debug for Geometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Geometry")
            .field("triangles", &self.tris.len())
            .field("meshes", &self.names)
            .field("mesh_start", &self.mesh_start)
            .field("content_blake3", &self.content_hash().to_hex().as_str())
            .field("accel", &self.accel)
            .finish()
    }
}

impl Geometry {
    /// BLAKE3 of the bit patterns of everything that defines the geometry:
    /// each triangle's vertices, its unit normal, its vertex normals (or
    /// their absence) and its mesh, then the mesh names. Equal hashes mean
    /// bitwise equal data (`-0.0` and `0.0` differ; so do NaN payloads).
    pub fn content_hash(&self) -> blake3::Hash {
        let mut h = blake3::Hasher::new();
        let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
        let put = |h: &mut blake3::Hasher, buf: &mut Vec<u8>, v: Vec3| {
            for x in v.to_array() {
                buf.extend_from_slice(&x.to_bits().to_le_bytes());
            }
            if buf.len() >= (1 << 16) - 64 {
                h.update(buf);
                buf.clear();
            }
        };
        for i in 0..self.tris.len() {
            for v in self.tris[i] {
                put(&mut h, &mut buf, v);
            }
            put(&mut h, &mut buf, self.ng[i]);
            match self.vertex_normals[i] {
                Some(ns) => {
                    buf.push(1);
                    for n in ns {
                        put(&mut h, &mut buf, n);
                    }
                }
                None => buf.push(0),
            }
            buf.extend_from_slice(&self.mesh_of[i].to_le_bytes());
        }
        h.update(&buf);
        for name in &self.names {
            h.update(&(name.len() as u64).to_le_bytes());
            h.update(name.as_bytes());
        }
        h.finalize()
    }

    /// Flattens `meshes` and builds the accelerator. Fails (naming the mesh) if a mesh
    /// is invalid ([`Mesh::validate`]) or the scene has 2^32 or more
    /// triangles. An empty list is allowed: nothing is ever hit.
    pub fn new(meshes: &[Mesh]) -> Result<Self, String> {
        let total: usize = meshes.iter().map(|m| m.indices.len()).sum();
        if total >= u32::MAX as usize {
            return Err(format!("{total} triangles: at most 2^32 - 1 are supported"));
        }
        let mut tris = Vec::with_capacity(total);
        let mut ng = Vec::with_capacity(total);
        let mut min_height = Vec::with_capacity(total);
        let mut vertex_normals = Vec::with_capacity(total);
        let mut mesh_of = Vec::with_capacity(total);
        let mut mesh_start = Vec::with_capacity(meshes.len() + 1);
        for (k, m) in meshes.iter().enumerate() {
            m.validate()?;
            mesh_start.push(tris.len() as u32);
            for (i, idx) in m.indices.iter().enumerate() {
                let t = m.triangle(i);
                tris.push(t);
                ng.push(unit_normal(t));
                min_height.push(least_height(t));
                vertex_normals.push(m.normals.as_ref().map(|ns| idx.map(|j| ns[j as usize])));
                mesh_of.push(k as u32);
            }
        }
        mesh_start.push(tris.len() as u32);
        // Independent of each other: built side by side (for a 1M-triangle
        // OBJ the crease table's 0.3-0.5 s hide behind the tree's build;
        // the two peaks of scratch memory then overlap, +25% of peak RSS).
        let (accel, creases) = rayon::join(|| Accel::new(&tris), || Creases::new(&tris));
        Ok(Self {
            tris,
            ng,
            min_height,
            vertex_normals,
            creases,
            mesh_of,
            mesh_start,
            names: meshes.iter().map(|m| m.name.clone()).collect(),
            accel,
        })
    }

    /// Number of triangles in the scene.
    pub fn triangle_count(&self) -> u32 {
        self.tris.len() as u32
    }

    /// Number of meshes.
    pub fn mesh_count(&self) -> u32 {
        self.names.len() as u32
    }

    /// Name of mesh `mesh`.
    pub fn mesh_name(&self, mesh: u32) -> &str {
        &self.names[mesh as usize]
    }

    /// The scene-wide triangle indices of mesh `mesh`.
    pub fn mesh_prims(&self, mesh: u32) -> Range<u32> {
        self.mesh_start[mesh as usize]..self.mesh_start[mesh as usize + 1]
    }

    /// The accelerator's layout (flat for few triangles, else the BVH).
    pub fn layout(&self) -> accel::Layout {
        self.accel.layout()
    }

    /// Mesh index of triangle `prim`.
    pub fn mesh_of(&self, prim: u32) -> u32 {
        self.mesh_of[prim as usize]
    }

    /// Marks the meshes rays pass through (`passes[mesh]`: a `null`
    /// material, medium boundaries and invisible meshes), so that
    /// [`Geometry::intersect`] prefers an opaque surface hit at the same
    /// place ([`crate::geometry::accel::Accel::intersect`]).
    pub fn set_pass_through(&mut self, passes: &[bool]) {
        let mesh_of = &self.mesh_of;
        self.accel
            .set_pass_through(|prim| passes.get(mesh_of[prim as usize] as usize) == Some(&true));
    }

    /// Marks the meshes (`emits[mesh]`) that are area lights: at coincident
    /// hits a closest-hit query prefers them to other opaque surfaces (a
    /// lamp lying on a floor; `accel::Closest`).
    pub fn set_emitters(&mut self, emits: &[bool]) {
        let mesh_of = &self.mesh_of;
        self.accel
            .set_emitters(|prim| emits.get(mesh_of[prim as usize] as usize) == Some(&true));
    }

    /// Whether the crossings of triangles `a` at `t_a` and then `b` at
    /// `t_b >= t_a` of the ray from `o` along unit `d`, with no crossing
    /// between, are one passage through a surface: the same mesh, and
    /// either the same `t` (a ray through a shared edge), or the same side
    /// crossed from (both exits or both entries) at `t` within `2^-20` of
    /// the coordinates' scale (`|o|_inf + t_b`, about 16 f32 ulps of them).
    ///
    /// A closed mesh cannot be left twice without being entered between;
    /// two exits that close together are one exit through an edge or a
    /// vertex whose faces' distances rounded apart (one f32 ulp on a ray
    /// aimed at a box's edge, about one ray in four: hostile round 4). The
    /// bound is relative to the geometry, as every other bound here.
    pub fn one_passage(
        &self,
        o: Vec3,
        d: Vec3,
        (a, t_a): (u32, f32),
        (b, t_b): (u32, f32),
    ) -> bool {
        if self.mesh_of(a) != self.mesh_of(b) {
            return false;
        }
        if t_a == t_b {
            return true;
        }
        let facing = |p: u32| self.normal(p).dot(d) < 0.0;
        facing(a) == facing(b)
            && (t_b - t_a).abs() <= (o.abs().max_element() + t_b.abs()) * ONE_PASSAGE_BOUND
    }

    /// The vertices of triangle `prim`.
    #[inline]
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        self.tris[prim as usize]
    }

    /// All triangles, in scene order.
    pub fn triangles(&self) -> &[[Vec3; 3]] {
        &self.tris
    }

    /// Unit geometric normal of triangle `prim`, as wound (zero if
    /// degenerate).
    #[inline]
    pub fn normal(&self, prim: u32) -> Vec3 {
        self.ng[prim as usize]
    }

    /// Where a shadow ray aimed at a point of triangle `prim` (a point sampled
    /// on an area light) must stop so that neither that triangle nor a
    /// coplanar neighbour can be reported as its occluder: the parameter one
    /// f32 below the lower error bound of the ray's crossing with the
    /// triangle's plane, computed exactly as the triangle test computes its
    /// distances ([`accel::plane_crossing`]). Occluders closer to the light
    /// than about 1e-7 of the distance are ignored; nothing else is. `None`
    /// if the crossing is not certainly ahead of the origin (the ray starts
    /// on the plane, or runs parallel to it): nothing lies between the
    /// origin and the light's surface then.
    ///
    /// This replaces a shortening of shadow rays by a fixed fraction, which
    /// is not enough where the light's coordinates are large compared with
    /// the distance, or the light is seen at a grazing angle (issue 9).
    pub fn t_short_of(&self, ray: &Ray, prim: u32) -> Option<f32> {
        let (t, err) = accel::plane_crossing(self.tris[prim as usize], ray.o, ray.d)?;
        let lower = t - err;
        if lower.is_nan() || lower <= 0.0 {
            return None;
        }
        // Rounded to nearest, then one f32 down: strictly below `lower`, and
        // below the f32 distance the triangle test reports for this plane.
        let below = next_float(lower as f32, -1.0);
        (below > 0.0).then_some(below)
    }

    /// Whether point `q` lies in the plane of triangle `prim` to within a few
    /// `f32` spacings of the larger of their coordinates (in f64: a point
    /// light placed on a surface, whose coordinates and the triangle's were
    /// each rounded to f32). False for a degenerate triangle.
    pub fn plane_holds(&self, prim: u32, q: Vec3) -> bool {
        let [a, b, c] = self.tris[prim as usize].map(|v| v.as_dvec3());
        let n = (b - a).cross(c - a);
        let len = n.length();
        if len == 0.0 || !len.is_finite() {
            return false;
        }
        let q64 = q.as_dvec3();
        let scale = q64
            .abs()
            .max(a.abs())
            .max(b.abs())
            .max(c.abs())
            .max_element();
        n.dot(q64 - a).abs() / len <= 4.0 * f32::EPSILON as f64 * scale
    }

    /// Area of triangle `prim`, squared scene units, from the f64 cross
    /// product of its f64 edges: in f32 the cross product of a sliver's
    /// edges cancels (a strip 2 long and 2e-6 wide lost 1.8% of its area,
    /// and an emitter so shaped as much of its light; hostile round 13).
    pub fn triangle_area(&self, prim: u32) -> f64 {
        let [a, b, c] = self.triangle(prim).map(|v| v.as_dvec3());
        0.5 * (b - a).cross(c - a).length()
    }

    /// Axis-aligned bounds `(min, max)` of all triangles, `None` if empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.tris.iter().flatten();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// The closest surface hit with `t_min < t < t_max`.
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<SurfaceHit> {
        let h = self.accel.intersect(ray, t_min, t_max)?;
        Some(self.surface_hit(h, ray))
    }

    /// The closest raw hit with `t_min < t < t_max` (distance, triangle,
    /// barycentrics), for callers that may not need the full
    /// [`SurfaceHit`] ([`Geometry::surface_hit`] completes it).
    #[inline]
    pub fn intersect_hit(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        self.accel.intersect(ray, t_min, t_max)
    }

    /// True if any surface lies at `t_min < t < t_max` (shadow rays: pass the
    /// distance to a point light, or [`Geometry::t_short_of`] the triangle of
    /// a point sampled on an area light).
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        self.accel.occluded(ray, t_min, t_max)
    }

    /// Every triangle crossed with `t_min < t < t_max`, unsorted, up to the
    /// first one `blocks` (see [`Accel::crossings`]).
    #[inline]
    pub fn crossings(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        out: &mut [Crossing],
        blocks: impl FnMut(u32) -> bool,
    ) -> Crossings {
        self.accel.crossings(ray, t_min, t_max, out, blocks)
    }

    /// Completes a raw [`Hit`] (point, normals, mesh).
    pub fn surface_hit(&self, h: Hit, ray: &Ray) -> SurfaceHit {
        let i = h.prim as usize;
        let b0 = 1.0 - h.b1 - h.b2;
        let (p, p_error) = hit_point(self.tris[i], &h, ray);
        let ng = self.ng[i];
        let ns = match self.vertex_normals[i] {
            Some([n0, n1, n2]) => {
                let n = (b0 * n0 + h.b1 * n1 + h.b2 * n2).normalize_or_zero();
                if n == Vec3::ZERO {
                    ng
                } else if n.dot(ng) < 0.0 {
                    -n
                } else {
                    n
                }
            }
            None => ng,
        };
        // The distance to the edge opposite vertex j is b_j times that
        // vertex's height, at least the least height; the barycentrics' f32
        // error (about 2^-24, 2^-22 allowed) is taken off.
        let least_b = b0.min(h.b1).min(h.b2) - 1.0 / (1u32 << 22) as f32;
        let edge_room = (least_b * self.min_height[i]).max(0.0);
        // Within about two f32 spacings of an edge (where rounding can put
        // `p` on an adjacent wall's plane): no further, since the inner
        // diagonal of a quad is an edge too, and the pull moves the origin.
        let inward = if edge_room < 4.0 * f32::EPSILON * p.abs().max_element() {
            let [v0, v1, v2] = self.tris[i];
            let w = (v0 + v1 + v2) / 3.0 - p;
            (w - ng * ng.dot(w)).normalize_or_zero()
        } else {
            Vec3::ZERO
        };
        // A new origin is within `reach` (L1) of the exact surface point
        // (`offset_ray_origin`: at most 8 k along the ray, k along the
        // normal, 2 k of pull, one f32 step per coordinate, plus `p`'s own
        // error), and a neighbour's plane is at least `edge_room` times the
        // sharpest crease from the exact point: twice that clears it.
        let k = 2.0 * ng.abs().dot(p_error);
        let reach = 20.0 * k + 3.0 * f32::EPSILON * p.abs().max_element() + p_error.element_sum();
        let near_crease = self
            .creases
            .sharpness(h.prim)
            .map(|s| edge_room * s < 2.0 * reach);
        SurfaceHit {
            t: h.t,
            p,
            p_error,
            ng,
            ns,
            mesh: self.mesh_of[i],
            prim: h.prim,
            b1: h.b1,
            b2: h.b2,
            edge_room,
            inward,
            near_crease,
        }
    }

    /// The origin of a new ray leaving hit `h` (of this geometry) in
    /// direction `dir`: [`SurfaceHit::spawn_origin`], checked near an edge
    /// against the walls across it ([`SurfaceHit::near_crease`],
    /// [`Creases::keep_inside`]). Trace the new ray with `t_min = 0`.
    #[inline]
    pub fn spawn_origin(&self, h: &SurfaceHit, dir: Vec3) -> Vec3 {
        let o = h.spawn_origin(dir);
        if h.near_crease[usize::from(h.ng.dot(dir) < 0.0)] {
            self.creases.keep_inside(&self.tris, h.prim, dir, o)
        } else {
            o
        }
    }
}

/// Where a ray leaving a surface into a medium starts: its origin `o`
/// ([`Geometry::spawn_origin`], a few ulps off the surface) and the
/// [`SurfaceStart`] it leaves from, from which its medium segments are
/// measured (`integrator::segment::MediumSegment`). Origins not on a surface
/// (a camera, a collision in a medium) have none ([`RayStart::from`] a point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayStart {
    /// The ray's origin.
    pub o: Vec3,
    /// The surface point the ray leaves, if it leaves one into a medium.
    pub surface: Option<SurfaceStart>,
}

impl From<Vec3> for RayStart {
    /// A start off every surface.
    #[inline]
    fn from(o: Vec3) -> Self {
        Self { o, surface: None }
    }
}

/// The surface point a ray into a medium leaves from ([`Geometry::spawn_in`]).
///
/// **Why.** The ray's origin is off the surface by about an `f32` ulp of
/// the point's coordinates, `delta` (1.8e-4 for a face at y = 1000). A
/// medium segment from the origin to the next surface is not the segment
/// from the surface point: on a slab (the next face parallel) it is
/// `delta / |cos|` short, so a medium of `sigma_t` 1000 there lost 0.18 mean
/// free paths per crossing (a Seeliger slab rendered 19% dark); where the
/// next face is perpendicular it is exact. Medium segments therefore start
/// at the surface point `p` and end at the exact distance from `p` to the
/// plane the traced ray ends on ([`SurfaceStart::length_to`]), whatever its
/// orientation: the optical depth is first-order exact, to the rounding of
/// `p` itself (zero-mean).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceStart {
    /// The hit point on the surface ([`SurfaceHit::p`]).
    pub p: Vec3,
    /// The triangle it lies on.
    pub prim: u32,
    /// The cosine between the ray and the triangle's unit geometric normal
    /// flipped toward the ray's side (`> 0`).
    pub cos: f32,
    /// The ray origin's height over `p` along that normal, `n . (o - p)`:
    /// the spawn offset (scene units, `> 0`).
    pub depth: f32,
}

/// [`SurfaceStart::length_to`] corrects a distance by at most this many
/// times the origin's offset from the surface point (bounded by the sum of
/// its components' magnitudes): for end planes within about `asin(2^-10)` =
/// 0.056 degrees of the ray, where the correction would be unbounded and the
/// traced line need not end on the same triangle.
pub const END_CORRECTION_MAX_RATIO: f32 = 1024.0;

impl SurfaceStart {
    /// The distance from `p` along unit `d` to a plane of unit normal
    /// `n_end` that the ray from `o` (off `p` by the spawn offset) reaches at
    /// `t_o`: `t_o + n_end . (o - p) / n_end . d`, the correction capped at
    /// [`SurfaceStart::reach`]. `o - p` is exact in `f32` (the two points are
    /// a few ulps apart) and a few ulps long, so the correction's `f32`
    /// roundings are far below any coordinate's spacing. For the end point
    /// of a point light, `n_end = d`.
    #[inline]
    pub fn length_to(&self, o: Vec3, d: Vec3, t_o: f32, n_end: Vec3) -> f32 {
        let off = o - self.p;
        let reach = self.reach(o);
        let c = n_end.dot(off) / n_end.dot(d);
        // NaN (a plane along the ray) fails the test: no correction.
        let c = if c.abs() <= reach {
            c
        } else if c.is_nan() {
            0.0
        } else {
            reach.copysign(c)
        };
        t_o + c
    }

    /// The largest correction [`SurfaceStart::length_to`] makes for a ray
    /// from `o`: [`END_CORRECTION_MAX_RATIO`] times the sum of the
    /// magnitudes of `o - p`'s components (at least its length).
    #[inline]
    pub fn reach(&self, o: Vec3) -> f32 {
        END_CORRECTION_MAX_RATIO * (o - self.p).abs().element_sum()
    }

    /// Whether the point at distance `t` from `p` along the ray is certainly
    /// on the ray's side of the surface without the exact test
    /// ([`Geometry::onto_side`]): its height `t cos` is at least twice
    /// the origin's, which itself exceeds twice the rounding error bound of
    /// `p` along the normal (so the point clears the plane by that bound
    /// plus its own rounding).
    #[inline]
    pub fn clearly_ahead(&self, t: f32) -> bool {
        t * self.cos >= 2.0 * self.depth
    }
}

impl Geometry {
    /// Where a ray leaving hit `h` along unit `dir` starts: at
    /// [`Geometry::spawn_origin`], and for a ray into a medium
    /// (`in_medium`) with the [`SurfaceStart`] its medium segments are
    /// measured from (a ray in vacuum has no use for it).
    #[inline]
    pub fn spawn_in(&self, h: &SurfaceHit, dir: Vec3, in_medium: bool) -> RayStart {
        let o = self.spawn_origin(h, dir);
        let surface = in_medium.then(|| {
            let n = if h.ng.dot(dir) < 0.0 { -h.ng } else { h.ng };
            SurfaceStart {
                p: h.p,
                prim: h.prim,
                cos: n.dot(dir),
                depth: n.dot(o - h.p),
            }
        });
        RayStart { o, surface }
    }

    /// A medium vertex `q` at distance `room` along unit `d` before the
    /// face `prim` (geometric normal `ng`) that its segment ends on, kept
    /// strictly before that face: `q` itself where `room` clearly exceeds
    /// `q`'s rounding (`room |ng . d|` at least `2^-21` of `q`'s largest
    /// coordinate), else [`Geometry::onto_side`] toward `-d`, else `q`. A
    /// collision that rounded onto or past the face would go on in the
    /// medium on the far side of it (an unbounded phantom of it), and its
    /// rays would trip the medium-declaration check.
    #[inline]
    pub fn kept_before(&self, prim: u32, ng: Vec3, d: Vec3, room: f32, q: Vec3) -> Vec3 {
        if room * ng.dot(d).abs() >= q.abs().max_element() * (1.0 / (1u32 << 21) as f32) {
            return q;
        }
        self.onto_side(prim, -d, q).unwrap_or(q)
    }

    /// `q`, a point rounded to `f32` next to triangle `prim`, if it lies
    /// strictly on the side of the triangle's plane that `toward` points to
    /// (the plane in `f64` from the triangle's vertices: exact to `f64`
    /// roundings, far below `f32` spacing); else `q` moved one `f32` step per
    /// coordinate toward that side (along the signs of the normal), if that
    /// lies on it; else `None`. The nearest representable point on that
    /// side, for a point that rounded onto the plane or past it. For a ray
    /// leaving the triangle along `d`, `toward = d`; for a point before a
    /// face the ray reaches, `toward = -d`.
    pub fn onto_side(&self, prim: u32, toward: Vec3, q: Vec3) -> Option<Vec3> {
        let [a, b, c] = self.tris[prim as usize].map(|v| v.as_dvec3());
        let mut n = (b - a).cross(c - a);
        if n.dot(toward.as_dvec3()) < 0.0 {
            n = -n;
        }
        let ahead = |q: Vec3| n.dot(q.as_dvec3() - a) > 0.0;
        if ahead(q) {
            return Some(q);
        }
        let step = |x: f32, n: f64| if n == 0.0 { x } else { next_float(x, n as f32) };
        let moved = Vec3::new(step(q.x, n.x), step(q.y, n.y), step(q.z, n.z));
        ahead(moved).then_some(moved)
    }
}

impl SurfaceHit {
    /// The origin of a new ray leaving this hit in direction `dir`: [`p`]
    /// moved off the surface to the side of `dir` by more than its error
    /// bound (see [`offset_ray_origin`]), without the check against the
    /// walls at inside corners that [`Geometry::spawn_origin`] adds (use
    /// that one to trace). A ray into a medium also carries the surface
    /// point ([`Geometry::spawn_in`]).
    ///
    /// [`p`]: SurfaceHit::p
    #[inline]
    pub fn spawn_origin(&self, dir: Vec3) -> Vec3 {
        offset_ray_origin(
            self.p,
            self.p_error,
            self.ng,
            dir,
            self.edge_room,
            self.inward,
        )
    }
}

/// The least of a triangle's three heights, `|e1 x e2| / max |e_i|` in f64,
/// rounded down to f32 (0 for a degenerate triangle).
fn least_height(t: [Vec3; 3]) -> f32 {
    let [a, b, c] = t.map(|v| v.as_dvec3());
    let twice_area = (b - a).cross(c - a).length();
    let longest = (b - a).length().max((c - b).length()).max((a - c).length());
    if longest > 0.0 && twice_area.is_finite() {
        let h = twice_area / longest * (1.0 - 2f64.powi(-40));
        (h as f32).min(f32::MAX)
    } else {
        0.0
    }
}

/// Unit geometric normal of a triangle as wound, from the f64 cross product
/// of f64 edges (accurate to an f32 rounding even for slivers), or zero for
/// a degenerate triangle.
pub fn unit_normal(t: [Vec3; 3]) -> Vec3 {
    let [a, b, c] = t.map(|v| v.as_dvec3());
    (b - a).cross(c - a).normalize_or_zero().as_vec3()
}

/// The point where `ray` hits triangle `t` (hit `h`, found on that ray), and
/// a bound on its error across the triangle's plane, per component (scene
/// units): [`barycentric_point`], or the point along the ray when that is
/// placed better within the plane.
///
/// **Why two.** The f32 barycentrics of the watertight test carry an
/// absolute error of about `2^-24`, which moves the barycentric point within
/// the plane by about `2^-24` of the triangle's edges, however close the
/// ray's origin: on a ground quad 1e6 across under a camera 5 above, 0.06
/// units, and a point light 1 above read 23% off (hostile round 10; 3% at
/// 1e5). Along the ray, `o + t d` in f64 with the f32 distance `t` (the f64
/// plane crossing rounded) is off by about `2^-24 t`, the ray's own scale.
/// The barycentric point is kept unless `2^-24 (|b1| |e1| + |b2| |e2|)` is
/// at least 16 times the ray's (most hits: triangles small beside their
/// distance, or not much larger), and for a
/// ray within 1e-6 radians of the plane. The ray's
/// point is projected onto the plane in f64 (`n = e1 x e2`) before its
/// rounding to f32, so that it lies as close to the plane as the barycentric
/// one (exactly on an axis-aligned plane: a medium of mean free path 1e-14
/// behind a face at y = 0 saw the difference); its distance to the plane,
/// `|n . (p - v0)| / |n|` evaluated within `gamma(6) |n| . |p - v0| / |n|`,
/// is in the bound, plus half an ulp of each coordinate as for the
/// barycentric point, so rays leave it as they leave that one.
#[inline]
pub fn hit_point(t: [Vec3; 3], h: &Hit, ray: &Ray) -> (Vec3, Vec3) {
    // The choice, in f32 and without roots: the ray's scale `t` against the
    // barycentric one in the 2-norm, `sqrt(b1^2 |e1|^2 + b2^2 |e2|^2)` (within
    // a factor sqrt 2 of the sum), the ray's point only where it is at least
    // 16 times better (either point is valid; the ray's costs about 60
    // instructions more, 4% of a path on the peer fog scene if taken at every
    // hit where it is merely better).
    let (f1, f2) = (t[1] - t[0], t[2] - t[0]);
    let bary2 = h.b1 * h.b1 * f1.length_squared() + h.b2 * h.b2 * f2.length_squared();
    if (256.0 * h.t * h.t).partial_cmp(&bary2) != Some(std::cmp::Ordering::Less) {
        return barycentric_point(t, h.b1, h.b2);
    }
    let [v0, v1, v2] = t.map(|v| v.as_dvec3());
    let n = (v1 - v0).cross(v2 - v0);
    let n2 = n.length_squared();
    let d = ray.d.as_dvec3();
    let nd = n.dot(d);
    // The f64 crossing's error grows like 1 / cos (about 1e-16 / cos
    // relative): a ray within 1e-6 of the plane keeps the barycentric point.
    if !(n2 > 0.0 && nd * nd > n2 * 1e-12) {
        return barycentric_point(t, h.b1, h.b2);
    }
    // Onto the plane (in f64), so that the point is as close to it as the
    // barycentric one (a floor at y = 0 gets y = 0 exactly): a medium whose
    // mean free path is 1e-14 sees the difference.
    let q = ray.o.as_dvec3() + d * f64::from(h.t);
    let p = (q - n * (n.dot(q - v0) / n2)).as_vec3();
    if !p.is_finite() {
        return barycentric_point(t, h.b1, h.b2);
    }
    let len = n2.sqrt();
    let w = p.as_dvec3() - v0;
    let gamma6 = 6.0 * f64::EPSILON * 0.5 / (1.0 - 6.0 * f64::EPSILON * 0.5);
    let across = (n.dot(w).abs() + gamma6 * n.abs().dot(w.abs())) / len;
    let unit = (n / len).abs();
    let err = (p.as_dvec3().abs() * 2f64.powi(-24) + unit * across) * (1.0 + 2f64.powi(-20));
    (p, err.as_vec3())
}

/// The point with barycentric coordinates `(b1, b2)` of triangle `t`, and a
/// bound on the rounding error of each of its components (scene units).
///
/// `v0 + b1 (v1 - v0) + b2 (v2 - v0)` is an exact point of the triangle's
/// plane for any `(b1, b2)`; evaluated in f64 it is within `gamma(4) M`
/// (`M = |v0| + |b1 (v1 - v0)| + |b2 (v2 - v0)|` per component, `gamma` of
/// the f64 unit roundoff) and the final rounding to f32 adds half an ulp,
/// `2^-24 |p|`. The bound is rounded up by a relative `2^-20`.
pub fn barycentric_point(t: [Vec3; 3], b1: f32, b2: f32) -> (Vec3, Vec3) {
    let [v0, v1, v2] = t.map(|v| v.as_dvec3());
    let (e1, e2) = ((v1 - v0) * b1 as f64, (v2 - v0) * b2 as f64);
    let p = v0 + e1 + e2;
    let m = v0.abs() + e1.abs() + e2.abs();
    let p32 = p.as_vec3();
    let gamma4 = 4.0 * f64::EPSILON * 0.5 / (1.0 - 4.0 * f64::EPSILON * 0.5);
    let err = (p32.as_dvec3().abs() * 2f64.powi(-24) + m * gamma4) * (1.0 + 2f64.powi(-20));
    (p32, err.as_vec3())
}

/// The f32 next to `x` away from zero in the direction of `sign`: the next
/// larger float for `sign > 0`, the next smaller for `sign < 0`. Finite `x`
/// only (the hit points it is used on are finite).
#[inline]
pub(crate) fn next_float(x: f32, sign: f32) -> f32 {
    if x == 0.0 {
        // The smallest subnormal of the right sign.
        return f32::from_bits(1).copysign(sign);
    }
    let bits = x.to_bits();
    // Away from zero grows the magnitude: one more in the bit pattern.
    let away = (x > 0.0) == (sign > 0.0);
    f32::from_bits(if away { bits + 1 } else { bits - 1 })
}

/// A ray origin near the surface point `p` that cannot re-hit the surface it
/// lies on, for a new ray leaving in direction `dir`.
///
/// `p_error` bounds the rounding error of each component of `p` (as
/// [`SurfaceHit::p_error`]), so the exact surface point lies in the box
/// `p +- p_error`, whose extent along the unit geometric normal `ng` is
/// `dot(|ng|, p_error)`. `p` is moved along `ng`, flipped to the side of
/// `dir`, by twice that extent (the factor 2 covers the rounding of `ng`
/// and of the sum), and each moved component is then rounded one f32 away
/// from `p` so that the final rounding cannot undo the move. The origin is
/// then strictly off the triangle's plane, on the side of `dir`, by about an
/// f32 ulp of the point's coordinates: relative to the geometry, with no
/// absolute distance anywhere. The triangle test's f64 distance is accurate
/// far below that, so a ray leaving the surface sees it behind itself.
///
/// This is the approach of Pharr, Jakob and Humphreys, "Physically Based
/// Rendering", 4th ed., sec. 6.8.6 (offsetting by the point's error bound
/// along the normal, then rounding away), with this crate's own bound for
/// `p`. Trace the new ray with `t_min = 0`.
///
/// No component of the origin is tiny ([`off_tiny`]): a point on a plane
/// through 0 (a floor at y = 0) has an error bound of 0 there, and rounding
/// its 0 one float away gave the smallest subnormal, 1.4e-45. Every ray
/// from such a point then fed subnormals into its sheared vertices and slab
/// distances, and x86 cores take a slow microcode assist for subnormal
/// operands: on the peer fog scene (a floor at y = 0) that was a third of
/// the render time (docs/BENCHMARKS.md).
///
/// **Along the ray, not the normal.** The move off the plane is made along
/// `dir` itself, by `k / cos` (`k` the distance off the plane above, `cos =
/// |ng . dir|`), so the new ray runs on the line through `p` and the surfaces
/// it reaches are hit where that line meets them. Moved along the normal, the
/// ray ran parallel to that line, `k sin` beside it, and every later vertex
/// was shifted sideways by about `k tan` (2 ulps x tan 30 = 1.1e-4 at
/// y = 1000: a floor lit by a point light 1.4e-3 away read -15%). Within
/// `acos(1 / ALONG_MAX)` of the plane (7.2 degrees) the move along `dir` is
/// capped at `ALONG_MAX k` and the rest of `k` is made along the normal, so
/// that a grazing ray cannot jump over nearby geometry.
///
/// **Not past an edge.** The move along `dir` is also at most `room`, a lower
/// bound on the distance from `p` to its triangle's edges
/// ([`SurfaceHit::edge_room`]; infinity for none): near an inside corner a
/// move along `dir` toward the adjacent wall carried the origin through it,
/// and light leaked into a closed room along its edges, in a band of about
/// 16 f32 spacings (0.4% of the sky at 1e4 from the origin, 4% at 1e5;
/// hostile round 10). Within `room` of an edge the rest of `k` is made along
/// the normal, which an adjacent wall at 90 degrees or more cannot be crossed
/// by, and the origin is pulled by `2 k` along `inward` (zero, or the unit
/// vector in the plane toward the triangle's centroid): a hit point rounded
/// to f32 next to an inside corner can land on the adjacent wall's plane
/// (at 1e4 from the origin the spacing is 1e-3), and a ray from there
/// passed the wall at `t = 0`. That is not enough at acute corners (the
/// normal move heads toward the other wall) nor on walls not aligned with
/// the axes (each coordinate's rounding can cross it): there
/// [`Geometry::spawn_origin`] checks the result against the walls across
/// the nearby edges ([`Creases::keep_inside`]).
#[inline]
pub fn offset_ray_origin(
    p: Vec3,
    p_error: Vec3,
    ng: Vec3,
    dir: Vec3,
    room: f32,
    inward: Vec3,
) -> Vec3 {
    let n = if ng.dot(dir) < 0.0 { -ng } else { ng };
    let k = 2.0 * ng.abs().dot(p_error);
    let cos = n.dot(dir);
    let along = if cos * ALONG_MAX >= 1.0 {
        k / cos
    } else {
        k * ALONG_MAX
    }
    .min(room);
    let moved = p + dir * along + n * (k - along * cos).max(0.0) + inward * (2.0 * k);
    let away = |q: f32, n: f32| off_tiny(if n == 0.0 { q } else { next_float(q, n) }, n);
    Vec3::new(away(moved.x, n.x), away(moved.y, n.y), away(moved.z, n.z))
}

/// `2^-20`: how close, relative to the coordinates, two crossings of one
/// mesh from the same side must be to count as one passage
/// ([`Geometry::one_passage`]).
const ONE_PASSAGE_BOUND: f32 = 1.0 / (1u32 << 20) as f32;

/// [`offset_ray_origin`] moves a ray's origin along its direction by at most
/// this many times its distance off the surface.
const ALONG_MAX: f32 = 8.0;

/// Origin components smaller than this (2^-100, 7.9e-31) and not 0 are
/// moved to it ([`off_tiny`]). Large enough that the origin's coordinate
/// times a shear factor or reciprocal direction (|x| >= 2^-26, all but
/// nearly axis-aligned rays) is a normal float; small enough that no
/// geometry resolves it (a unit scene scaled by 1e-4 has f32 spacing 1e-11
/// near its features). It is an absolute distance, but below every scale
/// f32 geometry works at: the watertight edge functions multiply two
/// coordinates, which underflow for scenes smaller than about 1e-19.
const ORIGIN_FLOOR: f32 = 1.0 / (1u128 << 100) as f32;

/// `q` if it is 0 or at least [`ORIGIN_FLOOR`] in magnitude; else
/// `ORIGIN_FLOOR` with the sign of `sign` (further from `q` in that
/// direction), or 0 if `sign` is 0 (a coordinate along which the surface's
/// normal has no component: moving it does not change the distance to the
/// plane).
#[inline]
fn off_tiny(q: f32, sign: f32) -> f32 {
    if q == 0.0 || q.abs() >= ORIGIN_FLOOR {
        q
    } else if sign != 0.0 {
        ORIGIN_FLOOR.copysign(sign)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::shapes::{box_mesh, quad, uv_sphere};
    use super::*;

    #[test]
    fn offset_moves_to_the_side_of_dir_by_a_few_ulps() {
        let ng = Vec3::new(0.3, -0.5, 0.8).normalize();
        for p in [
            Vec3::ZERO,
            Vec3::new(1e-6, -2e-6, 3e-7),
            Vec3::new(100.0, -200.0, 3.0),
            Vec3::splat(-1e4),
        ] {
            let err = p.abs() * 2f32.powi(-24);
            for dir in [ng, -ng] {
                let q = offset_ray_origin(p, err, ng, dir, f32::INFINITY, Vec3::ZERO);
                assert!((q - p).dot(dir) > 0.0, "{p:?} {dir:?}");
                // A few ulps of the largest coordinate, and at the origin
                // the floor of origin components.
                let ulp = (p.abs().max_element() * f32::EPSILON).max(ORIGIN_FLOOR);
                let ulps = (q - p).abs() / ulp;
                assert!(ulps.max_element() <= 4.0, "{p:?}: {ulps:?} ulps");
            }
        }
    }

    /// A point on a plane through 0 (error bound 0 in that coordinate) used
    /// to leave at the smallest subnormal, which made every ray from a floor
    /// at y = 0 take x86's slow path for subnormal operands.
    #[test]
    fn origins_off_planes_through_zero_are_not_tiny() {
        let up = Vec3::Y;
        let tiny = |c: f32| c != 0.0 && c.abs() < ORIGIN_FLOOR;
        for (p, err) in [
            (Vec3::new(0.3, 0.0, -2.0), Vec3::new(1e-8, 0.0, 1e-7)),
            (Vec3::ZERO, Vec3::ZERO),
            (Vec3::new(1e-40, -1e-41, 3.0), Vec3::new(0.0, 0.0, 1e-7)),
            (Vec3::new(0.0, 1e-35, 0.0), Vec3::ZERO),
        ] {
            for dir in [up, -up, Vec3::new(0.6, 0.8, 0.0)] {
                let q = offset_ray_origin(p, err, up, dir, f32::INFINITY, Vec3::ZERO);
                assert!(!q.to_array().into_iter().any(tiny), "{p:?} -> {q:?}");
                let side = if dir.y > 0.0 { 1.0 } else { -1.0 };
                assert!((q.y - p.y) * side > 0.0, "{p:?} {dir:?} -> {q:?}");
                assert_eq!((q.x, q.z), (if tiny(p.x) { 0.0 } else { p.x }, p.z));
            }
        }
        assert_eq!(ORIGIN_FLOOR, 2f32.powi(-100));
        assert_eq!(off_tiny(1e-40, 1.0), ORIGIN_FLOOR);
        assert_eq!(off_tiny(-1e-33, 1.0), ORIGIN_FLOOR);
        assert_eq!(off_tiny(1e-33, -1.0), -ORIGIN_FLOOR);
        assert_eq!(off_tiny(1e-40, 0.0), 0.0);
        assert_eq!(off_tiny(0.0, 1.0), 0.0);
        assert_eq!(off_tiny(0.25, 1.0), 0.25);
    }

    #[test]
    fn barycentric_point_error_bound_holds() {
        // Far from the origin and small: the f64 point rounded to f32 is
        // within its bound of the exact plane point (checked in f64).
        let t = [
            Vec3::new(1000.1, -2000.3, 500.7),
            Vec3::new(1000.4, -2000.1, 500.2),
            Vec3::new(999.8, -1999.9, 501.1),
        ];
        for (b1, b2) in [(0.1f32, 0.2f32), (0.7, 0.29), (1e-7, 1e-7), (0.5, 0.5)] {
            let (p, err) = barycentric_point(t, b1, b2);
            let [a, b, c] = t.map(|v| v.as_dvec3());
            let exact = a + (b - a) * b1 as f64 + (c - a) * b2 as f64;
            let off = (p.as_dvec3() - exact).abs();
            assert!(off.cmple(err.as_dvec3()).all(), "{off:?} > {err:?}");
            // About half an ulp of each coordinate.
            assert!(err.cmple(p.abs() * f32::EPSILON).all(), "{err:?}");
        }
    }

    #[test]
    fn geometry_flattens_meshes() {
        let meshes = [
            box_mesh(Vec3::ZERO, Vec3::ONE),
            uv_sphere(Vec3::new(3.0, 0.0, 0.0), 1.0, 4, 8),
        ];
        let g = Geometry::new(&meshes).unwrap();
        assert_eq!(g.triangle_count(), 12 + 48);
        assert_eq!(g.mesh_prims(0), 0..12);
        assert_eq!(g.mesh_prims(1), 12..60);
        assert_eq!(g.mesh_of(20), 1);
        let ray = Ray::new(Vec3::new(3.0, 0.0, 5.0), -Vec3::Z);
        let h = g.intersect(&ray, 0.0, f32::INFINITY).unwrap();
        assert_eq!(h.mesh, 1);
        assert!(g.mesh_prims(1).contains(&h.prim));
        assert!((h.p - Vec3::new(3.0, 0.0, 1.0)).length() < 1e-5);
        assert!((h.ns - Vec3::Z).length() < 1e-4);
        assert!(h.ng.dot(Vec3::Z) > 0.9);
        assert!(g.occluded(&ray, 0.0, 10.0));
        assert!(!g.occluded(&ray, 0.0, 3.5));
        let (lo, hi) = g.bounds().unwrap();
        assert_eq!(lo, Vec3::new(0.0, -1.0, -1.0));
        assert!((hi - Vec3::new(4.0, 1.0, 1.0)).length() < 1e-6);
    }

    /// A 1000 x 1000 floor at y = 1000, facing up (f32 spacing 6.1e-5 there).
    fn floor_at_1000() -> Mesh {
        quad(
            Vec3::new(-500.0, 1000.0, -500.0),
            Vec3::new(0.0, 0.0, 1000.0),
            Vec3::new(1000.0, 0.0, 0.0),
        )
    }

    #[test]
    fn segments_from_a_surface_start_reach_any_end_plane_exactly() {
        // A floor at y = 1000 (f32 spacing 6.1e-5; origins 1.8e-4 off it)
        // and a tilted quad far from the origin; rays entering at several
        // angles, and end planes parallel, perpendicular and oblique.
        let floor = floor_at_1000();
        let tilted = quad(
            Vec3::new(3000.0, -200.0, 700.0),
            Vec3::new(0.0, 400.0, 300.0),
            Vec3::new(500.0, 100.0, 0.0),
        );
        for mesh in [floor, tilted] {
            let g = Geometry::new(std::slice::from_ref(&mesh)).unwrap();
            let centre = mesh.positions.iter().copied().sum::<Vec3>() / 4.0;
            let ng = g.normal(0);
            let side = ng.any_orthonormal_vector();
            for cos in [1.0f32, 0.5, 0.1] {
                let sin = (1.0 - cos * cos).sqrt();
                for d in [-ng * cos + side * sin, ng * cos + side * sin] {
                    let d = d.normalize();
                    let h = g
                        .intersect(&Ray::new(centre - d * 10.0, d), 0.0, 100.0)
                        .unwrap();
                    let start = g.spawn_in(&h, d, true);
                    assert_eq!(start.o, h.spawn_origin(d));
                    let s = start.surface.unwrap();
                    assert!(s.cos > 0.0 && s.depth > 0.0);
                    let n = if ng.dot(d) < 0.0 { -ng } else { ng };
                    let (p, o, dd) = (h.p.as_dvec3(), start.o.as_dvec3(), d.as_dvec3());
                    for n_end in [n, side, (n + side).normalize(), d] {
                        // An end plane 0.01 from p along the ray.
                        let x = p + dd * 0.01;
                        let ne = n_end.as_dvec3();
                        if ne.dot(dd).abs() < 0.05 {
                            continue;
                        }
                        let t_o = (ne.dot(x - o) / ne.dot(dd)) as f32;
                        let want = ne.dot(x - p) / ne.dot(dd);
                        let got = s.length_to(start.o, d, t_o, n_end) as f64;
                        // Exact but for the f32 roundings of t_o and the sum.
                        assert!((got - want).abs() <= 2e-9, "{got} against {want}");
                    }
                    assert!(s.clearly_ahead(1.0));
                    assert!(!s.clearly_ahead(0.0));
                    assert_eq!(g.spawn_in(&h, d, false).surface, None);
                }
            }
        }
    }

    #[test]
    fn a_point_rounded_onto_the_plane_moves_one_step_to_the_rays_side() {
        let floor = floor_at_1000();
        let g = Geometry::new(&[floor]).unwrap();
        let d = Vec3::new(0.5, -0.75f32.sqrt(), 0.0);
        let h = g
            .intersect(&Ray::new(Vec3::new(-1.0, 1002.0, 0.0), d), 0.0, 10.0)
            .unwrap();
        let s = g.spawn_in(&h, d, true).surface.unwrap();
        let below = f32::from_bits(1000f32.to_bits() - 1);
        // On the plane: one f32 below it (the ray goes down).
        let on = Vec3::new(0.25, 1000.0, 0.0);
        assert_eq!(
            g.onto_side(s.prim, d, on),
            Some(Vec3::new(0.25, below, 0.0))
        );
        // Already below: kept; one step above: not mended.
        let q = Vec3::new(0.25, below, 0.0);
        assert_eq!(g.onto_side(s.prim, d, q), Some(q));
        let above = f32::from_bits(1000f32.to_bits() + 1);
        assert_eq!(g.onto_side(s.prim, d, Vec3::new(0.25, above, 0.0)), None);
    }

    #[test]
    fn shading_normal_flips_to_geometric_side() {
        let mut q = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        q.normals = Some(vec![-Vec3::Z; 4]);
        let g = Geometry::new(&[q]).unwrap();
        let h = g
            .intersect(&Ray::new(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z), 0.0, 2.0)
            .unwrap();
        assert_eq!(h.ng, Vec3::Z);
        assert_eq!(h.ns, Vec3::Z);
    }

    #[test]
    fn content_hash_sees_every_bit_and_debug_is_short() {
        let b = box_mesh(Vec3::ZERO, Vec3::ONE);
        let hash = |m: &Mesh| {
            Geometry::new(std::slice::from_ref(m))
                .unwrap()
                .content_hash()
        };
        let h0 = hash(&b);
        assert_eq!(h0, hash(&b.clone()));
        // One ulp of one coordinate, and -0.0 against 0.0.
        let mut ulp = b.clone();
        ulp.positions[3].x = f32::from_bits(ulp.positions[3].x.to_bits() + 1);
        assert_ne!(h0, hash(&ulp));
        let mut neg = b.clone();
        let i = neg.positions.iter().position(|p| p.x == 0.0).unwrap();
        neg.positions[i].x = -0.0;
        assert_ne!(h0, hash(&neg));
        // Vertex normals present or not, and the mesh's name.
        let mut with_normals = b.clone();
        with_normals.normals = Some(vec![Vec3::Z; b.positions.len()]);
        assert_ne!(h0, hash(&with_normals));
        let mut renamed = b.clone();
        renamed.name.push('x');
        assert_ne!(h0, hash(&renamed));
        // Debug is a summary, not every triangle.
        let big = uv_sphere(Vec3::ZERO, 1.0, 64, 128);
        let text = format!("{:?}", Geometry::new(&[big]).unwrap());
        assert!(
            text.len() < 400 && text.contains("content_blake3"),
            "{text}"
        );
    }

    #[test]
    fn empty_geometry_and_invalid_mesh() {
        let g = Geometry::new(&[]).unwrap();
        let ray = Ray::new(Vec3::ZERO, Vec3::X);
        assert!(g.intersect(&ray, 0.0, f32::INFINITY).is_none());
        assert!(!g.occluded(&ray, 0.0, f32::INFINITY));
        assert!(g.bounds().is_none());
        let mut bad = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        bad.indices[1][2] = 9;
        assert!(Geometry::new(&[bad]).is_err());
    }
}
