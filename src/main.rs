//! The `voltrace` command line: parses arguments and calls the library.
#![forbid(unsafe_code)]
// Every line goes through `voltrace::console` (never a panic on a full or
// closed stream).
#![deny(clippy::print_stdout, clippy::print_stderr)]

use clap::{Args, Parser, Subcommand};
use std::ops::Range;
use std::path::PathBuf;
use std::process::ExitCode;
use voltrace::app::shard::ShardSpec;
use voltrace::app::{self, MergeOptions, RenderOptions, RenderStatus};
use voltrace::film::Rect;
use voltrace::progress::ProgressMode;
use voltrace::render::PassSize;
use voltrace::scene::Overrides;

/// voltrace: a Monte Carlo path tracer for triangle meshes and participating
/// media, built to compare volumetric estimators.
///
/// With no command, renders the built-in default scene to voltrace.exr and
/// voltrace.png in the current folder.
#[derive(Parser, Debug)]
#[command(name = "voltrace", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene file to OpenEXR (mean, variance, sample counts) plus a PNG
    /// preview. Flags override the scene file.
    Render(Box<RenderArgs>),
    /// Draw a phase function as a polar plot overlaid with the histogram of
    /// its samples.
    Phase(PhaseArgs),
    /// Run an estimator study (speed against error) described by a study file.
    Study(StudyArgs),
    /// Print error metrics between two EXR images.
    Compare(CompareArgs),
    /// Merge part files (sample ranges and crops of one render, in any
    /// order) into the full render; refuses overlapping, missing or
    /// mismatched parts.
    Merge(MergeArgs),
}

