//! The commands behind the `voltrace` binary: the binary parses arguments
//! and calls these. Scheduler glue ([`shard`]) and signal handling
//! ([`signals`]) live here, at the edge, never inside the render loop.

pub mod shard;
pub mod signals;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::error::{Error, Result};
use crate::film::Rect;
use crate::output::{self, OutputKind, OutputPlan, RenderMetadata, attributes};
use crate::progress::{BarProgress, JsonProgress, ProgressMode};
use crate::render::identity::Identity;
use crate::render::part::{self, Info, Kind};
use crate::render::{self, Controls, Finish, Job, NoProgress, PassSize, Progress, RenderState};
use crate::scene::{self, Overrides, Scene};
use crate::study::Stage;
use shard::ShardSpec;

pub use crate::render::with_threads;

/// Options of `voltrace render`.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    /// The scene file; `None` renders the built-in default scene.
    pub scene: Option<PathBuf>,
    /// Values that override the scene file.
    pub overrides: Overrides,
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// Output path; its extension chooses the format ([`OutputPlan`]).
    /// Default: the scene's file stem in the current folder
    /// (`voltrace.exr` for the default scene; a `.npz` part name for a
    /// sample range or shard).
    pub out: Option<PathBuf>,
    /// Render one pixel and print its estimate instead of an image.
    pub pixel: Option<(u32, u32)>,
    /// No progress and no summary.
    pub quiet: bool,
    /// How progress is reported (ignored when `quiet`).
    pub progress: ProgressMode,
    /// Stop at the end of the pass that reaches this many seconds
    /// (overrides `render.time_limit`; infinity: none, switching the
    /// scene's off).
    pub time_limit_s: Option<f64>,
    /// Samples per pixel per pass; `None`: [`PassSize::Whole`] when the
    /// render writes an image without a checkpoint or time limit (tile by
    /// tile, no film: [`render::stream`]), else [`PassSize::Auto`].
    pub pass_size: Option<PassSize>,
    /// Checkpoint file (written on SIGINT/SIGTERM, every
    /// `checkpoint_every_s`, and at the end).
    pub checkpoint: Option<PathBuf>,
    /// Seconds between periodic checkpoints.
    pub checkpoint_every_s: Option<f64>,
    /// Continue the render saved in this checkpoint (implies `checkpoint`
    /// = the same file unless given).
    pub resume: Option<PathBuf>,
    /// Only these sample indices (`--samples A..B`): writes a part file.
    pub samples: Option<Range<u32>>,
    /// Only this window of the image.
    pub crop: Option<Rect>,
    /// This task's share of the sample range (`--shard`).
    pub shard: Option<ShardSpec>,
    /// Leave wall-clock times out of the EXR header (byte-comparable files).
    pub no_timings: bool,
    /// Install SIGINT/SIGTERM handlers (the binary does; library callers
    /// keep the default behaviour).
    pub handle_signals: bool,
}

/// How `voltrace render` ended (the binary turns it into the exit status).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RenderStatus {
    /// Finished (all samples, or an image's time limit): exit 0.
    Done,
    /// Stopped by a signal after writing the checkpoint and the image so
    /// far: exit 128 + signal.
    Interrupted(i32),
    /// A part file stopped by the time limit before the end of its range:
    /// written, resumable, but not yet mergeable, so not a success (a Slurm
    /// `afterok` merge must not start): exit [`EXIT_UNFINISHED`].
    Unfinished,
}

/// Exit status of a part stopped by its time limit ([`RenderStatus::Unfinished`]):
/// 75, `EX_TEMPFAIL` of BSD's sysexits ("try again later").
pub const EXIT_UNFINISHED: u8 = 75;

/// Loads the scene named by `path`, or the built-in default scene, and
/// prints its warnings on stderr (one `warning:` line each).
pub fn load_scene(path: Option<&Path>, overrides: &Overrides) -> Result<Scene> {
    let scene = match path {
        Some(p) => scene::build::load(p, overrides),
        None => scene::build::from_str(
            scene::default::DEFAULT_SCENE,
            Path::new("."),
            Path::new("<default scene>"),
            overrides,
        ),
    }?;
    for w in &scene.warnings {
        crate::diag!("warning: {}: {w}", scene.file.display());
    }
    Ok(scene)
}

/// EXR header pairs that describe the scene and its settings (the same for
/// every part of a render; stored in part files for `voltrace merge`).
///
/// The media estimators are named only for `volpath`, the one integrator
/// that uses them (hostile round 19: a ray-marched EXR said
/// `voltrace.transmittance = ratio`, which it never used).
pub fn scene_attributes(scene: &Scene) -> Vec<(String, String)> {
    let s = &scene.settings;
    let mut pairs = vec![
        ("scene".into(), scene.file.display().to_string()),
        ("integrator".into(), s.integrator.name().into()),
    ];
    if s.integrator == crate::integrator::IntegratorKind::VolPath {
        pairs.push(("free_flight".into(), s.free_flight.name().into()));
        pairs.push(("transmittance".into(), s.transmittance.name().into()));
    }
    pairs.push((
        "max_depth".into(),
        s.max_depth.map_or("unlimited".into(), |d| d.to_string()),
    ));
    pairs
}

/// The identity's settings lines on one line for the header, without the
/// three it clears (`spp`, `seed` and `time_limit_s`, which have their own
/// attributes).
fn settings_line(lines: &[String]) -> String {
    let cleared = ["spp: 0,", "seed: 0,", "time_limit_s: None,"];
    lines
        .iter()
        .map(|l| l.trim())
        .filter(|l| !cleared.contains(l))
        .collect::<Vec<_>>()
        .join(" ")
        .replace("( ", "(")
        .replace(", )", ")")
        .replace(", }", " }")
}

/// The key of a `voltrace.<key>` attribute name.
fn key(attribute: &str) -> String {
    attribute
        .strip_prefix(attributes::PREFIX)
        .unwrap_or(attribute)
        .to_string()
}

