//! The study file (TOML): what a study renders and how it is measured.
//!
//! ```toml
//! title = "Smoke: transmittance estimators"
//! scene = "../smoke.toml"            # relative to the study file
//! output = "../../docs/studies/smoke" # optional, relative to the study file
//!
//! [render]                            # applied to every render
//! resolution = [64, 64]
//! max_depth = "unlimited"             # or a count; single_scattering = true
//!
//! [scene_overrides]                   # merged into the scene TOML (see below)
//! render = { jitter = false }
//!
//! [reference]                         # "raymarch", "render" (cached) or "exr"
//! type = "render"
//! spp = 4096
//! transmittance = "ratio"
//!
//! [budget]                            # exactly one of spp and time_s
//! spp = [4, 16, 64, 256]
//! repeats = 3
//!
//! [metrics]
//! target_rel_mse = 0.01
//!
//! [[configurations]]
//! name = "ratio-global"
//! free_flight = "delta"
//! transmittance = "ratio"
//! medium_overrides = { smoke = { majorant = { type = "global" } } }
//! ```
//!
//! Unknown keys are errors, and every error names the study file and the key
//! path ([`StudyDesc::check`]).
//!
//! Overrides are merged into the parsed scene document before it is built
//! ([`merge_toml`]): tables merge key by key, recursively, except that a table
//! carrying a `type` key (a tagged variant such as `majorant`, `density` or
//! `phase`) replaces the scene's value whole, so that switching
//! `{ type = "grid", resolution = 16 }` to `{ type = "global" }` does not keep a
//! stray `resolution`.

use crate::error::KeyError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A whole study file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudyDesc {
    /// Title of the report; default: the study file's stem.
    pub title: Option<String>,
    /// Free text (Markdown) put under the report's title.
    #[serde(default)]
    pub description: String,
    /// Scene file, relative to the study file.
    pub scene: String,
    /// Output folder, relative to the study file; `--out` wins over it.
    /// Default: the study file's stem in the current folder.
    pub output: Option<String>,
    /// Render settings applied to the reference and every configuration.
    #[serde(default)]
    pub render: RenderDesc,
    /// Merged into the scene document before building, for every render
    /// (e.g. `{ render = { jitter = false } }`).
    #[serde(default)]
    pub scene_overrides: toml::Table,
    /// The reference image every render is measured against.
    pub reference: ReferenceDesc,
    /// The budget ladder and the repeats.
    pub budget: BudgetDesc,
    /// Error metric settings.
    #[serde(default)]
    pub metrics: MetricsDesc,
    /// False-colour image settings.
    #[serde(default)]
    pub images: ImagesDesc,
    /// The variance breakdown by scattering depth (off unless `spp` is set).
    #[serde(default)]
    pub breakdown: BreakdownDesc,
    /// The configurations compared, at least one.
    pub configurations: Vec<ConfigDesc>,
}

/// `max_depth`: a count of scattering events or `"unlimited"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum DepthValue {
    /// At most this many real scattering events.
    Count(i64),
    /// `"unlimited"`.
    Word(String),
}

impl DepthValue {
    /// `Some(None)` for unlimited, `Some(Some(n))` for a count, an error for
    /// anything else. `key` names the key in errors.
    pub fn resolve(&self, key: &str) -> Result<Option<u32>, KeyError> {
        match self {
            DepthValue::Count(n) if (0..=u32::MAX as i64).contains(n) => Ok(Some(*n as u32)),
            DepthValue::Count(n) => Err(KeyError::new(key, n, "must be >= 0")),
            DepthValue::Word(w) if w == "unlimited" => Ok(None),
            DepthValue::Word(w) => Err(KeyError::new(key, w, "expected a count or \"unlimited\"")),
        }
    }
}

/// `[render]` of a study: settings shared by every render.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RenderDesc {
    /// Image size `[width, height]` in pixels (overrides the scene's).
    #[serde(default, deserialize_with = "crate::scene::de::exact_array_opt")]
    pub resolution: Option<[u32; 2]>,
    /// Maximum scattering events, or `"unlimited"`.
    pub max_depth: Option<DepthValue>,
    /// Restrict to single scattering (`max_depth = 1`).
    pub single_scattering: Option<bool>,
}

