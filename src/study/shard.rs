//! A study spread over the tasks of a cluster job: the rows files that tasks
//! write concurrently into one output folder, and the collect's check that
//! nothing is missing. (The stages themselves are run by [`super::run`].)
//!
//! The chain of jobs (`docs/CLUSTER.md` has the sbatch scripts):
//!
//! 1. `voltrace study S.toml --reference --shard I/N` for every `I`: the
//!    reference's parts ([`super::reference`]);
//! 2. `voltrace study S.toml --reference --merge`: `cache/reference.exr`,
//!    and the pilots of a time ladder (`pilots.json`, measured once so that
//!    every task renders the same spp);
//! 3. `voltrace study S.toml --shard I/M` for every `I`: task `I`'s renders
//!    ([`super::plan::Study::share`]); each task writes only its own rows
//!    file `shards/rows-I-of-M.json` (atomically, after every render) and
//!    its own cached images, so tasks never write the same file;
//! 4. `voltrace study S.toml --collect`: reads `results.json` and every rows
//!    file, fills the across-repeat and per-configuration columns, and
//!    writes `results.csv`, `results.json`, the figures and `report.md`.
//!    It renders nothing and fails, naming the missing renders and their
//!    tasks, if a task did not finish. A plain `voltrace study S.toml`
//!    instead renders whatever is missing and then does the same.
//!
//! A task that finds all its rows finished (in any rows file or in
//! `results.json`) does nothing, so a finished task can be re-run and a
//! failed one re-run alone. Every value but the timing columns is the same
//! however the study was cut (`tests/study_shards.rs`).

use super::plan::{RenderId, Study};
use super::results::Row;
use crate::error::{Error, Result};
use crate::output::write_atomic;
use std::collections::{BTreeSet, HashSet};
use std::path::{Path, PathBuf};

/// Task `index` of `count`'s rows file: `shards/rows-I-of-N.json`.
pub fn rows_file(out: &Path, index: u32, count: u32) -> PathBuf {
    out.join("shards")
        .join(format!("rows-{index}-of-{count}.json"))
}

/// `rows-I-of-N.json` as `(I, N)`.
fn rows_name(path: &Path) -> Option<(u32, u32)> {
    let stem = path
        .file_name()?
        .to_str()?
        .strip_prefix("rows-")?
        .strip_suffix(".json")?;
    let (i, n) = stem.split_once("-of-")?;
    Some((i.parse().ok()?, n.parse().ok()?))
}

/// The rows files in `out/shards`, sorted by name.
fn rows_files(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out.join("shards"))
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| rows_name(p).is_some())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn read_rows(path: &Path) -> Result<Vec<Row>> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| Error::File {
        file: path.to_path_buf(),
        message: format!("cannot read the rows of an earlier run ({e}); delete it to start over"),
    })
}

/// Every row written so far: `results.json`, then the rows files in name
/// order; a render found more than once (with the same seed and
/// fingerprint) is kept once, first found.
pub fn load_rows(out: &Path) -> Result<Vec<Row>> {
    let mut rows = super::results::load(out)?;
    for f in rows_files(out) {
        rows.extend(read_rows(&f)?);
    }
    let mut seen = HashSet::new();
    rows.retain(|r| {
        seen.insert((
            r.config.clone(),
            r.point,
            r.repeat,
            r.seed,
            r.key.clone(),
            r.budget_kind.clone(),
            r.budget.to_bits(),
        ))
    });
    Ok(rows)
}

/// Writes task `index` of `count`'s rows file, atomically.
pub fn save_rows(out: &Path, index: u32, count: u32, rows: &[Row]) -> Result<()> {
    let path = rows_file(out, index, count);
    let dir = out.join("shards");
    std::fs::create_dir_all(&dir).map_err(|source| Error::Io {
        path: dir.clone(),
        source,
    })?;
    let json = serde_json::to_vec_pretty(rows).map_err(|e| Error::File {
        file: path.clone(),
        message: e.to_string(),
    })?;
    write_atomic(&path, &json)
}

/// The collect's error: which renders are missing and which tasks (of every
/// task count that wrote a rows file) own them.
pub(super) fn missing_error(study: &Study, out: &Path, missing: &[RenderId]) -> Error {
    let d = &study.desc;
    let (kind, ladder) = d.budget.ladder();
    let all = study.renders();
    let shown: Vec<String> = missing
        .iter()
        .take(8)
        .map(|m| {
            format!(
                "{} {}={} repeat {}",
                d.configurations[m.config].name,
                kind.name(),
                super::report::budget_text(ladder[m.point]),
                m.repeat
            )
        })
        .collect();
    let more = missing.len().saturating_sub(shown.len());
    let counts: BTreeSet<u32> = rows_files(out)
        .iter()
        .filter_map(|p| rows_name(p).map(|(_, n)| n))
        .collect();
    let file = study.file.display();
    let mut tasks = Vec::new();
    for &n in &counts {
        let task = study.tasks(n);
        let owners: BTreeSet<u32> = missing
            .iter()
            .filter_map(|m| all.iter().position(|r| r == m).map(|i| task[i]))
            .collect();
        let list: Vec<String> = owners.iter().map(|i| format!("{i}/{n}")).collect();
        tasks.push(format!(
            "with {n} tasks they are those of --shard {}",
            list.join(", ")
        ));
    }
    let owners = if tasks.is_empty() {
        "no task has written rows yet".to_string()
    } else {
        tasks.join("; ")
    };
    Error::File {
        file: study.file.clone(),
        message: format!(
            "--collect: {} of {} renders have no row yet: {}{} ({owners}); re-run those tasks \
             (`voltrace study {file} --shard I/N`), or run `voltrace study {file}` to render \
             what is missing in one process",
            missing.len(),
            all.len(),
            shown.join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            }
        ),
    }
}
