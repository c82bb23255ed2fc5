//! Running a study: the reference, then every configuration, budget point and
//! repeat; results written as they come; plots and report at the end.
//!
//! Output folder layout:
//! - `results.csv`, `results.json`: one row per render ([`super::results`]);
//! - `report.md` and its figures: `error_time.png`, `error_spp.png`,
//!   `efficiency.png`, `reference.png`, `images/relerr_<config>.png`,
//!   `images/variance_<config>.png`;
//! - `cache/`: `reference.exr` (a rendered reference, reused while its
//!   description is unchanged) and the renders still needed (the repeats of
//!   an unfinished budget point, and those at the false-colour budget). It
//!   may be deleted: a rerun re-renders what it needs, deterministically,
//!   without re-measuring finished rows.
//!
//! Resuming: a row is finished when `results.json` has it with the same
//! configuration, budget point, repeat, seed and fingerprint (of the scene
//! text, the study's shared settings, the reference and the configuration);
//! rows whose fingerprint changed are measured again.
//!
//! Timing: `wall_s` is the renderer's own wall clock (scene loading
//! excluded, reported once per configuration as `setup_s`); `cpu_s` is the
//! process CPU time ([`super::machine::process_cpu_time_s`]) across the
//! render. A time ladder is met by a pilot render per configuration that
//! measures the time per sample per pixel; each point then renders
//! `round(time / time_per_spp)` spp (at least 1) and records its real time.

use super::breakdown::{self, DepthBreakdown};
use super::desc::{self, BudgetKind, ConfigDesc, EstimatorDesc, ReferenceDesc, StudyDesc};
use super::machine;
use super::metrics;
use super::plot::{self, Series};
use super::report;
use super::results::{self, Row};
use crate::error::{Error, Result};
use crate::film::Image;
use crate::output::{self, RenderMetadata};
use crate::render::{self, Progress};
use crate::scene::{Overrides, Scene};
use std::path::{Path, PathBuf};