#[derive(Args, Debug, Default)]
struct RenderArgs {
    /// Scene file (TOML). Without it, the built-in default scene.
    scene: Option<PathBuf>,
    /// Samples per pixel (overrides render.spp); with --time-limit, the
    /// ceiling. At most 2^24 (the EXR samples layer is f32).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_positive_u32)]
    spp: Option<u32>,
    /// Seed of the per-sample random streams (overrides render.seed).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_u64)]
    seed: Option<u64>,
    /// Worker threads (default: all cores; capped at 4 per core). The image
    /// does not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_positive_usize)]
    threads: Option<usize>,
    /// Output file; the extension chooses the format: .exr (statistics, with
    /// a .png preview beside it), .png (the preview only) or .npz (a part
    /// file for `voltrace merge` or --resume). Default: the scene file's stem
    /// in the current folder (.exr; a .npz part name for --samples/--shard).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Maximum number of real scattering events, or "unlimited" (Russian
    /// roulette alone ends paths). Overrides render.max_depth.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_depth)]
    max_depth: Option<Depth>,
    /// Render only pixel X,Y and print its estimate (mean, standard error);
    /// writes no file, so --out and --crop do not apply.
    #[arg(long, value_parser = parse_pixel)]
    pixel: Option<(u32, u32)>,
    /// No progress and no summary (so not with --progress).
    #[arg(long, short)]
    quiet: bool,
    /// Progress report on stderr: bar (for people), json (one JSON line per
    /// pass, for programs) or none.
    #[arg(long, value_parser = parse_progress, default_value = "bar", conflicts_with = "quiet")]
    progress: ProgressMode,
    /// Stop at the end of the pass that reaches this many seconds of
    /// rendering (overrides render.time_limit); --spp is the ceiling and
    /// every pixel keeps the same sample count. "none" switches off a limit
    /// the scene file sets.
    #[arg(long, value_name = "SECONDS|none", allow_negative_numbers = true, value_parser = parse_time_limit)]
    time_limit: Option<f64>,
    /// Samples per pixel per pass: N, "auto" (adaptive passes of about 2 to
    /// 60 s, every pixel advancing together) or "all" (each tile takes all
    /// its samples at once and goes straight into the image: 32 bytes per
    /// pixel instead of 192). Default: "all", or "auto" with --checkpoint,
    /// --resume, --time-limit or a .npz output. Changes nothing in the image.
    #[arg(long, value_name = "N|auto|all", allow_negative_numbers = true, value_parser = parse_pass_size)]
    samples_per_pass: Option<PassSize>,
    /// Write a checkpoint here (a .npz part file) on SIGINT/SIGTERM, every
    /// --checkpoint-every seconds, and at the end.
    #[arg(long, value_name = "PATH")]
    checkpoint: Option<PathBuf>,
    /// Seconds between periodic checkpoints (needs --checkpoint, or a .npz
    /// part output, whose state then goes to NAME.partial.npz).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, value_parser = parse_seconds)]
    checkpoint_every: Option<f64>,
    /// Continue the render saved in CHECKPOINT (give the same scene and
    /// flags; --spp may be raised). Keeps checkpointing to it unless
    /// --checkpoint says otherwise. The result equals an uninterrupted
    /// render bit for bit. "auto": continue this render's --checkpoint, or
    /// its part output (NAME.npz stopped by a time limit, NAME.partial.npz
    /// of an interrupted run), if one exists, else start; a finished part
    /// is left as it is. For job scripts: the same command every time.
    #[arg(long, value_name = "CHECKPOINT|auto")]
    resume: Option<PathBuf>,
    /// Render only sample indices A..B (0 <= A < B <= spp) of every pixel and
    /// write a part file (.npz) for `voltrace merge`.
    #[arg(long, value_name = "A..B", value_parser = parse_range)]
    samples: Option<Range<u32>>,
    /// Render only the window X0,Y0,X1,Y1 (pixels, X1 and Y1 exclusive); it
    /// equals that window of the full render bit for bit.
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = parse_crop)]
    crop: Option<Rect>,
    /// Render task I of N's share of the sample range (I from 0) as a part
    /// file; "auto" reads SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, and
    /// "auto/N" also JOB_COMPLETION_INDEX (Kubernetes Indexed Jobs) with N
    /// tasks.
    #[arg(long, value_name = "I/N|auto|auto/N", value_parser = ShardSpec::parse)]
    shard: Option<ShardSpec>,
    /// Leave wall-clock times out of the EXR header, so that the files of
    /// the same render compare byte for byte.
    #[arg(long)]
    no_timings: bool,
    /// Integrator: volpath, path or raymarch (overrides render.integrator).
    #[arg(long)]
    integrator: Option<String>,
    /// Free-flight estimator for heterogeneous media: delta, spectral or decomposition.
    #[arg(long)]
    free_flight: Option<String>,
    /// Transmittance estimator: closed-form, delta, ratio, residual-ratio,
    /// ray-march or unbiased-ray-march.
    #[arg(long)]
    transmittance: Option<String>,
    /// Distance sampling of medium next-event estimates: transmittance, equiangular or mis.
    #[arg(long)]
    distance_sampling: Option<String>,
    /// Next-event MIS: direction or null-scattering.
    #[arg(long)]
    nee_mis: Option<String>,
    /// Step of the fixed-step ray-march transmittance estimator (scene units).
    #[arg(long, allow_negative_numbers = true)]
    march_step: Option<f64>,
    /// Restrict paths to one scattering event (same as --max-depth 1).
    #[arg(long)]
    single_scattering: bool,
    /// Step of the raymarch integrator (overrides raymarch.step).
    #[arg(long, allow_negative_numbers = true)]
    step: Option<f64>,
    /// Quadrature rule of the raymarch integrator: left, midpoint or trapezoid.
    #[arg(long)]
    rule: Option<String>,
    /// Image resolution WIDTH,HEIGHT (overrides render.width and render.height).
    #[arg(long, value_parser = parse_pixel)]
    resolution: Option<(u32, u32)>,
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// Part files (.npz from --samples, --crop or --shard), in any order.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// Output file: .exr (with a .png preview), .png or .npz.
    #[arg(long, short)]
    out: PathBuf,
    /// No summary.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_positive_u32(s: &str) -> Result<u32, String> {
    match s.trim().parse::<i64>() {
        Ok(n) if (1..=u32::MAX as i64).contains(&n) => Ok(n as u32),
        Ok(n) => Err(format!("{n}: must be an integer >= 1")),
        Err(_) => Err(format!("{s:?}: must be an integer >= 1")),
    }
}

fn parse_positive_usize(s: &str) -> Result<usize, String> {
    parse_positive_u32(s).map(|n| n as usize)
}

fn parse_u64(s: &str) -> Result<u64, String> {
    s.trim()
        .parse::<u64>()
        .map_err(|_| format!("{s:?}: must be an integer >= 0"))
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t > 0.0 => Ok(t),
        _ => Err(format!("{s:?}: must be a number of seconds > 0")),
    }
}

/// `--time-limit`: seconds, or `none` (infinity: no limit, overriding the
/// scene's).
fn parse_time_limit(s: &str) -> Result<f64, String> {
    if s.trim() == "none" {
        return Ok(f64::INFINITY);
    }
    parse_seconds(s).map_err(|e| format!("{e}, or \"none\""))
}

