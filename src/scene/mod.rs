//! Scenes: the description a file gives ([`desc`], [`phase_desc`],
//! [`medium_desc`]) apart from the built scene the renderer uses ([`Scene`]),
//! and the builder between them ([`build`]).

pub mod build;
pub mod de;
pub mod default;
pub mod desc;
pub mod flags;
pub mod key_path;
pub mod limits;
pub mod lint;
pub mod medium_desc;
pub mod offsets;
pub mod parse;
pub mod phase_desc;

use crate::camera::Camera;
use crate::geometry::{Geometry, RayStart, SurfaceHit};
use crate::integrator::RenderSettings;
use crate::light::Light;
use crate::material::Material;
use crate::math::Vec3;
use crate::medium::Medium;
use std::path::PathBuf;

pub use build::Overrides;

/// What a mesh is made of and which media it separates.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Human-readable name (`meshes[i] (file)`), for messages.
    pub name: String,
    /// Material.
    pub material: Material,
    /// Whether the mesh is a medium interface (declares `interior` or
    /// `exterior`); crossing a non-interface mesh leaves the medium unchanged.
    pub is_interface: bool,
    /// Medium on the back side of the triangles (inside a closed, outward mesh).
    pub interior: Option<u32>,
    /// Medium on the front side.
    pub exterior: Option<u32>,
    /// Index of its area light in `Scene::lights`, if emissive.
    pub light: Option<u32>,
}

/// The built scene.
#[derive(Debug)]
pub struct Scene {
    /// The scene file (or a label for the built-in scene).
    pub file: PathBuf,
    /// Render settings, after command-line overrides.
    pub settings: RenderSettings,
    /// The camera.
    pub camera: Camera,
    /// Medium the camera sits in.
    pub camera_medium: Option<u32>,
    /// All triangles and the BVH.
    pub geometry: Geometry,
    /// One entry per mesh of `geometry`.
    pub surfaces: Vec<Surface>,
    /// All lights, area lights included.
    pub lights: Vec<Light>,
    /// Media, indexed by the ids stored in [`Surface`].
    pub media: Vec<Medium>,
    /// Media names, same order as `media`.
    pub medium_names: Vec<String>,
    /// Per medium, whether rays entering it from a surface measure their
    /// medium segments from the surface point ([`Scene::spawn`],
    /// [`offsets::surface_starts`]).
    pub surface_starts: Vec<bool>,
    /// Time spent loading and building, seconds.
    pub setup_time_s: f64,
    /// Likely mistakes that are not errors (see [`lint`]), one line each,
    /// `key = value: problem (line N)`; filled by [`build::from_str`] and
    /// [`build::load`], printed by the CLI as `warning: FILE: ...`.
    pub warnings: Vec<String>,
}

impl Surface {
    /// The medium past this surface for a ray whose direction has dot
    /// product `facing` with the geometric normal (negative: entering the
    /// interior), coming from `current`. A ray that reaches an interface in
    /// a medium other than the one declared on the side it comes from adds
    /// one to `mismatches` (the declarations contradict each other: media
    /// boxes sharing a face, a nested box without its `exterior`, an
    /// orthographic camera plane across a boundary); the declared medium on
    /// the far side is entered all the same.
    #[inline]
    fn medium_after(&self, facing: f32, current: Option<u32>, mismatches: &mut u64) -> Option<u32> {
        if !self.is_interface {
            return current;
        }
        let (from, to) = if facing < 0.0 {
            (self.exterior, self.interior)
        } else {
            (self.interior, self.exterior)
        };
        if from != current {
            *mismatches += 1;
        }
        to
    }
}

impl Scene {
    /// Where a ray leaving hit `h` along unit `dir` into `medium` (`None`:
    /// vacuum) starts: with the surface point its medium segments are
    /// measured from if that medium needs it ([`Scene::surface_starts`]),
    /// else at the origin alone ([`Geometry::spawn_in`]).
    #[inline]
    pub fn spawn(&self, h: &SurfaceHit, dir: Vec3, medium: Option<u32>) -> RayStart {
        let exact = medium.is_some_and(|m| self.surface_starts[m as usize]);
        self.geometry.spawn_in(h, dir, exact)
    }

    /// The medium a ray enters when it crosses surface `hit` travelling along
    /// `d`, given that it was in `current` (see `Surface::medium_after` for
    /// `mismatches`).
    #[inline]
    pub fn medium_after(
        &self,
        hit: &SurfaceHit,
        d: Vec3,
        current: Option<u32>,
        mismatches: &mut u64,
    ) -> Option<u32> {
        self.surfaces[hit.mesh as usize].medium_after(d.dot(hit.ng), current, mismatches)
    }

    /// [`Scene::medium_after`] for a crossing of triangle `prim` known only
    /// by its index (the same surface and geometric normal).
    #[inline]
    pub fn medium_after_prim(
        &self,
        prim: u32,
        d: Vec3,
        current: Option<u32>,
        mismatches: &mut u64,
    ) -> Option<u32> {
        self.surfaces[self.geometry.mesh_of(prim) as usize].medium_after(
            d.dot(self.geometry.normal(prim)),
            current,
            mismatches,
        )
    }

    /// True if triangle `prim` stops light (any material but `null`).
    #[inline]
    pub fn is_opaque(&self, prim: u32) -> bool {
        self.surfaces[self.geometry.mesh_of(prim) as usize].material != Material::Null
    }

    /// Index of the first environment light, if any.
    pub fn environment(&self) -> Option<usize> {
        self.lights
            .iter()
            .position(|l| matches!(l, Light::Environment { .. }))
    }
}
