//! What a scene file says: serde types mirroring the TOML layout, with no
//! validation beyond types and unknown keys. [`super::build`] turns a
//! [`SceneDesc`] into the runtime [`super::Scene`], checking every value.
//!
//! The format is documented key by key in `docs/SCENES.md`.

pub use super::de::NoKeys;
use super::de::{self, IntegerOrWord, OneOrThree, Variant};
use super::medium_desc::MediumDesc;
use serde::{Deserialize, Deserializer};
use std::collections::BTreeMap;

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// `[render]`: resolution, samples, integrator and estimators.
    #[serde(default)]
    pub render: RenderDesc,
    /// `[raymarch]`: settings of the deterministic `raymarch` integrator.
    #[serde(default)]
    pub raymarch: RayMarchDesc,
    /// `[camera]`.
    pub camera: CameraDesc,
    /// `[materials.NAME]`.
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialDesc>,
    /// `[[meshes]]`.
    #[serde(default)]
    pub meshes: Vec<MeshDesc>,
    /// `[[lights]]`: point, directional and environment lights (area lights are
    /// emissive meshes).
    #[serde(default)]
    pub lights: Vec<LightDesc>,
    /// `[media.NAME]`.
    #[serde(default)]
    pub media: BTreeMap<String, MediumDesc>,
}

/// `max_depth`: a number of scattering events, or `"unlimited"`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthDesc {
    /// At most this many real scattering events (surface or medium).
    Count(i64),
    /// The word `"unlimited"`: Russian roulette alone ends paths.
    Word(UnlimitedWord),
}

/// The only word accepted for `max_depth`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UnlimitedWord {
    /// No depth limit.
    Unlimited,
}

impl<'de> Deserialize<'de> for DepthDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(
            match IntegerOrWord::deserialize_expecting(
                d,
                &["unlimited"],
                "an integer >= 0 or \"unlimited\"",
            )? {
                IntegerOrWord::Integer(n) => DepthDesc::Count(n),
                IntegerOrWord::Word(_) => DepthDesc::Word(UnlimitedWord::Unlimited),
            },
        )
    }
}

/// `[render]`. Every key is optional.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderDesc {
    /// Image width in pixels, >= 1.
    pub width: i64,
    /// Image height in pixels, >= 1.
    pub height: i64,
    /// Samples per pixel, >= 1.
    pub spp: i64,
    /// Seed of every per-sample random stream, >= 0.
    pub seed: i64,
    /// Maximum number of real scattering events (64 when not given).
    pub max_depth: Option<DepthDesc>,
    /// Number of scattering events after which Russian roulette starts.
    pub rr_depth: i64,
    /// `"volpath"`, `"path"` or `"raymarch"`.
    pub integrator: String,
    /// Restrict `volpath` to paths with at most one scattering event.
    pub single_scattering: bool,
    /// Free-flight estimator name for heterogeneous media: `"delta"`,
    /// `"spectral"` or `"decomposition"`.
    pub free_flight: String,
    /// Where next-event estimates of medium vertices are taken:
    /// `"transmittance"`, `"equiangular"` or `"mis"`.
    pub distance_sampling: String,
    /// Weighting of next-event estimation against emission found by the
    /// path: `"direction"` or `"null-scattering"`.
    pub nee_mis: String,
    /// Transmittance estimator name for shadow rays.
    pub transmittance: String,
    /// Step (scene units) of the fixed-step `"ray-march"` transmittance estimator.
    pub march_step: f64,
    /// Control of `"residual-ratio"`: `"mean"` or `"min"`.
    pub residual_control: String,
    /// Jitter the sample position inside the pixel (box filter); `false` sends
    /// every sample through the pixel centre.
    pub jitter: bool,
    /// Exposure (stops) of the PNG preview only.
    pub preview_exposure: f64,
    /// Stop at the end of the pass that reaches this many seconds of
    /// rendering (`spp` becomes the ceiling); none by default.
    pub time_limit: Option<f64>,
}

impl Default for RenderDesc {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            spp: 16,
            seed: 0,
            max_depth: None,
            rr_depth: 5,
            integrator: "volpath".into(),
            single_scattering: false,
            free_flight: "delta".into(),
            distance_sampling: "transmittance".into(),
            nee_mis: "direction".into(),
            transmittance: "ratio".into(),
            march_step: 0.05,
            residual_control: "mean".into(),
            jitter: true,
            preview_exposure: 0.0,
            time_limit: None,
        }
    }
}

