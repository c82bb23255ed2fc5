//! The reference every render is measured against: an EXR file, or a render
//! (the `raymarch` integrator or a high-spp Monte Carlo render) cached in
//! `cache/reference.exr` and reused while its description is unchanged.
//!
//! A rendered reference is its own stage, which a cluster runs as a job
//! array before the renders of the study:
//!
//! - `voltrace study S.toml --reference --shard I/N` renders task `I`'s share
//!   ([`super::plan::reference_share`]) as a part file
//!   `cache/reference-parts/KEY/I-of-N.npz` (KEY: the reference's
//!   fingerprint, so parts of an older description are never mixed in), with
//!   its render time beside it in `I-of-N.json`. A part that is already there
//!   and complete, of this scene and build, is not rendered again; a retried
//!   task writes the same bytes.
//! - `voltrace study S.toml --reference --merge` merges the parts of a
//!   complete set (every `I` of one `N`) into `cache/reference.exr`, bitwise
//!   the reference rendered in one piece, and refuses a set with missing
//!   parts, naming them. A rows task or a collect that finds a complete set
//!   but no `reference.exr` merges them itself (a rows task in memory only:
//!   many of them run at once).
//! - `voltrace study S.toml --reference` renders it in one piece.

use super::compare::RandomStream;
use super::desc::{BudgetKind, ReferenceDesc};
use super::measure::{Bar, pixels_samples};
use super::plan::{Study, estimator_text, folder, io, reference_share};
use crate::error::{Error, Result};
use crate::film::Image;
use crate::output;
use crate::render::identity::Identity;
use crate::render::part::{self, Info, Kind};
use crate::render::{self, Controls, Finish, Job, RenderState};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The reference image and how it was obtained (for the report).
pub struct Reference {
    /// The image.
    pub image: Image,
    /// One line for the report.
    pub description: String,
    /// Render time, seconds (0 for a file).
    pub render_time_s: f64,
}

/// What the report says of the reference; `spp` for a rendered one.
fn describe(study: &Study, spp: u32) -> String {
    let d = &study.desc;
    match &d.reference {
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
        ReferenceDesc::Exr { file } => format!("the EXR file `{file}`"),
    }
}

fn cache_file(out: &Path) -> PathBuf {
    out.join("cache").join("reference.exr")
}

/// The folder of the reference's part files (see the module docs).
pub fn parts_dir(study: &Study, out: &Path) -> PathBuf {
    out.join("cache")
        .join("reference-parts")
        .join(study.reference_key())
}

fn attribute(name: &str) -> String {
    format!("{}{name}", output::attributes::PREFIX)
}

fn find<'a>(attrs: &'a [(String, String)], name: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.as_str())
}

/// The reference given as a file (`type = "exr"`), or `None`.
fn from_file(study: &Study) -> Result<Option<Reference>> {
    let ReferenceDesc::Exr { file } = &study.desc.reference else {
        return Ok(None);
    };
    let p = folder(&study.file).join(file);
    let (mut image, attrs) = output::read_exr(&p).map_err(|e| Error::File {
        file: study.file.clone(),
        message: format!("reference.file = \"{file}\": cannot read the reference image: {e}"),
    })?;
    super::compare::check_measurable(&image, &attrs).map_err(|m| Error::File {
        file: study.file.clone(),
        message: format!("reference.file = \"{file}\": {m}"),
    })?;
    // A crop of a larger render is another camera's window, whatever its
    // size (hostile round 20: accepted without a word).
    if let Some(size) = find(&attrs, output::attributes::IMAGE_SIZE)
        && size != format!("{},{}", image.width, image.height)
    {
        return Err(Error::File {
            file: study.file.clone(),
            message: format!(
                "reference.file = \"{file}\" is the window {} of a {} render (voltrace.crop, \
                 voltrace.image_size), not a whole image: merge its crops first (`voltrace merge`)",
                find(&attrs, output::attributes::CROP).unwrap_or("?"),
                size.replace(',', "x")
            ),
        });
    }
    // A ray-marched file is deterministic too (see `without_spread`).
    if output::is_ray_marched(&attrs) {
        image.variance.fill([0.0; 3]);
    } else if let Some(stream) = super::compare::random_stream(&attrs) {
        refuse_shared_stream(study, file, &stream)?;
    }
    // The renders' size: the study's resolution, else the scene's.
    let size = match study.desc.render.resolution {
        Some([w, h]) => Some((w as i64, h as i64)),
        None => crate::scene::build::parse(&study.scene_text, &study.scene_file)
            .ok()
            .map(|d| (d.render.width, d.render.height)),
    };
    if let Some((w, h)) = size
        && (w, h) != (image.width as i64, image.height as i64)
    {
        return Err(Error::File {
            file: study.file.clone(),
            message: format!(
                "reference.file = \"{file}\": the reference image is {}x{} but the study renders \
                 {w}x{h}",
                image.width, image.height
            ),
        });
    }
    let mut description = describe(study, 0);
    if let Some(w) = depth_mismatch(study, file, &attrs)? {
        crate::diag!("warning: {}: {w}", study.file.display());
        description.push_str(&format!(" (**warning**: {w})"));
    }
    Ok(Some(Reference {
        image,
        description,
        render_time_s: 0.0,
    }))
}