/// A study file loaded and checked.
#[derive(Clone, Debug)]
pub struct Study {
    /// The description.
    pub desc: StudyDesc,
    /// The study file.
    pub file: PathBuf,
    /// The scene file (resolved against the study file's folder).
    pub scene_file: PathBuf,
    /// The scene file's text.
    pub scene_text: String,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn folder(file: &Path) -> &Path {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

impl Study {
    /// Reads, parses and checks the study file at `path` and reads its scene.
    pub fn load(path: &Path) -> Result<Study> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let desc: StudyDesc = crate::scene::build::parse_toml(&text, path)?;
        desc.check().map_err(|e| Error::key(path, e))?;
        let scene_file = folder(path).join(&desc.scene);
        let scene_text = std::fs::read_to_string(&scene_file).map_err(|source| Error::File {
            file: path.to_path_buf(),
            message: format!(
                "scene = {}: cannot read {}: {source}",
                desc.scene,
                scene_file.display()
            ),
        })?;
        // A reference image is checked before anything is rendered.
        if let ReferenceDesc::Exr { file } = &desc.reference {
            let p = folder(path).join(file);
            if !p.is_file() {
                return Err(Error::File {
                    file: path.to_path_buf(),
                    message: format!(
                        "reference.file = \"{file}\": the reference image {} does not exist \
                         (paths are relative to the study file)",
                        p.display()
                    ),
                });
            }
        }
        Ok(Study {
            desc,
            file: path.to_path_buf(),
            scene_file,
            scene_text,
        })
    }

    /// The output folder: `out`, else the study's `output` key (relative to
    /// the study file), else the study file's stem in the current folder.
    pub fn output_dir(&self, out: Option<&Path>) -> PathBuf {
        if let Some(o) = out {
            return o.to_path_buf();
        }
        if let Some(o) = &self.desc.output {
            return folder(&self.file).join(o);
        }
        PathBuf::from(
            self.file
                .file_stem()
                .map_or("study".into(), |s| s.to_string_lossy().into_owned()),
        )
    }

    /// The title: the `title` key or the file stem.
    pub fn title(&self) -> String {
        self.desc.title.clone().unwrap_or_else(|| {
            self.file
                .file_stem()
                .map_or("study".into(), |s| s.to_string_lossy().into_owned())
        })
    }

    /// Fingerprint of what every render depends on besides its configuration.
    fn shared_key(&self) -> String {
        let d = &self.desc;
        let s = serde_json::json!({
            "scene": desc::fingerprint(&self.scene_text),
            "render": d.render,
            "scene_overrides": d.scene_overrides,
            "eps": d.metrics.relative_epsilon,
            "repeats": d.budget.repeats,
        });
        desc::fingerprint(&s.to_string())
    }

    /// Fingerprint of the reference: the scene, the shared render settings
    /// and the reference description (not the budget or metrics).
    fn reference_key(&self) -> String {
        let d = &self.desc;
        let s = serde_json::json!({
            "scene": desc::fingerprint(&self.scene_text),
            "render": d.render,
            "scene_overrides": d.scene_overrides,
            "reference": d.reference,
        });
        desc::fingerprint(&s.to_string())
    }

    /// Fingerprint of a configuration's rows.
    pub fn config_key(&self, c: &ConfigDesc, reference_key: &str) -> String {
        let s = serde_json::json!({
            "shared": self.shared_key(),
            "reference": reference_key,
            "estimators": c.estimators(),
        });
        desc::fingerprint(&s.to_string())
    }

    /// Builds the scene with the study's and `est`'s overrides; `key` names
    /// the part of the study file responsible in errors.
    pub fn scene(&self, est: &EstimatorDesc, key: &str) -> Result<Scene> {
        let fail = |message: String| Error::File {
            file: self.file.clone(),
            message,
        };
        let mut t: toml::Table = toml::from_str(&self.scene_text).map_err(|e| {
            fail(format!(
                "scene {}: {}",
                self.scene_file.display(),
                e.message()
            ))
        })?;
        desc::merge_toml(&mut t, &self.desc.scene_overrides);
        desc::merge_toml(&mut t, &est.scene_overrides);
        desc::apply_medium_overrides(
            &mut t,
            &est.medium_overrides,
            &format!("{key}.medium_overrides"),
        )
        .map_err(|e| Error::key(&self.file, e))?;
        let text = toml::to_string(&t).map_err(|e| fail(format!("{key}: {e}")))?;
        let r = &self.desc.render;
        let max_depth = match &r.max_depth {
            Some(d) => Some(
                d.resolve("render.max_depth")
                    .map_err(|e| Error::key(&self.file, e))?,
            ),
            None => None,
        };
        let ov = Overrides {
            integrator: est.integrator.clone(),
            free_flight: est.free_flight.clone(),
            transmittance: est.transmittance.clone(),
            march_step: est.march_step,
            raymarch_step: est.raymarch_step,
            raymarch_rule: est.raymarch_rule.clone(),
            resolution: r.resolution.map(|[w, h]| (w, h)),
            max_depth,
            single_scattering: r.single_scattering,
            ..Overrides::default()
        };
        crate::scene::build::from_str(&text, folder(&self.scene_file), &self.scene_file, &ov)
            .map_err(|e| fail(format!("{key}: {e}")))
    }
}

/// Options of [`run`].
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output folder (see [`Study::output_dir`]).
    pub out: Option<PathBuf>,
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// No progress bar and no messages.
    pub quiet: bool,
}

/// What [`run`] did.
#[derive(Clone, Debug)]
pub struct StudyRun {
    /// The output folder.
    pub out: PathBuf,
    /// All rows, finished ones from earlier runs included.
    pub rows: Vec<Row>,
    /// Renders measured by this run.
    pub measured: usize,
    /// Rows found finished and skipped.
    pub skipped: usize,
}

/// The study-wide progress bar (samples over the whole study).
struct Bar {
    bar: Option<indicatif::ProgressBar>,
}

impl Bar {
    fn new(quiet: bool) -> Self {
        if quiet {
            return Self { bar: None };
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(0),
            indicatif::ProgressDrawTarget::stderr(),
        );
        let style = indicatif::ProgressStyle::with_template(
            "study [{elapsed_precise}] {wide_bar} {percent}% (ETA {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
        bar.set_style(style);
        Self { bar: Some(bar) }
    }
    fn add(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc_length(n);
        }
    }
    fn message(&self, m: String) {
        if let Some(b) = &self.bar {
            b.set_message(m);
        }
    }
    fn note(&self, m: &str) {
        if let Some(b) = &self.bar {
            b.println(m);
        }
    }
    fn done(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for Bar {
    fn advance(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
        }
    }
}

/// One render with its timings.
struct Measured {
    image: Image,
    row_counts: [u64; 8],
    wall_s: f64,
    cpu_s: f64,
}

fn render_measured(scene: &Scene, bar: &Bar) -> Measured {
    let c0 = machine::process_cpu_time_s();
    let out = render::render(scene, bar);
    let c1 = machine::process_cpu_time_s();
    let m = &out.counters.media;
    let sum = |f: &dyn Fn(usize) -> u64| (0..m.len()).map(f).sum::<u64>();
    Measured {
        row_counts: [
            out.counters.paths,
            out.counters.rays,
            sum(&|i| m[i].density_lookups),
            sum(&|i| m[i].tentative_collisions),
            sum(&|i| m[i].null_collisions),
            sum(&|i| m[i].real_collisions),
            sum(&|i| m[i].majorant_violations),
            out.nonfinite,
        ],
        image: out.image,
        wall_s: out.render_time_s,
        cpu_s: match (c0, c1) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        },
    }
}