/// The EXR metadata of a render's output: the scene's pairs, then what the
/// render reached (sample counts, status, window, overflow, identity). Used
/// alike for a direct render and a merged one, so that both write the same
/// header.
pub fn render_metadata(
    scene_pairs: &[(String, String)],
    identity: &Identity,
    time_limit_s: Option<f64>,
    setup_time_s: f64,
    out: &render::RenderOutput,
) -> RenderMetadata {
    let job = &out.job;
    let mut extra = scene_pairs.to_vec();
    let mut pairs = vec![
        (attributes::SPP_REACHED, out.spp_done.0.to_string()),
        (attributes::SPP_REACHED_MAX, out.spp_done.1.to_string()),
        (attributes::STATUS, out.finish.name().to_string()),
        (
            attributes::TIME_LIMIT,
            time_limit_s.map_or("none".into(), |t| t.to_string()),
        ),
        (
            attributes::SAMPLE_RANGE,
            format!("{}..{}", job.samples.start, job.samples.end),
        ),
        (attributes::CROP, job.crop.to_string()),
        (
            attributes::IMAGE_SIZE,
            format!("{},{}", job.width, job.height),
        ),
        (attributes::NONFINITE_SAMPLES, out.nonfinite.to_string()),
        (attributes::F32_OVERFLOW, out.overflow_pixels.to_string()),
        (attributes::SCENE_HASH, identity.scene_hash.clone()),
        (attributes::BUILD, identity.build.clone()),
        (attributes::SETTINGS, settings_line(&identity.settings)),
        (attributes::SETTINGS_HASH, identity.settings_hash.clone()),
    ];
    if let Some(e) = &out.raymarch_error {
        pairs.push((attributes::RAYMARCH_ERROR, e.header_value()));
    }
    extra.extend(pairs.into_iter().map(|(k, v)| (key(k), v)));
    RenderMetadata {
        seed: identity.seed,
        spp: job.spp,
        render_time_s: out.render_time_s,
        setup_time_s,
        version: env!("CARGO_PKG_VERSION").to_string(),
        extra,
    }
}

/// Metadata written into the EXR header of a render of `scene`.
pub fn metadata(scene: &Scene, out: &render::RenderOutput) -> RenderMetadata {
    render_metadata(
        &scene_attributes(scene),
        &Identity::of(scene),
        scene.settings.time_limit_s,
        scene.setup_time_s,
        out,
    )
}

fn usage(m: impl Into<String>) -> Error {
    Error::Usage(m.into())
}

/// `voltrace render --pixel X,Y`.
fn pixel_command(scene: &Scene, x: u32, y: u32) -> Result<()> {
    let s = &scene.settings;
    if x >= s.width || y >= s.height {
        return Err(usage(format!(
            "--pixel {x},{y}: outside the {}x{} image",
            s.width, s.height
        )));
    }
    Job::full(scene).map_err(usage)?;
    let (px, counters) = render::render_pixel(scene, x, y);
    let m = px.mean();
    let v = px.variance_of_mean();
    // The ray marcher's "samples" are a fixed grid of sub-pixel rays: their
    // spread over the pixel, not a Monte Carlo standard error.
    let spread = if s.integrator == crate::integrator::IntegratorKind::RayMarch {
        "subpixel spread of the mean"
    } else {
        "stderr"
    };
    crate::out!(
        "pixel ({x}, {y}): {} samples, mean = [{:.6e}, {:.6e}, {:.6e}], {spread} = [{:.3e}, {:.3e}, {:.3e}], non-finite = {}, rays/path = {:.2}",
        px.count(),
        m.x,
        m.y,
        m.z,
        v.x.sqrt(),
        v.y.sqrt(),
        v.z.sqrt(),
        px.nonfinite(),
        counters.rays as f64 / counters.paths.max(1) as f64
    )?;
    for w in render::counter_warnings(&counters) {
        crate::diag!("{w}");
    }
    Ok(())
}

fn stem(opts: &RenderOptions) -> String {
    opts.scene
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "voltrace".into())
}

/// Checks the combination of flags before anything is loaded.
fn check_flags(opts: &RenderOptions) -> Result<()> {
    if opts.pixel.is_some() && (opts.out.is_some() || opts.crop.is_some()) {
        return Err(usage(
            "--pixel prints one pixel's estimate and writes no file: do not give --out or --crop",
        ));
    }
    if opts.pixel.is_some()
        && (opts.time_limit_s.is_some()
            || opts.checkpoint.is_some()
            || opts.resume.is_some()
            || opts.samples.is_some()
            || opts.shard.is_some()
            || opts.checkpoint_every_s.is_some()
            || opts.pass_size.is_some())
    {
        return Err(usage(
            "--pixel takes all the samples of one pixel at once: --time-limit, --checkpoint, \
             --checkpoint-every, --resume, --samples, --shard and --samples-per-pass do not \
             apply to it",
        ));
    }
    if opts.pixel.is_some() && opts.progress == ProgressMode::Json {
        // Round 15 F06: --pixel reports no progress, and said nothing.
        return Err(usage(
            "--pixel prints one pixel's estimate and reports no progress: --progress json does \
             not apply to it",
        ));
    }
    if opts.pixel.is_some() && opts.no_timings {
        return Err(usage(
            "--pixel prints one pixel's estimate and writes no file: --no-timings (of the EXR \
             header) does not apply to it",
        ));
    }
    if opts.resume.is_some()
        && !resume_is_auto(opts)
        && (opts.samples.is_some() || opts.crop.is_some() || opts.shard.is_some())
    {
        return Err(usage(
            "--resume: the sample range and the crop come from the checkpoint; \
             do not give --samples, --crop or --shard",
        ));
    }
    if opts.samples.is_some() && opts.shard.is_some() {
        return Err(usage("give either --samples or --shard, not both"));
    }
    // `--time-limit none` (infinity) switches a scene's limit off.
    for (flag, v, off) in [
        ("--time-limit", opts.time_limit_s, f64::INFINITY),
        ("--checkpoint-every", opts.checkpoint_every_s, f64::NAN),
    ] {
        if let Some(t) = v
            && !(t.is_finite() && t > 0.0)
            && t != off
        {
            return Err(usage(format!("{flag} {t}: must be > 0 seconds")));
        }
    }
    if opts.pass_size == Some(PassSize::Fixed(0)) {
        return Err(usage("--samples-per-pass 0: must be >= 1 (or auto)"));
    }
    if let Some(c) = &opts.checkpoint {
        let npz = c
            .extension()
            .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("npz"));
        if !npz {
            return Err(usage(format!(
                "--checkpoint {}: a checkpoint is a part file: give it the extension .npz",
                c.display()
            )));
        }
    }
    Ok(())
}