/// A warning when the reference file's path depth (`voltrace.max_depth`;
/// single scattering for a ray-marched file) is not the one the study's
/// renders take: every configuration is then measured against another
/// quantity and reads biased, with nothing in the report to say why
/// (hostile round 17 F02: an unbiased configuration at bias z 343 against a
/// 64-bounce reference of a single-scattering study). A warning, not an
/// error: measuring what truncating the depth costs is a study one may
/// want. Files without the attribute (other renderers) are not checked.
fn depth_mismatch(study: &Study, file: &str, attrs: &[(String, String)]) -> Result<Option<String>> {
    let depth_text = |d: Option<u32>| d.map_or("unlimited".to_string(), |n| n.to_string());
    let theirs = if output::is_ray_marched(attrs) {
        Some("1".to_string())
    } else {
        find(attrs, &attribute("max_depth")).map(str::to_string)
    };
    let Some(theirs) = theirs else {
        return Ok(None);
    };
    let ours = depth_text(scene(study)?.settings.max_depth);
    Ok((theirs != ours).then(|| {
        format!(
            "reference.file = \"{file}\" was rendered with max_depth {theirs}{}, but the \
             study's renders take max_depth {ours}: every configuration is measured against \
             another quantity and will read biased",
            if output::is_ray_marched(attrs) {
                " (ray-marched: single scattering)"
            } else {
                " (its voltrace.max_depth)"
            }
        )
    }))
}

/// Refuses a Monte Carlo reference file rendered with the seed of a budget
/// render over sample indices that render also takes (budget renders take
/// `0..spp`; a time budget any number): the budget render repeats the
/// reference's random numbers and is measured against itself (hostile round
/// 16 F02: the same estimator read MSE 0, efficiency inf, bias z -11.3; a
/// rendered reference's seed was refused already, `reference.seed`).
fn refuse_shared_stream(study: &Study, file: &str, stream: &RandomStream) -> Result<()> {
    let budget = &study.desc.budget;
    let (kind, ladder) = budget.ladder();
    for (point, &value) in ladder.iter().enumerate() {
        let end = match kind {
            BudgetKind::Spp => value as u64,
            BudgetKind::Time => u64::MAX,
        };
        for repeat in 0..budget.repeats {
            let seed = budget.seed_of(point, repeat);
            if stream.overlaps(&RandomStream {
                seed,
                samples: 0..end,
            }) {
                return Err(Error::File {
                    file: study.file.clone(),
                    message: format!(
                        "reference.file = \"{file}\": rendered with seed {seed} (its \
                         voltrace.seed) over sample indices {}..{}, which the budget render of \
                         point {point}, repeat {repeat} also takes (budget.seed {}: seed = \
                         budget.seed + point x repeats + repeat): it repeats the reference's \
                         random numbers and would be measured against itself. Render the \
                         reference with another seed (`voltrace render --seed N`) or move \
                         budget.seed",
                        stream.samples.start, stream.samples.end, budget.seed
                    ),
                });
            }
        }
    }
    Ok(())
}