/// `[reference]`: the ground truth.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "lowercase")]
pub enum ReferenceDesc {
    /// The deterministic `raymarch` integrator (single scattering ground
    /// truth) at step `step` (scene units).
    Raymarch {
        /// March step along camera rays, scene units, > 0.
        step: f64,
        /// Quadrature rule (`left`, `midpoint`, `trapezoid`); default: the scene's.
        rule: Option<String>,
    },
    /// A high-spp Monte Carlo render made by the study and cached in the
    /// output folder (`reference.exr`, reused while its description is unchanged).
    Render {
        /// Samples per pixel, >= 1.
        spp: u32,
        /// Seed (distinct from the configurations' seeds).
        #[serde(default = "default_reference_seed")]
        seed: u64,
        /// As [`EstimatorDesc::integrator`].
        integrator: Option<String>,
        /// As [`EstimatorDesc::free_flight`].
        free_flight: Option<String>,
        /// As [`EstimatorDesc::transmittance`].
        transmittance: Option<String>,
        /// As [`EstimatorDesc::march_step`].
        march_step: Option<f64>,
        /// As [`EstimatorDesc::medium_overrides`].
        #[serde(default)]
        medium_overrides: BTreeMap<String, toml::Table>,
        /// As [`EstimatorDesc::scene_overrides`].
        #[serde(default)]
        scene_overrides: toml::Table,
    },
    /// An existing EXR file, relative to the study file.
    Exr {
        /// The file.
        file: String,
    },
}

impl ReferenceDesc {
    /// What a `render` reference sets (empty for the other kinds).
    pub fn estimators(&self) -> EstimatorDesc {
        match self {
            ReferenceDesc::Render {
                integrator,
                free_flight,
                transmittance,
                march_step,
                medium_overrides,
                scene_overrides,
                ..
            } => EstimatorDesc {
                integrator: integrator.clone(),
                free_flight: free_flight.clone(),
                transmittance: transmittance.clone(),
                march_step: *march_step,
                medium_overrides: medium_overrides.clone(),
                scene_overrides: scene_overrides.clone(),
                ..EstimatorDesc::default()
            },
            ReferenceDesc::Raymarch { step, rule } => EstimatorDesc {
                integrator: Some("raymarch".into()),
                raymarch_step: Some(*step),
                raymarch_rule: rule.clone(),
                ..EstimatorDesc::default()
            },
            ReferenceDesc::Exr { .. } => EstimatorDesc::default(),
        }
    }
}

fn default_reference_seed() -> u64 {
    0x7265_6665_7265_6e63
}

/// Integrator, estimators and their parameters: what a configuration (or the
/// reference) changes in the scene. `None` keeps the scene's value.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct EstimatorDesc {
    /// `volpath`, `path` or `raymarch`.
    pub integrator: Option<String>,
    /// Free-flight estimator: `delta` or `spectral`.
    pub free_flight: Option<String>,
    /// Transmittance estimator: `closed-form`, `delta`, `ratio`,
    /// `residual-ratio`, `ray-march` or `unbiased-ray-march`.
    pub transmittance: Option<String>,
    /// Step of `ray-march` transmittance, scene units.
    pub march_step: Option<f64>,
    /// Step of the `raymarch` integrator, scene units.
    pub raymarch_step: Option<f64>,
    /// Quadrature rule of the `raymarch` integrator.
    pub raymarch_rule: Option<String>,
    /// Keys replaced in `[media.NAME]` of the scene, per medium name.
    #[serde(default)]
    pub medium_overrides: BTreeMap<String, toml::Table>,
    /// Merged into the scene document, after the study's `scene_overrides`.
    #[serde(default)]
    pub scene_overrides: toml::Table,
}

