//! From a [`SceneDesc`] to a [`Scene`]: every value is checked here, and every
//! error names the file, the key path and the problem.

use super::desc::{
    BoxDesc, CameraDesc, ColorDesc, DepthDesc, DiffuseDesc, DirectionalLightDesc, EmissiveDesc,
    EnvironmentLightDesc, LightDesc, MaterialDesc, MeshDesc, PointLightDesc, QuadDesc, ScaleDesc,
    SceneDesc, ShapeDesc, SphereDesc,
};
use super::{Scene, Surface, limits};
use crate::camera::{Camera, CameraError, Projection};
use crate::error::{Error, KeyError, Result};
use crate::estimator::{FreeFlightEstimator, ResidualControl, TransmittanceEstimator};
use crate::geometry::{self, Geometry, Mesh, Transform, shapes};
use crate::integrator::{
    DistanceSampling, IntegratorKind, NeeMis, QuadratureRule, RayMarchSettings, RenderSettings,
    raymarch,
};
use crate::light::{AreaLight, Light};
use crate::material::Material;
use crate::math::{DVec3, Ray, Rgb, Vec3};
use crate::medium::Medium;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `render.max_depth` when neither the file nor a flag gives a depth.
pub const DEFAULT_MAX_DEPTH: u32 = 64;

