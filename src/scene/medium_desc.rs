//! Scene description of participating media: the `[media.NAME]` tables.
//!
//! Deserialized with serde (unknown keys are rejected) and validated by
//! [`MediumDesc::build`], which names the offending key in every error, e.g.
//! `media.fog.sigma_s = -1: must be >= 0`. Every key, its unit, default and
//! allowed range is documented in docs/MEDIA.md.
//!
//! ```toml
//! [media.fog]
//! type = "homogeneous"
//! sigma_a = 0.05                      # scalar or [r, g, b], 1/scene-units
//! sigma_s = [0.5, 0.6, 0.7]
//! phase = { type = "hg", g = 0.7 }
//!
//! [media.smoke]
//! type = "heterogeneous"
//! density = { type = "vol", file = "smoke.vol" }
//! density_scale = 4.0
//! sigma_a = 0.1                       # per unit density
//! sigma_s = 0.9
//! majorant = { type = "grid", resolution = 16 }
//! ```

use crate::error::KeyError;
use crate::math::{Rgb, Vec3};
use crate::medium::{
    Blob, Blobs, ConstantDensity, Density, Heterogeneous, Homogeneous, MajorantKind, Medium,
    MediumParams, Noise, Placement, Ramp, VoxelGrid, rayleigh_sigma_s, read_vol,
};
use crate::phase::PhaseFunction;
use crate::scene::de::{self, NoKeys, OneOrThree, Variant};
use crate::scene::limits;
use crate::scene::phase_desc::PhaseDesc;
use glam::{Affine3A, Quat};
use serde::{Deserialize, Deserializer};
use std::path::Path;

/// A scalar (grey) or an `[r, g, b]` triple.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScalarOrRgb {
    /// The same value on every channel.
    Scalar(f32),
    /// One value per channel.
    Rgb([f32; 3]),
}

impl ScalarOrRgb {
    /// As an RGB triple.
    pub fn rgb(&self) -> Rgb {
        match *self {
            ScalarOrRgb::Scalar(v) => Rgb::splat(v),
            ScalarOrRgb::Rgb(c) => Rgb::from_array(c),
        }
    }
}

impl<'de> Deserialize<'de> for ScalarOrRgb {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // Values beyond f32 become infinite and are refused by the checks;
        // nonzero values below its normal range are refused here.
        let f = |v: f64| de::normal_f32(v).map_err(serde::de::Error::custom);
        Ok(
            match OneOrThree::deserialize_expecting(
                d,
                "a number or an [r, g, b] array of three numbers",
            )? {
                OneOrThree::One(v) => ScalarOrRgb::Scalar(f(v)?),
                OneOrThree::Three(c) => ScalarOrRgb::Rgb([f(c[0])?, f(c[1])?, f(c[2])?]),
            },
        )
    }
}

impl std::fmt::Display for ScalarOrRgb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ScalarOrRgb::Scalar(v) => write!(f, "{v}"),
            ScalarOrRgb::Rgb(c) => write!(f, "[{}, {}, {}]", c[0], c[1], c[2]),
        }
    }
}

/// One `[media.NAME]` table, chosen by its `type` key.
#[derive(Clone, Debug)]
pub enum MediumDesc {
    /// `type = "homogeneous"`.
    Homogeneous(HomogeneousDesc),
    /// `type = "heterogeneous"`.
    Heterogeneous(HeterogeneousDesc),
}

impl<'de> Deserialize<'de> for MediumDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<MediumDesc>] = &[
            (&["homogeneous"], |t| {
                de::fields(t).map(MediumDesc::Homogeneous)
            }),
            (&["heterogeneous"], |t| {
                de::fields(t).map(MediumDesc::Heterogeneous)
            }),
        ];
        de::tagged(d, "medium", VARIANTS)
    }
}

/// Rayleigh scattering: `sigma_s` at a reference wavelength, RGB derived by lambda^-4.
#[derive(Deserialize, Clone, Copy, Debug)]
#[serde(deny_unknown_fields)]
pub struct RayleighDesc {
    /// Scattering coefficient at `wavelength_nm`, 1/scene-units (per unit density), >= 0.
    #[serde(deserialize_with = "de::coefficient")]
    pub sigma_s: f32,
    /// Reference wavelength, nm, in [300, 1000]; default 550.
    #[serde(default = "default_wavelength")]
    pub wavelength_nm: f32,
}

