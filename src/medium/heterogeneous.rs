//! A heterogeneous medium: a density field on a unit cube placed in the world,
//! times per-density coefficients, with a majorant grid built at load time.

use super::MediumParams;
use super::dda::clip_unit_cube_f64;
use super::density::Density;
use super::majorant::{MajorantGrid, MajorantKind};
use crate::math::{Ray, Rgb, Vec3};
use crate::phase::PhaseFunction;
use glam::{Affine3A, DAffine3};

/// World placement of the medium's local unit cube `[0, 1]^3`.
///
/// The world-to-local map is inverted and applied in `f64`: on a ray that
/// grazes a face at angle `a`, an error `e` in the local origin moves the entry
/// by `e / sin(a)`, so the `f32` transform (`e` ~ 1e-7 of the origin's
/// coordinates) put the entry of a ray 1e-4 rad under a face 2e-3 late.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    world_to_local: Affine3A,
    world_to_local_f64: DAffine3,
    local_to_world: Affine3A,
}

impl Placement {
    /// The axis-aligned box `[min, max]` (scene units); requires `min < max` on every axis.
    pub fn from_bounds(min: Vec3, max: Vec3) -> Self {
        let l2w = Affine3A::from_scale_rotation_translation(max - min, glam::Quat::IDENTITY, min);
        Self::from_local_to_world(l2w)
    }

    /// A full affine map from the local unit cube to the world (must be invertible).
    pub fn from_local_to_world(local_to_world: Affine3A) -> Self {
        let l2w = local_to_world.matrix3;
        let l2w = DAffine3::from_cols(
            l2w.x_axis.as_dvec3(),
            l2w.y_axis.as_dvec3(),
            l2w.z_axis.as_dvec3(),
            local_to_world.translation.as_dvec3(),
        );
        let w2l = l2w.inverse();
        Self {
            world_to_local: Affine3A::from_cols(
                w2l.matrix3.x_axis.as_vec3().into(),
                w2l.matrix3.y_axis.as_vec3().into(),
                w2l.matrix3.z_axis.as_vec3().into(),
                w2l.translation.as_vec3().into(),
            ),
            world_to_local_f64: w2l,
            local_to_world,
        }
    }

    /// World to local unit-cube coordinates (the `f64` inverse, rounded).
    pub fn world_to_local(&self) -> Affine3A {
        self.world_to_local
    }

    /// World to local unit-cube coordinates in `f64` (the inverse of
    /// [`Self::local_to_world`] computed in `f64`).
    pub fn world_to_local_f64(&self) -> DAffine3 {
        self.world_to_local_f64
    }

    /// Local unit cube to world.
    pub fn local_to_world(&self) -> Affine3A {
        self.local_to_world
    }

    /// The world-space axis-aligned bounding box of the placed cube.
    pub fn world_bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for c in 0..8 {
            let p = Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32);
            let w = self.local_to_world.transform_point3(p);
            lo = lo.min(w);
            hi = hi.max(w);
        }
        (lo, hi)
    }
}

/// A ray in the medium's local coordinates. `d` is the image of the world's unit
/// direction and is *not* renormalised, so the parameter `t` stays the world
/// distance (REFERENCE hard case 11) and no Jacobian enters the optical depth.
#[derive(Clone, Copy, Debug)]
pub struct LocalRay {
    /// Local origin.
    pub o: Vec3,
    /// Local direction (not unit).
    pub d: Vec3,
}

impl LocalRay {
    /// Local point at world distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// A density field placed in the world with per-density coefficients.
///
/// Coefficients at a world point `p` inside the cube are
/// `density(p_local) * density_scale * sigma_{a,s}` (1/scene-units); outside they are 0.
#[derive(Clone, Debug)]
pub struct Heterogeneous {
    density: Density,
    density_scale: f32,
    params: MediumParams,
    placement: Placement,
    majorant_kind: MajorantKind,
    majorant: MajorantGrid,
    k_a: Rgb,
    k_s: Rgb,
    k_t: Rgb,
    k_t_max: f32,
    chromatic: bool,
}

impl Heterogeneous {
    /// Build the medium and its majorant grid. `params.sigma_a` / `sigma_s` are
    /// per unit density; `density_scale` (>= 0) multiplies the density.
    pub fn new(
        density: Density,
        density_scale: f32,
        params: MediumParams,
        placement: Placement,
        majorant_kind: MajorantKind,
    ) -> Self {
        let majorant = MajorantGrid::build(&density, majorant_kind);
        let k_a = params.sigma_a * density_scale;
        let k_s = params.sigma_s * density_scale;
        let k_t = k_a + k_s;
        Self {
            density,
            density_scale,
            placement,
            majorant_kind,
            majorant,
            k_a,
            k_s,
            k_t,
            k_t_max: k_t.max_element(),
            chromatic: !(k_t.x == k_t.y && k_t.y == k_t.z),
            params,
        }
    }