/// Command-line values that override the scene file. `None` keeps the file's.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `--spp`.
    pub spp: Option<u32>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--max-depth`: `Some(None)` is unlimited.
    pub max_depth: Option<Option<u32>>,
    /// `--integrator`.
    pub integrator: Option<String>,
    /// `--free-flight`.
    pub free_flight: Option<String>,
    /// `--transmittance`.
    pub transmittance: Option<String>,
    /// `--distance-sampling`.
    pub distance_sampling: Option<String>,
    /// `--nee-mis`.
    pub nee_mis: Option<String>,
    /// `--march-step`.
    pub march_step: Option<f64>,
    /// `--single-scattering`.
    pub single_scattering: Option<bool>,
    /// `--step` (ray marcher).
    pub raymarch_step: Option<f64>,
    /// `--rule` (ray marcher).
    pub raymarch_rule: Option<String>,
    /// `--resolution W,H`.
    pub resolution: Option<(u32, u32)>,
}

impl Overrides {
    /// Checks every flag on its own (ranges, limits, names), before the
    /// scene file is read. Errors are keyed by the flag (`--step`), so that
    /// they are reported as command-line errors, not as errors of the file.
    pub fn validate(&self) -> Result<(), KeyError> {
        if let Some(spp) = self.spp {
            limits::count("--spp", spp as i64, 1, limits::MAX_SPP, limits::SPP_WHY)?;
        }
        if let Some((w, h)) = self.resolution {
            limits::image("--resolution", "--resolution", w, h)
                .map_err(|e| KeyError::new("--resolution", format!("{w},{h}"), e.problem))?;
        }
        for (flag, v) in [
            ("--march-step", self.march_step),
            ("--step", self.raymarch_step),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0 && (v as f32) > 0.0 && (v as f32).is_finite())
            {
                // `{:e}` past f32's range: `1e300` printed in full is 301 digits.
                let shown = if v.abs() > f32::MAX as f64 || (v != 0.0 && v.abs() < 1e-6) {
                    format!("{v:e}")
                } else {
                    v.to_string()
                };
                return Err(KeyError::new(
                    flag,
                    shown,
                    "must be a finite number > 0 within f32's range (about 1.2e-38 to 3.4e38; \
                     a length in scene units)",
                ));
            }
        }
        type Known<'a> = &'a dyn Fn(&str) -> bool;
        let names: [(&str, Option<&str>, Known, &str); 6] = [
            (
                "--integrator",
                self.integrator.as_deref(),
                &|n| IntegratorKind::from_name(n).is_some(),
                "volpath, path or raymarch",
            ),
            (
                "--free-flight",
                self.free_flight.as_deref(),
                &|n| FreeFlightEstimator::from_name(n).is_some(),
                "delta, spectral or decomposition",
            ),
            (
                "--transmittance",
                self.transmittance.as_deref(),
                &|n| TransmittanceEstimator::from_name(n, 1.0, ResidualControl::Mean).is_some(),
                "closed-form, delta, ratio, residual-ratio, ray-march or unbiased-ray-march",
            ),
            (
                "--rule",
                self.raymarch_rule.as_deref(),
                &|n| QuadratureRule::from_name(n).is_some(),
                "left, midpoint or trapezoid",
            ),
            (
                "--distance-sampling",
                self.distance_sampling.as_deref(),
                &|n| DistanceSampling::from_name(n).is_some(),
                "transmittance, equiangular or mis",
            ),
            (
                "--nee-mis",
                self.nee_mis.as_deref(),
                &|n| NeeMis::from_name(n).is_some(),
                "direction or null-scattering",
            ),
        ];
        for (flag, value, known, accepted) in names {
            if let Some(v) = value
                && !known(v)
            {
                return Err(KeyError::new(flag, v, format!("expected {accepted}")));
            }
        }
        Ok(())
    }
}

/// Reads, parses and builds the scene file at `path`.
pub fn load(path: &Path, overrides: &Overrides) -> Result<Scene> {
    let text = std::fs::read_to_string(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::InvalidData {
            Error::File {
                file: path.to_path_buf(),
                message: "not a text file: a scene file is TOML, in UTF-8".into(),
            }
        } else {
            Error::Io {
                path: path.to_path_buf(),
                source,
            }
        }
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    from_str(&text, dir, path, overrides)
}

/// Parses and builds scene text; relative OBJ and grid paths are resolved
/// against `dir`, and errors name `file`.
pub fn from_str(text: &str, dir: &Path, file: &Path, overrides: &Overrides) -> Result<Scene> {
    let start = Instant::now();
    overrides.validate().map_err(flag_error)?;
    let desc = parse(text, file)?;
    let mut scene = build(&desc, dir, overrides).map_err(|e| {
        if e.key.starts_with("--") {
            flag_error(e)
        } else {
            locate_key_error(text, file, e)
        }
    })?;
    scene.file = file.to_path_buf();
    let lints: Vec<String> = lint::warnings(&desc, &scene, overrides)
        .iter()
        .map(|w| with_line(text, w))
        .collect();
    scene.warnings.extend(lints);
    scene.setup_time_s = start.elapsed().as_secs_f64();
    Ok(scene)
}

/// A check that failed on a command-line flag: `--step 0: must be > 0`.
fn flag_error(e: KeyError) -> Error {
    Error::Usage(format!("{} {}: {}", e.key, e.value, e.problem))
}

/// Parses scene text into its description. Unknown keys and wrong types are
/// errors naming the key path.
pub fn parse(text: &str, file: &Path) -> Result<SceneDesc> {
    parse_toml(text, file)
}

use super::lint;
pub use super::parse::parse_toml;
use super::parse::{locate_key_error, with_line};

fn finite(key: &str, v: f64) -> Result<f32, KeyError> {
    if v.is_finite() && (v as f32).is_finite() {
        Ok(v as f32)
    } else {
        Err(KeyError::new(key, v, "must be a finite number"))
    }
}

fn vec3(key: &str, v: [f64; 3]) -> Result<Vec3, KeyError> {
    let show = format!("[{}, {}, {}]", v[0], v[1], v[2]);
    if v.iter().all(|x| x.is_finite() && (*x as f32).is_finite()) {
        Ok(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
    } else {
        Err(KeyError::new(key, show, "must be finite"))
    }
}

fn color(key: &str, c: &ColorDesc, max: Option<f64>) -> Result<Rgb, KeyError> {
    let ch = c.channels();
    if !ch.iter().all(|x| x.is_finite() && (*x as f32).is_finite()) {
        return Err(KeyError::new(key, c.display(), "must be finite"));
    }
    if ch.iter().any(|&x| x < 0.0) {
        return Err(KeyError::new(key, c.display(), "must be >= 0"));
    }
    if let Some(e) = ch.iter().find_map(|&x| super::de::normal_f32(x).err()) {
        return Err(KeyError::new(key, c.display(), e));
    }
    if let Some(m) = max
        && ch.iter().any(|&x| x > m)
    {
        return Err(KeyError::new(key, c.display(), format!("must be <= {m}")));
    }
    Ok(Rgb::new(ch[0] as f32, ch[1] as f32, ch[2] as f32))
}

fn count(key: &str, v: i64, min: i64) -> Result<u32, KeyError> {
    if v < min {
        Err(KeyError::new(key, v, format!("must be >= {min}")))
    } else if v > u32::MAX as i64 {
        Err(KeyError::new(
            key,
            v,
            format!("is too large: must be in {min}..={}", u32::MAX),
        ))
    } else {
        Ok(v as u32)
    }
}

fn positive(key: &str, v: f64) -> Result<f32, KeyError> {
    let x = finite(key, v)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(KeyError::new(key, v, "must be > 0"))
    }
}

/// Builds render settings from the `[render]` and `[raymarch]` tables with
/// overrides applied. Errors name the scene key (or the flag).
pub fn settings(desc: &SceneDesc, ov: &Overrides) -> Result<RenderSettings, KeyError> {
    let r = &desc.render;
    ov.validate()?;
    let side = "pixels per side";
    let (width, height) = match ov.resolution {
        Some(wh) => wh,
        None => {
            let w = limits::count("render.width", r.width, 1, limits::MAX_IMAGE_SIDE, side)?;
            let h = limits::count("render.height", r.height, 1, limits::MAX_IMAGE_SIDE, side)?;
            limits::image("render.width", "render.height", w, h)?;
            (w, h)
        }
    };
    let spp = match ov.spp {
        Some(s) => s,
        None => limits::count("render.spp", r.spp, 1, limits::MAX_SPP, limits::SPP_WHY)?,
    };
    let seed = match ov.seed {
        Some(s) => s,
        None => {
            if r.seed < 0 {
                return Err(KeyError::new(
                    "render.seed",
                    r.seed,
                    "must be >= 0 (a scene file holds at most 2^63 - 1, TOML's largest \
                     integer; --seed takes up to 2^64 - 1)",
                ));
            }
            r.seed as u64
        }
    };
    // `single_scattering` is `max_depth = 1` spelled differently: a flag of
    // either kind overrides both keys of the file, and a contradiction
    // within the file or within the flags is refused (hostile round 14c F2:
    // the file's `single_scattering` silently beat `--max-depth 5`).
    let file_depth = match &r.max_depth {
        Some(DepthDesc::Count(n)) => Some(Some(count("render.max_depth", *n, 0)?)),
        Some(DepthDesc::Word(_)) => Some(None),
        None => None,
    };
    let shown = |d: Option<u32>| d.map_or("\"unlimited\"".to_string(), |n| n.to_string());
    let flag_single = ov.single_scattering == Some(true);
    if flag_single && let Some(d) = ov.max_depth.filter(|d| *d != Some(1)) {
        return Err(KeyError::new(
            "--max-depth",
            shown(d),
            "contradicts --single-scattering (which is --max-depth 1): give one of them",
        ));
    }
    if r.single_scattering
        && let Some(d) = file_depth.filter(|d| *d != Some(1))
    {
        return Err(KeyError::new(
            "render.single_scattering",
            "true",
            format!(
                "contradicts render.max_depth = {} (single scattering is max_depth = 1): \
                 give one of them",
                shown(d)
            ),
        ));
    }
    let max_depth = match (ov.max_depth, ov.single_scattering) {
        (Some(d), _) => d,
        (None, Some(true)) => Some(1),
        (None, None) if r.single_scattering => Some(1),
        (None, _) => file_depth.unwrap_or(Some(DEFAULT_MAX_DEPTH)),
    };
    let rr_depth = count("render.rr_depth", r.rr_depth, 0)?;
    let integrator_name = ov.integrator.as_deref().unwrap_or(&r.integrator);
    let integrator = IntegratorKind::from_name(integrator_name).ok_or_else(|| {
        KeyError::new(
            "render.integrator",
            integrator_name,
            "unknown integrator (expected volpath, path or raymarch)",
        )
    })?;
    let ff_name = ov.free_flight.as_deref().unwrap_or(&r.free_flight);
    let free_flight = FreeFlightEstimator::from_name(ff_name).ok_or_else(|| {
        KeyError::new(
            "render.free_flight",
            ff_name,
            "unknown free-flight estimator (expected delta, spectral or decomposition)",
        )
    })?;
    let ds_name = ov
        .distance_sampling
        .as_deref()
        .unwrap_or(&r.distance_sampling);
    let distance_sampling = DistanceSampling::from_name(ds_name).ok_or_else(|| {
        KeyError::new(
            "render.distance_sampling",
            ds_name,
            "expected transmittance, equiangular or mis",
        )
    })?;
    let nm_name = ov.nee_mis.as_deref().unwrap_or(&r.nee_mis);
    let nee_mis = NeeMis::from_name(nm_name).ok_or_else(|| {
        KeyError::new(
            "render.nee_mis",
            nm_name,
            "expected direction or null-scattering",
        )
    })?;
    let march_step = positive("render.march_step", ov.march_step.unwrap_or(r.march_step))?;
    let control = match r.residual_control.as_str() {
        "mean" => ResidualControl::Mean,
        "min" => ResidualControl::Min,
        other => {
            return Err(KeyError::new(
                "render.residual_control",
                other,
                "expected mean or min",
            ));
        }
    };
    let tr_name = ov.transmittance.as_deref().unwrap_or(&r.transmittance);
    let transmittance = TransmittanceEstimator::from_name(tr_name, march_step, control)
        .ok_or_else(|| {
            KeyError::new(
                "render.transmittance",
                tr_name,
                "unknown transmittance estimator (expected closed-form, delta, ratio, \
                 residual-ratio, ray-march or unbiased-ray-march)",
            )
        })?;
    let m = &desc.raymarch;
    let step = positive("raymarch.step", ov.raymarch_step.unwrap_or(m.step))?;
    let rule_name = ov.raymarch_rule.as_deref().unwrap_or(&m.rule);
    let rule = QuadratureRule::from_name(rule_name).ok_or_else(|| {
        KeyError::new(
            "raymarch.rule",
            rule_name,
            "expected left, midpoint or trapezoid",
        )
    })?;
    let exact_light_transmittance = match m.light_transmittance.as_str() {
        "exact" => true,
        "march" => false,
        other => {
            return Err(KeyError::new(
                "raymarch.light_transmittance",
                other,
                "expected exact or march",
            ));
        }
    };
    let cutoff = finite("raymarch.cutoff_transmittance", m.cutoff_transmittance)?;
    if !(0.0..1.0).contains(&cutoff) {
        return Err(KeyError::new(
            "raymarch.cutoff_transmittance",
            m.cutoff_transmittance,
            "must be in [0, 1)",
        ));
    }
    let max_step_depth = finite("raymarch.max_step_depth", m.max_step_depth)?;
    if max_step_depth <= 0.0 {
        return Err(KeyError::new(
            "raymarch.max_step_depth",
            m.max_step_depth,
            "must be > 0",
        ));
    }
    let exposure = finite("render.preview_exposure", r.preview_exposure)?;
    if let Some(t) = r.time_limit
        && !(t.is_finite() && t > 0.0)
    {
        return Err(KeyError::new("render.time_limit", t, "must be > 0 seconds"));
    }
    // The ray marcher computes single scattering whatever the file says
    // (a depth from a flag other than 1 is refused in `flags::check`; one
    // from the file is warned about in `lint`): say so in the settings, so
    // that the EXR's `voltrace.max_depth` is what was rendered (hostile
    // round 19 F02: a file's `max_depth = 0` labelled a depth-1 image).
    let max_depth = if integrator == IntegratorKind::RayMarch && ov.max_depth.is_none() {
        Some(1)
    } else {
        max_depth
    };
    Ok(RenderSettings {
        width,
        height,
        spp,
        seed,
        max_depth,
        rr_depth,
        integrator,
        free_flight,
        transmittance,
        distance_sampling,
        nee_mis,
        jitter: r.jitter,
        preview_exposure: exposure,
        raymarch: RayMarchSettings {
            step,
            rule,
            exact_light_transmittance,
            subpixels: count("raymarch.subpixels", m.subpixels, 1)?,
            edge_levels: count("raymarch.edge_levels", m.edge_levels, 0)?,
            light_points: count("raymarch.light_points", m.light_points, 1)?,
            environment_directions: count(
                "raymarch.environment_directions",
                m.environment_directions,
                1,
            )?,
            cutoff_transmittance: cutoff,
            max_step_depth,
            max_steps: count("raymarch.max_steps", m.max_steps, 1)?,
            error_estimate: m.error_estimate,
            offset_edge_leaves: false,
            align_kinks: m.align_kinks,
            scene_bounds: None,
        },
        time_limit_s: r.time_limit,
    })
}

/// The ray marcher's quadrature sizes against their [`limits`].
fn check_raymarch_counts(m: &RayMarchSettings) -> Result<(), KeyError> {
    for (key, v, max, why) in [
        (
            "raymarch.subpixels",
            m.subpixels,
            limits::MAX_SUBPIXELS,
            "subpixels^2 rays per pixel",
        ),
        (
            "raymarch.edge_levels",
            m.edge_levels,
            limits::MAX_EDGE_LEVELS,
            "an edge cell is split into up to 4^levels rays",
        ),
        (
            "raymarch.light_points",
            m.light_points,
            limits::MAX_LIGHT_POINTS,
            "light_points^2 shadow rays per light triangle at every step",
        ),
        (
            "raymarch.environment_directions",
            m.environment_directions,
            limits::MAX_ENVIRONMENT_DIRECTIONS,
            "shadow rays toward the environment at every step",
        ),
    ] {
        if v > max {
            return Err(KeyError::new(
                key,
                v,
                format!("must be at most {max} ({why})"),
            ));
        }
    }
    Ok(())
}

/// Smallest extent of a scene's geometry (with the camera), scene units:
/// the watertight triangle test multiplies two coordinates relative to the
/// ray's origin in f32, whose products leave f32's normal range below
/// about `1e-19` (hostile round 22 F04: cornell scaled by 1e-22 read 3.9x
/// too bright with only "non-finite samples dropped", by 1e-25 black with
/// "the camera sees nothing"; down to 1e-18 it renders the same image).
pub const MIN_EXTENT: f64 = 1e-18;

/// Refuses geometry (with the camera) that spans less than [`MIN_EXTENT`].
fn check_scene_extent(scene: &Scene) -> Result<(), KeyError> {
    let Some((_, _, extent)) = super::lint::coordinate_rounding(scene) else {
        return Ok(());
    };
    if extent < MIN_EXTENT {
        return Err(KeyError::new(
            "meshes",
            "",
            format!(
                "the geometry and the camera span {extent:.3e} scene units, below {MIN_EXTENT:e}, \
                 the smallest extent f32 geometry handles (the triangle test multiplies two \
                 coordinates, which underflow there): scale the scene up"
            ),
        ));
    }
    Ok(())
}

/// March steps against the size of the scene (see [`limits::step`]): the
/// ray-march transmittance step when that estimator is used, the ray
/// marcher's step when it is the integrator.
fn check_steps(
    geometry: &Geometry,
    media: &[Medium],
    s: &RenderSettings,
    ov: &Overrides,
) -> Result<(), KeyError> {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let boxes = geometry
        .bounds()
        .into_iter()
        .chain(media.iter().filter_map(|m| m.bounds()));
    for (a, b) in boxes {
        lo = lo.min(a);
        hi = hi.max(b);
    }
    let diagonal = (hi - lo).length();
    if let TransmittanceEstimator::RayMarching { step } = s.transmittance {
        let key = if ov.march_step.is_some() {
            "--march-step"
        } else {
            "render.march_step"
        };
        limits::step(key, step, diagonal)?;
    }
    if s.integrator == IntegratorKind::RayMarch {
        limits::step(raymarch_step_key(ov), s.raymarch.step, diagonal)?;
    }
    Ok(())
}

/// The name of the ray marcher's step as the user gave it.
/// The ray marcher integrates emission along the camera ray and light
/// scattered once from the lights, but not a medium's own emission scattered
/// once: for a medium that both emits and scatters its answer is not the
/// single-scattering quantity of `volpath` with `max_depth = 1` (in an
/// infinite medium of albedo `w` it gives `(1 - w) L_e` against `(1 - w^2)
/// L_e`), so such scenes are refused rather than given a wrong reference.
fn refuse_scattered_emission(
    media: &[Medium],
    names: &[String],
    ov: &Overrides,
) -> Result<(), KeyError> {
    for (m, name) in media.iter().zip(names) {
        let scatters = match m {
            Medium::Homogeneous(h) => h.sigma_s != Rgb::ZERO,
            Medium::Heterogeneous(h) => h.k_s() != Rgb::ZERO,
        };
        if m.has_emission() && scatters {
            let key = if ov.integrator.is_some() {
                "--integrator"
            } else {
                "render.integrator"
            };
            return Err(KeyError::new(
                key,
                "raymarch",
                format!(
                    "cannot render media.{name}, which both emits and scatters: the ray \
                     marcher does not integrate emission scattered once, so its image \
                     would miss that light; use volpath with max_depth = 1 (the same \
                     single-scattering quantity), or a medium that does not scatter"
                ),
            ));
        }
    }
    Ok(())
}