/// Whether two paths name the same file, however spelled (`./o.npz`,
/// `$PWD/o.npz`, `sub/../o.npz`): their folders compared canonically, then
/// the names (the files need not exist; hostile round 8: a checkpoint at
/// `./o.npz` beside `--out o.npz` was overwritten by the output).
fn same_file_path(a: &Path, b: &Path) -> bool {
    let canonical = |p: &Path| {
        let dir = output::parent_dir(p);
        let dir = std::fs::canonicalize(&dir).unwrap_or(dir);
        p.file_name().map(|n| dir.join(n))
    };
    a == b || (canonical(a).is_some() && canonical(a) == canonical(b))
}

/// Refuses a `--checkpoint` path that a fresh run would overwrite at a
/// loss: a file that is not a voltrace part or checkpoint (the scene file, a
/// mesh, an image), or a checkpoint of unfinished work, which `--resume`
/// continues (hostile round 8: both were overwritten without a word). A
/// finished checkpoint may be replaced. `resume` is the file this run
/// resumes from, which it may write back to.
fn check_checkpoint_target(c: &Path, resume: Option<&Path>) -> Result<()> {
    check_npz_target(c, resume, "--checkpoint", Kind::Checkpoint)
}

/// The guard of [`check_checkpoint_target`] for a file `flag` writes of
/// `kind`: refuses a file that is not a voltrace part or checkpoint, one of
/// the other kind (a finished part is someone's output, not a checkpoint to
/// replace; hostile round 9), and unfinished work of either kind (a
/// time-limited part re-run from the start lost 1141 of its spp; round 9).
fn check_npz_target(c: &Path, resume: Option<&Path>, flag: &str, kind: Kind) -> Result<()> {
    if resume.is_some_and(|r| same_file_path(r, c)) || !c.exists() {
        return Ok(());
    }
    let refuse = |why: String| {
        Err(Error::File {
            file: c.to_path_buf(),
            message: format!("{flag}: {why}"),
        })
    };
    match part::read_header(c) {
        Err(_) => refuse(
            "the file exists and is not a voltrace checkpoint or part file: refusing to \
             overwrite it (name another file)"
                .into(),
        ),
        Ok((meta, _)) if !meta.complete => refuse(format!(
            "holds an unfinished render ({} of {} samples per pixel done): continue it with \
             --resume {} (and its render's other flags), or delete the file to start over",
            meta.spp_done[0],
            meta.samples[1] - meta.samples[0],
            c.display()
        )),
        Ok((meta, _)) if meta.kind != kind => refuse(format!(
            "the file is a finished {}, not a {}: refusing to overwrite it (name another file)",
            kind_name(meta.kind),
            kind_name(kind)
        )),
        Ok(_) => Ok(()),
    }
}

fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::Part => "part file",
        Kind::Checkpoint => "checkpoint",
    }
}

/// Whether `path`, an output's `NAME.partial.*` leftover, is an interrupted
/// attempt at this same render (the same scene, settings, seed and build,
/// sample range and window): only those are superseded by its finished
/// output and removed (hostile round 9: an unrelated render's resumable
/// `p.partial.npz` was deleted), and only one holding no more samples per
/// pixel than the output just written, `done`: its samples are then a prefix
/// of the output's, nothing is lost (hostile round 14a F5: a render whose
/// own `--out` was `o.partial.exr`, 804 samples per pixel by its time
/// limit, was deleted by a 45-sample render of the same scene to `o.exr`).
/// A preview PNG goes with its EXR.
fn is_partial_of(path: &Path, identity: &Identity, job: &Job, done: u32) -> bool {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("npz") => part::read_header(path).is_ok_and(|(m, _)| {
            m.spp_done[0] <= done
                && m.identity == *identity
                && m.samples == [job.samples.start, job.samples.end]
                && m.crop == [job.crop.x0, job.crop.y0, job.crop.x1, job.crop.y1]
        }),
        Some("exr") => output::read_exr(path).is_ok_and(|(_, attrs)| {
            let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
            get(attributes::SPP_REACHED)
                .and_then(|v| v.parse::<u32>().ok())
                .is_some_and(|n| n <= done)
                && get(attributes::SCENE_HASH) == Some(identity.scene_hash.as_str())
                && get(attributes::SETTINGS_HASH) == Some(identity.settings_hash.as_str())
                && get(attributes::BUILD) == Some(identity.build.as_str())
                && get(attributes::SEED) == Some(identity.seed.to_string().as_str())
                && get(attributes::SAMPLE_RANGE)
                    == Some(format!("{}..{}", job.samples.start, job.samples.end).as_str())
                && get(attributes::CROP) == Some(job.crop.to_string().as_str())
        }),
        _ => false,
    }
}

/// Where a render starts.
enum Start {
    /// A fresh job (its film, if any, is made once the way of rendering is
    /// chosen).
    Fresh(Job),
    /// The checkpoint being resumed.
    Resumed(Box<RenderState>),
}

impl Start {
    fn job(&self) -> &Job {
        match self {
            Start::Fresh(job) => job,
            Start::Resumed(state) => &state.job,
        }
    }
}

/// Whether `--resume auto` was given ([`auto_resume`]). A file named
/// `auto` is `--resume ./auto` (a checkpoint voltrace writes is always a
/// `.npz`).
fn resume_is_auto(opts: &RenderOptions) -> bool {
    opts.resume.as_deref() == Some(Path::new("auto"))
}