    /// The same medium with every majorant-grid upper bound multiplied by
    /// `factor` > 0 (the per-cell mean and min are kept, clamped to the new
    /// bound): for studies and tests of loose majorants (`factor` > 1: correct
    /// but more null collisions) and of majorants that are too low (`factor` <
    /// 1: the estimators count majorant violations).
    pub fn with_majorant_scaled(mut self, factor: f32) -> Self {
        let g = &mut self.majorant;
        for i in 0..g.max.len() {
            g.max[i] *= factor;
            g.mean[i] = g.mean[i].min(g.max[i]);
            g.min[i] = g.min[i].min(g.max[i]);
        }
        self
    }

    /// The density field.
    pub fn density(&self) -> &Density {
        &self.density
    }

    /// The density scale.
    pub fn density_scale(&self) -> f32 {
        self.density_scale
    }

    /// Parameters (coefficients per unit density, phase, emission).
    pub fn params(&self) -> &MediumParams {
        &self.params
    }

    /// Placement.
    pub fn placement(&self) -> &Placement {
        &self.placement
    }

    /// The majorant grid.
    pub fn majorant(&self) -> &MajorantGrid {
        &self.majorant
    }

    /// How the majorant grid was built.
    pub fn majorant_kind(&self) -> MajorantKind {
        self.majorant_kind
    }

    /// Absorption per unit density, scale included (1/scene-units).
    #[inline]
    pub fn k_a(&self) -> Rgb {
        self.k_a
    }

    /// Scattering per unit density, scale included.
    #[inline]
    pub fn k_s(&self) -> Rgb {
        self.k_s
    }

    /// Extinction per unit density, scale included.
    #[inline]
    pub fn k_t(&self) -> Rgb {
        self.k_t
    }

    /// Largest channel of [`Self::k_t`]: turns a density majorant into `sigma_maj`.
    #[inline]
    pub fn k_t_max(&self) -> f32 {
        self.k_t_max
    }

    /// Whether extinction differs per channel.
    #[inline]
    pub fn is_chromatic(&self) -> bool {
        self.chromatic
    }

    /// The world ray in local coordinates (transformed in `f64`, rounded once).
    #[inline]
    pub fn local_ray(&self, ray: &Ray) -> LocalRay {
        let m = &self.placement.world_to_local_f64;
        LocalRay {
            o: m.transform_point3(ray.o.as_dvec3()).as_vec3(),
            d: m.transform_vector3(ray.d.as_dvec3()).as_vec3(),
        }
    }

    /// The local ray and the part of `[t0, t1]` inside the cube, if any.
    ///
    /// The transform and the slab clip run in `f64` and the ends are rounded
    /// to the nearest `f32` once, so each end is within half an `f32` ulp of
    /// itself (`2^-24 |t|`) plus the `f64` clip's error (a few `2^-53` of
    /// `(|o_a| + 1) / |d_a|` in local units, for the slab of axis `a` that
    /// sets it: ~1e-12 relative on a ray 1e-4 rad under a face), however
    /// grazing the ray. `None` for NaN or infinite rays (see
    /// [`clip_unit_cube_f64`]).
    #[inline]
    pub fn segment(&self, ray: &Ray, t0: f32, t1: f32) -> Option<(LocalRay, f32, f32)> {
        let m = &self.placement.world_to_local_f64;
        let o = m.transform_point3(ray.o.as_dvec3());
        let d = m.transform_vector3(ray.d.as_dvec3());
        let (a, b) = clip_unit_cube_f64(o, d, t0 as f64, t1 as f64)?;
        let (a, b) = (a as f32, b as f32);
        // (a, b) are ordered and not NaN here; rounding may close the gap.
        if a >= b {
            return None;
        }
        let lr = LocalRay {
            o: o.as_vec3(),
            d: d.as_vec3(),
        };
        Some((lr, a, b))
    }

    /// Density (scale not applied) at a world point; 0 outside the cube.
    pub fn density_at(&self, p: Vec3) -> f32 {
        let local = self
            .placement
            .world_to_local_f64
            .transform_point3(p.as_dvec3());
        self.density.density(local.as_vec3())
    }

    /// Optical depth per channel of the world segment, deterministic (see
    /// [`crate::medium::Medium::optical_depth`]), and the lookups it took.
    pub fn optical_depth_counted(&self, ray: &Ray, t0: f32, t1: f32) -> (Rgb, u64) {
        match self.segment(ray, t0, t1) {
            None => (Rgb::ZERO, 0),
            Some((lr, a, b)) => {
                let (tau, n) = self.density.optical_depth(lr.o, lr.d, a, b);
                (self.k_t * tau as f32, n)
            }
        }
    }

    /// The phase function.
    pub fn phase(&self) -> &PhaseFunction {
        &self.params.phase
    }
}