fn raymarch_step_key(ov: &Overrides) -> &'static str {
    if ov.raymarch_step.is_some() {
        "--step"
    } else {
        "raymarch.step"
    }
}

fn material(key: &str, m: &MaterialDesc) -> Result<Material, KeyError> {
    Ok(match m {
        MaterialDesc::Diffuse(DiffuseDesc { albedo }) => Material::Diffuse {
            albedo: color(&format!("{key}.albedo"), albedo, Some(1.0))?,
        },
        MaterialDesc::Null(_) => Material::Null,
        MaterialDesc::Emissive(EmissiveDesc {
            radiance,
            albedo,
            two_sided,
        }) => Material::Emissive {
            radiance: color(&format!("{key}.radiance"), radiance, None)?,
            albedo: match albedo {
                Some(a) => color(&format!("{key}.albedo"), a, Some(1.0))?,
                None => Rgb::ZERO,
            },
            two_sided: *two_sided,
        },
    })
}

fn transform(key: &str, m: &MeshDesc) -> Result<Transform, KeyError> {
    let t = &m.transform;
    let scale = match t.scale {
        ScaleDesc::Uniform(s) => [s; 3],
        ScaleDesc::Axes(a) => a,
    };
    let scale = vec3(&format!("{key}.transform.scale"), scale)?;
    if scale.x == 0.0 || scale.y == 0.0 || scale.z == 0.0 {
        return Err(KeyError::new(
            format!("{key}.transform.scale"),
            format!("[{}, {}, {}]", scale.x, scale.y, scale.z),
            "must be non-zero on every axis",
        ));
    }
    Ok(Transform {
        translate: vec3(&format!("{key}.transform.translate"), t.translate)?,
        rotate_deg: vec3(&format!("{key}.transform.rotate"), t.rotate)?,
        scale,
    })
}