fn default_wavelength() -> f32 {
    550.0
}

/// Keys of a homogeneous medium.
#[derive(Deserialize, Clone, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct HomogeneousDesc {
    /// Absorption, 1/scene-units, >= 0; default 0.
    pub sigma_a: Option<ScalarOrRgb>,
    /// Scattering, 1/scene-units, >= 0; default 0.
    pub sigma_s: Option<ScalarOrRgb>,
    /// Extinction (with `albedo`, instead of `sigma_a`/`sigma_s`).
    pub sigma_t: Option<ScalarOrRgb>,
    /// Single-scattering albedo in [0, 1] (with `sigma_t`).
    pub albedo: Option<ScalarOrRgb>,
    /// Rayleigh scattering instead of `sigma_s`.
    pub rayleigh: Option<RayleighDesc>,
    /// Emitted radiance, >= 0; default 0.
    pub emission: Option<ScalarOrRgb>,
    /// Phase function; default isotropic.
    pub phase: Option<PhaseDesc>,
}

/// Keys of a heterogeneous medium.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct HeterogeneousDesc {
    /// The density field.
    pub density: DensityDesc,
    /// Multiplier of the density, >= 0; default 1.
    #[serde(default, deserialize_with = "de::coefficient_opt")]
    pub density_scale: Option<f32>,
    /// World box of the density's unit cube; default the `.vol` file's box.
    pub bounds: Option<BoundsDesc>,
    /// Optional transform applied to the box.
    pub transform: Option<TransformDesc>,
    /// Absorption per unit density, 1/scene-units, >= 0; default 0.
    pub sigma_a: Option<ScalarOrRgb>,
    /// Scattering per unit density, >= 0; default 0.
    pub sigma_s: Option<ScalarOrRgb>,
    /// Extinction per unit density (with `albedo`).
    pub sigma_t: Option<ScalarOrRgb>,
    /// Albedo in [0, 1] (with `sigma_t`).
    pub albedo: Option<ScalarOrRgb>,
    /// Rayleigh scattering instead of `sigma_s`.
    pub rayleigh: Option<RayleighDesc>,
    /// Emitted radiance, >= 0; default 0.
    pub emission: Option<ScalarOrRgb>,
    /// Phase function; default isotropic.
    pub phase: Option<PhaseDesc>,
    /// Majorant; default `{ type = "grid", resolution = 16 }`.
    pub majorant: Option<MajorantDesc>,
}

/// An axis-aligned world box.
#[derive(Deserialize, Clone, Copy, Debug)]
#[serde(deny_unknown_fields)]
pub struct BoundsDesc {
    /// Minimum corner, scene units.
    pub min: [f32; 3],
    /// Maximum corner, scene units (> min on every axis).
    pub max: [f32; 3],
}

/// Placement of the medium space in the world, as for meshes: scale, then
/// rotate about x, then y, then z (degrees), then translate.
#[derive(Deserialize, Clone, Copy, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct TransformDesc {
    /// Translation, scene units; default 0.
    pub translate: Option<[f32; 3]>,
    /// Rotation angles about x, y, z, degrees; default 0.
    pub rotate: Option<[f32; 3]>,
    /// Scale factors (scalar or per axis), non-zero; default 1.
    pub scale: Option<ScalarOrRgb>,
}

/// The density field of a heterogeneous medium, chosen by its `type` key.
/// Positions and lengths of the procedural fields are in medium space (the
/// space of `bounds`, which is the world unless a `transform` is given).
#[derive(Clone, Debug)]
pub enum DensityDesc {
    /// `type = "vol"`: a Mitsuba 3 `.vol` file (1 channel, float32).
    Vol(VolDesc),
    /// `type = "grid"`: an inline grid, x fastest.
    Grid(GridDesc),
    /// `type = "ramp"`: a linear ramp, clamped beyond its ends.
    Ramp(RampDesc),
    /// `type = "blobs"`: a sum of Gaussian blobs.
    Blobs(BlobsDesc),
    /// `type = "noise"`: smooth value noise.
    Noise(NoiseDesc),
    /// `type = "constant"`: a constant density.
    Constant(ConstantDesc),
}

