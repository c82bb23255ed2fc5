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
use super::desc::BudgetKind;
use super::figures::figures;
use super::measure::{Bar, cache_path, pixels_samples, render_measured, write_cache};
use super::metrics;
use super::pilot::pilot_spps;
use super::plan::{RenderId, io};
use super::reference;
use super::report;
use super::results::{self, Row};
use super::shard;
use crate::error::{Error, Result};
use crate::film::Image;
use crate::output;
use crate::render;
use crate::scene::Scene;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

// Items that lived here before the plan / run / report split, at their old
// paths.
pub use super::figures::Figures;
pub use super::plan::{Stage, Study, estimator_text, inline, params_text};
pub use super::reference::Reference;

/// Options of [`run`].
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output folder (see [`Study::output_dir`]).
    pub out: Option<PathBuf>,
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// No progress bar and no messages.
    pub quiet: bool,
    /// Which part of the study to run (default: all of it).
    pub stage: Stage,
    /// Set (by a signal handler) to stop a reference part after the tiles
    /// in flight and save its state (`--reference --shard I/N`; the other
    /// stages end at the first signal: `app::signals::exit_on_signal`).
    pub interrupt: Option<Arc<AtomicBool>>,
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
    /// A reference part stopped by [`RunOptions::interrupt`] (its state
    /// saved for the next run of the same command).
    pub interrupted: bool,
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
    let stage = opts.stage;
    crate::render::with_threads(opts.threads, || match stage {
        Stage::Reference | Stage::ReferencePart { .. } | Stage::ReferenceMerge => {
            reference_stage(&study, &out, quiet, stage, opts.interrupt.as_deref())
        }
        _ => run_in_pool(&study, &out, quiet, stage),
    })?
}

