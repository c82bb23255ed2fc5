//! Lights: emissive meshes (area lights), point, directional and constant
//! environment lights, sampled for next-event estimation.

use crate::geometry::Geometry;
use crate::math::{Rgb, Vec2, Vec3};
use crate::sampling::warp::{INV_4PI, uniform_sphere, uniform_triangle};

/// Closed set of lights.
#[derive(Clone, Debug)]
pub enum Light {
    /// The triangles of one emissive mesh, sampled uniformly by area.
    Area(AreaLight),
    /// Isotropic point light of radiant intensity `intensity` (power / sr).
    Point {
        /// Position.
        position: Vec3,
        /// Radiant intensity.
        intensity: Rgb,
    },
    /// Collimated light: travels along `direction` (unit) with irradiance
    /// `irradiance` on a surface perpendicular to it.
    Directional {
        /// Unit direction of propagation.
        direction: Vec3,
        /// Irradiance perpendicular to the beam.
        irradiance: Rgb,
    },
    /// Constant radiance from every direction.
    Environment {
        /// Radiance.
        radiance: Rgb,
    },
}

/// An emissive mesh.
#[derive(Clone)]
pub struct AreaLight {
    /// Index of the mesh in the scene geometry.
    pub mesh: u32,
    /// First triangle of the mesh in the scene geometry.
    pub first_prim: u32,
    /// Cumulative triangle areas, normalised so the last entry is 1.
    pub cdf: Vec<f32>,
    /// Total area, scene units squared.
    pub area: f32,
    /// Emitted radiance.
    pub radiance: Rgb,
    /// Emits from both sides.
    pub two_sided: bool,
}

/// Every field, the CDF as a digest (see [`crate::digest`]).
impl std::fmt::Debug for AreaLight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AreaLight")
            .field("mesh", &self.mesh)
            .field("first_prim", &self.first_prim)
            .field("cdf", &crate::digest::F32Summary(&self.cdf))
            .field("area", &self.area)
            .field("radiance", &self.radiance)
            .field("two_sided", &self.two_sided)
            .finish()
    }
}

/// A light sample as seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the reference point toward the light.
    pub d: Vec3,
    /// Distance to the sampled point (`f32::INFINITY` for directional and
    /// environment lights).
    pub dist: f32,
    /// Incident radiance (or, for delta lights, irradiance at the point, to be
    /// used with `pdf = 1`).
    pub radiance: Rgb,
    /// Solid-angle density of `d` (1 for delta lights).
    pub pdf: f32,
    /// A point or direction light (no MIS possible).
    pub is_delta: bool,
    /// For area lights, the scene-wide triangle the point was sampled on: a
    /// shadow ray toward it stops just short of that triangle's plane
    /// ([`Geometry::t_short_of`]) rather than at `dist`.
    pub prim: Option<u32>,
    /// For a point light, its position (the shadow ray's exact end).
    pub point: Option<Vec3>,
}

impl AreaLight {
    /// Builds the light of mesh `mesh`; `None` if it has no area.
    pub fn new(geometry: &Geometry, mesh: u32, radiance: Rgb, two_sided: bool) -> Option<Self> {
        let prims = geometry.mesh_prims(mesh);
        let first_prim = prims.start;
        let mut cdf = Vec::with_capacity(prims.len());
        let mut acc = 0.0f64;
        for prim in prims {
            acc += geometry.triangle_area(prim);
            cdf.push(acc as f32);
        }
        if acc <= 0.0 {
            return None;
        }
        for v in &mut cdf {
            *v = (*v as f64 / acc) as f32;
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        Some(Self {
            mesh,
            first_prim,
            cdf,
            area: acc as f32,
            radiance,
            two_sided,
        })
    }

    /// Radiance leaving a point of normal `ng` toward direction `-d`
    /// (`d` from the reference point to the light).
    #[inline]
    fn emitted(&self, ng: Vec3, d: Vec3) -> Rgb {
        if self.two_sided || ng.dot(d) < 0.0 {
            self.radiance
        } else {
            Rgb::ZERO
        }
    }
}

impl Light {
    /// Is this a point or directional light?
    pub fn is_delta(&self) -> bool {
        matches!(self, Light::Point { .. } | Light::Directional { .. })
    }