impl<'de> Deserialize<'de> for DensityDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<DensityDesc>] = &[
            (&["vol"], |t| de::fields(t).map(DensityDesc::Vol)),
            (&["grid"], |t| de::fields(t).map(DensityDesc::Grid)),
            (&["ramp"], |t| de::fields(t).map(DensityDesc::Ramp)),
            (&["blobs"], |t| de::fields(t).map(DensityDesc::Blobs)),
            (&["noise"], |t| de::fields(t).map(DensityDesc::Noise)),
            (&["constant"], |t| de::fields(t).map(DensityDesc::Constant)),
        ];
        de::tagged(d, "density", VARIANTS)
    }
}

/// `type = "vol"`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct VolDesc {
    /// Path, relative to the scene file.
    pub file: String,
}

/// `type = "grid"`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct GridDesc {
    /// Resolution (x, y, z), each >= 1.
    pub resolution: [u32; 3],
    /// `x * y * z` values >= 0.
    pub data: Vec<f32>,
}

/// `type = "ramp"`: from `start` (value `start_value`) to `end` (`end_value`).
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct RampDesc {
    /// Medium-space point where the density is `start_value`.
    pub start: [f32; 3],
    /// Medium-space point where the density is `end_value` (!= start).
    pub end: [f32; 3],
    /// Density at `start`, >= 0.
    pub start_value: f32,
    /// Density at `end`, >= 0.
    pub end_value: f32,
}

/// `type = "blobs"`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct BlobsDesc {
    /// The blobs (at least one).
    pub blobs: Vec<BlobDesc>,
}

/// `type = "noise"`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct NoiseDesc {
    /// Mean density, >= 0.
    pub base: f32,
    /// Variation amplitude, >= 0.
    pub amplitude: f32,
    /// Lattice cells per medium-space unit, > 0; default 4.
    pub frequency: Option<f32>,
    /// Octaves, 1..=8; default 3.
    pub octaves: Option<u32>,
    /// Hash seed; default 0.
    pub seed: Option<u32>,
}

/// `type = "constant"`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct ConstantDesc {
    /// Density, >= 0.
    pub value: f32,
}

/// One Gaussian blob.
#[derive(Deserialize, Clone, Copy, Debug)]
#[serde(deny_unknown_fields)]
pub struct BlobDesc {
    /// Centre, medium space.
    pub center: [f32; 3],
    /// Standard deviation, scene units (medium space), > 0.
    pub radius: f32,
    /// Peak density, >= 0.
    pub amplitude: f32,
}

/// The majorant of a heterogeneous medium, chosen by its `type` key.
#[derive(Clone, Copy, Debug)]
pub enum MajorantDesc {
    /// `type = "grid"`: a grid of `resolution`^3 cells.
    Grid(MajorantGridDesc),
    /// `type = "global"`: one global majorant.
    Global(NoKeys),
}

impl<'de> Deserialize<'de> for MajorantDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<MajorantDesc>] = &[
            (&["grid"], |t| de::fields(t).map(MajorantDesc::Grid)),
            (&["global"], |t| de::fields(t).map(MajorantDesc::Global)),
        ];
        de::tagged(d, "majorant", VARIANTS)
    }
}

/// `type = "grid"` majorant.
#[derive(Deserialize, Clone, Copy, Debug)]
#[serde(deny_unknown_fields)]
pub struct MajorantGridDesc {
    /// Cells per axis, 1..=256; default 16.
    pub resolution: Option<u32>,
}

type R<T> = Result<T, KeyError>;

fn finite(key: &str, v: f32) -> R<f32> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(KeyError::new(key, v, "must be a finite number"))
    }
}