fn shape_mesh(key: &str, s: &ShapeDesc) -> Result<Mesh, KeyError> {
    Ok(match s {
        ShapeDesc::Box(BoxDesc { min, max }) => {
            let lo = vec3(&format!("{key}.min"), *min)?;
            let hi = vec3(&format!("{key}.max"), *max)?;
            if !(lo.cmplt(hi).all()) {
                return Err(KeyError::new(
                    format!("{key}.max"),
                    format!("[{}, {}, {}]", max[0], max[1], max[2]),
                    "must be greater than min on every axis",
                ));
            }
            shapes::box_mesh(lo, hi)
        }
        ShapeDesc::Sphere(SphereDesc {
            center,
            radius,
            rings,
        }) => {
            let c = vec3(&format!("{key}.center"), *center)?;
            let r = positive(&format!("{key}.radius"), *radius)?;
            let n = limits::count(
                &format!("{key}.rings"),
                *rings,
                3,
                limits::MAX_SPHERE_RINGS,
                "a sphere of 1024 rings has 4.2 million triangles and a silhouette within \
                 1.2e-6 of its radius",
            )?;
            shapes::uv_sphere(c, r, n, 2 * n)
        }
        ShapeDesc::Quad(QuadDesc { corner, u, v }) => {
            let c = vec3(&format!("{key}.corner"), *corner)?;
            let eu = vec3(&format!("{key}.u"), *u)?;
            let ev = vec3(&format!("{key}.v"), *v)?;
            // In f64: the f32 squared length of a tiny quad's cross product
            // underflows (legs of 1e-12 read as parallel; round 13b).
            if eu.as_dvec3().cross(ev.as_dvec3()).length_squared() == 0.0 {
                return Err(KeyError::new(
                    format!("{key}.v"),
                    "",
                    "u and v must not be parallel (the quad would have no area)",
                ));
            }
            shapes::quad(c, eu, ev)
        }
    })
}