/// One `[[configurations]]` entry: a name and what it sets (see
/// [`EstimatorDesc`] for the meaning of each key).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConfigDesc {
    /// Unique name: letters, digits, `-`, `_` and `.` (used in file names).
    pub name: String,
    /// Text for legends and tables; default: the name.
    pub label: Option<String>,
    /// As [`EstimatorDesc::integrator`].
    pub integrator: Option<String>,
    /// As [`EstimatorDesc::free_flight`].
    pub free_flight: Option<String>,
    /// As [`EstimatorDesc::transmittance`].
    pub transmittance: Option<String>,
    /// As [`EstimatorDesc::march_step`].
    pub march_step: Option<f64>,
    /// As [`EstimatorDesc::raymarch_step`].
    pub raymarch_step: Option<f64>,
    /// As [`EstimatorDesc::raymarch_rule`].
    pub raymarch_rule: Option<String>,
    /// As [`EstimatorDesc::medium_overrides`].
    #[serde(default)]
    pub medium_overrides: BTreeMap<String, toml::Table>,
    /// As [`EstimatorDesc::scene_overrides`].
    #[serde(default)]
    pub scene_overrides: toml::Table,
}

impl ConfigDesc {
    /// The label, or the name.
    pub fn label(&self) -> &str {
        self.label.as_deref().unwrap_or(&self.name)
    }

    /// What the configuration sets.
    pub fn estimators(&self) -> EstimatorDesc {
        EstimatorDesc {
            integrator: self.integrator.clone(),
            free_flight: self.free_flight.clone(),
            transmittance: self.transmittance.clone(),
            march_step: self.march_step,
            raymarch_step: self.raymarch_step,
            raymarch_rule: self.raymarch_rule.clone(),
            medium_overrides: self.medium_overrides.clone(),
            scene_overrides: self.scene_overrides.clone(),
        }
    }
}

/// `[budget]`: a ladder of spp values or of wall-clock times, and repeats.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BudgetDesc {
    /// Samples per pixel, increasing.
    pub spp: Option<Vec<u32>>,
    /// Wall-clock render times, seconds, increasing. Each is met by choosing
    /// the spp from a pilot render's time per sample.
    pub time_s: Option<Vec<f64>>,
    /// Independent repeats (distinct seeds) per budget point, >= 1.
    #[serde(default = "default_repeats")]
    pub repeats: u32,
    /// Base seed: point `i`, repeat `r` uses `seed + i * repeats + r`.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Samples per pixel of the pilot render that calibrates a time ladder.
    #[serde(default = "default_pilot")]
    pub pilot_spp: u32,
}

fn default_repeats() -> u32 {
    3
}
fn default_seed() -> u64 {
    1
}
fn default_pilot() -> u32 {
    4
}

/// Which kind of ladder a study uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BudgetKind {
    /// Samples per pixel.
    Spp,
    /// Wall-clock seconds.
    Time,
}

impl BudgetKind {
    /// `spp` or `time`.
    pub fn name(self) -> &'static str {
        match self {
            BudgetKind::Spp => "spp",
            BudgetKind::Time => "time",
        }
    }
}

impl BudgetDesc {
    /// The ladder kind and its values (spp as `f64`).
    pub fn ladder(&self) -> (BudgetKind, Vec<f64>) {
        match (&self.spp, &self.time_s) {
            (Some(s), _) => (BudgetKind::Spp, s.iter().map(|&v| v as f64).collect()),
            (None, Some(t)) => (BudgetKind::Time, t.clone()),
            (None, None) => (BudgetKind::Spp, Vec::new()),
        }
    }

    /// Seed of point `point`, repeat `repeat`.
    pub fn seed_of(&self, point: usize, repeat: u32) -> u64 {
        self.seed
            .wrapping_add(point as u64 * self.repeats as u64)
            .wrapping_add(repeat as u64)
    }
}

/// `[metrics]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MetricsDesc {
    /// The relative MSE whose time to reach is tabulated.
    #[serde(default = "default_target")]
    pub target_rel_mse: f64,
    /// `eps` of the relative squared error `(x - r)^2 / (r^2 + eps)`, squared
    /// radiance units (keeps dark pixels from dominating).
    #[serde(default = "default_eps")]
    pub relative_epsilon: f64,
    /// Family-wise significance of the bias test over configurations.
    #[serde(default = "default_alpha")]
    pub bias_alpha: f64,
}

fn default_target() -> f64 {
    1e-2
}
fn default_eps() -> f64 {
    1e-2
}
fn default_alpha() -> f64 {
    1e-3
}

impl Default for MetricsDesc {
    fn default() -> Self {
        Self {
            target_rel_mse: default_target(),
            relative_epsilon: default_eps(),
            bias_alpha: default_alpha(),
        }
    }
}

