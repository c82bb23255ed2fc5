//! The plan of a study: what it renders. The study file loaded and checked
//! ([`Study`]), the fingerprints that decide which results are still valid,
//! the scene of each configuration, and the list of renders (configuration x
//! budget point x repeat) with their split into shards ([`share`]).
//!
//! Shards: the renders are assigned to `N` tasks by their estimated cost
//! (the budget value: spp for an spp ladder, seconds for a time ladder;
//! every configuration is assumed to cost the same per budget unit),
//! longest first, each to the task with the least cost so far, ties to the
//! lower task index and, among equal costs, in the renders' order
//! ([`assign`], Graham's LPT rule: the busiest task ends at most 4/3 of the
//! optimum). The assignment depends only on the study file and `N`, never on
//! what is already done, so concurrent tasks agree on it.
//!
//! The reference is split apart ([`reference_share`]): by sample ranges when
//! it has at least `N` samples per pixel, else by bands of image rows.

use super::desc::{self, ConfigDesc, EstimatorDesc, StudyDesc};
use crate::error::{Error, Result};
use crate::film::Rect;
use crate::scene::{Overrides, Scene};
use std::ops::Range;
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
    /// BLAKE3 of the built scene with the study's scene overrides
    /// ([`crate::render::identity::scene_hash`]: geometry, materials,
    /// lights, media, camera, so also every mesh and grid file the scene
    /// reads), part of every fingerprint: an edited asset re-measures
    /// everything, as `merge` and `--resume` refuse parts of another scene.
    pub scene_hash: String,
}