fn merge(mut meshes: Vec<Mesh>) -> Mesh {
    if meshes.len() == 1
        && let Some(m) = meshes.pop()
    {
        return m;
    }
    let with_normals = meshes.iter().all(|m| m.normals.is_some());
    let mut out = Mesh {
        positions: Vec::new(),
        normals: if with_normals { Some(Vec::new()) } else { None },
        indices: Vec::new(),
        name: meshes.first().map(|m| m.name.clone()).unwrap_or_default(),
    };
    for m in meshes {
        let base = out.positions.len() as u32;
        out.positions.extend_from_slice(&m.positions);
        if let (Some(dst), Some(src)) = (out.normals.as_mut(), m.normals.as_ref()) {
            dst.extend_from_slice(src);
        }
        out.indices.extend(
            m.indices
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    out
}

fn medium_ref(
    key: &str,
    name: &Option<String>,
    ids: &BTreeMap<&str, u32>,
) -> Result<Option<u32>, KeyError> {
    match name {
        None => Ok(None),
        Some(n) => ids.get(n.as_str()).copied().map(Some).ok_or_else(|| {
            let known: Vec<&str> = ids.keys().copied().collect();
            KeyError::new(
                key,
                format!("\"{n}\""),
                if known.is_empty() {
                    "unknown medium (the scene declares no [media])".to_string()
                } else {
                    format!("unknown medium (declared: {})", known.join(", "))
                },
            )
        }),
    }
}

/// A closed medium boundary must face outward: its `interior` is the side
/// its normals point away from, so an inside-out mesh would put the
/// interior medium everywhere outside it (and the camera check would then
/// ask for the wrong `camera.medium`).
fn check_orientation(key: &str, m: &MeshDesc, mesh: &Mesh) -> Result<(), KeyError> {
    let v = mesh.signed_volume();
    if !v.is_inside_out() {
        return Ok(());
    }
    let (k, value) = match &m.file {
        Some(f) => (format!("{key}.file"), format!("\"{f}\"")),
        None => (format!("{key}.shape"), String::new()),
    };
    Err(KeyError::new(
        k,
        value,
        format!(
            "this medium boundary is inside out: its triangles' normals point inward \
             (enclosed volume {:.4e} < 0), so its interior medium would fill everything \
             outside it. Reverse the winding of its faces (flip the normals in the modeller \
             that wrote it); a medium around a mesh is its `exterior`",
            v.volume
        ),
    ))
}

/// Largest `pieces x triangles` of a medium boundary for which
/// [`check_nesting`] runs (each piece's test point is checked against every
/// other triangle: about a second of load time at this size).
const NESTING_CHECK_WORK: usize = 100_000_000;

/// A medium boundary made of several closed pieces must bound its interior
/// consistently: an outward-facing piece may not lie inside another piece
/// (a hollow shell's inner surface must face inward), and an inward-facing
/// piece (a cavity) must lie inside an outward-facing one; otherwise the
/// medium a ray is in is wrong past that piece (hostile round 13b F7: a
/// separate inside-out box passed [`check_orientation`], whose test is the
/// summed volume, and only rays that reached it were flagged at run time).
/// Tested with the other pieces' generalised winding number
/// ([`Mesh::winding_number`]) at a point of each piece: it must be 0 for an
/// outward-facing piece and 1 for an inward-facing one. Points where it is
/// not near an integer (a piece touching another) are skipped; a piece none
/// of whose test points is clear is not judged.
fn check_nesting(key: &str, m: &MeshDesc, mesh: &Mesh) -> Result<(), KeyError> {
    let pieces = mesh.components();
    if pieces.len() < 2 || pieces.len().saturating_mul(mesh.indices.len()) > NESTING_CHECK_WORK {
        return Ok(());
    }
    let mut piece_of = vec![0u32; mesh.indices.len()];
    for (i, piece) in pieces.iter().enumerate() {
        for &t in piece {
            piece_of[t as usize] = i as u32;
        }
    }
    const TEST_POINTS: usize = 16;
    for (i, piece) in pieces.iter().enumerate() {
        let v = mesh.signed_volume_of(piece.iter().copied());
        if v.is_flat() {
            continue;
        }
        let inward = v.volume < 0.0;
        let others =
            || (0..mesh.indices.len() as u32).filter(|&t| piece_of[t as usize] != i as u32);
        let stride = piece.len().div_ceil(TEST_POINTS).max(1);
        let found = piece.iter().step_by(stride).find_map(|&t| {
            let [a, b, c] = mesh.indices[t as usize].map(|k| mesh.positions[k as usize].as_dvec3());
            let w = mesh.winding_number((a + b + c) / 3.0, others());
            ((w - w.round()).abs() < 0.1).then_some((w.round(), (a + b + c) / 3.0))
        });
        let Some((w, at)) = found else {
            continue;
        };
        let expected = if inward { 1.0 } else { 0.0 };
        if w == expected {
            continue;
        }
        let (k, value) = match &m.file {
            Some(f) => (format!("{key}.file"), format!("\"{f}\"")),
            None => (format!("{key}.shape"), String::new()),
        };
        let what = if inward {
            "faces inward (a cavity) but lies outside every outward-facing piece, so its \
             interior medium would fill everything outside it; reverse its faces' winding"
                .to_string()
        } else {
            format!(
                "faces outward but lies inside another piece (the other pieces' winding \
                 number there is {w}, not 0); a hollow shell's inner surface must face \
                 inward (a cavity), and pieces may not overlap"
            )
        };
        return Err(KeyError::new(
            k,
            value,
            format!(
                "this medium boundary is made of {} closed pieces, and piece {} ({} triangles, \
                 enclosed volume {:.4e}, e.g. around {:?}) {what}",
                pieces.len(),
                i + 1,
                piece.len(),
                v.volume,
                at.as_vec3().to_array()
            ),
        ));
    }
    Ok(())
}

/// Builds the runtime scene. `dir` resolves relative paths.
pub fn build(desc: &SceneDesc, dir: &Path, ov: &Overrides) -> Result<Scene, KeyError> {
    let settings = settings(desc, ov)?;
    check_raymarch_counts(&settings.raymarch)?;

    // Media.
    let mut media = Vec::new();
    let mut medium_names = Vec::new();
    let mut medium_ids: BTreeMap<&str, u32> = BTreeMap::new();
    for (name, m) in &desc.media {
        let medium = m.build(&format!("media.{name}"), dir)?;
        medium_ids.insert(name.as_str(), media.len() as u32);
        media.push(medium);
        medium_names.push(name.clone());
    }

    // Materials.
    let mut materials: BTreeMap<&str, Material> = BTreeMap::new();
    for (name, m) in &desc.materials {
        if name == "null" {
            return Err(KeyError::new(
                format!("materials.{name}"),
                "",
                "the name \"null\" is reserved for the built-in null material",
            ));
        }
        materials.insert(name.as_str(), material(&format!("materials.{name}"), m)?);
    }

    // Meshes.
    let mut meshes = Vec::new();
    let mut surfaces = Vec::new();
    for (i, m) in desc.meshes.iter().enumerate() {
        let key = format!("meshes[{i}]");
        let (mesh, label) = match (&m.file, &m.shape) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(KeyError::new(
                    &key,
                    "",
                    "give exactly one of `file` and `shape`",
                ));
            }
            (Some(file), None) => {
                let path: PathBuf = dir.join(file);
                let objs = geometry::load_obj(&path)
                    .map_err(|e| KeyError::new(format!("{key}.file"), format!("\"{file}\""), e))?;
                let merged = merge(objs);
                if merged.indices.is_empty() {
                    return Err(KeyError::new(
                        format!("{key}.file"),
                        format!("\"{file}\""),
                        "the OBJ file has no triangles",
                    ));
                }
                (merged, format!("{key} ({file})"))
            }
            (None, Some(shape)) => (shape_mesh(&format!("{key}.shape"), shape)?, key.clone()),
        };
        let mesh = mesh.transformed(&transform(&key, m)?);
        let material = if m.material == "null" {
            Material::Null
        } else {
            *materials.get(m.material.as_str()).ok_or_else(|| {
                let known: Vec<&str> = materials.keys().copied().collect();
                KeyError::new(
                    format!("{key}.material"),
                    format!("\"{}\"", m.material),
                    format!(
                        "unknown material (declared: {}; or the built-in \"null\")",
                        known.join(", ")
                    ),
                )
            })?
        };
        let interior = medium_ref(&format!("{key}.interior"), &m.interior, &medium_ids)?;
        let exterior = medium_ref(&format!("{key}.exterior"), &m.exterior, &medium_ids)?;
        let is_interface = m.interior.is_some() || m.exterior.is_some();
        if is_interface {
            mesh.is_closed().map_err(|e| {
                KeyError::new(
                    format!("{key}.interior"),
                    "",
                    format!("a medium boundary must be a closed mesh: {e}"),
                )
            })?;
            check_orientation(&key, m, &mesh)?;
            check_nesting(&key, m, &mesh)?;
        }
        surfaces.push(Surface {
            name: label,
            material,
            is_interface,
            interior,
            exterior,
            light: None,
        });
        meshes.push(mesh);
    }
    let mut geometry = Geometry::new(&meshes).map_err(|e| KeyError::new("meshes", "", e))?;
    geometry.set_pass_through(
        &surfaces
            .iter()
            .map(|s| s.material == Material::Null)
            .collect::<Vec<_>>(),
    );

    // Lights: emissive meshes first, then the [[lights]] entries.
    let mut lights = Vec::new();
    for (i, s) in surfaces.iter_mut().enumerate() {
        if let Material::Emissive {
            radiance,
            two_sided,
            ..
        } = s.material
            && radiance != Rgb::ZERO
            && let Some(a) = AreaLight::new(&geometry, i as u32, radiance, two_sided)
        {
            s.light = Some(lights.len() as u32);
            lights.push(Light::Area(a));
        }
    }
    geometry.set_emitters(
        &surfaces
            .iter()
            .map(|s| s.light.is_some())
            .collect::<Vec<_>>(),
    );
    let mut environments = 0;
    for (i, l) in desc.lights.iter().enumerate() {
        let key = format!("lights[{i}]");
        lights.push(match l {
            LightDesc::Point(PointLightDesc {
                position,
                intensity,
            }) => Light::Point {
                position: vec3(&format!("{key}.position"), *position)?,
                intensity: color(&format!("{key}.intensity"), intensity, None)?,
            },
            LightDesc::Directional(DirectionalLightDesc {
                direction,
                irradiance,
            }) => {
                vec3(&format!("{key}.direction"), *direction)?;
                // Normalised from the f64 values as written: an f32
                // `normalize` overflows beyond about 1e19 and underflows below
                // 1e-19, giving a zero direction (a light that adds nothing).
                let Some(d) = crate::math::unit_vector(glam::DVec3::from_array(*direction)) else {
                    return Err(KeyError::new(
                        format!("{key}.direction"),
                        format!("[{}, {}, {}]", direction[0], direction[1], direction[2]),
                        "must not be the zero vector",
                    ));
                };
                Light::Directional {
                    direction: d,
                    irradiance: color(&format!("{key}.irradiance"), irradiance, None)?,
                }
            }
            LightDesc::Environment(EnvironmentLightDesc { radiance }) => {
                environments += 1;
                if environments > 1 {
                    return Err(KeyError::new(
                        &key,
                        "",
                        "only one environment light is allowed",
                    ));
                }
                Light::Environment {
                    radiance: color(&format!("{key}.radiance"), radiance, None)?,
                }
            }
        });
    }

    let camera = camera(&desc.camera, &settings)?;
    let camera_medium = medium_ref("camera.medium", &desc.camera.medium, &medium_ids)?;
    let mut settings = settings;
    check_steps(&geometry, &media, &settings, ov)?;
    let flag_warnings = super::flags::check(ov, &settings, &media)?;
    let marched = settings.integrator == IntegratorKind::RayMarch;
    settings.raymarch = raymarch::resolve(
        settings.raymarch,
        marched.then_some(raymarch_step_key(ov)),
        &geometry,
        &lights,
        &media,
        camera.position,
    )?;
    if marched {
        refuse_scattered_emission(&media, &medium_names, ov)?;
    }
    let mut scene = Scene {
        file: PathBuf::new(),
        settings,
        camera,
        camera_medium,
        geometry,
        surfaces,
        lights,
        media,
        medium_names,
        surface_starts: Vec::new(),
        setup_time_s: 0.0,
        // Flags that change nothing here, `--seed 3: ...` (no file line).
        warnings: flag_warnings
            .iter()
            .map(|w| format!("{} {}: {}", w.key, w.value, w.problem))
            .collect(),
    };
    scene.surface_starts = super::offsets::surface_starts(&super::offsets::origin_offsets(&scene));
    check_scene_extent(&scene)?;
    check_camera_off_surfaces(&scene)?;
    check_camera_medium(&scene)?;
    check_null_scattering(&scene, ov)?;
    check_unbounded_media(&scene)?;
    Ok(scene)
}