fn pixels_samples(scene: &Scene) -> u64 {
    scene.settings.width as u64
        * scene.settings.height as u64
        * render::samples_per_pixel(scene) as u64
}

/// The reference image and how it was obtained (for the report).
pub struct Reference {
    /// The image.
    pub image: Image,
    /// One line for the report.
    pub description: String,
    /// Render time, seconds (0 for a file).
    pub render_time_s: f64,
}

fn cache_path(out: &Path, config: &str, point: usize, repeat: u32) -> PathBuf {
    out.join("cache")
        .join(config)
        .join(format!("p{point}_r{repeat}.exr"))
}

fn write_cache(path: &Path, image: &Image, seed: u64, spp: u32) -> Result<()> {
    if let Some(p) = path.parent() {
        std::fs::create_dir_all(p).map_err(io(p))?;
    }
    let meta = RenderMetadata {
        seed,
        spp,
        version: env!("CARGO_PKG_VERSION").into(),
        ..RenderMetadata::default()
    };
    output::write_exr(path, image, &meta)
}

fn reference(study: &Study, out: &Path, bar: &Bar) -> Result<Reference> {
    let d = &study.desc;
    if let ReferenceDesc::Exr { file } = &d.reference {
        let p = folder(&study.file).join(file);
        let (image, _) = output::read_exr(&p).map_err(|e| Error::File {
            file: study.file.clone(),
            message: format!("reference.file = \"{file}\": cannot read the reference image: {e}"),
        })?;
        return Ok(Reference {
            image,
            description: format!("the EXR file `{file}`"),
            render_time_s: 0.0,
        });
    }
    let key = study.reference_key();
    let cached = out.join("cache").join("reference.exr");
    let attr = format!("{}study_reference_key", output::attributes::PREFIX);
    let describe = |spp: u32| match &d.reference {
        ReferenceDesc::Raymarch { step, rule } => format!(
            "the deterministic `raymarch` integrator, step {step}{}",
            rule.as_ref()
                .map_or(String::new(), |r| format!(", {r} rule"))
        ),
        ReferenceDesc::Render { seed, .. } => {
            let e = d.reference.estimators();
            format!(
                "a {spp}-spp render ({}), seed {seed}, cached in cache/reference.exr",
                estimator_text(&e)
            )
        }
        ReferenceDesc::Exr { .. } => String::new(),
    };
    if cached.exists()
        && let Ok((image, attrs)) = output::read_exr(&cached)
        && attrs.iter().any(|(k, v)| *k == attr && *v == key)
    {
        let time = attrs
            .iter()
            .find(|(k, _)| k == output::attributes::RENDER_TIME)
            .and_then(|(_, v)| v.parse().ok())
            .unwrap_or(0.0);
        let spp = attrs
            .iter()
            .find(|(k, _)| k == output::attributes::SPP)
            .and_then(|(_, v)| v.parse().ok())
            .unwrap_or(0);
        return Ok(Reference {
            image,
            description: describe(spp),
            render_time_s: time,
        });
    }
    let mut scene = study.scene(&d.reference.estimators(), "reference")?;
    if let ReferenceDesc::Render { spp, seed, .. } = &d.reference {
        scene.settings.spp = *spp;
        scene.settings.seed = *seed;
    }
    bar.add(pixels_samples(&scene));
    bar.message("reference".into());
    let m = render_measured(&scene, bar);
    let spp = render::samples_per_pixel(&scene);
    let meta = RenderMetadata {
        seed: scene.settings.seed,
        spp,
        render_time_s: m.wall_s,
        setup_time_s: scene.setup_time_s,
        version: env!("CARGO_PKG_VERSION").into(),
        extra: vec![("study_reference_key".into(), key)],
    };
    std::fs::create_dir_all(out.join("cache")).map_err(io(out))?;
    output::write_exr(&cached, &m.image, &meta)?;
    Ok(Reference {
        image: m.image,
        description: describe(spp),
        render_time_s: m.wall_s,
    })
}