pub(super) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(super) fn folder(file: &Path) -> &Path {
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
        if let desc::ReferenceDesc::Exr { file } = &desc.reference {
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
        let mut study = Study {
            desc,
            file: path.to_path_buf(),
            scene_file,
            scene_text,
            scene_hash: String::new(),
        };
        let base = study.scene(&EstimatorDesc::default(), "scene")?;
        study.scene_hash = crate::render::identity::scene_hash(&base);
        Ok(study)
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

    /// Fingerprint of what every render depends on besides its configuration
    /// (the scene's text and its built hash, the shared settings).
    pub(crate) fn shared_key(&self) -> String {
        let d = &self.desc;
        let s = serde_json::json!({
            "scene": desc::fingerprint(&self.scene_text),
            "scene_hash": self.scene_hash,
            "render": d.render,
            "scene_overrides": d.scene_overrides,
            "eps": d.metrics.relative_epsilon,
            "repeats": d.budget.repeats,
        });
        desc::fingerprint(&s.to_string())
    }

    /// Fingerprint of the reference: the scene (text and built hash), the shared render settings
    /// and the reference description (not the budget or metrics).
    pub(crate) fn reference_key(&self) -> String {
        let d = &self.desc;
        let s = serde_json::json!({
            "scene": desc::fingerprint(&self.scene_text),
            "scene_hash": self.scene_hash,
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
            .map_err(|e| {
                let message = in_study_terms(without_line(&e.to_string()));
                // A key the study set names where it was set (hostile round
                // 21 F02: `render.nee_mis` from `scene_overrides` was blamed
                // on the scene file, which does not hold it).
                let mut set_by = Vec::new();
                let mut medium_keys = toml::Table::new();
                for (name, keys) in &est.medium_overrides {
                    let mut medium = toml::Table::new();
                    medium.insert(name.clone(), toml::Value::Table(keys.clone()));
                    medium_keys.insert("media".into(), toml::Value::Table(medium));
                }
                for (table, what) in [
                    (&self.desc.scene_overrides, "scene_overrides".to_string()),
                    (&est.scene_overrides, format!("{key}.scene_overrides")),
                    (&medium_keys, format!("{key}.medium_overrides")),
                ] {
                    for path in key_paths(table, "") {
                        if message.contains(&format!("{path} ="))
                            || message.contains(&format!("{path}:"))
                        {
                            set_by.push(format!("{path} is set by the study's {what}"));
                        }
                    }
                }
                let note = if set_by.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", set_by.join("; "))
                };
                fail(format!("{key}: {message}{note}"))
            })
    }
}

/// The dotted paths of the leaf keys of `t` (`render.nee_mis`), under
/// `prefix`.
fn key_paths(t: &toml::Table, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (k, v) in t {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(inner) => out.extend(key_paths(inner, &path)),
            _ => out.push(path),
        }
    }
    out
}

/// `message` without the ` (line N)` the scene builder ends it with: the
/// text it built from is the scene file merged with the study's overrides
/// and written out again, whose lines are not the file's (hostile round 15
/// F09: "(line 29)" of a 22-line scene file).
fn without_line(message: &str) -> &str {
    if let Some(i) = message.rfind(" (line ")
        && let Some(n) = message[i + 7..].strip_suffix(')')
        && !n.is_empty()
        && n.bytes().all(|b| b.is_ascii_digit())
    {
        return &message[..i];
    }
    message
}

/// A scene error as the study file says it: the study's keys stand where
/// the scene builder names the command-line flags they are passed as
/// (`--march-step 0.1: ...` is the configuration's `march_step`).
fn in_study_terms(message: &str) -> String {
    // Longest first: `--march-step` before `--step`.
    const TERMS: [(&str, &str); 9] = [
        ("--single-scattering", "render.single_scattering"),
        ("--transmittance", "transmittance"),
        ("--free-flight", "free_flight"),
        ("--march-step", "march_step"),
        ("--integrator", "integrator"),
        ("--resolution", "render.resolution"),
        ("--max-depth", "render.max_depth"),
        ("--step", "raymarch_step"),
        ("--rule", "raymarch_rule"),
    ];
    let mut out = message.to_string();
    for (flag, key) in TERMS {
        // `--free-flight spectral` as the study file says it,
        // `free_flight = "spectral"` (round 21 F02: `free_flight spectral`).
        let mut rest = out.as_str();
        let mut done = String::new();
        while let Some(i) = rest.find(flag) {
            done.push_str(&rest[..i]);
            let after = &rest[i + flag.len()..];
            let value: String = after
                .strip_prefix(' ')
                .map(|v| {
                    v.chars()
                        .take_while(|c| !c.is_whitespace() && !matches!(c, ':' | ',' | ')' | ';'))
                        .collect()
                })
                .unwrap_or_default();
            // Only a flag's value: a number or a name it takes (prose such
            // as "--step and --rule" keeps its words).
            let numeric = value.parse::<f64>().is_ok();
            let name = crate::integrator::IntegratorKind::from_name(&value).is_some()
                || crate::estimator::FreeFlightEstimator::from_name(&value).is_some()
                || crate::estimator::TransmittanceEstimator::from_name(
                    &value,
                    1.0,
                    crate::estimator::residual::ResidualControl::Mean,
                )
                .is_some()
                || crate::integrator::QuadratureRule::from_name(&value).is_some()
                || value == "unlimited";
            if value.is_empty() || !(numeric || name) {
                done.push_str(key);
                rest = after;
            } else {
                let quoted = if numeric {
                    value.clone()
                } else {
                    format!("\"{value}\"")
                };
                done.push_str(&format!("{key} = {quoted}"));
                rest = &after[1 + value.len()..];
            }
        }
        done.push_str(rest);
        out = done;
    }
    out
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

/// One render of a study: configuration `config` (an index into
/// `configurations`), budget point `point`, repeat `repeat`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RenderId {
    /// Index of the configuration.
    pub config: usize,
    /// Index of the budget point in the ladder.
    pub point: usize,
    /// Repeat index.
    pub repeat: u32,
}

impl Study {
    /// Every render, in the study's order: configurations, then budget
    /// points, then repeats.
    pub fn renders(&self) -> Vec<RenderId> {
        let d = &self.desc;
        let points = d.budget.ladder().1.len();
        let mut v = Vec::new();
        for config in 0..d.configurations.len() {
            for point in 0..points {
                for repeat in 0..d.budget.repeats {
                    v.push(RenderId {
                        config,
                        point,
                        repeat,
                    });
                }
            }
        }
        v
    }

    /// The task of each render of [`Study::renders`] among `count` tasks:
    /// [`assign`] with the ladder values as costs.
    pub fn tasks(&self, count: u32) -> Vec<u32> {
        let ladder = self.desc.budget.ladder().1;
        let costs: Vec<f64> = self.renders().iter().map(|r| ladder[r.point]).collect();
        assign(&costs, count)
    }

    /// The renders of task `index` of `count`, in the study's order.
    pub fn share(&self, index: u32, count: u32) -> Vec<RenderId> {
        self.renders()
            .into_iter()
            .zip(self.tasks(count))
            .filter(|&(_, t)| t == index)
            .map(|(r, _)| r)
            .collect()
    }
}

/// The task (`0..count`) of each item of cost `costs[i]`: longest first
/// (stable among equal costs), each to the task with the smallest total so
/// far (the lowest index among equals). Deterministic; the largest total is
/// at most the smallest plus the largest single cost.
pub fn assign(costs: &[f64], count: u32) -> Vec<u32> {
    let count = count.max(1) as usize;
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]));
    let mut load = vec![0.0f64; count];
    let mut task = vec![0u32; costs.len()];
    for i in order {
        let mut best = 0;
        for (t, l) in load.iter().enumerate() {
            if *l < load[best] {
                best = t;
            }
        }
        load[best] += costs[i];
        task[i] = best as u32;
    }
    task
}