fn nonneg(key: &str, v: f32) -> R<f32> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(KeyError::new(key, v, "must be >= 0"))
    }
}

fn positive(key: &str, v: f32) -> R<f32> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(KeyError::new(key, v, "must be > 0"))
    }
}

fn rgb_nonneg(key: &str, v: &ScalarOrRgb) -> R<Rgb> {
    let c = v.rgb();
    if !c.is_finite() {
        return Err(KeyError::new(key, v, "must be finite numbers"));
    }
    if c.min_element() < 0.0 {
        return Err(KeyError::new(key, v, "must be >= 0"));
    }
    Ok(c)
}

fn vec3_finite(key: &str, v: [f32; 3]) -> R<Vec3> {
    let p = Vec3::from_array(v);
    if p.is_finite() {
        Ok(p)
    } else {
        Err(KeyError::new(
            key,
            ScalarOrRgb::Rgb(v),
            "must be finite numbers",
        ))
    }
}

/// The coefficient keys shared by both medium kinds.
struct Coefs<'a> {
    sigma_a: &'a Option<ScalarOrRgb>,
    sigma_s: &'a Option<ScalarOrRgb>,
    sigma_t: &'a Option<ScalarOrRgb>,
    albedo: &'a Option<ScalarOrRgb>,
    rayleigh: &'a Option<RayleighDesc>,
    emission: &'a Option<ScalarOrRgb>,
    phase: &'a Option<PhaseDesc>,
}

impl Coefs<'_> {
    fn build(&self, key: &str) -> R<MediumParams> {
        let k = |s: &str| format!("{key}.{s}");
        let (sigma_a, sigma_s) = match (self.sigma_t, self.albedo) {
            (Some(st), Some(al)) => {
                for (name, given) in [
                    ("sigma_a", self.sigma_a.is_some()),
                    ("sigma_s", self.sigma_s.is_some()),
                    ("rayleigh", self.rayleigh.is_some()),
                ] {
                    if given {
                        return Err(KeyError::new(
                            k(name),
                            "",
                            "cannot be combined with sigma_t and albedo",
                        ));
                    }
                }
                let st = rgb_nonneg(&k("sigma_t"), st)?;
                let al = rgb_nonneg(&k("albedo"), al)?;
                if al.max_element() > 1.0 {
                    return Err(KeyError::new(
                        k("albedo"),
                        self.albedo.unwrap(),
                        "must be in [0, 1]",
                    ));
                }
                (st * (Rgb::ONE - al), st * al)
            }
            (Some(_), None) => {
                return Err(KeyError::new(k("albedo"), "", "is required with sigma_t"));
            }
            (None, Some(_)) => {
                return Err(KeyError::new(k("sigma_t"), "", "is required with albedo"));
            }
            (None, None) => {
                let sa = match self.sigma_a {
                    Some(v) => rgb_nonneg(&k("sigma_a"), v)?,
                    None => Rgb::ZERO,
                };
                let ss = match (self.sigma_s, self.rayleigh) {
                    (Some(_), Some(_)) => {
                        return Err(KeyError::new(
                            k("rayleigh"),
                            "",
                            "cannot be combined with sigma_s",
                        ));
                    }
                    (Some(v), None) => rgb_nonneg(&k("sigma_s"), v)?,
                    (None, Some(r)) => {
                        let s = nonneg(&k("rayleigh.sigma_s"), r.sigma_s)?;
                        let l = finite(&k("rayleigh.wavelength_nm"), r.wavelength_nm)?;
                        if !(300.0..=1000.0).contains(&l) {
                            return Err(KeyError::new(
                                k("rayleigh.wavelength_nm"),
                                l,
                                "must be in [300, 1000] nm",
                            ));
                        }
                        let ss = rayleigh_sigma_s(s, l);
                        if !ss.is_finite() {
                            return Err(KeyError::new(
                                k("rayleigh.sigma_s"),
                                s,
                                format!(
                                    "gives sigma_s = {ss:?} at the RGB wavelengths \
                                     (sigma_s (wavelength_nm / lambda)^4 overflows f32)"
                                ),
                            ));
                        }
                        ss
                    }
                    (None, None) => Rgb::ZERO,
                };
                (sa, ss)
            }
        };
        // Each is finite, their sum need not be: an infinite sigma_t in one
        // channel gave wrong numbers in the others (hostile round 10: green
        // and blue 8.9% low, z -106), as heterogeneous media refuse.
        let st = sigma_a + sigma_s;
        if !st.is_finite() {
            return Err(KeyError::new(
                k(if self.sigma_a.is_some() {
                    "sigma_a"
                } else {
                    "sigma_s"
                }),
                self.sigma_a
                    .or(*self.sigma_s)
                    .map_or(String::new(), |v| v.to_string()),
                format!(
                    "sigma_a + sigma_s = {st:?}: the extinction sigma_t must be finite in f32 \
                     (at most 3.4e38 per unit)"
                ),
            ));
        }
        let emission = match self.emission {
            Some(v) => rgb_nonneg(&k("emission"), v)?,
            None => Rgb::ZERO,
        };
        let phase = match self.phase {
            Some(p) => p.build(&k("phase"))?,
            None => PhaseFunction::isotropic(),
        };
        Ok(MediumParams {
            sigma_a,
            sigma_s,
            phase,
            emission,
        })
    }
}

