//! Scene geometry: triangle meshes, their placement, OBJ input, and the
//! scene-wide ray query structure [`Geometry`].
//!
//! Conventions: a triangle `(v0, v1, v2)` has the geometric normal
//! `normalize((v1 - v0) x (v2 - v0))` ("as wound"); closed meshes are wound so
//! that it points outward. Ray hits are reported for `t_min < t < t_max`
//! (see [`accel`]).

pub mod accel;
pub mod mesh;
pub mod obj;
pub mod shapes;
pub mod transform;

use std::ops::Range;

use glam::Vec3;

pub use accel::{Accel, Hit};
pub use mesh::{Mesh, SignedVolume};
pub use obj::{load_obj, parse_obj, write_obj};
pub use transform::Transform;

use crate::math::Ray;

/// A surface hit, with everything shading needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Ray parameter (a distance for unit directions).
    pub t: f32,
    /// Hit point, from the barycentric coordinates (more accurate than
    /// `o + t d`; use it with [`offset_ray_origin`]).
    pub p: Vec3,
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
}

/// All meshes of a scene, flattened into one triangle list (the triangles of
/// one mesh are contiguous, meshes in the given order) with one BVH over it.
#[derive(Debug)]
pub struct Geometry {
    tris: Vec<[Vec3; 3]>,
    /// Unit geometric normal per triangle (zero for degenerate triangles).
    ng: Vec<Vec3>,
    /// Vertex normals per triangle, for meshes that have them.
    vertex_normals: Vec<Option<[Vec3; 3]>>,
    /// Mesh index per triangle.
    mesh_of: Vec<u32>,
    /// First triangle of each mesh, plus the total at the end.
    mesh_start: Vec<u32>,
    names: Vec<String>,
    accel: Accel,
}

impl Geometry {
    /// Flattens `meshes` and builds the BVH. Fails (naming the mesh) if a mesh
    /// is invalid ([`Mesh::validate`]) or the scene has 2^32 or more
    /// triangles. An empty list is allowed: nothing is ever hit.
    pub fn new(meshes: &[Mesh]) -> Result<Self, String> {
        let total: usize = meshes.iter().map(|m| m.indices.len()).sum();
        if total >= u32::MAX as usize {
            return Err(format!("{total} triangles: at most 2^32 - 1 are supported"));
        }
        let mut tris = Vec::with_capacity(total);
        let mut ng = Vec::with_capacity(total);
        let mut vertex_normals = Vec::with_capacity(total);
        let mut mesh_of = Vec::with_capacity(total);
        let mut mesh_start = Vec::with_capacity(meshes.len() + 1);
        for (k, m) in meshes.iter().enumerate() {
            m.validate()?;
            mesh_start.push(tris.len() as u32);
            for (i, idx) in m.indices.iter().enumerate() {
                let t = m.triangle(i);
                tris.push(t);
                ng.push((t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero());
                vertex_normals.push(m.normals.as_ref().map(|ns| idx.map(|j| ns[j as usize])));
                mesh_of.push(k as u32);
            }
        }
        mesh_start.push(tris.len() as u32);
        let accel = Accel::new(&tris);
        Ok(Self {
            tris,
            ng,
            vertex_normals,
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

    /// Mesh index of triangle `prim`.
    pub fn mesh_of(&self, prim: u32) -> u32 {
        self.mesh_of[prim as usize]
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

    /// Area of triangle `prim`, squared scene units.
    pub fn triangle_area(&self, prim: u32) -> f32 {
        let [a, b, c] = self.triangle(prim);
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
        Some(self.surface_hit(h))
    }

    /// True if any surface lies at `t_min < t < t_max` (shadow rays: pass the
    /// distance to the light, shortened if the light is itself a surface).
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        self.accel.occluded(ray, t_min, t_max)
    }

    /// Completes a raw [`Hit`] (point, normals, mesh).
    pub fn surface_hit(&self, h: Hit) -> SurfaceHit {
        let i = h.prim as usize;
        let [v0, v1, v2] = self.tris[i];
        let b0 = 1.0 - h.b1 - h.b2;
        let p = b0 * v0 + h.b1 * v1 + h.b2 * v2;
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
        SurfaceHit {
            t: h.t,
            p,
            ng,
            ns,
            mesh: self.mesh_of[i],
            prim: h.prim,
            b1: h.b1,
            b2: h.b2,
        }
    }
}

/// A ray origin near the surface point `p` that cannot re-hit the surface it
/// lies on, for a new ray leaving in direction `dir`.
///
/// Method of Wächter and Binder 2019, "A Fast and Robust Method for Avoiding
/// Self-Intersection" (Ray Tracing Gems, chapter 6): `p` is moved along the
/// geometric normal `ng`, flipped to the side of `dir`, by a fixed number of
/// float ULPs per component (256 x the normal component), which scales with
/// `|p|`; components within 1/32 of zero, where ULPs are tiny, are instead
/// moved by the absolute distance `n / 65536`. `p` should be computed from
/// barycentric coordinates ([`SurfaceHit::p`]). Trace the new ray with
/// `t_min = 0`.
#[inline]
pub fn offset_ray_origin(p: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let n = if ng.dot(dir) < 0.0 { -ng } else { ng };
    let offset = |p: f32, n: f32| {
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            let ulps = (INT_SCALE * n) as i32;
            // Moving the bit pattern away from zero grows |p|; toward zero
            // shrinks it: add for p and n of equal sign, subtract otherwise.
            let bits = p.to_bits() as i32;
            let moved = if p < 0.0 {
                bits.wrapping_sub(ulps)
            } else {
                bits.wrapping_add(ulps)
            };
            f32::from_bits(moved as u32)
        }
    };
    Vec3::new(offset(p.x, n.x), offset(p.y, n.y), offset(p.z, n.z))
}

#[cfg(test)]
mod tests {
    use super::shapes::{box_mesh, quad, uv_sphere};
    use super::*;

    #[test]
    fn offset_moves_to_the_side_of_dir() {
        let ng = Vec3::new(0.3, -0.5, 0.8).normalize();
        for p in [Vec3::ZERO, Vec3::new(100.0, -200.0, 3.0), Vec3::splat(-1e4)] {
            for dir in [ng, -ng] {
                let q = offset_ray_origin(p, ng, dir);
                assert!((q - p).dot(dir) > 0.0, "{p:?} {dir:?}");
                // Small relative to |p| (or absolute near 0).
                assert!((q - p).length() <= 1e-4 * p.length().max(1.0));
            }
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
