//! Scenes: the description a file gives ([`desc`], [`phase_desc`],
//! [`medium_desc`]) apart from the built scene the renderer uses ([`Scene`]),
//! and the builder between them ([`build`]).

pub mod build;
pub mod de;
pub mod default;
pub mod desc;
pub mod key_path;
pub mod limits;
pub mod lint;
pub mod medium_desc;
pub mod parse;
pub mod phase_desc;

use crate::camera::Camera;
use crate::geometry::{Geometry, SurfaceHit};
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
    /// Time spent loading and building, seconds.
    pub setup_time_s: f64,
    /// Likely mistakes that are not errors (see [`lint`]), one line each,
    /// `key = value: problem (line N)`; filled by [`build::from_str`] and
    /// [`build::load`], printed by the CLI as `warning: FILE: ...`.
    pub warnings: Vec<String>,
}

impl Scene {
    /// The medium a ray enters when it crosses surface `hit` travelling along
    /// `d`, given that it was in `current`.
    #[inline]
    pub fn medium_after(&self, hit: &SurfaceHit, d: Vec3, current: Option<u32>) -> Option<u32> {
        let s = &self.surfaces[hit.mesh as usize];
        if !s.is_interface {
            return current;
        }
        if d.dot(hit.ng) < 0.0 {
            s.interior
        } else {
            s.exterior
        }
    }

    /// Index of the first environment light, if any.
    pub fn environment(&self) -> Option<usize> {
        self.lights
            .iter()
            .position(|l| matches!(l, Light::Environment { .. }))
    }
}