/// `--resume auto`: the file this run continues, if there is one. The
/// candidates are `--checkpoint`'s file and, for a part output `P`, `P`
/// itself (a part stopped by a time limit) and `P.partial.npz` (an
/// interrupted attempt's state, also written every `--checkpoint-every`).
/// Each that exists must be this render (identity, sample range, window;
/// a whole-range checkpoint may have another spp, which `--resume`
/// extends or refuses): anything else is an error naming the file, never
/// silently replaced (hostile round 10: the shipped Slurm array script
/// re-ran an interrupted or timed-out task from sample 0, and an
/// environment without `SHARDS` replaced a finished part with the whole
/// render). Of several, the one with the most samples is continued; none
/// means a fresh start.
fn auto_resume(
    plan: &OutputPlan,
    checkpoint: Option<&Path>,
    identity: &Identity,
    job: &Job,
) -> Result<Option<(PathBuf, bool)>> {
    let mut candidates: Vec<PathBuf> = checkpoint.map(Path::to_path_buf).into_iter().collect();
    if plan.kind == OutputKind::Part {
        candidates.push(plan.path.clone());
        candidates.push(plan.partial().path);
    }
    if candidates.is_empty() {
        return Err(usage(
            "--resume auto continues this render's checkpoint (--checkpoint PATH) or part file \
             (a .npz output): this render has neither",
        ));
    }
    let mut best: Option<(PathBuf, bool, u64)> = None;
    for c in candidates {
        if !c.is_file() || best.as_ref().is_some_and(|(b, ..)| same_file_path(b, &c)) {
            continue;
        }
        let refuse = |why: String| Error::File {
            file: c.clone(),
            message: format!("--resume auto: {why}; delete the file to start over"),
        };
        let (meta, tile_done) = part::read_header(&c).map_err(|_| {
            refuse("the file exists and is not a voltrace checkpoint or part file".into())
        })?;
        if let Some(d) = identity.differences(&meta.identity, "this run", "the file") {
            return Err(refuse(format!("cannot continue it: {d}")));
        }
        let whole = |s: [u32; 2], spp: u32| s == [0, spp];
        let crop = [job.crop.x0, job.crop.y0, job.crop.x1, job.crop.y1];
        // The same samples of the same spp; only a whole-range render may
        // change its spp (`--resume` extends it or refuses). Round 11: a
        // 256-spp part was taken for `--spp 512 --samples 0..256` and
        // extended to 0..512, and a finished one called "nothing to do".
        let same_range = (meta.samples == [job.samples.start, job.samples.end]
            && meta.spp == job.spp)
            || (whole(meta.samples, meta.spp)
                && whole([job.samples.start, job.samples.end], job.spp));
        if !same_range || meta.crop != crop || (meta.width, meta.height) != (job.width, job.height)
        {
            return Err(refuse(format!(
                "cannot continue it: it holds sample indices {}..{} of window {} of a {}x{} \
                 {}-spp render, and this run renders {}..{} of window {} of {}x{} at {} spp",
                meta.samples[0],
                meta.samples[1],
                Rect {
                    x0: meta.crop[0],
                    y0: meta.crop[1],
                    x1: meta.crop[2],
                    y1: meta.crop[3]
                },
                meta.width,
                meta.height,
                meta.spp,
                job.samples.start,
                job.samples.end,
                job.crop,
                job.width,
                job.height,
                job.spp
            )));
        }
        let done: u64 = tile_done.iter().map(|&n| u64::from(n)).sum();
        let better = best
            .as_ref()
            .is_none_or(|&(_, complete, d)| (meta.complete, done) > (complete, d));
        if better {
            best = Some((c, meta.complete, done));
        }
    }
    Ok(best.map(|(c, complete, _)| (c, complete)))
}

/// The state to start from: a fresh job, or the checkpoint being resumed
/// (checked against this scene and build).
fn initial_state(
    resume: Option<&Path>,
    opts: &RenderOptions,
    scene: &Scene,
    identity: &Identity,
) -> Result<Start> {
    let Some(ckpt) = resume else {
        let samples = match opts.shard {
            Some(spec) => {
                let (i, n) = spec.resolve(&|k| std::env::var(k).ok()).map_err(usage)?;
                Some(
                    render::job::shard_range(i, n, render::samples_per_pixel(scene))
                        .map_err(|m| usage(format!("--shard: {m}")))?,
                )
            }
            None => opts.samples.clone(),
        };
        let job = Job::new(scene, samples, opts.crop).map_err(usage)?;
        return Ok(Start::Fresh(job));
    };
    let ckpt = &ckpt.to_path_buf();
    let (meta, _) = part::read_header(ckpt)?;
    if let Some(d) = identity.differences(&meta.identity, "this run", "the checkpoint") {
        return Err(Error::File {
            file: ckpt.clone(),
            message: format!(
                "cannot resume: {d} (the checkpoint was made from {})",
                meta.scene_file
            ),
        });
    }
    let mut state = part::read(ckpt)?.state;
    let spp = render::samples_per_pixel(scene);
    let job = &state.job;
    if spp != job.spp {
        let (_, max) = state.spp_done();
        if job.samples.start != 0 || job.samples.end != job.spp {
            return Err(Error::File {
                file: ckpt.clone(),
                message: format!(
                    "cannot resume: the checkpoint holds sample indices {}..{} of a {}-spp \
                     render, and this run asks for {spp} spp",
                    job.samples.start, job.samples.end, job.spp
                ),
            });
        }
        if spp < max {
            return Err(Error::File {
                file: ckpt.clone(),
                message: format!(
                    "cannot resume: the checkpoint already has {max} samples per pixel, more \
                     than the {spp} asked for"
                ),
            });
        }
        state.job =
            Job::with_size(job.width, job.height, spp, None, Some(job.crop)).map_err(usage)?;
        // A companion covers the old range only.
        state.companion = None;
    }
    Ok(Start::Resumed(Box::new(state)))
}

/// The ray marcher with a time limit is refused, naming where the limit
/// came from (`--time-limit` or the scene's `render.time_limit`): its
/// samples are the cells of the sub-pixel grid, and a limit that stopped
/// the pass loop part-way through the grid wrote an image of the cells done
/// so far without saying so (hostile round 14c F14). A deterministic render
/// has no use for a time limit: its cost is fixed by its settings.
fn refuse_marcher_time_limit(scene: &Scene, opts: &RenderOptions) -> Result<()> {
    let Some(t) = scene.settings.time_limit_s else {
        return Ok(());
    };
    if scene.settings.integrator != crate::integrator::IntegratorKind::RayMarch {
        return Ok(());
    }
    let why = "does not apply to the ray marcher (integrator = \"raymarch\"): its image is \
               complete only with every cell of its sub-pixel grid, so a time limit could \
               only stop it with a partial grid; render it without one";
    if opts.time_limit_s.is_some() {
        Err(usage(format!("--time-limit {t}: {why}")))
    } else {
        Err(Error::File {
            file: scene.file.clone(),
            message: format!("render.time_limit = {t}: {why} (--time-limit none switches it off)"),
        })
    }
}