/// `integrator, free flight, transmittance` of an estimator description.
pub fn estimator_text(e: &EstimatorDesc) -> String {
    let mut parts = vec![
        format!(
            "integrator {}",
            e.integrator.as_deref().unwrap_or("(scene)")
        ),
        format!(
            "free flight {}",
            e.free_flight.as_deref().unwrap_or("(scene)")
        ),
        format!(
            "transmittance {}",
            e.transmittance.as_deref().unwrap_or("(scene)")
        ),
    ];
    if !params_text(e).is_empty() {
        parts.push(params_text(e));
    }
    parts.join(", ")
}

/// The parameters of an estimator description, `key=value; ...`.
pub fn params_text(e: &EstimatorDesc) -> String {
    let mut p = Vec::new();
    if let Some(s) = e.march_step {
        p.push(format!("march_step={s}"));
    }
    if let Some(s) = e.raymarch_step {
        p.push(format!("raymarch_step={s}"));
    }
    if let Some(s) = &e.raymarch_rule {
        p.push(format!("raymarch_rule={s}"));
    }
    for (m, t) in &e.medium_overrides {
        for (k, v) in t {
            p.push(format!("{m}.{k}={}", inline(v)));
        }
    }
    for (k, v) in &e.scene_overrides {
        p.push(format!("{k}={}", inline(v)));
    }
    p.join("; ")
}

/// A TOML value on one line (tables as inline tables).
pub fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) => {
            let inner: Vec<String> = t
                .iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect();
            format!("{{ {} }}", inner.join(", "))
        }
        other => other.to_string(),
    }
}

fn keep(e: &Option<String>) -> String {
    e.clone().unwrap_or_else(|| "scene".into())
}

/// Runs the study at `path` (see the module docs).
pub fn run(path: &Path, opts: &RunOptions) -> Result<StudyRun> {
    let study = Study::load(path)?;
    let out = study.output_dir(opts.out.as_deref());
    std::fs::create_dir_all(&out).map_err(io(&out))?;
    let quiet = opts.quiet;
    crate::render::with_threads(opts.threads, || run_in_pool(&study, &out, quiet))?
}