/// Smallest non-zero extinction (1/scene-units) of a homogeneous medium that
/// may fill unbounded space: its mean free path is then at most 1e16, and a
/// free flight (at most `16.6` mean free paths, `-ln(2^-24)`) stays within
/// [`crate::geometry::mesh::MAX_COORDINATE`] (1e18).
pub const MIN_UNBOUNDED_SIGMA_T: f32 = 1e-16;

/// A homogeneous medium that may fill unbounded space (the camera's, or the
/// `exterior` of a mesh) with an extinction so small that its collisions
/// fall beyond the coordinates `f32` geometry can handle is refused (hostile
/// round 14c F15: `sigma_s` 1e-38 around the camera: the free flight
/// overflowed to infinity and was counted as an escape to the environment,
/// image 0.49 where the truth is 0, and 0.98 at 1e-40; the estimators
/// disagreed with each other). Such a medium is a vacuum to every
/// representable distance: give 0.
fn check_unbounded_media(scene: &Scene) -> Result<(), KeyError> {
    let mut unbounded: Vec<(u32, String)> = Vec::new();
    if let Some(m) = scene.camera_medium {
        unbounded.push((m, "camera.medium".into()));
    }
    for (i, s) in scene.surfaces.iter().enumerate() {
        if let Some(m) = s.exterior {
            unbounded.push((m, format!("meshes[{i}].exterior")));
        }
    }
    for (m, why) in unbounded {
        let Medium::Homogeneous(h) = &scene.media[m as usize] else {
            continue;
        };
        let s = h.sigma_t();
        let smallest = [s.x, s.y, s.z]
            .into_iter()
            .filter(|&c| c > 0.0)
            .fold(f32::INFINITY, f32::min);
        if smallest < MIN_UNBOUNDED_SIGMA_T {
            return Err(KeyError::new(
                format!("media.{}", scene.medium_names[m as usize]),
                "",
                format!(
                    "has sigma_t = {smallest:.3e} in a channel and may fill unbounded space \
                     (it is {why}): its mean free path {:.1e} is beyond what f32 positions \
                     can place (coordinates up to 1e18), so its collisions cannot be traced; \
                     use 0 for a vacuum, or a sigma_t >= {MIN_UNBOUNDED_SIGMA_T:e}",
                    1.0 / smallest as f64
                ),
            ));
        }
    }
    Ok(())
}