/// `voltrace render`: renders (or resumes) a job and writes its output.
pub fn render_command(opts: &RenderOptions) -> Result<RenderStatus> {
    check_flags(opts)?;
    if let Some(out) = &opts.out {
        // Fail on a bad --out before loading anything.
        let plan = OutputPlan::new(out)?;
        for f in plan.files() {
            output::check_output_dir(&f, "--out")?;
        }
    }
    let mut scene = load_scene(opts.scene.as_deref(), &opts.overrides)?;
    // Before --pixel's branch: it ignored --spp with the marcher silently
    // (hostile round 15 F06).
    if let (Some(asked), true) = (
        opts.overrides.spp,
        scene.settings.integrator == crate::integrator::IntegratorKind::RayMarch,
    ) {
        let n = scene.settings.raymarch.subpixels;
        crate::diag!(
            "warning: --spp {asked} does not apply to the ray marcher: its samples are the \
             {n} x {n} sub-pixel grid (raymarch.subpixels = {n}), {} per pixel",
            n * n
        );
    }
    if let Some((x, y)) = opts.pixel {
        if let Some(t) = scene.settings.time_limit_s {
            crate::diag!(
                "warning: {}: render.time_limit = {t}: does not apply to --pixel, which takes \
                 all the samples of its pixel",
                scene.file.display()
            );
        }
        return pixel_command(&scene, x, y).map(|()| RenderStatus::Done);
    }
    if let Some(t) = opts.time_limit_s {
        scene.settings.time_limit_s = t.is_finite().then_some(t);
    }
    refuse_marcher_time_limit(&scene, opts)?;
    let identity = Identity::of(&scene);
    let auto = resume_is_auto(opts);
    let mut resume = opts.resume.clone().filter(|_| !auto);
    let mut start = initial_state(resume.as_deref(), opts, &scene, &identity)?;
    let job = start.job().clone();
    let plan = OutputPlan::new(&opts.out.clone().unwrap_or_else(|| {
        if job.samples == (0..job.spp) {
            PathBuf::from(format!("{}.exr", stem(opts)))
        } else {
            part::default_name(&stem(opts), &job)
        }
    }))?;
    if job.samples != (0..job.spp) && plan.kind != OutputKind::Part {
        return Err(usage(format!(
            "{}: a sample range ({}..{}) is a part of a render, not an image: write it as .npz \
             and combine the parts with `voltrace merge`",
            plan.path.display(),
            job.samples.start,
            job.samples.end
        )));
    }
    if auto
        && let Some((c, complete)) =
            auto_resume(&plan, opts.checkpoint.as_deref(), &identity, &job)?
    {
        if complete && plan.kind == OutputKind::Part && same_file_path(&c, &plan.path) {
            // A finished part of this render: a re-submitted array's
            // finished tasks end here, at no cost.
            let all = job.samples.end - job.samples.start;
            remove_superseded_partials(&plan, &identity, &job, all, opts.quiet);
            if !opts.quiet {
                crate::diag!(
                    "{}: already holds this render's samples {}..{}: nothing to do",
                    c.display(),
                    job.samples.start,
                    job.samples.end
                );
            }
            return Ok(RenderStatus::Done);
        }
        if !opts.quiet {
            crate::diag!("--resume auto: continuing {}", c.display());
        }
        start = initial_state(Some(&c), opts, &scene, &identity)?;
        resume = Some(c);
    }
    let job = start.job().clone();
    let checkpoint = opts.checkpoint.clone().or(resume.clone());
    for f in plan.files().iter().chain(&plan.partial().files()) {
        output::check_output_dir(f, "--out")?;
    }
    // Under `--resume auto` every existing candidate was checked to be this
    // render, and the one with the most samples is continued: the others
    // may be replaced.
    if plan.kind == OutputKind::Part && !auto {
        check_npz_target(&plan.path, resume.as_deref(), "--out", Kind::Part)?;
    }
    // A part resumed in place (`--resume P --out P`, P a part file) is the
    // one case where the checkpoint and the output may be one file: the
    // part written last is itself resumable. So may an interrupted part's
    // leftover, resumed into its proper name (`--resume P.partial.npz --out
    // P.npz`; round 9).
    let in_place = checkpoint.as_ref().is_some_and(|c| {
        plan.kind == OutputKind::Part
            && resume.as_deref() == Some(c.as_path())
            && (same_file_path(&plan.path, c) || same_file_path(&plan.partial().path, c))
    });
    if let Some(c) = &checkpoint {
        output::check_output_dir(c, "--checkpoint")?;
        if !auto {
            check_checkpoint_target(c, resume.as_deref())?;
        }
        let same = |f: &PathBuf| same_file_path(f, c);
        if !in_place && (plan.files().iter().any(same) || plan.partial().files().iter().any(same)) {
            return Err(usage(format!(
                "--checkpoint {}: the same file as the output",
                c.display()
            )));
        }
    }
    // A part's state between passes goes to its NAME.partial.npz, the file
    // an interrupted run writes and `--resume auto` continues: every
    // `--checkpoint-every` seconds (a SIGKILL, a node failure, then loses
    // at most that much), with no separate final checkpoint (the part is
    // itself resumable; hostile round 10). Other renders checkpoint to
    // `--checkpoint` (or the file resumed).
    let part_state = plan.kind == OutputKind::Part && (checkpoint.is_none() || in_place);
    if opts.checkpoint_every_s.is_some() && checkpoint.is_none() && !part_state {
        return Err(usage(
            "--checkpoint-every needs --checkpoint PATH (or a .npz part output, whose state \
             goes to NAME.partial.npz)",
        ));
    }
    let info = |kind| Info {
        kind,
        identity: identity.clone(),
        scene_file: scene.file.display().to_string(),
        medium_names: scene.medium_names.clone(),
        header: scene_attributes(&scene),
        preview_exposure: scene.settings.preview_exposure,
        setup_time_s: scene.setup_time_s,
    };
    let checkpoint_info = info(Kind::Checkpoint);
    let part_info = info(Kind::Part);
    let (state_file, state_info) = if part_state {
        (Some(plan.partial().path), &part_info)
    } else {
        (checkpoint.clone(), &checkpoint_info)
    };
    // The checkpoint written at the end (a part's own state has none: the
    // part is written).
    let final_checkpoint = checkpoint.clone().filter(|_| !part_state);

    let progress: Box<dyn Progress> = match (opts.quiet, opts.progress) {
        (true, _) | (_, ProgressMode::None) => Box::new(NoProgress),
        (false, ProgressMode::Bar) => Box::new(BarProgress::new("render")),
        (false, ProgressMode::Json) => Box::new(JsonProgress::default()),
    };
    let sigs = if opts.handle_signals {
        Some(signals::Signals::install()?)
    } else {
        None
    };
    let flag: Option<&AtomicBool> = sigs.as_ref().map(|s| s.flag.as_ref());
    // Without a checkpoint, part file or time limit nothing needs the film
    // between passes: by default each tile then takes all its samples at
    // once and goes straight into the image (render::stream).
    let needs_film = checkpoint.is_some()
        || scene.settings.time_limit_s.is_some()
        || plan.kind == OutputKind::Part;
    let pass_size = opts.pass_size.unwrap_or(if needs_film {
        PassSize::Auto
    } else {
        PassSize::Whole
    });
    let tile_at_a_time = pass_size == PassSize::Whole && !needs_film;
    let mut checkpoint_error: Option<Error> = None;
    // Time limits and periodic checkpoints act between passes.
    let range = job.samples.end - job.samples.start;
    let one_pass = match pass_size {
        PassSize::Whole => true,
        PassSize::Fixed(n) => n >= range,
        PassSize::Auto => false,
    };
    // Warnings are printed under --quiet too (a batch job's log is where
    // they are needed; hostile round 9), like errors.
    if one_pass {
        if let Some(t) = scene.settings.time_limit_s {
            crate::diag!(
                "warning: the time limit ({t} s) is checked between passes, and this render is \
                 one pass of {range} samples per pixel (--samples-per-pass): it will run to \
                 the end; use --samples-per-pass auto or a smaller pass"
            );
        }
        if let (Some(e), Some(_)) = (opts.checkpoint_every_s, &state_file) {
            crate::diag!(
                "warning: periodic checkpoints (--checkpoint-every {e}) are written between \
                 passes, and this render is one pass of {range} samples per pixel: only the \
                 final (or interrupted) checkpoint will be written; use --samples-per-pass \
                 auto or a smaller pass"
            );
        }
    }
    let (mut out, state) = match start {
        Start::Fresh(job) if tile_at_a_time => {
            let scene = &scene;
            let progress = progress.as_ref();
            let out = with_threads(opts.threads, move || {
                render::stream::run(scene, &job, flag, progress)
            })?;
            (out, None)
        }
        start => {
            let mut state = match start {
                Start::Fresh(job) => RenderState::new(job, scene.media.len()),
                Start::Resumed(state) => *state,
            };
            let finish = {
                // A checkpoint is a safety net: one that cannot be written
                // (a full disk) is warned about, and the render goes on
                // (hostile round 8: the render aborted and wrote nothing).
                let mut write_checkpoint = |s: &RenderState| {
                    if let Some(c) = &state_file
                        && let Err(e) = part::write(c, s, state_info)
                    {
                        crate::diag!(
                            "warning: periodic checkpoint not written ({e}); rendering on"
                        );
                    }
                    Ok(())
                };
                let mut controls = Controls {
                    time_limit_s: scene.settings.time_limit_s,
                    pass_size,
                    interrupt: flag,
                    checkpoint_every_s: opts.checkpoint_every_s.filter(|_| state_file.is_some()),
                    checkpoint: Some(&mut write_checkpoint),
                };
                let scene = &scene;
                let state = &mut state;
                let progress = progress.as_ref();
                with_threads(opts.threads, move || {
                    render::pass::run(scene, state, &mut controls, progress)
                })??
            };
            // The final checkpoint's failure does not cost the image: it is
            // reported once the image is written.
            if let Some(c) = &final_checkpoint
                && let Err(e) = part::write(c, &state, &checkpoint_info)
            {
                checkpoint_error = Some(e);
            }
            let out = state.output(finish);
            if plan.kind == OutputKind::Part {
                // What `voltrace merge` needs for `voltrace.raymarch_error`
                // (complete parts of a raymarch render with the estimate;
                // not after a signal, which asks to stop now).
                if finish == Finish::Complete {
                    let scene = &scene;
                    let state = &mut state;
                    with_threads(opts.threads, move || render::attach_companion(scene, state))?;
                }
            } else {
                // Only a part file is written from the film itself; an image
                // is written from `out`, so the film (160 bytes per pixel)
                // goes before the encoders allocate theirs.
                state.release_film();
            }
            (out, Some(state))
        }
    };
    let finish = out.finish;
    let plan_for_partials = plan.clone();
    let target = if finish == Finish::Interrupted {
        plan.partial()
    } else {
        plan
    };
    render::attach_raymarch_error(&scene, &mut out);
    let mut meta = metadata(&scene, &out);
    if opts.no_timings {
        meta.render_time_s = f64::NAN;
        meta.setup_time_s = f64::NAN;
    }
    let written = write_output(
        &target,
        &out,
        &meta,
        state.as_ref(),
        &part_info,
        scene.settings.preview_exposure,
    )?;
    if finish != Finish::Interrupted {
        remove_superseded_partials(
            &plan_for_partials,
            &identity,
            &job,
            out.spp_done.0,
            opts.quiet,
        );
    }
    if out.nonfinite > 0 {
        crate::diag!(
            "warning: {} samples had non-finite radiance and were left out of their pixels \
             (counted in the `nonfinite` layer)",
            out.nonfinite
        );
    }
    if !opts.quiet {
        crate::diag!("{}", render::summary(&scene, &out));
        if let Some(c) = &final_checkpoint
            && checkpoint_error.is_none()
        {
            crate::diag!("checkpoint {}", c.display());
        }
        crate::diag!("wrote {written}");
    }
    if let Some(e) = checkpoint_error {
        return Err(Error::Usage(format!(
            "the checkpoint could not be written ({e}); the render's output was: {written}"
        )));
    }
    match (finish, sigs.and_then(|s| s.received())) {
        (Finish::Interrupted, sig) => {
            let sig = sig.unwrap_or(signal_hook::consts::SIGINT);
            if !opts.quiet {
                crate::diag!(
                    "interrupted by {}: the image so far is {}{}",
                    signals::name(sig),
                    target.path.display(),
                    if part_state {
                        "; continue it with the same command and --resume auto".to_string()
                    } else {
                        checkpoint.as_ref().map_or(String::new(), |c| {
                            format!("; continue with --resume {}", c.display())
                        })
                    }
                );
            }
            Ok(RenderStatus::Interrupted(sig))
        }
        (Finish::TimeLimit, _) if plan_for_partials.kind == OutputKind::Part => {
            let (done, _) = state.as_ref().map_or((0, 0), |s| s.spp_done());
            crate::diag!(
                "unfinished: {} holds {done} of its {} samples per pixel (the time limit): \
                 continue it with the same command and --resume auto",
                target.path.display(),
                job.samples.end - job.samples.start
            );
            Ok(RenderStatus::Unfinished)
        }
        _ => Ok(RenderStatus::Done),
    }
}