/// `[images]`: the false-colour images.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImagesDesc {
    /// Budget point (a value of the ladder) shown; default: the largest.
    pub budget: Option<f64>,
    /// Integer upscaling of the image pixels; default: about 256 pixels wide.
    pub scale: Option<u32>,
}

/// `[breakdown]`: the variance breakdown by scattering depth
/// ([`super::breakdown`]), a separate pass per configuration.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BreakdownDesc {
    /// Samples per pixel of the pass (>= 2); absent: no breakdown.
    pub spp: Option<u32>,
}

/// Names usable in file names.
fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && !s.starts_with('.')
}

fn check_estimators(key: &str, e: &EstimatorDesc) -> Result<(), KeyError> {
    for (k, v) in [
        ("march_step", e.march_step),
        ("raymarch_step", e.raymarch_step),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v > 0.0)
        {
            return Err(KeyError::new(format!("{key}.{k}"), v, "must be > 0"));
        }
    }
    Ok(())
}

/// The first key of `overrides` (a `scene_overrides` table, at `key`) that
/// the study sets itself for a render of `est` under `render`, so that it
/// would be overruled without a word (hostile round 14c F13: a
/// configuration's `scene_overrides.render.spp` or `.integrator` was
/// silently replaced by the budget's or the configuration's own key).
/// `by` names the part of the study file that `est` comes from.
fn overruled_key(
    key: &str,
    overrides: &toml::Table,
    est: &EstimatorDesc,
    by: &str,
    render: &RenderDesc,
) -> Result<(), KeyError> {
    let set = |table: &str, k: &str| {
        overrides
            .get(table)
            .and_then(|t| t.as_table())
            .and_then(|t| t.get(k))
    };
    let study = "the study sets every render's";
    let rules: [(&str, &str, Option<String>); 13] = [
        (
            "render",
            "spp",
            Some(format!("{study} spp (budget, reference)")),
        ),
        (
            "render",
            "seed",
            Some(format!("{study} seed (budget.seed, reference.seed)")),
        ),
        (
            "render",
            "time_limit",
            Some(format!(
                "{study} length (budget); a time limit would cut it short"
            )),
        ),
        (
            "render",
            "integrator",
            est.integrator
                .as_ref()
                .map(|_| format!("{by}.integrator sets it")),
        ),
        (
            "render",
            "free_flight",
            est.free_flight
                .as_ref()
                .map(|_| format!("{by}.free_flight sets it")),
        ),
        (
            "render",
            "transmittance",
            est.transmittance
                .as_ref()
                .map(|_| format!("{by}.transmittance sets it")),
        ),
        (
            "render",
            "march_step",
            est.march_step.map(|_| format!("{by}.march_step sets it")),
        ),
        (
            "raymarch",
            "step",
            est.raymarch_step
                .map(|_| format!("{by}.raymarch_step sets it")),
        ),
        (
            "raymarch",
            "rule",
            est.raymarch_rule
                .as_ref()
                .map(|_| format!("{by}.raymarch_rule sets it")),
        ),
        (
            "render",
            "width",
            render
                .resolution
                .map(|_| "render.resolution sets it".into()),
        ),
        (
            "render",
            "height",
            render
                .resolution
                .map(|_| "render.resolution sets it".into()),
        ),
        (
            "render",
            "max_depth",
            (render.max_depth.is_some() || render.single_scattering.is_some())
                .then(|| "the study's [render] sets the depth".into()),
        ),
        (
            "render",
            "single_scattering",
            (render.max_depth.is_some() || render.single_scattering.is_some())
                .then(|| "the study's [render] sets the depth".into()),
        ),
    ];
    for (table, k, why) in rules {
        if let (Some(v), Some(why)) = (set(table, k), why) {
            return Err(KeyError::new(
                format!("{key}.{table}.{k}"),
                v,
                format!("would be overruled: {why}; leave it out of scene_overrides"),
            ));
        }
    }
    Ok(())
}