#[allow(clippy::too_many_lines)]
fn run_in_pool(study: &Study, out: &Path, quiet: bool, stage: Stage) -> Result<StudyRun> {
    let d = &study.desc;
    let bar = Bar::new(quiet);
    let threads = rayon::current_num_threads();
    // Fail fast: every configuration's scene must build before anything renders.
    let mut renders_depth = None;
    for (ci, c) in d.configurations.iter().enumerate() {
        let scene = study.scene(&c.estimators(), &format!("configurations[{ci}]"))?;
        if scene.settings.integrator == crate::integrator::IntegratorKind::RayMarch
            && let Some(w) =
                marcher_depth_warning(*renders_depth.get_or_insert_with(|| depth_of_renders(study)))
        {
            crate::diag!(
                "warning: {}: configurations[{ci}] ({}): {w}",
                study.file.display(),
                c.name
            );
        }
    }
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
    let earlier = shard::load_rows(out)?;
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
    // The label is not part of what is measured (not in the key): the
    // current file's (hostile round 20 F04: a relabelled configuration kept
    // its old label in results.csv and results.json, the new one in the
    // report).
    for r in &mut rows {
        if let Some(c) = d.configurations.iter().find(|c| c.name == r.config) {
            r.label = c.label().to_string();
        }
    }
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

    // What this run renders: whatever is missing, a task's share, or nothing.
    let share: HashSet<RenderId> = match stage {
        Stage::Rows { index, count } => study.share(index, count).into_iter().collect(),
        _ => HashSet::new(),
    };
    let mine = |ci: usize, p: usize, r: u32| match stage {
        Stage::Rows { .. } => share.contains(&RenderId {
            config: ci,
            point: p,
            repeat: r,
        }),
        Stage::Collect => false,
        _ => true,
    };
    let missing: Vec<RenderId> = study
        .renders()
        .into_iter()
        .filter(|x| !done(&rows, &names[x.config], x.point, x.repeat))
        .collect();
    let mut own: Vec<Row> = Vec::new();
    match stage {
        Stage::Rows { index, count } => {
            own = rows
                .iter()
                .filter(|x| {
                    names.iter().position(|n| *n == x.config).is_some_and(|ci| {
                        share.contains(&RenderId {
                            config: ci,
                            point: x.point,
                            repeat: x.repeat,
                        })
                    })
                })
                .cloned()
                .collect();
            if !missing.iter().any(|x| mine(x.config, x.point, x.repeat)) {
                if !quiet {
                    crate::diag!(
                        "study {} task {index}/{count}: nothing to do ({} renders, all finished)",
                        study.title(),
                        share.len()
                    );
                }
                return Ok(StudyRun {
                    out: out.to_path_buf(),
                    rows,
                    measured: 0,
                    skipped,
                    interrupted: false,
                });
            }
        }
        Stage::Collect if !missing.is_empty() => {
            return Err(shard::missing_error(study, out, &missing));
        }
        _ => {}
    }
    let reference = match stage {
        Stage::All => reference::reference(study, out, &bar)?,
        Stage::Rows { .. } => reference::ready(study, out, false)?,
        _ => reference::ready(study, out, true)?,
    };

    // Pre-count the samples of an spp ladder for the bar.
    if kind == BudgetKind::Spp {
        let (w, h) = d
            .render
            .resolution
            .map(|[w, h]| (w as u64, h as u64))
            .unwrap_or((reference.image.width as u64, reference.image.height as u64));
        for (ci, c) in names.iter().enumerate() {
            for (p, spp) in ladder.iter().enumerate() {
                for r in 0..repeats {
                    if !done(&rows, c, p, r) && mine(ci, p, r) {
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
            .any(|(p, r)| !done(&rows, &c.name, p, r) && mine(ci, p, r));
        let stats_missing = !matches!(stage, Stage::Rows { .. })
            && (0..ladder.len()).any(|p| {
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
                let spps = pilot_spps(study, out, ci, &mut scene, &bar, stage == Stage::All)?;
                for (p, s) in spps.iter().enumerate() {
                    for r in 0..repeats {
                        if !done(&rows, &c.name, p, r) && mine(ci, p, r) {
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
                if done(&rows, &c.name, p, r) || !mine(ci, p, r) {
                    continue;
                }
                let seed = d.budget.seed_of(p, r);
                scene.settings.spp = spps[p];
                scene.settings.seed = seed;
                bar.message(format!("{} {}={budget} repeat {r}", c.name, kind.name()));
                let m = render_measured(&scene, &bar);
                // A ray-marched render is deterministic: its variance layer
                // is its sub-pixel spread, not noise.
                let exact = est.integrator.as_deref() == Some("raymarch");
                let met = metrics::metrics(&m.image, &reference.image, eps, exact).map_err(
                    |message| Error::File {
                        file: study.file.clone(),
                        message: format!("{key_path}: {message}"),
                    },
                )?;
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
                    mean_error_se: met.mean_error_se,
                    ref_mean_error_se: met.ref_mean_error_se,
                    ref_bias2_se: met.ref_bias2_se,
                    rel_bias2: met.rel_bias2,
                    rel_bias2_se: met.rel_bias2_se,
                    ref_rel_bias2_se: met.ref_rel_bias2_se,
                    bias2_rounding: met.bias2_rounding,
                    rel_bias2_rounding: met.rel_bias2_rounding,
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
                    point_rel_bias2_repeats: None,
                    point_rel_bias2_repeats_se: None,
                    point_bias2: None,
                    point_bias2_se: None,
                    point_bias_z: None,
                    point_mean_error_z: None,
                    point_rel_bias_z: None,
                    cfg_slope_spp: None,
                    cfg_slope_time: None,
                    cfg_slope_tail: None,
                    cfg_time_to_target_s: None,
                    cfg_time_to_target_how: String::new(),
                    cfg_bias_z: None,
                    cfg_mean_error_z: None,
                    cfg_rel_bias_z: None,
                    cfg_biased: None,
                    key: keys[ci].clone(),
                });
                measured += 1;
                if repeats > 1 || p == image_point {
                    write_cache(&cache_path(out, &c.name, p, r), &m.image, seed, spp)?;
                }
                images[r as usize] = Some(m.image);
                if let Stage::Rows { index, count } = stage {
                    own.extend(rows.last().cloned());
                    shard::save_rows(out, index, count, &own)?;
                    continue;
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
            }
            // Across-repeat statistics once the point is complete.
            let complete = (0..repeats).all(|r| done(&rows, &c.name, p, r));
            let missing = rows
                .iter()
                .any(|x| x.config == c.name && x.point == p && x.point_mean_bias.is_none());
            if complete && missing && !matches!(stage, Stage::Rows { .. }) {
                let imgs = point_images(&mut scene, out, &rows, &c.name, p, repeats, images, &bar)?;
                let refs: Vec<&Image> = imgs.iter().collect();
                let exact = est.integrator.as_deref() == Some("raymarch");
                let s = metrics::repeat_stats(&refs, &reference.image, eps, exact).map_err(
                    |message| Error::File {
                        file: study.file.clone(),
                        message: format!("{key_path}: {message}"),
                    },
                )?;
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
    if let Stage::Rows { index, count } = stage {
        bar.done();
        if !quiet {
            crate::diag!(
                "study {} task {index}/{count}: {measured} renders measured, {} of its {} \
                 found finished; wrote {}",
                study.title(),
                share.len() - measured,
                share.len(),
                shard::rows_file(out, index, count).display()
            );
        }
        return Ok(StudyRun {
            out: out.to_path_buf(),
            rows,
            measured,
            skipped,
            interrupted: false,
        });
    }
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
        crate::diag!(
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
        interrupted: false,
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
    scene: &mut Scene,
    out: &Path,
    rows: &[Row],
    config: &str,
    point: usize,
    repeats: u32,
    mut images: Vec<Option<Image>>,
    bar: &Bar,
) -> Result<Vec<Image>> {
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

/// The reference stages: `--reference` (in one piece), `--reference
/// --shard I/N` (a part), `--reference --merge`. The first and the last
/// also measure a time ladder's pilots.
fn reference_stage(
    study: &Study,
    out: &Path,
    quiet: bool,
    stage: Stage,
    interrupt: Option<&AtomicBool>,
) -> Result<StudyRun> {
    let bar = Bar::new(quiet);
    let mut measured = 0;
    let mut interrupted = false;
    let what = match stage {
        Stage::ReferencePart { index, count } => {
            match reference::render_part(study, out, index, count, &bar, interrupt)? {
                reference::PartDone::Wrote(p) => {
                    measured = 1;
                    format!("wrote the reference part {}", p.display())
                }
                reference::PartDone::Skipped(why) => {
                    format!("reference part {index}/{count}: nothing to do ({why})")
                }
                reference::PartDone::Interrupted { state, done, of } => {
                    interrupted = true;
                    format!(
                        "reference part {index}/{count} interrupted after {done} of {of} samples \
                         per pixel; its state is in {} and the same command continues it",
                        state.display()
                    )
                }
            }
        }
        Stage::ReferenceMerge => {
            if reference::merge_parts(study, out)? {
                measured = 1;
                "merged the reference parts into cache/reference.exr".to_string()
            } else {
                "the reference needs no merge (a file, or merged already)".to_string()
            }
        }
        _ => {
            let r = reference::reference(study, out, &bar)?;
            format!("the reference is {}", r.description)
        }
    };
    let mut pilots = 0;
    if !matches!(stage, Stage::ReferencePart { .. })
        && study.desc.budget.ladder().0 == BudgetKind::Time
    {
        for (ci, c) in study.desc.configurations.iter().enumerate() {
            let mut scene = study.scene(&c.estimators(), &format!("configurations[{ci}]"))?;
            pilot_spps(study, out, ci, &mut scene, &bar, true)?;
            pilots += 1;
        }
    }
    bar.done();
    if !quiet {
        let p = if pilots > 0 {
            format!("; pilots of {pilots} configurations in pilots.json")
        } else {
            String::new()
        };
        crate::diag!("study {}: {what}{p}", study.title());
    }
    Ok(StudyRun {
        out: out.to_path_buf(),
        rows: Vec::new(),
        measured,
        skipped: 0,
        interrupted,
    })
}

/// The depth the study's renders take (`None`: unlimited): a `volpath`
/// build's, since a ray-marched scene's settings say depth 1 whatever the
/// file gives (hostile round 19 F02). `Some(1)` if that build fails (its
/// error is the configurations' to report).
fn depth_of_renders(study: &Study) -> Option<u32> {
    let volpath = crate::study::desc::EstimatorDesc {
        integrator: Some("volpath".to_string()),
        ..Default::default()
    };
    study
        .scene(&volpath, "render")
        .map_or(Some(1), |s| s.settings.max_depth)
}

/// A warning for a ray-marched configuration of a study whose renders take
/// `depth` bounces (`None`: unlimited) where that is not one: the marcher
/// computes single scattering whatever the depth, so against a reference of
/// more bounces it reads biased by the multiple scattering it leaves out
/// (hostile round 18 F03: bias z 21 in a fog-box study, with nothing to say
/// why).
fn marcher_depth_warning(depth: Option<u32>) -> Option<String> {
    (depth != Some(1)).then(|| {
        format!(
            "the ray marcher computes single scattering, but the study's renders take max_depth \
             {}: against its reference this configuration reads biased by the multiple \
             scattering it leaves out (set render.single_scattering = true to compare \
             single scattering)",
            depth.map_or("unlimited".to_string(), |d| d.to_string())
        )
    })
}

#[cfg(test)]
mod tests {
    use super::{depth_of_renders, marcher_depth_warning};
    use crate::study::plan::Study;
    use std::path::Path;

    /// A marcher configuration is warned about unless the study's renders
    /// are single scattering (round 18 F03), with the depth from the scene
    /// file, not from the marcher's own settings (depth 1 whatever the file
    /// says since round 19 F02).
    #[test]
    fn a_marcher_configuration_beyond_single_scattering_is_warned_about() {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/study-unit-tests/marcher-depth");
        std::fs::create_dir_all(&d).unwrap();
        let study = |depth: &str, study_render: &str| {
            std::fs::write(
                d.join("s.toml"),
                format!(
                    "[render]\nwidth = 4\nheight = 4\n{depth}\n[camera]\n\
                     from = [0.0, 0.0, 3.0]\nat = [0.0, 0.0, 0.0]\n[materials.lamp]\n\
                     type = \"emissive\"\nradiance = 1.0\n[[meshes]]\nshape = {{ type = \
                     \"quad\", corner = [-1.0, -1.0, 0.0], u = [2.0, 0.0, 0.0], \
                     v = [0.0, 2.0, 0.0] }}\nmaterial = \"lamp\"\n"
                ),
            )
            .unwrap();
            let f = d.join("study.toml");
            std::fs::write(
                &f,
                format!(
                    "title = \"t\"\nscene = \"s.toml\"\n{study_render}\n[reference]\n\
                     type = \"raymarch\"\nstep = 0.1\n[budget]\nspp = [2]\nrepeats = 1\n\
                     [[configurations]]\nname = \"m\"\nintegrator = \"raymarch\"\n"
                ),
            )
            .unwrap();
            let s = Study::load(&f).unwrap();
            let marched = s
                .scene(&s.desc.configurations[0].estimators(), "configurations[0]")
                .unwrap();
            assert_eq!(marched.settings.max_depth, Some(1));
            depth_of_renders(&s)
        };
        assert_eq!(study("max_depth = \"unlimited\"", ""), None);
        assert_eq!(study("max_depth = 5", ""), Some(5));
        assert_eq!(study("", ""), Some(crate::scene::build::DEFAULT_MAX_DEPTH));
        assert_eq!(study("max_depth = 1", ""), Some(1));
        assert_eq!(
            study("max_depth = 5", "[render]\nsingle_scattering = true"),
            Some(1)
        );
        let w = marcher_depth_warning(None);
        assert!(w.is_some_and(|w| w.contains("max_depth unlimited")));
        assert!(marcher_depth_warning(Some(1)).is_none());
    }
}