    /// Samples the light from reference point `p` with uniform numbers
    /// `u_prim` (triangle choice) and `u` (point / direction).
    pub fn sample(
        &self,
        geometry: &Geometry,
        p: Vec3,
        u_prim: f32,
        u: Vec2,
    ) -> Option<LightSample> {
        match self {
            Light::Area(a) => {
                let i = a.cdf.partition_point(|&c| c <= u_prim).min(a.cdf.len() - 1);
                let prim = a.first_prim + i as u32;
                let [v0, v1, v2] = geometry.triangle(prim);
                let (b0, b1) = uniform_triangle(u);
                let q = v0 * b0 + v1 * b1 + v2 * (1.0 - b0 - b1);
                let ng = geometry.normal(prim);
                let to = q - p;
                let dist2 = to.length_squared();
                if dist2 == 0.0 || ng == Vec3::ZERO {
                    return None;
                }
                let dist = dist2.sqrt();
                let d = to / dist;
                let cos_l = ng.dot(d).abs();
                if cos_l == 0.0 {
                    return None;
                }
                let radiance = a.emitted(ng, d);
                Some(LightSample {
                    d,
                    dist,
                    radiance,
                    pdf: dist2 / (cos_l * a.area),
                    is_delta: false,
                    prim: Some(prim),
                    point: None,
                })
            }
            Light::Point {
                position,
                intensity,
            } => {
                let to = *position - p;
                let dist2 = to.length_squared();
                if dist2 == 0.0 {
                    return None;
                }
                let dist = dist2.sqrt();
                Some(LightSample {
                    d: to / dist,
                    dist,
                    radiance: *intensity / dist2,
                    pdf: 1.0,
                    is_delta: true,
                    prim: None,
                    point: Some(*position),
                })
            }
            Light::Directional {
                direction,
                irradiance,
            } => Some(LightSample {
                d: -*direction,
                dist: f32::INFINITY,
                radiance: *irradiance,
                pdf: 1.0,
                is_delta: true,
                prim: None,
                point: None,
            }),
            Light::Environment { radiance } => Some(LightSample {
                d: uniform_sphere(u),
                dist: f32::INFINITY,
                radiance: *radiance,
                pdf: INV_4PI,
                is_delta: false,
                prim: None,
                point: None,
            }),
        }
    }

    /// Whether equiangular distance sampling can aim at this light: a point
    /// light, or an area light through a sampled point of it
    /// ([`Light::sample_point`]).
    pub fn has_points(&self) -> bool {
        matches!(self, Light::Point { .. } | Light::Area(_))
    }

    /// Whether the light has points to connect to ([`Light::sample_point`]
    /// gives one): area and point lights; directional and environment
    /// lights do not.
    pub fn has_point(&self) -> bool {
        matches!(self, Light::Area(_) | Light::Point { .. })
    }

    /// The point [`Light::sample`] aims at for the same `u_prim` and `u`,
    /// whatever the reference point: the position of a point light, the
    /// sampled point of an area light (uniform by area); `None` for
    /// directional and environment lights, which have no position. Used by
    /// equiangular sampling (Kulla and Fajardo 2012), which picks the light
    /// point before the distance along the ray and then connects to it.
    pub fn sample_point(&self, geometry: &Geometry, u_prim: f32, u: Vec2) -> Option<Vec3> {
        match self {
            Light::Area(a) => {
                let i = a.cdf.partition_point(|&c| c <= u_prim).min(a.cdf.len() - 1);
                let [v0, v1, v2] = geometry.triangle(a.first_prim + i as u32);
                let (b0, b1) = uniform_triangle(u);
                Some(v0 * b0 + v1 * b1 + v2 * (1.0 - b0 - b1))
            }
            Light::Point { position, .. } => Some(*position),
            Light::Directional { .. } | Light::Environment { .. } => None,
        }
    }

    /// Solid-angle density with which [`Light::sample`] would produce the
    /// direction from `p` to the point `q` of normal `ng` on this area light
    /// (or, for the environment, any direction).
    pub fn pdf(&self, p: Vec3, q: Vec3, ng: Vec3) -> f32 {
        match self {
            Light::Area(a) => {
                let to = q - p;
                let dist2 = to.length_squared();
                if dist2 == 0.0 {
                    // `p` on the light itself (a collision rounded onto
                    // it): the density `dist^2 / (cos A)` goes to 0 with
                    // the distance (as `dist^2 / cos^3` along any direction).
                    return 0.0;
                }
                let cos_l = ng.dot(to).abs() / dist2.sqrt();
                if cos_l == 0.0 {
                    0.0
                } else {
                    dist2 / (cos_l * a.area)
                }
            }
            Light::Environment { .. } => INV_4PI,
            _ => 0.0,
        }
    }

    /// The light's kind, as the scene file names it (for messages).
    pub fn name(&self) -> &'static str {
        match self {
            Light::Area(_) => "area",
            Light::Point { .. } => "point",
            Light::Directional { .. } => "directional",
            Light::Environment { .. } => "environment",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_light() -> Light {
        Light::Area(AreaLight {
            mesh: 0,
            first_prim: 0,
            cdf: vec![0.5, 1.0],
            area: 1.0,
            radiance: Rgb::ONE,
            two_sided: true,
        })
    }

    #[test]
    fn the_area_density_from_a_point_on_the_light_is_zero() {
        // A collision rounded onto an emitter's face far from the origin
        // read 0 / 0 here, and the MIS weight of the emission the next ray
        // found there was NaN (round 12a F5: 348 of 16,384 samples dropped).
        let p = Vec3::new(1e5, 1e5, 1e5);
        let ng = Vec3::new(0.0, 0.0, 1.0);
        assert_eq!(square_light().pdf(p, p, ng), 0.0);
        // Off the light the density is dist^2 / (cos A).
        let q = p + Vec3::new(0.0, 0.0, 2.0);
        assert_eq!(square_light().pdf(q, p, ng), 4.0);
    }
}