impl StudyDesc {
    /// Checks values serde cannot: ladders, names, ranges. Errors name the key.
    pub fn check(&self) -> Result<(), KeyError> {
        let b = &self.budget;
        match (&b.spp, &b.time_s) {
            (Some(_), Some(_)) => {
                return Err(KeyError::new(
                    "budget",
                    "",
                    "give either spp or time_s, not both",
                ));
            }
            (None, None) => return Err(KeyError::new("budget", "", "give spp or time_s")),
            (Some(s), None) => {
                if s.is_empty() {
                    return Err(KeyError::new("budget.spp", "[]", "must not be empty"));
                }
                for (i, &v) in s.iter().enumerate() {
                    use crate::scene::limits;
                    limits::count(
                        &format!("budget.spp[{i}]"),
                        v as i64,
                        1,
                        limits::MAX_SPP,
                        limits::SPP_WHY,
                    )?;
                    if i > 0 && v <= s[i - 1] {
                        return Err(KeyError::new(
                            format!("budget.spp[{i}]"),
                            v,
                            "must be larger than the previous value",
                        ));
                    }
                }
            }
            (None, Some(t)) => {
                if t.is_empty() {
                    return Err(KeyError::new("budget.time_s", "[]", "must not be empty"));
                }
                for (i, &v) in t.iter().enumerate() {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(KeyError::new(
                            format!("budget.time_s[{i}]"),
                            v,
                            "must be > 0",
                        ));
                    }
                    if i > 0 && v <= t[i - 1] {
                        return Err(KeyError::new(
                            format!("budget.time_s[{i}]"),
                            v,
                            "must be larger than the previous value",
                        ));
                    }
                }
            }
        }
        if b.repeats == 0 {
            return Err(KeyError::new("budget.repeats", 0, "must be >= 1"));
        }
        if b.pilot_spp == 0 {
            return Err(KeyError::new("budget.pilot_spp", 0, "must be >= 1"));
        }
        let m = &self.metrics;
        if !(m.target_rel_mse.is_finite() && m.target_rel_mse > 0.0) {
            return Err(KeyError::new(
                "metrics.target_rel_mse",
                m.target_rel_mse,
                "must be > 0",
            ));
        }
        if !(m.relative_epsilon.is_finite() && m.relative_epsilon > 0.0) {
            return Err(KeyError::new(
                "metrics.relative_epsilon",
                m.relative_epsilon,
                "must be > 0",
            ));
        }
        if !(m.bias_alpha > 0.0 && m.bias_alpha < 1.0) {
            return Err(KeyError::new(
                "metrics.bias_alpha",
                m.bias_alpha,
                "must be in (0, 1)",
            ));
        }
        if let Some([w, h]) = self.render.resolution {
            crate::scene::limits::image("render.resolution", "render.resolution", w, h)
                .map_err(|e| KeyError::new(e.key, format!("[{w}, {h}]"), e.problem))?;
        }
        if let Some(d) = &self.render.max_depth {
            d.resolve("render.max_depth")?;
        }
        match &self.reference {
            ReferenceDesc::Raymarch { step, .. } => {
                if !(step.is_finite() && *step > 0.0) {
                    return Err(KeyError::new("reference.step", step, "must be > 0"));
                }
            }
            ReferenceDesc::Render { spp, seed, .. } => {
                use crate::scene::limits;
                // A render with the reference's seed shares its random
                // numbers: measured against itself, it reads MSE 0 and
                // efficiency inf (hostile round 12).
                let (_, ladder) = self.budget.ladder();
                let points = ladder.len().max(1) as u64;
                let first = self.budget.seed;
                let count = points.saturating_mul(u64::from(self.budget.repeats));
                if seed.wrapping_sub(first) < count {
                    return Err(KeyError::new(
                        "reference.seed",
                        seed,
                        format!(
                            "is the seed of a budget render (budget.seed {first} .. {}: seed = \
                             budget.seed + point x repeats + repeat); a render with the \
                             reference's seed repeats its random numbers and is measured against \
                             itself. Choose a seed outside that range",
                            first.wrapping_add(count - 1)
                        ),
                    ));
                }
                if *spp == 1 {
                    return Err(KeyError::new(
                        "reference.spp",
                        spp,
                        "must be >= 2: a rendered reference needs two samples per pixel for \
                         its own variance, which the error metrics subtract (with one, its noise \
                         would be reported as bias)",
                    ));
                }
                limits::count(
                    "reference.spp",
                    *spp as i64,
                    1,
                    limits::MAX_SPP,
                    limits::SPP_WHY,
                )?;
                check_estimators("reference", &self.reference.estimators())?;
            }
            ReferenceDesc::Exr { file } => {
                if file.is_empty() {
                    return Err(KeyError::new("reference.file", "\"\"", "must name a file"));
                }
            }
        }
        if self.configurations.is_empty() {
            return Err(KeyError::new(
                "configurations",
                "[]",
                "give at least one [[configurations]]",
            ));
        }
        for (i, c) in self.configurations.iter().enumerate() {
            let key = format!("configurations[{i}]");
            if !valid_name(&c.name) {
                return Err(KeyError::new(
                    format!("{key}.name"),
                    &c.name,
                    "must be 1-64 letters, digits, '-', '_' or '.', not starting with '.'",
                ));
            }
            if self.configurations[..i].iter().any(|o| o.name == c.name) {
                return Err(KeyError::new(format!("{key}.name"), &c.name, "duplicated"));
            }
            check_estimators(&key, &c.estimators())?;
            let est = c.estimators();
            overruled_key(
                &format!("{key}.scene_overrides"),
                &c.scene_overrides,
                &est,
                &key,
                &self.render,
            )?;
            overruled_key(
                "scene_overrides",
                &self.scene_overrides,
                &est,
                &key,
                &self.render,
            )?;
        }
        let reference = self.reference.estimators();
        overruled_key(
            "scene_overrides",
            &self.scene_overrides,
            &reference,
            "reference",
            &self.render,
        )?;
        overruled_key(
            "reference.scene_overrides",
            &reference.scene_overrides,
            &reference,
            "reference",
            &self.render,
        )?;
        if let Some(v) = self.images.budget {
            let (_, ladder) = self.budget.ladder();
            if !ladder.contains(&v) {
                return Err(KeyError::new(
                    "images.budget",
                    v,
                    "must be one of the budget ladder's values",
                ));
            }
        }
        if self.images.scale == Some(0) {
            return Err(KeyError::new("images.scale", 0, "must be >= 1"));
        }
        if let Some(n) = self.breakdown.spp
            && n < 2
        {
            return Err(KeyError::new("breakdown.spp", n, "must be >= 2"));
        }
        Ok(())
    }

    /// Index of the budget point of the false-colour images.
    pub fn image_point(&self) -> usize {
        let (_, ladder) = self.budget.ladder();
        self.images
            .budget
            .and_then(|v| ladder.iter().position(|&x| x == v))
            .unwrap_or(ladder.len().saturating_sub(1))
    }
}