impl MediumDesc {
    /// Validate and build the medium. `key` is the table's path (e.g.
    /// `media.fog`); relative file names are resolved against `scene_dir`.
    pub fn build(&self, key: &str, scene_dir: &Path) -> Result<Medium, KeyError> {
        match self {
            MediumDesc::Homogeneous(h) => {
                let params = Coefs {
                    sigma_a: &h.sigma_a,
                    sigma_s: &h.sigma_s,
                    sigma_t: &h.sigma_t,
                    albedo: &h.albedo,
                    rayleigh: &h.rayleigh,
                    emission: &h.emission,
                    phase: &h.phase,
                }
                .build(key)?;
                Ok(Medium::Homogeneous(Homogeneous::new(params)))
            }
            MediumDesc::Heterogeneous(h) => h.build(key, scene_dir).map(Medium::Heterogeneous),
        }
    }
}

impl HeterogeneousDesc {
    fn build(&self, key: &str, scene_dir: &Path) -> R<Heterogeneous> {
        let k = |s: &str| format!("{key}.{s}");
        let params = Coefs {
            sigma_a: &self.sigma_a,
            sigma_s: &self.sigma_s,
            sigma_t: &self.sigma_t,
            albedo: &self.albedo,
            rayleigh: &self.rayleigh,
            emission: &self.emission,
            phase: &self.phase,
        }
        .build(key)?;
        let density_scale = nonneg(&k("density_scale"), self.density_scale.unwrap_or(1.0))?;
        let given = match self.bounds {
            Some(b) => {
                let min = vec3_finite(&k("bounds.min"), b.min)?;
                let max = vec3_finite(&k("bounds.max"), b.max)?;
                if !min.cmplt(max).all() {
                    return Err(KeyError::new(
                        k("bounds"),
                        format!(
                            "{{ min = {}, max = {} }}",
                            ScalarOrRgb::Rgb(b.min),
                            ScalarOrRgb::Rgb(b.max)
                        ),
                        "min must be < max on every axis",
                    ));
                }
                Some((min, max))
            }
            None => None,
        };
        let (density, (min, max)) =
            self.density
                .build(&k("density"), scene_dir, given, &k("bounds"))?;
        let mut l2w = Affine3A::from_scale_rotation_translation(max - min, Quat::IDENTITY, min);
        if let Some(t) = &self.transform {
            l2w = t.build(&k("transform"))? * l2w;
        }
        let kind = match self.majorant {
            None => MajorantKind::default(),
            Some(MajorantDesc::Global(_)) => MajorantKind::Global,
            Some(MajorantDesc::Grid(MajorantGridDesc { resolution })) => {
                let r = resolution.unwrap_or(16);
                if !(1..=limits::MAX_MAJORANT_RESOLUTION).contains(&r) {
                    return Err(KeyError::new(
                        k("majorant.resolution"),
                        r,
                        format!(
                            "must be in 1..={} (cells per axis; 256^3 cells take 64 MiB)",
                            limits::MAX_MAJORANT_RESOLUTION
                        ),
                    ));
                }
                MajorantKind::Grid { resolution: r }
            }
        };
        let per_unit = (params.sigma_a + params.sigma_s).max_element();
        let medium = Heterogeneous::new(
            density,
            density_scale,
            params,
            Placement::from_local_to_world(l2w),
            kind,
        );
        // Each factor may be a valid f32 while their product is not: an
        // infinite extinction makes every tracking step zero (the medium
        // turns into vacuum or the walk never ends).
        if !medium.k_t().is_finite() || !medium.sigma_t_peak().is_finite() {
            return Err(KeyError::new(
                k("density_scale"),
                density_scale,
                format!(
                    "times the largest density ({}) and sigma_t per unit density ({}) \
                     overflows f32 (largest finite 3.4e38): lower the density, the scale \
                     or the coefficients",
                    medium.majorant().global_max(),
                    per_unit
                ),
            ));
        }
        Ok(medium)
    }
}