/// Removes the output's `NAME.partial.*` left by an interrupted earlier run,
/// once the output is written: the finished output supersedes it, and left
/// in place a part's leftover matched the merge's `part-*.npz` glob and
/// overlapped the re-run task's part (hostile round 8). Only an attempt at
/// this same render is superseded (round 9); another is left with a
/// warning.
fn remove_superseded_partials(
    plan: &OutputPlan,
    identity: &Identity,
    job: &Job,
    done: u32,
    quiet: bool,
) {
    let partial = plan.partial();
    if !partial.path.is_file() {
        return;
    }
    if is_partial_of(&partial.path, identity, job, done) {
        for f in partial.files() {
            if f.is_file() && std::fs::remove_file(&f).is_ok() && !quiet {
                crate::diag!(
                    "removed {}: an interrupted earlier attempt at this render, superseded",
                    f.display()
                );
            }
        }
    } else {
        crate::diag!(
            "warning: left {} in place: not an earlier, smaller attempt at this render (it \
             holds more samples per pixel, or is another render's: scene, settings, seed, \
             samples or window differ); delete it if it is not wanted",
            partial.path.display()
        );
    }
}

/// Writes a render's output as `plan` says; returns what was written, for
/// the message.
fn write_output(
    plan: &OutputPlan,
    out: &render::RenderOutput,
    meta: &RenderMetadata,
    state: Option<&RenderState>,
    info: &Info,
    exposure: f32,
) -> Result<String> {
    match &plan.kind {
        OutputKind::Exr { preview } => {
            // Both written in full before either replaces anything, so a
            // failed write (a full disk) leaves both old files (hostile
            // round 14a F2). Then the preview first: the EXR is the data,
            // and its replacement is the last step, so a kill between the
            // two renames leaves a new preview beside the old EXR at worst,
            // never a new EXR beside an old preview that looks like its own
            // (hostile round 8).
            let png = output::stage_png_preview(preview, &out.image, exposure)?;
            let exr = output::stage_exr(&plan.path, &out.image, meta)?;
            png.commit()?;
            exr.commit()?;
            Ok(format!("{} and {}", plan.path.display(), preview.display()))
        }
        OutputKind::Png => {
            output::write_png_preview(&plan.path, &out.image, exposure)?;
            Ok(plan.path.display().to_string())
        }
        OutputKind::Part => {
            let state =
                state.expect("a part file is only planned for the pass loop, which keeps its film");
            part::write(&plan.path, state, info)?;
            Ok(plan.path.display().to_string())
        }
    }
}