/// Deep-merges `over` into `base` (see the module docs: tables merge key by
/// key, a table with a `type` key replaces whole, anything else replaces).
pub fn merge_toml(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) if !o.contains_key("type") => {
                merge_toml(b, o)
            }
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Applies `medium_overrides` to a parsed scene: each key of
/// `overrides[NAME]` replaces the key in `[media.NAME]`. `key` prefixes the
/// key path in errors (e.g. `configurations[2].medium_overrides`).
pub fn apply_medium_overrides(
    scene: &mut toml::Table,
    overrides: &BTreeMap<String, toml::Table>,
    key: &str,
) -> Result<(), KeyError> {
    if overrides.is_empty() {
        return Ok(());
    }
    let media = match scene.get_mut("media") {
        Some(toml::Value::Table(m)) => m,
        _ => {
            let name = overrides.keys().next().cloned().unwrap_or_default();
            return Err(KeyError::new(
                format!("{key}.{name}"),
                "",
                "the scene has no [media] table",
            ));
        }
    };
    let known: Vec<String> = media.keys().cloned().collect();
    for (name, table) in overrides {
        match media.get_mut(name) {
            Some(toml::Value::Table(m)) => {
                for (k, v) in table {
                    m.insert(k.clone(), v.clone());
                }
            }
            _ => {
                return Err(KeyError::new(
                    format!("{key}.{name}"),
                    "",
                    format!(
                        "no medium named {name} in the scene (it has: {})",
                        known.join(", ")
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// A stable 64-bit FNV-1a hash of `s` (hex), used to tell whether cached
/// results and references still match their description.
pub fn fingerprint(s: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<StudyDesc, String> {
        let d: StudyDesc = toml::from_str(text).map_err(|e| e.to_string())?;
        d.check().map_err(|e| e.to_string())?;
        Ok(d)
    }

    const MIN: &str = r#"
scene = "a.toml"
[reference]
type = "raymarch"
step = 0.01
[budget]
spp = [1, 4]
[[configurations]]
name = "a"
transmittance = "ratio"
"#;

    #[test]
    fn minimal_study_parses_with_defaults() {
        let d = parse(MIN).unwrap();
        assert_eq!(d.budget.repeats, 3);
        assert_eq!(d.budget.ladder(), (BudgetKind::Spp, vec![1.0, 4.0]));
        assert_eq!(d.configurations[0].transmittance.as_deref(), Some("ratio"));
        assert_eq!(d.image_point(), 1);
        assert_eq!(d.budget.seed_of(1, 2), 1 + 3 + 2);
    }

    /// Hostile round 14c F13: scene overrides the study replaces anyway.
    #[test]
    fn scene_overrides_the_study_would_overrule_are_refused() {
        let config = |extra: &str| {
            MIN.replace(
                "transmittance = \"ratio\"\n",
                &format!("transmittance = \"ratio\"\n{extra}\n"),
            )
        };
        for (extra, key) in [
            (
                "scene_overrides = { render = { spp = 64 } }",
                "configurations[0].scene_overrides.render.spp = 64: would be overruled",
            ),
            (
                "scene_overrides = { render = { seed = 3 } }",
                "configurations[0].scene_overrides.render.seed = 3",
            ),
            (
                "scene_overrides = { render = { time_limit = 3.0 } }",
                "configurations[0].scene_overrides.render.time_limit",
            ),
            (
                "scene_overrides = { render = { transmittance = \"delta\" } }",
                "configurations[0].transmittance sets it",
            ),
        ] {
            let e = parse(&config(extra)).unwrap_err();
            assert!(
                e.starts_with("configurations[0].scene_overrides.render.")
                    && e.contains("would be overruled")
                    && e.contains(key),
                "{extra}: {e}"
            );
        }
        // The study's own table, against a configuration's key.
        let e = parse(&MIN.replace(
            "[reference]",
            "[scene_overrides]\nrender = { transmittance = \"delta\" }\n[reference]",
        ))
        .unwrap_err();
        assert!(
            e.starts_with("scene_overrides.render.transmittance = \"delta\": would be overruled: configurations[0].transmittance"),
            "{e}"
        );
        // ... and against the raymarch reference's step.
        let e = parse(&MIN.replace(
            "[reference]",
            "[scene_overrides]\nraymarch = { step = 0.5 }\n[reference]",
        ))
        .unwrap_err();
        assert!(e.contains("reference.raymarch_step sets it"), "{e}");
        let e = parse(&MIN.replace(
            "scene = \"a.toml\"",
            "scene = \"a.toml\"\n[render]\nresolution = [8, 8]\n[scene_overrides]\nrender = { width = 4 }",
        ))
        .unwrap_err();
        assert!(e.contains("render.resolution sets it"), "{e}");
        // What the study does not set is kept.
        parse(&config(
            "scene_overrides = { render = { jitter = false, distance_sampling = \"mis\" } }",
        ))
        .unwrap();
        parse(&config(
            "scene_overrides = { render = { integrator = \"volpath\" } }",
        ))
        .unwrap();
    }

    #[test]
    fn bad_values_name_their_key() {
        let e = parse(&MIN.replace("[1, 4]", "[4, 4]")).unwrap_err();
        assert!(e.starts_with("budget.spp[1] = 4"), "{e}");
        let e = parse(&format!("{MIN}[[configurations]]\nname = \"a\"\n")).unwrap_err();
        assert!(
            e.starts_with("configurations[1].name = a: duplicated"),
            "{e}"
        );
        let e = parse(&MIN.replace("name = \"a\"", "name = \"a/b\"")).unwrap_err();
        assert!(e.starts_with("configurations[0].name = a/b"), "{e}");
        let e = parse(&MIN.replace("step = 0.01", "step = -1.0")).unwrap_err();
        assert!(e.starts_with("reference.step = -1"), "{e}");
        let e = parse(&format!("{MIN}[images]\nbudget = 2\n")).unwrap_err();
        assert!(e.starts_with("images.budget = 2"), "{e}");
        // One sample per pixel leaves the reference without a variance.
        let one = MIN.replace(
            "type = \"raymarch\"\nstep = 0.01",
            "type = \"render\"\nspp = 1",
        );
        let e = parse(&one).unwrap_err();
        assert!(e.starts_with("reference.spp = 1: must be >= 2"), "{e}");
        assert!(parse(&one.replace("spp = 1", "spp = 2")).is_ok());
        // The reference's seed among the budget renders' (budget seed 1,
        // 2 points x 3 repeats: 1..=6): it would be measured against itself.
        let same = one.replace("spp = 1", "spp = 2\nseed = 4");
        let e = parse(&same).unwrap_err();
        assert!(
            e.starts_with("reference.seed = 4: is the seed of a budget render"),
            "{e}"
        );
        assert!(parse(&one.replace("spp = 1", "spp = 2\nseed = 7")).is_ok());
    }

    /// Hostile round 14c F8: elements past the second were dropped.
    #[test]
    fn resolution_takes_exactly_two_elements() {
        let with = |r: &str| {
            let text = format!("{MIN}[render]\nresolution = {r}\n");
            crate::scene::parse::parse_toml::<StudyDesc>(&text, std::path::Path::new("s.toml"))
                .map_err(|e| e.to_string())
        };
        let d = with("[4, 3]").unwrap();
        assert_eq!(d.render.resolution, Some([4, 3]));
        for (r, n) in [("[4, 4, 4]", 3), ("[4, 4, \"x\"]", 3), ("[4]", 1)] {
            let e = with(r).unwrap_err();
            assert!(
                e.contains(&format!(
                    "s.toml: render.resolution = {r}: has {n} elements; expected an array of length 2"
                )),
                "{e}"
            );
        }
        assert!(parse(MIN).unwrap().render.resolution.is_none());
    }

    #[test]
    fn unknown_keys_are_rejected() {
        assert!(parse(&MIN.replace("[budget]", "[budget]\nspps = 3")).is_err());
        assert!(parse(&MIN.replace("step = 0.01", "step = 0.01\nstpe = 1")).is_err());
        assert!(parse(&MIN.replace("transmittance =", "transmitance =")).is_err());
        let render_ref = MIN.replace(
            "type = \"raymarch\"\nstep = 0.01",
            "type = \"render\"\nspp = 64\ntransmittance = \"ratio\"",
        );
        let d = parse(&render_ref).unwrap();
        assert!(matches!(d.reference, ReferenceDesc::Render { spp: 64, .. }));
    }

    #[test]
    fn merge_replaces_tagged_tables_whole() {
        let mut scene: toml::Table = toml::from_str(
            "[render]\nspp = 4\njitter = true\n[media.smoke]\nsigma_s = 1.0\nmajorant = { type = \"grid\", resolution = 16 }\n",
        )
        .unwrap();
        let over: toml::Table = toml::from_str("render = { jitter = false }").unwrap();
        merge_toml(&mut scene, &over);
        assert_eq!(scene["render"]["spp"].as_integer(), Some(4));
        assert_eq!(scene["render"]["jitter"].as_bool(), Some(false));
        let mut m = BTreeMap::new();
        m.insert(
            "smoke".to_string(),
            toml::from_str::<toml::Table>("majorant = { type = \"global\" }").unwrap(),
        );
        apply_medium_overrides(&mut scene, &m, "c.medium_overrides").unwrap();
        let maj = scene["media"]["smoke"]["majorant"].as_table().unwrap();
        assert_eq!(maj.len(), 1);
        let mut bad = BTreeMap::new();
        bad.insert("fog".to_string(), toml::Table::new());
        let e = apply_medium_overrides(&mut scene, &bad, "c.medium_overrides").unwrap_err();
        assert_eq!(e.key, "c.medium_overrides.fog");
    }

    #[test]
    fn fingerprint_is_stable() {
        assert_eq!(fingerprint(""), "cbf29ce484222325");
        assert_ne!(fingerprint("a"), fingerprint("b"));
    }
}