/// `[raymarch]`: the deterministic ground-truth integrator.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RayMarchDesc {
    /// Step along camera rays, scene units, > 0.
    pub step: f64,
    /// Quadrature rule: `"midpoint"`, `"trapezoid"` or `"left"` (left Riemann sum).
    pub rule: String,
    /// Transmittance toward lights: `"march"` (same step and rule) or `"exact"`
    /// (the medium's deterministic optical depth).
    pub light_transmittance: String,
    /// Sub-pixel positions per axis: a fixed `n x n` grid of cell centres.
    pub subpixels: i64,
    /// Levels of edge refinement: a sub-pixel cell whose probes disagree on
    /// what they see is split 2 x 2, up to this many times (0: never).
    pub edge_levels: i64,
    /// Quadrature points per axis on each area-light triangle (`n * (n + 1) / 2` points).
    pub light_points: i64,
    /// Directions used to integrate a constant environment light (spherical
    /// Fibonacci set).
    pub environment_directions: i64,
    /// A camera ray is cut where its transmittance falls below this value
    /// (in [0, 1); 0 never cuts: the march is bounded anyway).
    pub cutoff_transmittance: f64,
    /// Largest optical depth of one step (in any channel whose
    /// transmittance is above the cut-off); thicker steps are cut.
    pub max_step_depth: f64,
    /// Most steps one camera ray may take (>= 1); a step too small for the
    /// scene's bounds is refused at load.
    pub max_steps: i64,
    /// Estimate the quadrature error with a coarse companion render, printed
    /// in the summary and written to the EXR header.
    pub error_estimate: bool,
    /// Cut each medium segment at the kinks of its density (a grid's planes
    /// through voxel centres, a ramp's clamp planes) before cutting it into
    /// equal steps.
    pub align_kinks: bool,
}

impl Default for RayMarchDesc {
    fn default() -> Self {
        Self {
            step: 0.02,
            rule: "midpoint".into(),
            light_transmittance: "exact".into(),
            subpixels: 2,
            edge_levels: 4,
            light_points: 8,
            environment_directions: 64,
            cutoff_transmittance: 1e-6,
            max_step_depth: 0.1,
            max_steps: crate::integrator::DEFAULT_MAX_STEPS as i64,
            error_estimate: true,
            align_kinks: true,
        }
    }
}

/// `[camera]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// `"perspective"` or `"orthographic"`.
    #[serde(rename = "type", default = "default_camera_type")]
    pub kind: String,
    /// Eye position.
    #[serde(deserialize_with = "super::de::exact_array")]
    pub from: [f64; 3],
    /// Point looked at.
    #[serde(deserialize_with = "super::de::exact_array")]
    pub at: [f64; 3],
    /// Up vector (need not be orthogonal to the view direction).
    #[serde(default = "default_up", deserialize_with = "super::de::exact_array")]
    pub up: [f64; 3],
    /// Vertical field of view in degrees, perspective only, in (0, 180).
    pub fov: Option<f64>,
    /// Width of the view in scene units, orthographic only, > 0.
    pub width: Option<f64>,
    /// Name of the medium the camera sits in (`[media.NAME]`), if any.
    pub medium: Option<String>,
}

fn default_camera_type() -> String {
    "perspective".into()
}

fn default_up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

/// `[materials.NAME]`, chosen by its `type` key.
#[derive(Clone, Debug)]
pub enum MaterialDesc {
    /// `type = "diffuse"`: Lambertian reflector.
    Diffuse(DiffuseDesc),
    /// `type = "null"`: index-matched boundary that only marks where media
    /// begin and end.
    Null(NoKeys),
    /// `type = "emissive"`: area light, emits `radiance` from its front side
    /// (or both sides).
    Emissive(EmissiveDesc),
}

impl<'de> Deserialize<'de> for MaterialDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<MaterialDesc>] = &[
            (&["diffuse"], |t| de::fields(t).map(MaterialDesc::Diffuse)),
            (&["emissive"], |t| de::fields(t).map(MaterialDesc::Emissive)),
            (&["null"], |t| de::fields(t).map(MaterialDesc::Null)),
        ];
        de::tagged(d, "material", VARIANTS)
    }
}

/// `type = "diffuse"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiffuseDesc {
    /// Reflectance in [0, 1] per channel (scalar or RGB).
    pub albedo: ColorDesc,
}

/// `type = "emissive"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissiveDesc {
    /// Emitted radiance (scalar or RGB), >= 0.
    pub radiance: ColorDesc,
    /// Reflectance of the emitter's surface; default 0.
    #[serde(default)]
    pub albedo: Option<ColorDesc>,
    /// Emit from both sides; default false (the side the normal points to).
    #[serde(default)]
    pub two_sided: bool,
}

/// A colour or coefficient: a scalar (grey) or `[r, g, b]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ColorDesc {
    /// Same value in all three channels.
    Grey(f64),
    /// Per-channel values.
    Rgb([f64; 3]),
}

impl ColorDesc {
    /// The three channels.
    pub fn channels(&self) -> [f64; 3] {
        match *self {
            ColorDesc::Grey(v) => [v; 3],
            ColorDesc::Rgb(c) => c,
        }
    }

    /// As written in the file, for error messages.
    pub fn display(&self) -> String {
        match *self {
            ColorDesc::Grey(v) => format!("{v}"),
            ColorDesc::Rgb(c) => format!("[{}, {}, {}]", c[0], c[1], c[2]),
        }
    }
}