#[allow(clippy::too_many_lines)]
fn run_in_pool(study: &Study, out: &Path, quiet: bool) -> Result<StudyRun> {
    let d = &study.desc;
    let bar = Bar::new(quiet);
    let threads = rayon::current_num_threads();
    // Fail fast: every configuration's scene must build before anything renders.
    for (ci, c) in d.configurations.iter().enumerate() {
        study.scene(&c.estimators(), &format!("configurations[{ci}]"))?;
    }
    let reference = reference(study, out, &bar)?;
    let ref_key = study.reference_key();
    let (kind, ladder) = d.budget.ladder();
    let repeats = d.budget.repeats;
    let names: Vec<String> = d.configurations.iter().map(|c| c.name.clone()).collect();
    let keys: Vec<String> = d
        .configurations
        .iter()
        .map(|c| study.config_key(c, &ref_key))
        .collect();

    // Earlier results: keep the rows that still match.
    let earlier = results::load(out)?;
    let n_earlier = earlier.len();
    let mut rows: Vec<Row> = earlier
        .into_iter()
        .filter(|r| {
            names.iter().zip(&keys).any(|(n, k)| {
                *n == r.config
                    && *k == r.key
                    && r.budget_kind == kind.name()
                    && ladder.get(r.point) == Some(&r.budget)
                    && r.repeat < repeats
                    && r.seed == d.budget.seed_of(r.point, r.repeat)
            })
        })
        .collect();
    if rows.len() < n_earlier {
        bar.note(&format!(
            "{} earlier result rows no longer match the study and will be measured again",
            n_earlier - rows.len()
        ));
    }
    let skipped = rows.len();
    let done = |rows: &[Row], c: &str, p: usize, r: u32| {
        rows.iter()
            .any(|x| x.config == c && x.point == p && x.repeat == r)
    };
    let threshold = results::bias_threshold(d.metrics.bias_alpha, names.len());
    let eps = d.metrics.relative_epsilon;
    let image_point = d.image_point();
    let mut measured = 0usize;

    // Pre-count the samples of an spp ladder for the bar.
    if kind == BudgetKind::Spp {
        let (w, h) = d
            .render
            .resolution
            .map(|[w, h]| (w as u64, h as u64))
            .unwrap_or((reference.image.width as u64, reference.image.height as u64));
        for c in &names {
            for (p, spp) in ladder.iter().enumerate() {
                for r in 0..repeats {
                    if !done(&rows, c, p, r) {
                        bar.add(w * h * *spp as u64);
                    }
                }
            }
        }
    }

    for (ci, c) in d.configurations.iter().enumerate() {
        let key_path = format!("configurations[{ci}]");
        let pending = (0..ladder.len())
            .flat_map(|p| (0..repeats).map(move |r| (p, r)))
            .any(|(p, r)| !done(&rows, &c.name, p, r));
        let stats_missing = (0..ladder.len()).any(|p| {
            rows.iter()
                .any(|x| x.config == c.name && x.point == p && x.point_mean_bias.is_none())
        });
        if !pending && !stats_missing {
            continue;
        }
        let est = c.estimators();
        let mut scene = study.scene(&est, &key_path)?;
        let (sw, sh) = (scene.settings.width, scene.settings.height);
        if (sw, sh) != (reference.image.width, reference.image.height) {
            return Err(Error::File {
                file: study.file.clone(),
                message: format!(
                    "{key_path}: renders are {sw}x{sh} but the reference is {}x{}",
                    reference.image.width, reference.image.height
                ),
            });
        }
        let setup_s = scene.setup_time_s;
        // spp of each point.
        let spps: Vec<u32> = match kind {
            BudgetKind::Spp => ladder.iter().map(|&v| v as u32).collect(),
            BudgetKind::Time if pending => {
                scene.settings.spp = d.budget.pilot_spp;
                scene.settings.seed = d.budget.seed ^ 0x7069_6c6f_7400_0000;
                bar.add(pixels_samples(&scene));
                bar.message(format!("{} pilot", c.name));
                let m = render_measured(&scene, &bar);
                let per_spp = (m.wall_s / d.budget.pilot_spp as f64).max(1e-9);
                let spps: Vec<u32> = ladder
                    .iter()
                    .map(|t| (t / per_spp).round().clamp(1.0, u32::MAX as f64) as u32)
                    .collect();
                for (p, s) in spps.iter().enumerate() {
                    for r in 0..repeats {
                        if !done(&rows, &c.name, p, r) {
                            bar.add(sw as u64 * sh as u64 * *s as u64);
                        }
                    }
                }
                spps
            }
            BudgetKind::Time => vec![0; ladder.len()],
        };
        for (p, &budget) in ladder.iter().enumerate() {
            let mut images: Vec<Option<Image>> = vec![None; repeats as usize];
            for r in 0..repeats {
                if done(&rows, &c.name, p, r) {
                    continue;
                }
                let seed = d.budget.seed_of(p, r);
                scene.settings.spp = spps[p];
                scene.settings.seed = seed;
                bar.message(format!("{} {}={budget} repeat {r}", c.name, kind.name()));
                let m = render_measured(&scene, &bar);
                let met = metrics::metrics(&m.image, &reference.image, eps).map_err(|message| {
                    Error::File {
                        file: study.file.clone(),
                        message: format!("{key_path}: {message}"),
                    }
                })?;
                let [
                    paths,
                    rays,
                    lookups,
                    tentative,
                    nulls,
                    reals,
                    violations,
                    nonfinite,
                ] = m.row_counts;
                let spp = render::samples_per_pixel(&scene);
                rows.push(Row {
                    config: c.name.clone(),
                    label: c.label().to_string(),
                    integrator: keep(&est.integrator),
                    free_flight: keep(&est.free_flight),
                    transmittance: keep(&est.transmittance),
                    params: params_text(&est),
                    budget_kind: kind.name().into(),
                    budget,
                    point: p,
                    repeat: r,
                    seed,
                    spp,
                    width: sw,
                    height: sh,
                    wall_s: m.wall_s,
                    cpu_s: m.cpu_s,
                    setup_s,
                    paths,
                    rays,
                    density_lookups: lookups,
                    tentative_collisions: tentative,
                    null_collisions: nulls,
                    real_collisions: reals,
                    majorant_violations: violations,
                    nonfinite,
                    mse: met.mse,
                    rmse: met.rmse,
                    rel_mse: met.rel_mse,
                    mae: met.mae,
                    mean_error: met.mean_error,
                    max_abs_error: met.max_abs_error,
                    bias2: met.bias2,
                    bias2_se: met.bias2_se,
                    efficiency: 1.0 / (met.mse * m.wall_s),
                    point_mse: None,
                    point_rmse: None,
                    point_rel_mse: None,
                    point_wall_s: None,
                    point_efficiency: None,
                    point_efficiency_rel: None,
                    point_mean_bias: None,
                    point_bias2_repeats: None,
                    point_variance_repeats: None,
                    point_bias2: None,
                    point_bias2_se: None,
                    point_bias_z: None,
                    cfg_slope_spp: None,
                    cfg_slope_time: None,
                    cfg_slope_tail: None,
                    cfg_time_to_target_s: None,
                    cfg_time_to_target_how: String::new(),
                    cfg_bias_z: None,
                    cfg_biased: None,
                    key: keys[ci].clone(),
                });
                measured += 1;
                if repeats > 1 || p == image_point {
                    write_cache(&cache_path(out, &c.name, p, r), &m.image, seed, spp)?;
                }
                images[r as usize] = Some(m.image);
                sort_rows(&mut rows, &names);
                results::aggregate(
                    &mut rows,
                    &names,
                    repeats,
                    d.metrics.target_rel_mse,
                    threshold,
                );
                results::save(out, &rows)?;
            }
            // Across-repeat statistics once the point is complete.
            let complete = (0..repeats).all(|r| done(&rows, &c.name, p, r));
            let missing = rows
                .iter()
                .any(|x| x.config == c.name && x.point == p && x.point_mean_bias.is_none());
            if complete && missing {
                let imgs = point_images(
                    study, &mut scene, out, &rows, &c.name, p, repeats, images, &bar,
                )?;
                let refs: Vec<&Image> = imgs.iter().collect();
                let s = metrics::repeat_stats(&refs, &reference.image).map_err(|message| {
                    Error::File {
                        file: study.file.clone(),
                        message: format!("{key_path}: {message}"),
                    }
                })?;
                results::set_repeat_stats(&mut rows, &c.name, p, &s);
                results::save(out, &rows)?;
                if p != image_point {
                    for r in 0..repeats {
                        let _ = std::fs::remove_file(cache_path(out, &c.name, p, r));
                    }
                }
            }
        }
    }
    sort_rows(&mut rows, &names);
    results::aggregate(
        &mut rows,
        &names,
        repeats,
        d.metrics.target_rel_mse,
        threshold,
    );
    results::save(out, &rows)?;

    // Variance by scattering depth (study-only pass).
    let breakdowns = breakdowns(study, out, &bar)?;

    // Figures and report.
    bar.message("figures".into());
    let figures = figures(study, out, &rows, &reference, &bar)?;
    bar.done();
    let info = report::ReportInput {
        study,
        rows: &rows,
        reference_description: &reference.description,
        reference_time_s: reference.render_time_s,
        threads,
        figures: &figures,
        breakdowns: &breakdowns,
    };
    output::write_atomic(&out.join("report.md"), report::markdown(&info).as_bytes())?;
    if !quiet {
        eprintln!(
            "study {}: {measured} renders measured, {skipped} found finished; wrote {}",
            study.title(),
            out.join("report.md").display()
        );
    }
    Ok(StudyRun {
        out: out.to_path_buf(),
        rows,
        measured,
        skipped,
    })
}

