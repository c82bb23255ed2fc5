//! How far ray origins leaving surfaces sit off them, against the density of
//! the media they enter: which media need their segments measured from the
//! surface point ([`crate::geometry::SurfaceStart`]), and which are so dense
//! that even that leaves a bias (the loader's warning, [`super::lint`]).

use super::Scene;
use crate::medium::Medium;

/// A medium's largest extinction and the largest distance a ray origin
/// leaving a surface it touches is moved off that surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OriginOffset {
    /// The largest `sigma_t` of the medium, per unit.
    pub sigma: f32,
    /// The largest origin offset, scene units: 3 ulps of the coordinates of
    /// a triangle along its normal ([`crate::geometry::offset_ray_origin`]
    /// moves by twice the hit point's error bound, about half an ulp per
    /// coordinate, then one rounding away), at least 2^-100; over the
    /// medium's interface meshes and every non-interface mesh.
    pub delta: f32,
}

impl OriginOffset {
    /// `sigma delta`: the optical depth between a surface and a ray origin
    /// moved off it, at normal incidence.
    pub fn skipped(&self) -> f32 {
        self.sigma * self.delta
    }
}

/// Media whose [`OriginOffset::skipped`] is at most this measure their
/// segments from the ray origin, as rays in vacuum do: the optical depth
/// left out is then below 1e-6 per surface crossing (about 2e-6 at most with
/// the offset's estimate; 1e-3 at the most grazing angle
/// [`crate::geometry::SurfaceStart::length_to`] corrects), far below any
/// Monte Carlo error, and such media do not pay for the surface point
/// (callgrind: 2.2-3.1% more instructions per path on the peer scenes where
/// it is on, 1.2-1.4% where it is off; docs/BENCHMARKS.md).
pub const SURFACE_START_ABOVE: f32 = 1e-6;

/// Per medium (in [`Scene::media`] order), its [`OriginOffset`]; `None` for
/// a medium with no positive extinction.
pub fn origin_offsets(scene: &Scene) -> Vec<Option<OriginOffset>> {
    let g = &scene.geometry;
    // Per mesh, the largest origin offset over its triangles.
    let offsets: Vec<f32> = (0..g.mesh_count())
        .map(|m| {
            g.mesh_prims(m)
                .map(|p| {
                    let [a, b, c] = g.triangle(p);
                    let far = a.abs().max(b.abs()).max(c.abs());
                    3.0 * f32::EPSILON * 0.5 * g.normal(p).abs().dot(far)
                })
                .fold(0.0, f32::max)
        })
        .collect();
    scene
        .media
        .iter()
        .enumerate()
        .map(|(mi, medium)| {
            let sigma = match medium {
                Medium::Homogeneous(h) => h.sigma_t().max_element(),
                Medium::Heterogeneous(h) => h.sigma_t_peak(),
            };
            if sigma.is_nan() || sigma <= 0.0 {
                return None;
            }
            let mi = mi as u32;
            let delta = scene
                .surfaces
                .iter()
                .zip(&offsets)
                .filter(|(s, _)| {
                    !s.is_interface || s.interior == Some(mi) || s.exterior == Some(mi)
                })
                .map(|(_, &o)| o)
                .fold(0.0, f32::max)
                .max(2f32.powi(-100));
            Some(OriginOffset { sigma, delta })
        })
        .collect()
}

/// Per medium, whether rays entering it from a surface measure their medium
/// segments from the surface point ([`Scene::spawn`]): where
/// [`OriginOffset::skipped`] exceeds [`SURFACE_START_ABOVE`].
pub fn surface_starts(offsets: &[Option<OriginOffset>]) -> Vec<bool> {
    offsets
        .iter()
        .map(|o| o.is_some_and(|o| o.skipped() > SURFACE_START_ABOVE))
        .collect()
}
