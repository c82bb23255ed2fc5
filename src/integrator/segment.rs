//! The stretch of a ray through one medium, measured from the surface the
//! ray left rather than from its origin.
//!
//! A ray leaving a surface starts a few `f32` ulps off it
//! ([`crate::geometry::SurfaceHit::spawn_origin`]). Its medium segment is
//! taken from the surface point `p` instead, on a ray from `p` along the same
//! direction, to the exact distance from `p` to the plane the traced ray ends
//! on ([`SurfaceStart::length_to`]): the estimators see the optical depth of
//! the segment the path really has (see [`SurfaceStart`] for why), and
//! points on it are kept on the medium's side of the surface they left
//! ([`MediumSegment::point`]).

use crate::geometry::{Geometry, SurfaceStart};
use crate::math::{Ray, Vec3};

/// A ray's medium segment, `[0, t_end)` of [`MediumSegment::ray`]: the
/// traced ray itself and its distance for a ray that did not leave a surface,
/// else the ray from the surface point and the distance from there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MediumSegment {
    /// The ray the medium's estimators are given.
    pub ray: Ray,
    /// The segment's length on `ray`.
    pub t_end: f32,
    /// The traced ray's origin.
    origin: Vec3,
    /// The surface point the ray left, if it left one into the medium.
    surface: Option<SurfaceStart>,
}

impl MediumSegment {
    /// The segment of the traced `ray` up to its distance `t_end`. A ray
    /// that left the surface point `surface` ends on a plane of unit normal
    /// `end_normal()` (the surface hit's, a light triangle's, or `ray.d` for
    /// a point; `None` for an infinite segment), asked only then.
    #[inline]
    pub fn new(
        ray: &Ray,
        surface: Option<SurfaceStart>,
        t_end: f32,
        end_normal: impl FnOnce() -> Option<Vec3>,
    ) -> Self {
        match surface {
            None => Self {
                ray: *ray,
                t_end,
                origin: ray.o,
                surface,
            },
            Some(s) => Self {
                ray: Ray::new(s.p, ray.d),
                t_end: match end_normal() {
                    Some(n) if t_end.is_finite() => s.length_to(ray.o, ray.d, t_end, n),
                    _ => t_end,
                },
                origin: ray.o,
                surface,
            },
        }
    }

    /// The point at parameter `t` of [`MediumSegment::ray`], for a vertex
    /// (a collision, a next-event point). Next to the surface the ray left
    /// (closer than twice the origin's depth,
    /// [`SurfaceStart::clearly_ahead`]), the point is kept only if its `f32`
    /// rounding lies strictly on the medium's side, else moved to the
    /// nearest representable point there ([`Geometry::onto_side`]; the
    /// traced ray's origin if that fails): a vertex on the plane or past it
    /// would trace its rays in the wrong medium.
    #[inline]
    pub fn point(&self, geometry: &Geometry, t: f32) -> Vec3 {
        let q = self.ray.at(t);
        self.kept(geometry, t, q)
    }

    /// [`MediumSegment::point`] for a parameter in `f64` (the ray marcher's
    /// distances), the point `o + t d` computed in `f64` and rounded once.
    #[inline]
    pub fn point_f64(&self, geometry: &Geometry, t: f64) -> Vec3 {
        let q = (self.ray.o.as_dvec3() + self.ray.d.as_dvec3() * t).as_vec3();
        self.kept(geometry, t as f32, q)
    }

    #[inline]
    fn kept(&self, geometry: &Geometry, t: f32, q: Vec3) -> Vec3 {
        match &self.surface {
            Some(s) if !s.clearly_ahead(t) => geometry
                .onto_side(s.prim, self.ray.d, q)
                .unwrap_or(self.origin),
            _ => q,
        }
    }

    /// How far past a collision at `t` on `ray` a query must look to find a
    /// face the collision point's coordinates could round onto: 4 ulps of
    /// the point's largest coordinate, over a cosine of 1/64 (faces within
    /// 89 degrees of the ray), bounded by `(|o| + t) 2^-16`.
    #[inline]
    pub fn rounding_room(ray: &Ray, t: f32) -> f32 {
        (ray.o.abs().max_element() + t) * (1.0 / 65536.0)
    }

    /// The largest amount by which [`MediumSegment::t_end`] can exceed the
    /// traced ray's distance (0 for a ray off every surface): a query of the
    /// traced ray that must find every end closer than `t` on this segment
    /// searches to `t` plus this.
    #[inline]
    pub fn slack(ray: &Ray, surface: Option<SurfaceStart>) -> f32 {
        surface.map_or(0.0, |s| s.reach(ray.o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_a_surface_the_segment_is_the_ray() {
        let g = Geometry::new(&[]).unwrap();
        let ray = Ray::new(Vec3::new(1.0, 2.0, 3.0), Vec3::Y);
        let s = MediumSegment::new(&ray, None, 5.0, || Some(Vec3::Y));
        assert_eq!((s.ray, s.t_end), (ray, 5.0));
        assert_eq!(s.point(&g, 2.5), ray.at(2.5));
        assert_eq!(s.point_f64(&g, 2.5), ray.at(2.5));
        assert_eq!(MediumSegment::slack(&ray, None), 0.0);
    }
}