/// Null-scattering MIS needs shadow rays that can evaluate the
/// unidirectional strategy's pdf of their own tentative collisions: not
/// possible for spectral tracking in a chromatic heterogeneous medium (its
/// collision probabilities depend on the path's history), nor, together with
/// equiangular distance sampling, for the hero channel's pdf ratios at an
/// equiangular point of a chromatic heterogeneous medium (they depend on the
/// null collisions delta tracking would have taken).
fn check_null_scattering(scene: &Scene, ov: &Overrides) -> Result<(), KeyError> {
    let s = &scene.settings;
    if s.nee_mis != NeeMis::NullScattering {
        return Ok(());
    }
    let chromatic_het = scene
        .media
        .iter()
        .position(|m| !m.is_homogeneous() && m.is_chromatic());
    let Some(i) = chromatic_het else {
        return Ok(());
    };
    let name = &scene.medium_names[i];
    // Each side named where it was given: a flag as the flag, a file's key
    // with its line (hostile round 19 F01: two flags were reported as
    // `render.nee_mis` at line 1 of a file holding neither).
    let key = if ov.nee_mis.is_some() {
        "--nee-mis"
    } else {
        "render.nee_mis"
    };
    let other = |flag: &str, given: bool, file_key: &str, value: &str| {
        if given {
            format!("{flag} {value}")
        } else if key.starts_with("--") {
            format!("the scene file's render.{file_key} = \"{value}\"")
        } else {
            format!("{file_key} = \"{value}\"")
        }
    };
    if s.free_flight == FreeFlightEstimator::SpectralTracking {
        return Err(KeyError::new(
            key,
            "null-scattering",
            format!(
                "cannot be combined with {} in the chromatic heterogeneous medium {name:?} \
                 (spectral tracking's collision probabilities depend on the path history, \
                 which a shadow ray cannot reproduce): use free flight \"delta\" or \
                 \"decomposition\"",
                other(
                    "--free-flight",
                    ov.free_flight.is_some(),
                    "free_flight",
                    "spectral"
                )
            ),
        ));
    }
    if s.distance_sampling != DistanceSampling::Transmittance {
        return Err(KeyError::new(
            key,
            "null-scattering",
            format!(
                "cannot be combined with {} in the chromatic heterogeneous medium {name:?} \
                 (the hero channel's pdf ratios at an equiangular point are not defined); use \
                 grey media or distance sampling \"transmittance\"",
                other(
                    "--distance-sampling",
                    ov.distance_sampling.is_some(),
                    "distance_sampling",
                    s.distance_sampling.name()
                )
            ),
        ));
    }
    Ok(())
}

fn camera(c: &CameraDesc, s: &RenderSettings) -> Result<Camera, KeyError> {
    let projection = match c.kind.as_str() {
        "perspective" => {
            if c.width.is_some() {
                return Err(KeyError::new(
                    "camera.width",
                    "",
                    "only for orthographic cameras",
                ));
            }
            let fov = c.fov.unwrap_or(40.0);
            let f = finite("camera.fov", fov)?;
            if !(f > 0.0 && f < 180.0) {
                return Err(KeyError::new(
                    "camera.fov",
                    fov,
                    "must be in (0, 180) degrees",
                ));
            }
            Projection::Perspective {
                tan_half_fov: (f.to_radians() * 0.5).tan(),
            }
        }
        "orthographic" => {
            if c.fov.is_some() {
                return Err(KeyError::new(
                    "camera.fov",
                    "",
                    "only for perspective cameras",
                ));
            }
            let w = positive("camera.width", c.width.unwrap_or(2.0))?;
            Projection::Orthographic {
                half_width: 0.5 * w,
            }
        }
        other => {
            return Err(KeyError::new(
                "camera.type",
                other,
                "expected perspective or orthographic",
            ));
        }
    };
    let from = vec3("camera.from", c.from)?;
    let at = vec3("camera.at", c.at)?;
    let up = vec3("camera.up", c.up)?;
    let show = |v: [f64; 3]| format!("[{}, {}, {}]", v[0], v[1], v[2]);
    // Rays must start where f32 geometry works, like vertices (hostile
    // round 14c F5: an orthographic camera 1e20 wide started rays 5e19 from
    // the origin, and they "hit" a room they could not reach).
    // Compared in f32, as vertices are: `1e18` itself is allowed.
    let far = c.from.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if far as f32 > crate::geometry::mesh::MAX_COORDINATE {
        return Err(KeyError::new(
            "camera.from",
            show(c.from),
            "has a coordinate beyond 1e18, the largest f32 geometry handles",
        ));
    }
    if let Projection::Orthographic { half_width } = projection {
        let aspect = s.height as f64 / s.width as f64;
        let reach = far + half_width as f64 * (1.0 + aspect * aspect).sqrt();
        if reach as f32 > crate::geometry::mesh::MAX_COORDINATE {
            return Err(KeyError::new(
                "camera.width",
                c.width.unwrap_or(2.0),
                format!(
                    "puts the image plane's corners {reach:.3e} from the origin, beyond \
                     1e18, the largest coordinate f32 geometry handles"
                ),
            ));
        }
    }
    Camera::look_at(from, at, up, projection, s.width, s.height).map_err(|e| match e {
        CameraError::NoViewDirection => KeyError::new(
            "camera.at",
            show(c.at),
            "equals camera.from; the camera must look at another point",
        ),
        CameraError::NoUp | CameraError::UpAlongView { .. } => {
            KeyError::new("camera.up", show(c.up), e.to_string())
        }
    })
}