fn parse_pass_size(s: &str) -> Result<PassSize, String> {
    match s {
        "auto" => return Ok(PassSize::Auto),
        "all" => return Ok(PassSize::Whole),
        _ => {}
    }
    parse_positive_u32(s)
        .map(PassSize::Fixed)
        .map_err(|_| format!("{s:?}: must be an integer >= 1, \"auto\" or \"all\""))
}

fn parse_progress(s: &str) -> Result<ProgressMode, String> {
    ProgressMode::from_name(s).ok_or_else(|| format!("{s:?}: expected bar, json or none"))
}

fn parse_range(s: &str) -> Result<Range<u32>, String> {
    let bad = || format!("expected A..B with integers 0 <= A < B, got {s:?}");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let a: u32 = a.trim().parse().map_err(|_| bad())?;
    let b: u32 = b.trim().parse().map_err(|_| bad())?;
    if a >= b {
        return Err(bad());
    }
    Ok(a..b)
}

fn parse_crop(s: &str) -> Result<Rect, String> {
    let bad = || format!("expected X0,Y0,X1,Y1 with X0 < X1 and Y0 < Y1, got {s:?}");
    let v: Vec<u32> = s
        .split(',')
        .map(|p| p.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    match v[..] {
        [x0, y0, x1, y1] if x0 < x1 && y0 < y1 => Ok(Rect { x0, y0, x1, y1 }),
        _ => Err(bad()),
    }
}

#[derive(Clone, Copy, Debug)]
struct Depth(Option<u32>);

fn parse_depth(s: &str) -> Result<Depth, String> {
    if s == "unlimited" {
        return Ok(Depth(None));
    }
    s.parse::<u32>()
        .map(|d| Depth(Some(d)))
        .map_err(|_| format!("expected a number >= 0 or \"unlimited\", got {s:?}"))
}

fn parse_pixel(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once([',', 'x'])
        .ok_or_else(|| format!("expected X,Y, got {s:?}"))?;
    let a = a.trim().parse().map_err(|_| format!("bad number {a:?}"))?;
    let b = b.trim().parse().map_err(|_| format!("bad number {b:?}"))?;
    Ok((a, b))
}

#[derive(Args, Debug)]
struct PhaseArgs {
    /// The phase function as a TOML inline table, as in a scene file, e.g.
    /// '{ type = "hg", g = 0.7 }'.
    spec: String,
    /// Output PNG (.png).
    #[arg(long, short, default_value = "phase.png")]
    out: PathBuf,
    /// Number of samples in the histogram, 1 to 1e9.
    #[arg(long, default_value_t = 1_000_000)]
    samples: u64,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Args, Debug)]
struct StudyArgs {
    /// Study file (TOML).
    study: PathBuf,
    /// Output folder (default: the study's `output` key, or the study file's stem).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
    /// Run only task I of N's share of the study's renders (I from 0),
    /// writing its rows to shards/rows-I-of-N.json; with --reference, that
    /// task's part of the reference. "auto" reads SLURM_ARRAY_TASK_ID and
    /// SLURM_ARRAY_TASK_COUNT, "auto/N" also JOB_COMPLETION_INDEX
    /// (Kubernetes Indexed Jobs). See docs/CLUSTER.md.
    #[arg(long, value_name = "I/N|auto|auto/N", value_parser = ShardSpec::parse)]
    shard: Option<ShardSpec>,
    /// Only the reference stage: render the cached reference (and measure a
    /// time ladder's pilots); with --shard, one part of it; with --merge,
    /// merge its parts.
    #[arg(long)]
    reference: bool,
    /// With --reference: merge the reference's parts into cache/reference.exr.
    #[arg(long, requires = "reference", conflicts_with = "shard")]
    merge: bool,
    /// Write the report from the rows of every task; renders nothing new and
    /// fails, naming them, if renders are missing.
    #[arg(long, conflicts_with_all = ["shard", "reference"])]
    collect: bool,
}

#[derive(Args, Debug)]
struct CompareArgs {
    /// Test image.
    test: PathBuf,
    /// Reference image.
    reference: PathBuf,
    /// Write the per-pixel relative-error image (false colour PNG).
    #[arg(long)]
    error_image: Option<PathBuf>,
}