/// The variance breakdown of every Monte Carlo configuration at
/// `breakdown.spp` with the study's seed, written to `breakdown.csv`; empty
/// when the study has no `[breakdown]`.
fn breakdowns(study: &Study, out: &Path, bar: &Bar) -> Result<Vec<(String, DepthBreakdown)>> {
    let d = &study.desc;
    let Some(spp) = d.breakdown.spp else {
        return Ok(Vec::new());
    };
    let mut list = Vec::new();
    for (ci, c) in d.configurations.iter().enumerate() {
        let mut scene = study.scene(&c.estimators(), &format!("configurations[{ci}]"))?;
        scene.settings.spp = spp;
        scene.settings.seed = d.budget.seed;
        bar.message(format!("{} depth breakdown", c.name));
        if let Some(b) = breakdown::measure(&scene, spp) {
            list.push((c.name.clone(), b));
        }
    }
    output::write_atomic(&out.join("breakdown.csv"), breakdown::csv(&list).as_bytes())?;
    Ok(list)
}

fn sort_rows(rows: &mut [Row], names: &[String]) {
    let idx = |c: &str| names.iter().position(|n| n == c).unwrap_or(usize::MAX);
    rows.sort_by(|a, b| {
        (idx(&a.config), a.point, a.repeat).cmp(&(idx(&b.config), b.point, b.repeat))
    });
}