/// Options of `voltrace merge`.
#[derive(Clone, Debug, Default)]
pub struct MergeOptions {
    /// Part files, any order.
    pub parts: Vec<PathBuf>,
    /// Output path (`.exr`, `.png` or `.npz`).
    pub out: PathBuf,
    /// No summary.
    pub quiet: bool,
    /// Leave wall-clock times out of the EXR header (a merged render has
    /// none anyway: the parts record none).
    pub no_timings: bool,
}

/// `voltrace merge PARTS... --out IMAGE.exr`.
pub fn merge_command(opts: &MergeOptions) -> Result<()> {
    let plan = OutputPlan::new(&opts.out)?;
    for f in plan.files() {
        output::check_output_dir(&f, "--out")?;
    }
    // The output must not replace one of the parts: a retried merge would
    // then find the merged part overlapping the others (hostile round 8).
    if let Ok(out) = std::fs::canonicalize(&opts.out) {
        for p in &opts.parts {
            if std::fs::canonicalize(p).is_ok_and(|q| q == out) {
                return Err(usage(format!(
                    "merge: --out {} is one of the parts: name a new file",
                    opts.out.display()
                )));
            }
        }
    }
    let start = std::time::Instant::now();
    let mut merged = render::merge::merge(&opts.parts)?;
    let mut out = merged.state.output(Finish::Complete);
    // The companions the parts rendered, merged exactly like the film: the
    // single render's estimate, bit for bit.
    out.raymarch_error = merged
        .state
        .companion
        .as_ref()
        .map(|c| c.estimate(&out.image));
    if !merged.lacking_companion.is_empty() {
        let names: Vec<String> = merged
            .lacking_companion
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        crate::diag!(
            "warning: merge: {} of the {} parts hold no coarse companion of the ray marcher \
             ({}; written by a build before 2026-12-25, or an interrupted part): the merged \
             output has no voltrace.raymarch_error (render those parts again with this build \
             to get it)",
            names.len(),
            opts.parts.len(),
            names.join(", ")
        );
    }
    if plan.kind != OutputKind::Part {
        merged.state.release_film();
    }
    let info = &merged.info;
    // Parts carry no wall-clock times: the merged header has none either.
    let mut meta = render_metadata(&info.header, &info.identity, None, f64::NAN, &out);
    meta.render_time_s = f64::NAN;
    let part_info = Info {
        kind: Kind::Part,
        ..info.clone()
    };
    let written = write_output(
        &plan,
        &out,
        &meta,
        Some(&merged.state),
        &part_info,
        info.preview_exposure,
    )?;
    if !opts.quiet {
        let c = &out.counters;
        let paths = c.paths.max(1) as f64;
        let mut s = format!(
            "merged {} parts into a {}x{} render at {} samples/pixel in {:.3} s\n\
             {:.2} rays/path, {} non-finite samples",
            opts.parts.len(),
            out.job.width,
            out.job.height,
            out.job.spp,
            start.elapsed().as_secs_f64(),
            c.rays as f64 / paths,
            out.nonfinite
        );
        if out.overflow_pixels > 0 {
            s.push_str(&format!(
                "\nwarning: {} pixels have a mean or variance too large for f32 (written as inf)",
                out.overflow_pixels
            ));
        }
        for (name, m) in info.medium_names.iter().zip(&c.media) {
            s.push_str(&render::medium_line(name, m, paths));
        }
        if let Some(e) = &out.raymarch_error {
            s.push_str(&format!("\n{}", e.summary_line()));
        }
        crate::diag!("{s}\nwrote {written}");
    }
    Ok(())
}

/// Most samples `voltrace phase` takes (`--samples`): every loop count has
/// an upper limit (docs/SCENES.md, Limits).
pub const MAX_PHASE_SAMPLES: u64 = 1_000_000_000;