fn main() -> ExitCode {
    let missing = voltrace::cpu::missing_features();
    if !missing.is_empty() {
        voltrace::diag!("error: {}", voltrace::cpu::unsupported_message(&missing));
        return ExitCode::FAILURE;
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_exit(&e),
    };
    let done = |r: voltrace::error::Result<()>| r.map(|()| RenderStatus::Done);
    // A render and a study install their own handlers (the first signal
    // stops a render or a study's reference part cleanly); the other
    // commands end at the first signal, without leaving temporary files.
    if let Some(Command::Phase(_) | Command::Compare(_) | Command::Merge(_)) = &cli.command
        && let Err(e) = app::signals::exit_on_signal()
    {
        voltrace::diag!("error: {e}");
        return ExitCode::FAILURE;
    }
    let result = match cli.command {
        None => app::render_command(&RenderOptions {
            handle_signals: true,
            ..RenderOptions::default()
        }),
        Some(Command::Render(a)) => app::render_command(&render_options(*a)),
        Some(Command::Phase(a)) => done(app::phase_command(&a.spec, &a.out, a.samples, a.seed)),
        Some(Command::Study(a)) => app::study_command(&app::StudyOptions {
            study: a.study,
            out: a.out,
            threads: a.threads,
            quiet: a.quiet,
            shard: a.shard,
            reference: a.reference,
            merge: a.merge,
            collect: a.collect,
        }),
        Some(Command::Compare(a)) => done(app::compare_command(
            &a.test,
            &a.reference,
            a.error_image.as_deref(),
        )),
        Some(Command::Merge(a)) => done(app::merge_command(&MergeOptions {
            parts: a.parts,
            out: a.out,
            quiet: a.quiet,
            no_timings: true,
        })),
    };
    match result {
        Ok(RenderStatus::Done) => ExitCode::SUCCESS,
        Ok(RenderStatus::Interrupted(sig)) => ExitCode::from((128 + sig).clamp(1, 255) as u8),
        Ok(RenderStatus::Unfinished) => ExitCode::from(app::EXIT_UNFINISHED),
        Err(voltrace::error::Error::Stdout(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            // The reader has gone (`voltrace compare ... | head -1`): quiet,
            // with the status of a Unix tool that SIGPIPE ended.
            ExitCode::from(EXIT_BROKEN_PIPE)
        }
        Err(e) => {
            voltrace::diag!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Exit status when stdout's reader has gone: 128 + SIGPIPE, what a shell
/// reports for a Unix tool that SIGPIPE ended (Rust ignores SIGPIPE, so the
/// write fails with `EPIPE` instead).
const EXIT_BROKEN_PIPE: u8 = 141;

/// Prints clap's message (help and version on stdout, usage errors on
/// stderr) and returns clap's status; help or version that could not be
/// written is a failure (clap's own `exit` ignores the write error and
/// exits 0).
fn clap_exit(e: &clap::Error) -> ExitCode {
    match e.print() {
        Ok(()) => ExitCode::from(e.exit_code().clamp(0, 255) as u8),
        Err(_) if e.use_stderr() => ExitCode::from(e.exit_code().clamp(1, 255) as u8),
        Err(w) if w.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::from(EXIT_BROKEN_PIPE),
        Err(w) => {
            voltrace::diag!("error: cannot write to stdout: {w}");
            ExitCode::FAILURE
        }
    }
}

fn render_options(a: RenderArgs) -> RenderOptions {
    RenderOptions {
        scene: a.scene,
        overrides: Overrides {
            spp: a.spp,
            seed: a.seed,
            max_depth: a.max_depth.map(|d| d.0),
            integrator: a.integrator,
            free_flight: a.free_flight,
            transmittance: a.transmittance,
            distance_sampling: a.distance_sampling,
            nee_mis: a.nee_mis,
            march_step: a.march_step,
            single_scattering: a.single_scattering.then_some(true),
            raymarch_step: a.step,
            raymarch_rule: a.rule,
            resolution: a.resolution,
        },
        threads: a.threads,
        out: a.out,
        pixel: a.pixel,
        quiet: a.quiet,
        progress: a.progress,
        time_limit_s: a.time_limit,
        pass_size: a.samples_per_pass,
        checkpoint: a.checkpoint,
        checkpoint_every_s: a.checkpoint_every,
        resume: a.resume,
        samples: a.samples,
        crop: a.crop,
        shard: a.shard,
        no_timings: a.no_timings,
        handle_signals: true,
    }
}