/// Checks that the camera's declared medium agrees with the medium
/// boundaries around it: rays cast from the eye that first meet a medium
/// interface tell which medium the eye is in.
/// Refuses a perspective camera whose eye lies on a triangle (in its plane to
/// within the rounding of the coordinates, [`crate::geometry::Geometry::plane_holds`],
/// and within it): its rays start in the surface, where the crossing at
/// distance 0 is never found, so it sees through an opaque surface and is
/// taken through a medium it is leaving (hostile round 13b: a camera on a
/// floor saw the sky below it, 1.000 for 0.848; one on a fog box's face,
/// looking out, read 0.005 for 0.468, whatever `camera.medium` said).
fn check_camera_off_surfaces(scene: &Scene) -> Result<(), KeyError> {
    let cam = &scene.camera;
    if !matches!(cam.projection, Projection::Perspective { .. }) {
        return Ok(());
    }
    let eye = cam.position;
    let g = &scene.geometry;
    for prim in 0..g.triangle_count() {
        if !g.plane_holds(prim, eye) {
            continue;
        }
        let [a, b, c] = g.triangle(prim).map(|v| v.as_dvec3());
        let q = eye.as_dvec3();
        let n = (b - a).cross(c - a);
        let n2 = n.length_squared();
        let bary = |u: DVec3, v: DVec3| n.dot((v - u).cross(q - u)) / n2;
        let tol = -1e-6;
        if bary(a, b) >= tol && bary(b, c) >= tol && bary(c, a) >= tol {
            let mesh = g.mesh_of(prim);
            // Far from the origin the rounding itself may be the cause
            // (hostile round 22 F03: a camera 3.9 units from a box, at 1e7).
            let far = super::lint::coordinate_rounding(scene)
                .filter(|&(_, half, extent)| half > 1e-3 * extent)
                .map_or(String::new(), |(far, half, _)| {
                    format!(
                        " (the coordinates reach {far:.3e}, where f32 rounds them by up to \
                         {half:.2e}: move the scene toward the origin)"
                    )
                });
            return Err(KeyError::new(
                "camera.from",
                format!("[{}, {}, {}]", eye.x, eye.y, eye.z),
                format!(
                    "the camera lies on a surface of {} (within the rounding of its \
                     coordinates): its rays would start inside the surface and see through it, \
                     or miss the medium boundary it lies on; move the camera off the surface{far}",
                    scene.surfaces[mesh as usize].name
                ),
            ));
        }
    }
    Ok(())
}

fn check_camera_medium(scene: &Scene) -> Result<(), KeyError> {
    let cam = &scene.camera;
    // A perspective camera's rays start at the eye; an orthographic one's
    // across its whole image plane, so a grid of points on it is checked
    // (a plane that straddles a medium's boundary gave every ray the
    // declared medium, fogging the rays that start outside it).
    let mut starts = vec![cam.position];
    if let Projection::Orthographic { half_width } = cam.projection {
        let half_height = half_width * cam.height as f32 / cam.width as f32;
        const N: i32 = 8;
        for i in -N..=N {
            for j in -N..=N {
                let (u, v) = (i as f32 / N as f32, j as f32 / N as f32);
                starts
                    .push(cam.position + cam.right * (u * half_width) + cam.up * (v * half_height));
            }
        }
    }
    for (k, &start) in starts.iter().enumerate() {
        if let Some((inside, mesh, expected)) = medium_seen_from(scene, start)
            && expected != scene.camera_medium
        {
            let name = |m: Option<u32>| match m {
                Some(i) => format!("\"{}\"", scene.medium_names[i as usize]),
                None => "none (vacuum)".to_string(),
            };
            let place = if k == 0 {
                "the camera is".to_string()
            } else {
                format!(
                    "the orthographic camera's image plane straddles a medium boundary: its \
                     point [{}, {}, {}] is",
                    start.x, start.y, start.z
                )
            };
            return Err(KeyError::new(
                "camera.medium",
                name(scene.camera_medium),
                format!(
                    "{place} {} {} whose {} medium is {}; set camera.medium to match{}",
                    if inside { "inside" } else { "outside" },
                    scene.surfaces[mesh as usize].name,
                    if inside { "interior" } else { "exterior" },
                    name(expected),
                    if k == 0 {
                        ""
                    } else {
                        " (every ray of an orthographic camera starts in camera.medium: keep \
                         its image plane on one side of every boundary)"
                    }
                ),
            ));
        }
    }
    Ok(())
}

/// The medium declared on the side of the first medium interface seen from
/// `p` (in a few directions): `(inside, mesh, medium)`, or `None` if no ray
/// from `p` meets an interface first.
fn medium_seen_from(scene: &Scene, p: Vec3) -> Option<(bool, u32, Option<u32>)> {
    let cam = &scene.camera;
    let dirs = [
        cam.forward,
        -cam.forward,
        cam.up,
        -cam.up,
        cam.right,
        -cam.right,
        (cam.forward + cam.up + cam.right).normalize(),
    ];
    for d in dirs {
        let ray = Ray::new(p, d);
        let Some(hit) = scene.geometry.intersect(&ray, 0.0, f32::INFINITY) else {
            continue;
        };
        let s = &scene.surfaces[hit.mesh as usize];
        if !s.is_interface {
            continue;
        }
        let inside = d.dot(hit.ng) > 0.0;
        return Some((
            inside,
            hit.mesh,
            if inside { s.interior } else { s.exterior },
        ));
    }
    None
}