impl<'de> Deserialize<'de> for ColorDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(
            match OneOrThree::deserialize_expecting(
                d,
                "a number or an [r, g, b] array of three numbers",
            )? {
                OneOrThree::One(v) => ColorDesc::Grey(v),
                OneOrThree::Three(c) => ColorDesc::Rgb(c),
            },
        )
    }
}

/// `scale` in a transform: uniform or per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScaleDesc {
    /// Uniform scale.
    Uniform(f64),
    /// Per-axis scale.
    Axes([f64; 3]),
}

impl<'de> Deserialize<'de> for ScaleDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(
            match OneOrThree::deserialize_expecting(
                d,
                "a number or an [x, y, z] array of three numbers",
            )? {
                OneOrThree::One(v) => ScaleDesc::Uniform(v),
                OneOrThree::Three(c) => ScaleDesc::Axes(c),
            },
        )
    }
}

/// `transform = { translate, rotate, scale }`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransformDesc {
    /// Translation, scene units.
    pub translate: [f64; 3],
    /// Rotation in degrees about x, then y, then z.
    pub rotate: [f64; 3],
    /// Scale, applied first.
    pub scale: ScaleDesc,
}

impl Default for TransformDesc {
    fn default() -> Self {
        Self {
            translate: [0.0; 3],
            rotate: [0.0; 3],
            scale: ScaleDesc::Uniform(1.0),
        }
    }
}

/// A built-in shape, usable instead of an OBJ file, chosen by its `type` key.
#[derive(Clone, Debug)]
pub enum ShapeDesc {
    /// `type = "box"`: axis-aligned box (12 triangles, outward normals, closed).
    Box(BoxDesc),
    /// `type = "sphere"`: UV sphere (closed, outward normals).
    Sphere(SphereDesc),
    /// `type = "quad"`: parallelogram `corner + s u + t v`, s, t in [0, 1];
    /// normal along `u x v`.
    Quad(QuadDesc),
}

impl<'de> Deserialize<'de> for ShapeDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<ShapeDesc>] = &[
            (&["box"], |t| de::fields(t).map(ShapeDesc::Box)),
            (&["sphere"], |t| de::fields(t).map(ShapeDesc::Sphere)),
            (&["quad"], |t| de::fields(t).map(ShapeDesc::Quad)),
        ];
        de::tagged(d, "shape", VARIANTS)
    }
}

/// `type = "box"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxDesc {
    /// Minimum corner.
    pub min: [f64; 3],
    /// Maximum corner.
    pub max: [f64; 3],
}

/// `type = "sphere"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereDesc {
    /// Centre.
    pub center: [f64; 3],
    /// Radius, > 0.
    pub radius: f64,
    /// Bands of latitude (twice as many segments of longitude); default 32.
    #[serde(default = "default_rings")]
    pub rings: i64,
}

/// `type = "quad"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadDesc {
    /// A corner.
    pub corner: [f64; 3],
    /// First edge.
    pub u: [f64; 3],
    /// Second edge.
    pub v: [f64; 3],
}

fn default_rings() -> i64 {
    32
}

/// `[[meshes]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDesc {
    /// OBJ file, relative to the scene file. Exactly one of `file` and `shape`.
    pub file: Option<String>,
    /// Built-in shape. Exactly one of `file` and `shape`.
    pub shape: Option<ShapeDesc>,
    /// Transform applied to the mesh.
    #[serde(default)]
    pub transform: TransformDesc,
    /// Material name (`[materials.NAME]`), or `"null"` for an index-matched
    /// medium boundary.
    pub material: String,
    /// Medium inside the (closed) mesh, i.e. on the side its normals point away from.
    pub interior: Option<String>,
    /// Medium outside the mesh.
    pub exterior: Option<String>,
}

/// `[[lights]]`, chosen by its `type` key.
#[derive(Clone, Debug)]
pub enum LightDesc {
    /// `type = "point"`: isotropic point light.
    Point(PointLightDesc),
    /// `type = "directional"`: collimated light from infinitely far away.
    Directional(DirectionalLightDesc),
    /// `type = "environment"`: constant radiance arriving from every
    /// direction not blocked by geometry.
    Environment(EnvironmentLightDesc),
}

impl<'de> Deserialize<'de> for LightDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<LightDesc>] = &[
            (&["point"], |t| de::fields(t).map(LightDesc::Point)),
            (&["directional"], |t| {
                de::fields(t).map(LightDesc::Directional)
            }),
            (&["environment"], |t| {
                de::fields(t).map(LightDesc::Environment)
            }),
        ];
        de::tagged(d, "light", VARIANTS)
    }
}

/// `type = "point"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointLightDesc {
    /// Position.
    pub position: [f64; 3],
    /// Radiant intensity (power per steradian), >= 0.
    pub intensity: ColorDesc,
}

/// `type = "directional"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirectionalLightDesc {
    /// Direction in which the light travels (need not be unit length).
    pub direction: [f64; 3],
    /// Irradiance on a surface perpendicular to the beam, >= 0.
    pub irradiance: ColorDesc,
}

/// `type = "environment"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentLightDesc {
    /// Radiance, >= 0.
    pub radiance: ColorDesc,
}