/// `voltrace phase SPEC`: a polar plot of the phase function given as a TOML
/// inline table, overlaid with the histogram of its samples. `--samples`
/// must be 1 to [`MAX_PHASE_SAMPLES`] and `--out` a `.png` (hostile round
/// 14c F6, F7: 2^64-1 ran for ever, 0 plotted nothing, `ph.exr` got PNG bytes).
pub fn phase_command(spec: &str, out: &Path, samples: u64, seed: u64) -> Result<()> {
    if !(1..=MAX_PHASE_SAMPLES).contains(&samples) {
        return Err(Error::Usage(format!(
            "--samples {samples}: must be an integer from 1 to {MAX_PHASE_SAMPLES} (1e9)"
        )));
    }
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() != Some("png") {
        return Err(Error::File {
            file: out.to_path_buf(),
            message: "--out: unknown output format: `voltrace phase` writes a PNG image; \
                      use .png"
                .into(),
        });
    }
    // Before the seconds of sampling: a bad folder, or a file there that is
    // not a PNG, fails at once.
    output::check_output_dir(out, "--out")?;
    let samples = samples as usize;
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Wrapper {
        phase: crate::scene::phase_desc::PhaseDesc,
    }
    let label = Path::new("<phase spec>");
    let w: Wrapper = crate::scene::build::parse_toml(&format!("phase = {spec}"), label)?;
    let phase = w.phase.build("phase").map_err(|e| Error::key(label, e))?;
    crate::phase::plot::plot_polar(&phase, samples, seed, out, spec).map_err(|message| {
        Error::File {
            file: out.to_path_buf(),
            message,
        }
    })?;
    crate::diag!("wrote {}", out.display());
    Ok(())
}

/// Options of `voltrace study`.
#[derive(Clone, Debug, Default)]
pub struct StudyOptions {
    /// The study file.
    pub study: PathBuf,
    /// Output folder (`--out`).
    pub out: Option<PathBuf>,
    /// Worker threads (`--threads`).
    pub threads: Option<usize>,
    /// No progress bar (`--quiet`).
    pub quiet: bool,
    /// This task's share (`--shard`).
    pub shard: Option<ShardSpec>,
    /// Only the reference stage (`--reference`).
    pub reference: bool,
    /// With `reference`: merge its parts (`--merge`).
    pub merge: bool,
    /// The report from every task's rows (`--collect`).
    pub collect: bool,
}

impl StudyOptions {
    /// The stage these flags ask for; `env` reads the scheduler's
    /// environment for `--shard auto`.
    pub fn stage(&self, env: &dyn Fn(&str) -> Option<String>) -> Result<Stage> {
        let shard = match self.shard {
            Some(spec) => Some(
                spec.resolve(env)
                    .map_err(|m| usage(format!("study --shard: {m}")))?,
            ),
            None => None,
        };
        Ok(match (self.reference, self.merge, self.collect, shard) {
            (false, true, _, _) => {
                return Err(usage(
                    "study --merge merges the reference's parts: give --reference too",
                ));
            }
            (_, _, true, Some(_)) | (true, _, true, _) => {
                return Err(usage(
                    "study --collect renders nothing: give it without --shard or --reference",
                ));
            }
            (true, true, _, Some(_)) => {
                return Err(usage(
                    "study --reference --merge merges every part: give it without --shard",
                ));
            }
            (false, _, true, None) => Stage::Collect,
            (true, true, _, None) => Stage::ReferenceMerge,
            (true, false, _, Some((index, count))) => Stage::ReferencePart { index, count },
            (true, false, _, None) => Stage::Reference,
            (false, false, false, Some((index, count))) => Stage::Rows { index, count },
            (false, false, false, None) => Stage::All,
        })
    }
}

/// `voltrace study STUDY.toml [--shard I/N] [--reference [--merge]] [--collect]`.
///
/// A reference part (`--reference --shard I/N`) stops at the first SIGINT or
/// SIGTERM after the tiles in flight, saves its state and exits with 128 +
/// signal, like a render; every other stage ends at the first signal (what
/// it finished is on disk already: rows are written as they come).
pub fn study_command(opts: &StudyOptions) -> Result<RenderStatus> {
    let stage = opts.stage(&|k| std::env::var(k).ok())?;
    let sigs = if matches!(stage, Stage::ReferencePart { .. }) {
        Some(signals::Signals::install()?)
    } else {
        signals::exit_on_signal()?;
        None
    };
    let run = crate::study::run::run(
        &opts.study,
        &crate::study::RunOptions {
            out: opts.out.clone(),
            threads: opts.threads,
            quiet: opts.quiet,
            stage,
            interrupt: sigs.as_ref().map(|s| std::sync::Arc::clone(&s.flag)),
        },
    )?;
    Ok(match sigs.and_then(|s| s.received()) {
        Some(sig) if run.interrupted => RenderStatus::Interrupted(sig),
        _ => RenderStatus::Done,
    })
}

/// `voltrace compare TEST.exr REFERENCE.exr`.
pub fn compare_command(test: &Path, reference: &Path, error_image: Option<&Path>) -> Result<()> {
    crate::study::compare(test, reference, error_image)
}

#[cfg(test)]
mod tests {
    use super::scene_attributes;
    use crate::scene::{Overrides, build};
    use std::path::Path;

    /// The media estimators are named for volpath only; a ray-marched EXR
    /// says depth 1 (hostile round 19).
    #[test]
    fn the_header_names_only_what_the_integrator_uses() {
        let text = "[render]\nwidth = 4\nheight = 4\nmax_depth = 0\n[camera]\n\
                    from = [0.0, 0.0, 3.0]\nat = [0.0, 0.0, 0.0]\n[materials.lamp]\n\
                    type = \"emissive\"\nradiance = 1.0\n[[meshes]]\nshape = { type = \"quad\", \
                    corner = [-1.0, -1.0, 0.0], u = [2.0, 0.0, 0.0], v = [0.0, 2.0, 0.0] }\n\
                    material = \"lamp\"\n";
        let attrs = |integrator: &str| {
            let ov = Overrides {
                integrator: Some(integrator.into()),
                ..Overrides::default()
            };
            let scene = build::from_str(text, Path::new("."), Path::new("t.toml"), &ov).unwrap();
            scene_attributes(&scene)
                .into_iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
        };
        let v = attrs("volpath");
        assert!(v.iter().any(|a| a.starts_with("transmittance=")), "{v:?}");
        assert!(v.iter().any(|a| a.starts_with("free_flight=")), "{v:?}");
        assert!(v.contains(&"max_depth=0".to_string()), "{v:?}");
        let m = attrs("raymarch");
        assert!(
            !m.iter()
                .any(|a| a.starts_with("transmittance=") || a.starts_with("free_flight=")),
            "{m:?}"
        );
        assert!(m.contains(&"max_depth=1".to_string()), "{m:?}");
    }
}