/// The images of every repeat of a point: in memory, from the cache, or
/// rendered again (deterministically, with the row's spp and seed).
#[allow(clippy::too_many_arguments)]
fn point_images(
    study: &Study,
    scene: &mut Scene,
    out: &Path,
    rows: &[Row],
    config: &str,
    point: usize,
    repeats: u32,
    mut images: Vec<Option<Image>>,
    bar: &Bar,
) -> Result<Vec<Image>> {
    let _ = study;
    let mut v = Vec::with_capacity(repeats as usize);
    for r in 0..repeats {
        if let Some(im) = images[r as usize].take() {
            v.push(im);
            continue;
        }
        let path = cache_path(out, config, point, r);
        if let Ok((im, _)) = output::read_exr(&path)
            && (im.width, im.height) == (scene.settings.width, scene.settings.height)
        {
            v.push(im);
            continue;
        }
        let row = rows
            .iter()
            .find(|x| x.config == config && x.point == point && x.repeat == r)
            .ok_or_else(|| {
                Error::Usage(format!(
                    "internal: no row for {config} point {point} repeat {r}"
                ))
            })?;
        scene.settings.spp = row.spp;
        scene.settings.seed = row.seed;
        bar.add(pixels_samples(scene));
        bar.message(format!(
            "{config} re-render {}={} repeat {r}",
            row.budget_kind, row.budget
        ));
        let m = render_measured(scene, bar);
        write_cache(&path, &m.image, row.seed, row.spp)?;
        v.push(m.image);
    }
    Ok(v)
}

/// File names of the figures, relative to the output folder.
#[derive(Clone, Debug, Default)]
pub struct Figures {
    /// Error against time.
    pub error_time: String,
    /// Error against spp.
    pub error_spp: String,
    /// Efficiency bars.
    pub efficiency: String,
    /// The reference preview.
    pub reference: String,
    /// Per configuration: (name, relative-error image, variance image).
    pub images: Vec<(String, String, String)>,
    /// Budget value of the false-colour images.
    pub image_budget: f64,
}