/// Task `index` of `count`'s share of a reference of `spp` samples per
/// pixel and `width x height` pixels: `(sample range, window)`. Sample
/// ranges of the whole image when `spp >= count`
/// ([`crate::render::job::shard_range`]), else every sample of a band of
/// rows `[floor(i h / n), floor((i + 1) h / n))`; `None` if the band is
/// empty (more tasks than rows).
pub fn reference_share(
    index: u32,
    count: u32,
    spp: u32,
    width: u32,
    height: u32,
) -> Option<(Range<u32>, Rect)> {
    if index >= count {
        return None;
    }
    if spp >= count {
        let samples = crate::render::job::shard_range(index, count, spp).ok()?;
        return Some((samples, Rect::full(width, height)));
    }
    let y0 = (index as u64 * height as u64 / count as u64) as u32;
    let y1 = ((index as u64 + 1) * height as u64 / count as u64) as u32;
    let band = Rect {
        x0: 0,
        y0,
        x1: width,
        y1,
    };
    (y1 > y0).then_some((0..spp, band))
}

/// Which part of a study a run does (the `voltrace study` flags; see
/// `docs/CLUSTER.md` for the chain of jobs on a cluster).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Stage {
    /// Everything still missing (the reference, renders), then the report.
    #[default]
    All,
    /// `--reference`: the reference in one piece, and a time ladder's
    /// pilots ([`super::reference`]).
    Reference,
    /// `--reference --shard I/N`: task `index`'s part of the reference.
    ReferencePart {
        /// Task index, from 0.
        index: u32,
        /// Number of tasks.
        count: u32,
    },
    /// `--reference --merge`: the reference's parts merged, and a time
    /// ladder's pilots.
    ReferenceMerge,
    /// `--shard I/N`: task `index`'s renders
    /// ([`super::plan::Study::share`]), their rows written to
    /// `shards/rows-I-of-N.json` ([`super::shard`]); no report.
    Rows {
        /// Task index, from 0.
        index: u32,
        /// Number of tasks.
        count: u32,
    },
    /// `--collect`: the report from every task's rows. Renders nothing
    /// (except images whose cached render is gone, deterministically); an
    /// error names the renders still missing and their tasks.
    Collect,
}

#[cfg(test)]
mod tests {