impl TransformDesc {
    fn build(&self, key: &str) -> R<Affine3A> {
        let k = |s: &str| format!("{key}.{s}");
        let scale = match &self.scale {
            Some(s) => {
                let v = s.rgb();
                if !v.is_finite() || v.cmpeq(Vec3::ZERO).any() {
                    return Err(KeyError::new(k("scale"), s, "must be finite and non-zero"));
                }
                v
            }
            None => Vec3::ONE,
        };
        let r = vec3_finite(&k("rotate"), self.rotate.unwrap_or([0.0; 3]))?;
        let translate = vec3_finite(&k("translate"), self.translate.unwrap_or([0.0; 3]))?;
        let rot = Quat::from_rotation_z(r.z.to_radians())
            * Quat::from_rotation_y(r.y.to_radians())
            * Quat::from_rotation_x(r.x.to_radians());
        Ok(Affine3A::from_scale_rotation_translation(
            scale, rot, translate,
        ))
    }
}

impl DensityDesc {
    /// The density and the medium-space box of its unit cube: `bounds` if
    /// given, else (`.vol` files only) the file's bounding box.
    fn build(
        &self,
        key: &str,
        scene_dir: &Path,
        bounds: Option<(Vec3, Vec3)>,
        bounds_key: &str,
    ) -> R<(Density, (Vec3, Vec3))> {
        let k = |s: &str| format!("{key}.{s}");
        let need = || {
            bounds.ok_or_else(|| {
                KeyError::new(
                    bounds_key,
                    "",
                    "is required for this density type (no file bounding box)",
                )
            })
        };
        Ok(match self {
            DensityDesc::Vol(VolDesc { file }) => {
                let path = scene_dir.join(file);
                let g = read_vol(&path).map_err(|e| KeyError::new(k("file"), file, e))?;
                if g.channels != 1 {
                    return Err(KeyError::new(
                        k("file"),
                        file,
                        format!(
                            "{}: has {} channels; a density grid needs 1",
                            path.display(),
                            g.channels
                        ),
                    ));
                }
                let (min, max) = match bounds {
                    Some(b) => b,
                    None => {
                        let (min, max) = (g.bbox_min, g.bbox_max);
                        if !(min.is_finite() && max.is_finite() && min.cmplt(max).all()) {
                            return Err(KeyError::new(
                                bounds_key,
                                "",
                                format!(
                                    "the .vol file's bounding box {min} .. {max} is empty or invalid; give bounds"
                                ),
                            ));
                        }
                        (min, max)
                    }
                };
                let grid = VoxelGrid::new(g.res, g.data).map_err(|e| {
                    KeyError::new(k("file"), file, format!("{}: {e}", path.display()))
                })?;
                (Density::Grid(grid), (min, max))
            }
            DensityDesc::Grid(GridDesc { resolution, data }) => {
                let b = need()?;
                let n: u128 = resolution.iter().map(|&r| r as u128).product();
                if n > limits::MAX_GRID_VALUES as u128 {
                    return Err(KeyError::new(
                        k("resolution"),
                        format!("[{}, {}, {}]", resolution[0], resolution[1], resolution[2]),
                        format!(
                            "{n} voxels; at most {} are allowed (1 GiB of float32)",
                            limits::MAX_GRID_VALUES
                        ),
                    ));
                }
                let grid = VoxelGrid::new(*resolution, data.clone())
                    .map_err(|e| KeyError::new(k("data"), "", e))?;
                (Density::Grid(grid), b)
            }
            DensityDesc::Ramp(RampDesc {
                start,
                end,
                start_value,
                end_value,
            }) => {
                let (min, max) = need()?;
                let s = vec3_finite(&k("start"), *start)?;
                let e = vec3_finite(&k("end"), *end)?;
                if s == e {
                    return Err(KeyError::new(
                        k("end"),
                        ScalarOrRgb::Rgb(e.to_array()),
                        "must differ from start",
                    ));
                }
                let v0 = nonneg(&k("start_value"), *start_value)?;
                let v1 = nonneg(&k("end_value"), *end_value)?;
                let ramp = Ramp::between(s, e, v0, v1, min, max).ok_or_else(|| {
                    KeyError::new(
                        k("end"),
                        ScalarOrRgb::Rgb(e.to_array()),
                        "is too close to start: the ramp's gradient (1 / distance) overflows f32",
                    )
                })?;
                (Density::Ramp(ramp), (min, max))
            }
            DensityDesc::Blobs(BlobsDesc { blobs }) => {
                let (min, max) = need()?;
                if blobs.is_empty() {
                    return Err(KeyError::new(k("blobs"), "[]", "needs at least one blob"));
                }
                if blobs.len() > limits::MAX_BLOBS {
                    return Err(KeyError::new(
                        k("blobs"),
                        "",
                        format!(
                            "has {} blobs; at most {} are allowed (every density lookup sums \
                             all of them; use a grid for detailed fields)",
                            blobs.len(),
                            limits::MAX_BLOBS
                        ),
                    ));
                }
                let mut out = Vec::with_capacity(blobs.len());
                for (i, b) in blobs.iter().enumerate() {
                    let kb = |s: &str| format!("{key}.blobs[{i}].{s}");
                    out.push(Blob::new(
                        vec3_finite(&kb("center"), b.center)?,
                        positive(&kb("radius"), b.radius)?,
                        nonneg(&kb("amplitude"), b.amplitude)?,
                        min,
                        max,
                    ));
                }
                (Density::Blobs(Blobs { blobs: out }), (min, max))
            }
            DensityDesc::Noise(NoiseDesc {
                base,
                amplitude,
                frequency,
                octaves,
                seed,
            }) => {
                let (min, max) = need()?;
                let octaves = octaves.unwrap_or(3);
                if !(1..=8).contains(&octaves) {
                    return Err(KeyError::new(k("octaves"), octaves, "must be in 1..=8"));
                }
                let noise = Noise::new(
                    nonneg(&k("base"), *base)?,
                    nonneg(&k("amplitude"), *amplitude)?,
                    positive(&k("frequency"), frequency.unwrap_or(4.0))?,
                    octaves,
                    seed.unwrap_or(0),
                    min,
                    max,
                );
                (Density::Noise(noise), (min, max))
            }
            DensityDesc::Constant(ConstantDesc { value }) => {
                let b = need()?;
                (
                    Density::Constant(ConstantDensity(nonneg(&k("value"), *value)?)),
                    b,
                )
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> MediumDesc {
        toml::from_str(s).unwrap()
    }

    fn err(s: &str) -> String {
        parse(s)
            .build("media.m", Path::new("."))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn homogeneous_with_rayleigh_and_integers() {
        let m = parse("type = \"homogeneous\"\nsigma_a = 0\nrayleigh = { sigma_s = 0.01 }\n")
            .build("media.air", Path::new("."))
            .unwrap();
        let (sa, ss) = m.sigma_a_s(Vec3::ZERO);
        assert_eq!(sa, Rgb::ZERO);
        assert!(ss.z > ss.y && ss.y > ss.x && (ss.y - 0.01).abs() < 1e-7);
        assert!(m.is_chromatic());
    }

    #[test]
    fn errors_name_the_key() {
        assert_eq!(
            err("type = \"homogeneous\"\nsigma_s = -1"),
            "media.m.sigma_s = -1: must be >= 0"
        );
        assert_eq!(
            err("type = \"homogeneous\"\nsigma_a = [0.1, -2, 0]"),
            "media.m.sigma_a = [0.1, -2, 0]: must be >= 0"
        );
        assert!(
            err("type = \"homogeneous\"\nsigma_t = 1\nalbedo = 1.5")
                .starts_with("media.m.albedo = 1.5")
        );
        assert!(
            err("type = \"homogeneous\"\nsigma_s = 1\nrayleigh = { sigma_s = 1 }")
                .starts_with("media.m.rayleigh")
        );
        assert!(err("type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1 }\nbounds = { min = [0, 0, 0], max = [1, 0, 1] }")
            .starts_with("media.m.bounds = "));
        assert!(
            err("type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1 }")
                .starts_with("media.m.bounds: is required")
        );
        assert!(
            err(
                "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1 }\nbounds = { min = [0, 0, 0], max = [1, 1, 1] }\nmajorant = { type = \"grid\", resolution = 0 }"
            )
            .starts_with("media.m.majorant.resolution = 0: must be in 1..=256")
        );
        let e = err(
            "type = \"heterogeneous\"\ndensity = { type = \"vol\", file = \"missing-file.vol\" }",
        );
        assert!(
            e.starts_with("media.m.density.file = missing-file.vol: ")
                && e.contains("missing-file.vol: cannot read"),
            "{e}"
        );
        assert!(err("type = \"heterogeneous\"\ndensity = { type = \"blobs\", blobs = [{ center = [0.5, 0.5, 0.5], radius = 0, amplitude = 1 }] }\nbounds = { min = [0, 0, 0], max = [1, 1, 1] }")
            .starts_with("media.m.density.blobs[0].radius = 0: must be > 0"));
        assert!(err("type = \"heterogeneous\"\ndensity = { type = \"constant\", value = nan }\nbounds = { min = [0, 0, 0], max = [1, 1, 1] }")
            .starts_with("media.m.density.value = NaN: must be a finite number"));
        assert!(toml::from_str::<MediumDesc>("type = \"homogeneous\"\nsigma_x = 1").is_err());
        assert!(
            toml::from_str::<MediumDesc>(
                "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1 }\nmajorant = { type = \"global\", resolution = 4 }"
            )
            .is_err()
        );
        assert!(
            toml::from_str::<MediumDesc>(
                "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1, extra = 2 }"
            )
            .is_err()
        );
    }

    #[test]
    fn heterogeneous_transform_places_the_box() {
        let m = parse(
            "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 2 }\nsigma_s = 0.5\n\
             bounds = { min = [0, 0, 0], max = [1, 1, 1] }\ntransform = { scale = 2, rotate = [0, 0, 0], translate = [10, 0, 0] }\n",
        )
        .build("media.m", Path::new("."))
        .unwrap();
        assert_eq!(m.sigma_a_s(Vec3::new(11.0, 1.0, 1.0)).1, Rgb::splat(1.0));
        assert_eq!(m.sigma_a_s(Vec3::new(0.5, 0.5, 0.5)).1, Rgb::ZERO);
        let (lo, hi) = m.bounds().unwrap();
        assert!((lo - Vec3::new(10.0, 0.0, 0.0)).abs().max_element() < 1e-5);
        assert!((hi - Vec3::new(12.0, 2.0, 2.0)).abs().max_element() < 1e-5);
        // A ray through the 2x-scaled box: optical depth is density * scale * world length.
        let ray = crate::math::Ray::new(Vec3::new(9.0, 1.0, 1.0), Vec3::X);
        let tau = m.optical_depth(&ray, 0.0, f32::INFINITY);
        assert!((tau.x - 2.0 * 0.5 * 2.0).abs() < 1e-5, "{tau}");
    }
}