fn figures(
    study: &Study,
    out: &Path,
    rows: &[Row],
    reference: &Reference,
    bar: &Bar,
) -> Result<Figures> {
    let d = &study.desc;
    let repeats = d.budget.repeats;
    let (kind, ladder) = d.budget.ladder();
    let mut rel_series = Vec::new();
    let mut spp_series = Vec::new();
    let mut bars = Vec::new();
    let image_point = d.image_point();
    let mut best = 0.0f64;
    let mut effs = Vec::new();
    for c in &d.configurations {
        let pts = results::points(rows, &c.name, repeats);
        let range = |p: &results::Point, f: &dyn Fn(&Row) -> f64| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.config == c.name && r.point == p.point)
                .map(f)
                .collect();
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        rel_series.push(Series {
            label: c.label().to_string(),
            points: pts
                .iter()
                .map(|p| {
                    let (lo, hi) = range(p, &|r| r.rel_mse);
                    (p.wall_s, p.rel_mse, lo, hi)
                })
                .collect(),
        });
        spp_series.push(Series {
            label: c.label().to_string(),
            points: pts
                .iter()
                .map(|p| (p.spp, p.rmse(), p.rmse_range.0, p.rmse_range.1))
                .collect(),
        });
        let e = pts
            .iter()
            .find(|p| p.point == image_point)
            .map_or(f64::NAN, |p| p.efficiency());
        if e.is_finite() {
            best = best.max(e);
        }
        // Names, not labels: they are short enough to sit under a bar.
        effs.push((c.name.clone(), e));
    }
    for (l, e) in effs {
        bars.push((l, if best > 0.0 { e / best } else { f64::NAN }));
    }
    let target = d.metrics.target_rel_mse;
    plot::line_plot(
        &out.join("error_time.png"),
        "Relative MSE against render time",
        "wall-clock render time (s)",
        "relative MSE",
        &rel_series,
        Some((target, "target")),
        Some((-1.0, "slope -1")),
    )?;
    plot::line_plot(
        &out.join("error_spp.png"),
        "RMSE against samples per pixel",
        "samples per pixel",
        "RMSE",
        &spp_series,
        None,
        Some((-0.5, "slope -1/2")),
    )?;
    let budget = ladder.get(image_point).copied().unwrap_or(0.0);
    plot::bar_plot(
        &out.join("efficiency.png"),
        &format!(
            "Efficiency 1/(MSE x time) relative to the best, at {} = {budget}",
            kind.name()
        ),
        "relative efficiency",
        &bars,
    )?;
    let exposure = 0.0;
    output::write_png_preview(&out.join("reference.png"), &reference.image, exposure)?;

    // False-colour images at the chosen budget, on shared scales.
    let eps = d.metrics.relative_epsilon;
    let mut rel_maps = Vec::new();
    let mut var_maps = Vec::new();
    let mut names = Vec::new();
    let mut scene_cache: Option<(String, Scene)> = None;
    for (ci, c) in d.configurations.iter().enumerate() {
        let complete = (0..repeats).all(|r| {
            rows.iter()
                .any(|x| x.config == c.name && x.point == image_point && x.repeat == r)
        });
        if !complete {
            continue;
        }
        let mut imgs = Vec::new();
        for r in 0..repeats {
            let path = cache_path(out, &c.name, image_point, r);
            match output::read_exr(&path) {
                Ok((im, _))
                    if (im.width, im.height) == (reference.image.width, reference.image.height) =>
                {
                    imgs.push(im)
                }
                _ => {
                    if scene_cache.as_ref().map(|s| &s.0) != Some(&c.name) {
                        scene_cache = Some((
                            c.name.clone(),
                            study.scene(&c.estimators(), &format!("configurations[{ci}]"))?,
                        ));
                    }
                    let scene = &mut scene_cache
                        .as_mut()
                        .map(|s| &mut s.1)
                        .ok_or_else(|| Error::Usage("internal: no scene".into()))?;
                    let row = rows
                        .iter()
                        .find(|x| x.config == c.name && x.point == image_point && x.repeat == r)
                        .ok_or_else(|| Error::Usage("internal: no row".into()))?;
                    scene.settings.spp = row.spp;
                    scene.settings.seed = row.seed;
                    bar.add(pixels_samples(scene));
                    bar.message(format!("{} re-render for images", c.name));
                    let m = render_measured(scene, bar);
                    write_cache(&path, &m.image, row.seed, row.spp)?;
                    imgs.push(m.image);
                }
            }
        }
        let rel =
            metrics::relative_error_map(&imgs[0], &reference.image, eps).map_err(|message| {
                Error::File {
                    file: study.file.clone(),
                    message,
                }
            })?;
        let refs: Vec<&Image> = imgs.iter().collect();
        rel_maps.push(rel);
        var_maps.push(metrics::variance_map(&refs));
        names.push(c.name.clone());
    }
    let rel_range = plot::log_range(rel_maps.iter().map(|m| m.as_slice()));
    let var_range = plot::log_range(var_maps.iter().map(|m| m.as_slice()));
    let (w, h) = (reference.image.width, reference.image.height);
    let scale = d.images.scale.unwrap_or_else(|| plot::auto_scale(w, h));
    let img_dir = out.join("images");
    std::fs::create_dir_all(&img_dir).map_err(io(&img_dir))?;
    let mut images = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let label = d
            .configurations
            .iter()
            .find(|c| &c.name == name)
            .map_or(name.as_str(), |c| c.label());
        let rel = format!("images/relerr_{name}.png");
        let var = format!("images/variance_{name}.png");
        plot::false_colour(
            &out.join(&rel),
            &rel_maps[i],
            w,
            h,
            scale,
            rel_range,
            &format!("{label}: relative error"),
        )?;
        plot::false_colour(
            &out.join(&var),
            &var_maps[i],
            w,
            h,
            scale,
            var_range,
            &format!("{label}: variance of the pixel mean"),
        )?;
        images.push((name.clone(), rel, var));
    }
    Ok(Figures {
        error_time: "error_time.png".into(),
        error_spp: "error_spp.png".into(),
        efficiency: "efficiency.png".into(),
        reference: "reference.png".into(),
        images,
        image_budget: budget,
    })
}