    /// Flags in scene errors read as the study file's keys, with their
    /// values where they have one (hostile round 21 F02: "free_flight
    /// spectral"); prose keeps its words.
    #[test]
    fn flags_read_as_study_keys() {
        use super::in_study_terms;
        assert_eq!(
            in_study_terms("cannot be combined with --free-flight spectral in the medium"),
            "cannot be combined with free_flight = \"spectral\" in the medium"
        );
        assert_eq!(
            in_study_terms(
                "--march-step 4: is the step; add --transmittance ray-march, or leave out --march-step"
            ),
            "march_step = 4: is the step; add transmittance = \"ray-march\", or leave out march_step"
        );
        assert_eq!(
            in_study_terms("`--step` and --rule without the ray marcher"),
            "`raymarch_step` and raymarch_rule without the ray marcher"
        );
        assert_eq!(
            in_study_terms(
                "--max-depth unlimited: contradicts --single-scattering (which is --max-depth 1)"
            ),
            "render.max_depth = \"unlimited\": contradicts render.single_scattering (which is render.max_depth = 1)"
        );
    }

    #[test]
    fn scene_errors_lose_the_line_of_the_rebuilt_text() {
        assert_eq!(
            super::without_line("./s.toml: raymarch.edge_levels = 9: must be at most 8 (line 29)"),
            "./s.toml: raymarch.edge_levels = 9: must be at most 8"
        );
        assert_eq!(super::without_line("a (line x)"), "a (line x)");
        assert_eq!(
            super::without_line("m.obj:12: bad face"),
            "m.obj:12: bad face"
        );
    }

    use super::*;

    fn loads(costs: &[f64], n: u32) -> Vec<f64> {
        let t = assign(costs, n);
        let mut l = vec![0.0; n as usize];
        for (c, t) in costs.iter().zip(t) {
            l[t as usize] += c;
        }
        l
    }

    #[test]
    fn lpt_is_balanced_and_deterministic() {
        // A ladder 4, 16, 64, 256 with 3 repeats and 8 configurations.
        let mut costs = Vec::new();
        for _ in 0..8 {
            for s in [4.0, 16.0, 64.0, 256.0] {
                costs.extend([s; 3]);
            }
        }
        for n in [1, 2, 3, 7, 8, 32, 200] {
            let l = loads(&costs, n);
            let (lo, hi) = l
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            assert!(hi - lo <= 256.0, "n {n}: {l:?}");
            assert_eq!(l.iter().sum::<f64>(), costs.iter().sum::<f64>());
            assert_eq!(assign(&costs, n), assign(&costs, n));
        }
        // 8 tasks: 24 largest renders, 3 each; the totals are equal.
        let l = loads(&costs, 8);
        assert!(l.iter().all(|&x| x == l[0]), "{l:?}");
        // Equal costs go round-robin in order.
        assert_eq!(assign(&[1.0; 5], 2), vec![0, 1, 0, 1, 0]);
        // Index modulo n, the obvious rule, is far off on the ladder above.
        let modulo: Vec<f64> = (0..4)
            .map(|t| {
                costs
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| i % 4 == t)
                    .map(|(_, c)| c)
                    .sum()
            })
            .collect();
        let l = loads(&costs, 4);
        let spread = |v: &[f64]| {
            v.iter().copied().fold(0.0f64, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
        };
        assert!(spread(&l) < spread(&modulo), "{l:?} against {modulo:?}");
    }

    #[test]
    fn reference_shares_cover_the_render_once() {
        for (n, spp, h) in [(3u32, 256u32, 16u32), (8, 4, 16), (8, 1, 5), (1, 1, 1)] {
            let mut cover = vec![0u32; (h * spp) as usize];
            for i in 0..n {
                if let Some((s, r)) = reference_share(i, n, spp, 7, h) {
                    assert_eq!((r.x0, r.x1), (0, 7));
                    for y in r.y0..r.y1 {
                        for k in s.clone() {
                            cover[(y * spp + k) as usize] += 1;
                        }
                    }
                }
            }
            assert!(cover.iter().all(|&c| c == 1), "n {n} spp {spp} h {h}");
        }
        assert_eq!(reference_share(3, 3, 256, 7, 16), None);
    }
}
