//! The `voltrace` command line: parses arguments and calls the library.
#![forbid(unsafe_code)]

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use voltrace::app::{self, RenderOptions};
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
    Render(RenderArgs),
    /// Draw a phase function as a polar plot overlaid with the histogram of
    /// its samples.
    Phase(PhaseArgs),
    /// Run an estimator study (speed against error) described by a study file.
    Study(StudyArgs),
    /// Print error metrics between two EXR images.
    Compare(CompareArgs),
}

#[derive(Args, Debug, Default)]
struct RenderArgs {
    /// Scene file (TOML). Without it, the built-in default scene.
    scene: Option<PathBuf>,
    /// Samples per pixel (overrides render.spp).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    spp: Option<u32>,
    /// Seed of the per-sample random streams (overrides render.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). The image does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(usize))]
    threads: Option<usize>,
    /// Output EXR file; the PNG preview is written beside it with extension .png.
    /// Default: the scene file's stem in the current folder.
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Maximum number of real scattering events, or "unlimited" (Russian
    /// roulette alone ends paths). Overrides render.max_depth.
    #[arg(long, value_parser = parse_depth)]
    max_depth: Option<Depth>,
    /// Render only pixel X,Y and print its estimate (mean, standard error).
    #[arg(long, value_parser = parse_pixel)]
    pixel: Option<(u32, u32)>,
    /// No progress bar and no summary.
    #[arg(long, short)]
    quiet: bool,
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
    #[arg(long)]
    march_step: Option<f64>,
    /// Restrict paths to one scattering event (same as --max-depth 1).
    #[arg(long)]
    single_scattering: bool,
    /// Step of the raymarch integrator (overrides raymarch.step).
    #[arg(long)]
    step: Option<f64>,
    /// Quadrature rule of the raymarch integrator: left, midpoint or trapezoid.
    #[arg(long)]
    rule: Option<String>,
    /// Image resolution WIDTH,HEIGHT (overrides render.width and render.height).
    #[arg(long, value_parser = parse_pixel)]
    resolution: Option<(u32, u32)>,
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
    /// Output PNG.
    #[arg(long, short, default_value = "phase.png")]
    out: PathBuf,
    /// Number of samples in the histogram.
    #[arg(long, default_value_t = 1_000_000)]
    samples: usize,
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
    let cli = Cli::parse();
    let result = match cli.command {
        None => app::render_command(&RenderOptions::default()),
        Some(Command::Render(a)) => app::render_command(&render_options(a)),
        Some(Command::Phase(a)) => app::phase_command(&a.spec, &a.out, a.samples, a.seed),
        Some(Command::Study(a)) => {
            app::study_command(&a.study, a.out.as_deref(), a.threads, a.quiet)
        }
        Some(Command::Compare(a)) => {
            app::compare_command(&a.test, &a.reference, a.error_image.as_deref())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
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
    }
}