/// `cache/reference.exr`, if it holds this study's reference.
fn cached(study: &Study, out: &Path) -> Option<Reference> {
    let key = study.reference_key();
    let cached = cache_file(out);
    let attr = attribute("study_reference_key");
    if cached.exists()
        && let Ok((image, attrs)) = output::read_exr(&cached)
        && attrs.iter().any(|(k, v)| *k == attr && *v == key)
    {
        let time = find(&attrs, output::attributes::RENDER_TIME)
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0);
        let spp = find(&attrs, output::attributes::SPP)
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        let mut description = describe(study, spp);
        if let Some(n) = find(&attrs, &attribute("study_reference_parts")) {
            description.push_str(&format!(", rendered in {n} parts"));
        }
        return Some(Reference {
            image,
            description,
            render_time_s: time,
        });
    }
    None
}

/// The scene of the reference (with a `render` reference's spp and seed).
fn scene(study: &Study) -> Result<crate::scene::Scene> {
    let d = &study.desc;
    let mut scene = study.scene(&d.reference.estimators(), "reference")?;
    if let ReferenceDesc::Render { spp, seed, .. } = &d.reference {
        scene.settings.spp = *spp;
        scene.settings.seed = *seed;
    }
    Ok(scene)
}

/// The reference for a run that may render it: the file, the cache, a
/// complete set of parts (merged and cached), or rendered in one piece and
/// cached.
pub(super) fn reference(study: &Study, out: &Path, bar: &Bar) -> Result<Reference> {
    reference_any(study, out, bar).map(|r| without_spread(study, r))
}

/// [`reference`] before [`without_spread`].
fn reference_any(study: &Study, out: &Path, bar: &Bar) -> Result<Reference> {
    if let Some(r) = from_file(study)? {
        return Ok(r);
    }
    if let Some(r) = cached(study, out) {
        return Ok(r);
    }
    match parts(study, out)? {
        Parts::Complete(m) => return write_merged(study, out, m),
        Parts::Incomplete(missing) => bar.note(&format!(
            "the reference's parts are incomplete ({missing}): rendering it in one piece"
        )),
        Parts::None => {}
    }
    let key = study.reference_key();
    let cached = cache_file(out);
    let scene = scene(study)?;
    bar.add(pixels_samples(&scene));
    bar.message("reference".into());
    let r = render::render(&scene, bar);
    let spp = render::samples_per_pixel(&scene);
    // The header a render writes (hostile round 20 F03), and the key.
    let mut meta = crate::app::metadata(&scene, &r);
    meta.extra.push(("study_reference_key".into(), key));
    std::fs::create_dir_all(out.join("cache")).map_err(io(out))?;
    output::write_exr(&cached, &r.image, &meta)?;
    Ok(Reference {
        image: r.image,
        description: describe(study, spp),
        render_time_s: r.render_time_s,
    })
}

/// The reference for a run that must not render it (a rows task, the
/// collect): the file, the cache, or a complete set of parts (merged; also
/// cached if `write`); else an error that says which stage to run.
pub(super) fn ready(study: &Study, out: &Path, write: bool) -> Result<Reference> {
    ready_any(study, out, write).map(|r| without_spread(study, r))
}

/// A ray-marched reference is deterministic: its `variance` layer is the
/// spread of its sub-pixel values, not noise of its mean, and the bias^2
/// estimates must not subtract it (hostile round 6: a study with the
/// default 2 x 2 sub-pixels had its bias^2 pulled down at every edge).
fn without_spread(study: &Study, mut r: Reference) -> Reference {
    if matches!(study.desc.reference, ReferenceDesc::Raymarch { .. }) {
        r.image.variance.fill([0.0; 3]);
    }
    r
}

