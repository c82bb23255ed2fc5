//! Estimator studies: `voltrace study STUDY.toml` renders a scene with a list
//! of configurations (integrator, free-flight and transmittance estimators,
//! their parameters) over a ladder of budgets and repeats, measures each
//! render against a reference, and writes tables, plots and a Markdown
//! report a researcher can put in a paper; `voltrace compare A.exr B.exr`
//! prints the same error metrics between two images.
//!
//! The plan (what to render):
//! - [`desc`]: the study file (serde, every error names the key);
//! - [`plan`]: the study loaded, its fingerprints and scenes, the list of
//!   renders and their split into shards, the stages of a run.
//!
//! The run (rendering, resuming, shards):
//! - [`run`]: orchestration (the stages, renders, resuming);
//! - [`measure`]: one render with its timings, the progress bar, the cache;
//! - [`pilot`]: a time ladder's pilot renders (`pilots.json`);
//! - [`reference`]: the reference: a file, cached, rendered, or merged from
//!   parts;
//! - [`shard`]: a study spread over the tasks of a cluster job (rows files,
//!   the collect's check);
//! - [`results`]: the result rows, CSV and JSON, aggregates;
//! - [`machine`]: CPU model, cores, process CPU time.
//!
//! The report:
//! - [`metrics`]: MSE, relative MSE, MAE, bias and variance estimates,
//!   convergence slopes, time to a target error;
//! - [`figures`]: what the report shows, drawn with [`plot`] (convergence
//!   plots, efficiency bars, false-colour images);
//! - [`report`]: writes `report.md`;
//! - [`breakdown`]: the variance breakdown by scattering depth;
//! - [`compare`]: the `compare` command.
//!
//! The study format and outputs are documented in `docs/STUDY.md`.

pub mod breakdown;
pub mod compare;
pub mod desc;
pub mod figures;
pub mod machine;
pub mod measure;
pub mod metrics;
pub mod pilot;
pub mod plan;
pub mod plot;
pub mod reference;
pub mod report;
pub mod results;
pub mod run;
pub mod shard;

use crate::error::Result;
use std::path::Path;

pub use plan::{Stage, Study};
pub use run::{RunOptions, StudyRun};

/// Runs the study file `path`, writing into `out` (default: the study's
/// `output` key, relative to the study file, or the study file's stem in the
/// current folder), on `threads` worker threads (all cores if `None`);
/// `quiet` hides the progress bar and the summary line.
pub fn run_study(
    path: &Path,
    out: Option<&Path>,
    threads: Option<usize>,
    quiet: bool,
) -> Result<()> {
    run::run(
        path,
        &RunOptions {
            out: out.map(Path::to_path_buf),
            threads,
            quiet,
            stage: Stage::All,
            interrupt: None,
        },
    )
    .map(|_| ())
}

/// Prints the error metrics of `test` against `reference` (EXR files) and
/// writes the error image if `error_image` is given (`.png`: false-colour
/// relative error; `.exr`: absolute error per channel).
pub fn compare(test: &Path, reference: &Path, error_image: Option<&Path>) -> Result<()> {
    compare::compare(test, reference, error_image)
}
