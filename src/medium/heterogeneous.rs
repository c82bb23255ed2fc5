//! A heterogeneous medium: a density field on a unit cube placed in the world,
//! times per-density coefficients, with a majorant grid built at load time.

use super::MediumParams;
use super::dda::narrow_to_slab;
use super::density::Density;
use super::majorant::{MajorantGrid, MajorantKind};
use crate::math::{Ray, Rgb, Vec3};
use crate::phase::PhaseFunction;
use glam::{Affine3A, DAffine3, DVec3};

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
    /// World image of the local origin (on the three faces `local_a = 0`).
    near_corner: DVec3,
    /// Per local axis `a`, a world point on the face `local_a = 1`.
    far_faces: [DVec3; 3],
    /// Rows of the world-to-local matrix: `local_a(p) = rows[a] . (p - near_corner)`.
    rows: [DVec3; 3],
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
        let near_corner = l2w.translation;
        Self {
            near_corner,
            far_faces: [0, 1, 2].map(|a| near_corner + l2w.matrix3.col(a)),
            rows: [0, 1, 2].map(|a| w2l.matrix3.row(a)),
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

    /// The part of `[t0, t1]` of the world ray `o + t d` inside the placed
    /// cube (a slab test in `f64`), or `None` if it is empty, NaN or `o` or
    /// `d` is not finite.
    ///
    /// Each face's distance is taken from a world point on that face:
    /// `local_a(o) = rows[a] . (o - near_corner)` and `1 - local_a(o) =
    /// rows[a] . (far_faces[a] - o)`. The differences of `f32` coordinates
    /// are exact or nearly so in `f64`, so the error is relative to the
    /// distance from the face, not to the cube's size. Transforming `o` into
    /// the cube first and subtracting from 1 there lost every depth below
    /// `2^-53` of the cube's size: in a slab 1000 units deep, scattering
    /// points 1e-14 under the face (a density of 1e14) read as on the face,
    /// their shadow rays saw no medium, and the slab shone twice as bright.
    pub fn clip_f64(&self, o: DVec3, d: DVec3, t0: f64, t1: f64) -> Option<(f64, f64)> {
        if !(o.is_finite() && d.is_finite()) {
            return None;
        }
        let mut near = t0;
        let mut far = t1;
        for a in 0..3 {
            let row = self.rows[a];
            let above_near = row.dot(o - self.near_corner);
            let below_far = row.dot(self.far_faces[a] - o);
            let rate = row.dot(d);
            if rate == 0.0 {
                if !(above_near >= 0.0 && below_far >= 0.0) {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / rate;
            narrow_to_slab(&mut near, &mut far, -above_near * inv, below_far * inv);
        }
        // Also `None` for a NaN t0 or t1.
        if near < far { Some((near, far)) } else { None }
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

    /// An upper bound on the extinction anywhere in the medium (1/scene
    /// units): [`Self::k_t_max`] times the majorant grid's largest cell;
    /// infinite if the product overflows `f32`.
    pub fn sigma_t_peak(&self) -> f32 {
        self.k_t_max * self.majorant.global_max()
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
    /// The slab clip runs in `f64` in world space ([`Placement::clip_f64`])
    /// and the ends are rounded to the nearest `f32` once, so each end is
    /// within half an `f32` ulp of itself (`2^-24 |t|`) plus the clip's error
    /// (a few `2^-53` of the distance to the face that sets it over the
    /// ray's rate of approach to it), however grazing the ray and however
    /// close to a face. `None` for NaN or infinite rays.
    #[inline]
    pub fn segment(&self, ray: &Ray, t0: f32, t1: f32) -> Option<(LocalRay, f32, f32)> {
        let (a, b) =
            self.placement
                .clip_f64(ray.o.as_dvec3(), ray.d.as_dvec3(), t0 as f64, t1 as f64)?;
        let m = &self.placement.world_to_local_f64;
        let o = m.transform_point3(ray.o.as_dvec3());
        let d = m.transform_vector3(ray.d.as_dvec3());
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

    /// Where the coefficients along the world ray have a kink or a jump for
    /// `t` strictly inside `[t0, t1]`, in increasing order, pushed onto
    /// `out` (world distances; the local ray's parameter is the world
    /// distance, [`LocalRay`]): the density's kinks ([`Density::kinks`]:
    /// a grid's planes through sample centres, a ramp's clamp planes) and,
    /// for such a density, where the ray enters and leaves the cube (inside
    /// `[t0, t1]` only when the placement is not axis-aligned). Nothing for
    /// the smooth densities.
    pub fn kinks(&self, ray: &Ray, t0: f32, t1: f32, out: &mut Vec<f64>) {
        if self.density.max_kinks() == 0 {
            return;
        }
        let Some((lr, a, b)) = self.segment(ray, t0, t1) else {
            return;
        };
        let m = &self.placement.world_to_local_f64;
        let o64 = m.transform_point3(ray.o.as_dvec3());
        let d64 = m.transform_vector3(ray.d.as_dvec3());
        if a > t0 {
            out.push(a as f64);
        }
        self.density.kinks((lr.o, lr.d), (o64, d64), a, b, out);
        if b < t1 {
            out.push(b as f64);
        }
    }

    /// The most entries [`Self::kinks`] can push for one line.
    pub fn max_kinks(&self) -> u64 {
        match self.density.max_kinks() {
            0 => 0,
            k => k + 2,
        }
    }

    /// The phase function.
    pub fn phase(&self) -> &PhaseFunction {
        &self.params.phase
    }
}