/// [`ready`] before [`without_spread`].
fn ready_any(study: &Study, out: &Path, write: bool) -> Result<Reference> {
    if let Some(r) = from_file(study)? {
        return Ok(r);
    }
    if let Some(r) = cached(study, out) {
        return Ok(r);
    }
    let file = study.file.display();
    let message = match parts(study, out)? {
        Parts::Complete(m) if write => return write_merged(study, out, m),
        Parts::Complete(m) => return Ok(m.reference(study)),
        Parts::Incomplete(missing) => format!(
            "the reference is not ready: {missing}; render them with `voltrace study {file} \
             --reference --shard I/N`, then `voltrace study {file} --reference --merge`"
        ),
        Parts::None => format!(
            "the reference is not ready (no cache/reference.exr of this study's current \
             reference description{}, and no parts): run the reference stage first, \
             `voltrace study {file} --reference` (one task) or `--reference --shard I/N` \
             for every I and then `--reference --merge`",
            if cache_file(out).is_file() {
                ": the one there was made from another scene or reference setting"
            } else {
                ""
            }
        ),
    };
    Err(Error::File {
        file: study.file.clone(),
        message,
    })
}

/// A merged set of reference parts.
struct MergedParts {
    /// The merged render.
    output: render::RenderOutput,
    /// Its identity (the parts').
    identity: Identity,
    count: u32,
    render_time_s: f64,
}

impl MergedParts {
    fn reference(self, study: &Study) -> Reference {
        Reference {
            description: format!(
                "{}, rendered in {} parts",
                describe(study, self.output.job.spp),
                self.count
            ),
            image: self.output.image,
            render_time_s: self.render_time_s,
        }
    }
}

/// What the parts folder holds.
enum Parts {
    /// No part files.
    None,
    /// Parts, but no complete set: which are missing.
    Incomplete(String),
    /// A complete set, merged.
    Complete(Box<MergedParts>),
}

/// `I-of-N.npz` as `(I, N)`.
fn part_name(path: &Path) -> Option<(u32, u32)> {
    let stem = path.file_name()?.to_str()?.strip_suffix(".npz")?;
    let (i, n) = stem.split_once("-of-")?;
    Some((i.parse().ok()?, n.parse().ok()?))
}

fn part_path(dir: &Path, index: u32, count: u32) -> PathBuf {
    dir.join(format!("{index}-of-{count}.npz"))
}

/// The state of an unfinished reference part, `I-of-N.partial.npz` (not a
/// part: [`part_name`] does not parse it).
fn partial_path(dir: &Path, index: u32, count: u32) -> PathBuf {
    dir.join(format!("{index}-of-{count}.partial.npz"))
}

/// Seconds between the writes of a reference part's state:
/// `VOLTRACE_CHECKPOINT_EVERY` if it is a positive number, else 600.
fn checkpoint_every_s() -> f64 {
    std::env::var("VOLTRACE_CHECKPOINT_EVERY")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(600.0)
}

/// Finds the reference's parts; merges the complete set of the smallest
/// count `N` that has one.
fn parts(study: &Study, out: &Path) -> Result<Parts> {
    let dir = parts_dir(study, out);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(Parts::None);
    };
    let mut groups: BTreeMap<u32, BTreeSet<u32>> = BTreeMap::new();
    for e in entries.flatten() {
        if let Some((i, n)) = part_name(&e.path())
            && i < n
        {
            groups.entry(n).or_default().insert(i);
        }
    }
    if groups.is_empty() {
        return Ok(Parts::None);
    }
    let mut missing_text = Vec::new();
    for (&n, have) in &groups {
        let any = part_path(&dir, *have.iter().next().unwrap_or(&0), n);
        let (meta, _) = part::read_header(&any)?;
        let expected: Vec<u32> = (0..n)
            .filter(|&i| reference_share(i, n, meta.spp, meta.width, meta.height).is_some())
            .collect();
        let missing: Vec<String> = expected
            .iter()
            .filter(|i| !have.contains(i))
            .map(|i| format!("{i}/{n}"))
            .collect();
        if !missing.is_empty() {
            missing_text.push(format!(
                "parts {} of {n} are missing in {}",
                missing.join(", "),
                dir.display()
            ));
            continue;
        }
        let paths: Vec<PathBuf> = expected.iter().map(|&i| part_path(&dir, i, n)).collect();
        let merged = render::merge::merge(&paths)?;
        let render_time_s = paths
            .iter()
            .map(|p| {
                std::fs::read(p.with_extension("json"))
                    .ok()
                    .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                    .and_then(|v| v["render_time_s"].as_f64())
                    .unwrap_or(f64::NAN)
            })
            .sum();
        return Ok(Parts::Complete(Box::new(MergedParts {
            output: merged.state.output(Finish::Complete),
            identity: merged.info.identity,
            count: n,
            render_time_s,
        })));
    }
    Ok(Parts::Incomplete(missing_text.join("; ")))
}

/// Writes merged parts as `cache/reference.exr`, with the header a render
/// writes (hostile round 20 F03: six attributes, so that the file reused as
/// an `exr` reference escaped the depth check, and hid its f32 overflows).
fn write_merged(study: &Study, out: &Path, m: Box<MergedParts>) -> Result<Reference> {
    let scene = scene(study)?;
    let mut meta = crate::app::render_metadata(
        &crate::app::scene_attributes(&scene),
        &m.identity,
        None,
        f64::NAN,
        &m.output,
    );
    meta.render_time_s = m.render_time_s;
    meta.extra.extend([
        ("study_reference_key".into(), study.reference_key()),
        ("study_reference_parts".into(), m.count.to_string()),
    ]);
    std::fs::create_dir_all(out.join("cache")).map_err(io(out))?;
    output::write_exr(&cache_file(out), &m.output.image, &meta)?;
    Ok(m.reference(study))
}

/// What [`render_part`] did.
pub(super) enum PartDone {
    /// Wrote this part file.
    Wrote(PathBuf),
    /// Nothing to do, and why.
    Skipped(&'static str),
    /// Stopped by the interrupt flag after the tiles in flight: its state
    /// was written to `state` (`I-of-N.partial.npz`), which the next run of
    /// the same task continues.
    Interrupted {
        /// The state file written.
        state: PathBuf,
        /// Samples per pixel done in every pixel of the part.
        done: u32,
        /// Samples per pixel of the part.
        of: u32,
    },
}

/// `--reference --shard I/N`: renders task `index` of `count`'s part of the
/// reference, unless the reference is a file, is cached already, the task's
/// share is empty, or its part is there already. A set `interrupt` (the
/// first SIGINT or SIGTERM: a Slurm time limit, `scancel`) stops it after
/// the tiles in flight and writes its state, as a render's checkpoint is
/// written, so no work since the last periodic state write is lost.
pub(super) fn render_part(
    study: &Study,
    out: &Path,
    index: u32,
    count: u32,
    bar: &Bar,
    interrupt: Option<&AtomicBool>,
) -> Result<PartDone> {
    if from_file(study)?.is_some() {
        return Ok(PartDone::Skipped("the reference is an EXR file"));
    }
    if cached(study, out).is_some() {
        return Ok(PartDone::Skipped("cache/reference.exr is there already"));
    }
    let scene = scene(study)?;
    let spp = render::samples_per_pixel(&scene);
    let (w, h) = (scene.settings.width, scene.settings.height);
    let Some((samples, crop)) = reference_share(index, count, spp, w, h) else {
        return Ok(PartDone::Skipped(
            "more tasks than the reference has samples per pixel and rows: this one has none",
        ));
    };
    let dir = parts_dir(study, out);
    let path = part_path(&dir, index, count);
    let identity = Identity::of(&scene);
    if let Ok((meta, _)) = part::read_header(&path)
        && meta.complete
        && meta.samples == [samples.start, samples.end]
        && meta.crop == [crop.x0, crop.y0, crop.x1, crop.y1]
        && identity.differences(&meta.identity, "", "").is_none()
    {
        return Ok(PartDone::Skipped("its part is there already"));
    }
    let job = Job::new(&scene, Some(samples.clone()), Some(crop)).map_err(|m| Error::File {
        file: study.file.clone(),
        message: format!("reference: {m}"),
    })?;
    // The part's state, written every `VOLTRACE_CHECKPOINT_EVERY` seconds
    // (default 600) and continued by the next run of the same task (hostile
    // round 10: a reference-part task stopped by its time limit started over
    // from sample 0, so one longer than its `--time` never finished).
    let state_path = partial_path(&dir, index, count);
    let resumed = match part::read_header(&state_path) {
        Ok((meta, _))
            if meta.samples == [samples.start, samples.end]
                && meta.crop == [crop.x0, crop.y0, crop.x1, crop.y1]
                && identity.differences(&meta.identity, "", "").is_none() =>
        {
            Some(part::read(&state_path)?.state)
        }
        _ => None,
    };
    let mut state = match resumed {
        Some(state) => {
            let (done, _) = state.spp_done();
            bar.message(format!(
                "reference part {index}/{count}, continuing {} ({done} of {} spp)",
                state_path.display(),
                samples.end - samples.start
            ));
            state
        }
        None => {
            bar.message(format!("reference part {index}/{count}"));
            RenderState::new(job, scene.media.len())
        }
    };
    bar.add(state.job.total_samples());
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let info = Info {
        kind: Kind::Part,
        identity,
        scene_file: scene.file.display().to_string(),
        medium_names: scene.medium_names.clone(),
        header: vec![("study_reference_key".into(), study.reference_key())],
        preview_exposure: scene.settings.preview_exposure,
        setup_time_s: scene.setup_time_s,
    };
    {
        let mut write_state = |s: &RenderState| {
            if let Err(e) = part::write(&state_path, s, &info) {
                crate::diag!(
                    "warning: the reference part's state was not written ({e}); rendering on"
                );
            }
            Ok(())
        };
        let mut controls = Controls {
            checkpoint_every_s: Some(checkpoint_every_s()),
            checkpoint: Some(&mut write_state),
            interrupt,
            ..Controls::default()
        };
        let finish = render::pass::run(&scene, &mut state, &mut controls, bar)?;
        if finish == Finish::Interrupted && !state.is_complete() {
            // Unlike the periodic writes, a failure here is an error: the
            // task's work would be lost without a word.
            part::write(&state_path, &state, &info)?;
            let (done, _) = state.spp_done();
            return Ok(PartDone::Interrupted {
                state: state_path.clone(),
                done,
                of: samples.end - samples.start,
            });
        }
    }
    part::write(&path, &state, &info)?;
    if state_path.is_file() {
        let _ = std::fs::remove_file(&state_path);
    }
    let times = serde_json::json!({
        "render_time_s": state.render_time_s,
        "setup_time_s": scene.setup_time_s,
        "threads": rayon::current_num_threads(),
    });
    output::write_atomic(&path.with_extension("json"), times.to_string().as_bytes())?;
    Ok(PartDone::Wrote(path))
}

/// `--reference --merge`: merges a complete set of parts into
/// `cache/reference.exr`. Returns whether it merged (not when the reference
/// is a file or cached already); an error names the missing parts.
pub(super) fn merge_parts(study: &Study, out: &Path) -> Result<bool> {
    if from_file(study)?.is_some() || cached(study, out).is_some() {
        return Ok(false);
    }
    let file = study.file.display();
    let message = match parts(study, out)? {
        Parts::Complete(m) => {
            write_merged(study, out, m)?;
            return Ok(true);
        }
        Parts::Incomplete(missing) => format!(
            "--reference --merge: {missing}; re-run those tasks (`voltrace study {file} \
             --reference --shard I/N`) and merge again"
        ),
        Parts::None => {
            // Interrupted tasks leave their state, not a part (hostile
            // round 20 F08: the message named neither them nor the tasks).
            let dir = parts_dir(study, out);
            let mut partial: Vec<String> = std::fs::read_dir(&dir)
                .into_iter()
                .flatten()
                .flatten()
                .filter_map(|e| e.file_name().into_string().ok())
                .filter(|n| n.ends_with(".partial.npz"))
                .collect();
            partial.sort();
            let interrupted = if partial.is_empty() {
                String::new()
            } else {
                format!(
                    " (only the state of interrupted tasks, {}: re-run those tasks to continue \
                     them)",
                    partial.join(", ")
                )
            };
            format!(
                "--reference --merge: no finished reference parts in {}{interrupted}: run \
                 `voltrace study {file} --reference --shard I/N` for every I first",
                dir.display()
            )
        }
    };
    Err(Error::File {
        file: study.file.clone(),
        message,
    })
}
