//! A time ladder's pilots: per configuration, a pilot render measures the
//! wall-clock time per sample per pixel, and each budget point then renders
//! `round(time / time_per_spp)` spp (at least 1). The pilots are stored in
//! `pilots.json` in the output folder and measured once (by a plain run or
//! the reference stage of a sharded study), so that every task of a sharded
//! study, and a rerun, renders the same spp.

use super::desc;
use super::measure::{Bar, pixels_samples, render_measured};
use super::plan::Study;
use crate::error::{Error, Result};
use crate::output;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A configuration's pilot render: what a time ladder's points render
/// (`pilots.json` in the output folder, by configuration name).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Pilot {
    /// Fingerprint of what the pilot depends on (scene, shared settings,
    /// configuration, ladder, pilot spp).
    key: String,
    /// Measured wall-clock seconds per sample per pixel.
    seconds_per_spp: f64,
    /// Samples per pixel of each point, `round(time / seconds_per_spp)`, at
    /// least 1.
    spp: Vec<u32>,
    /// Worker threads the pilot rendered with (absent in older files): the
    /// time per spp holds for tasks of as many threads only.
    #[serde(default)]
    threads: Option<usize>,
}

/// The spp of each point of a time ladder for configuration `ci`: from
/// `pilots.json` when it holds this configuration's pilot, else measured
/// by a pilot render of `scene` (if `measure`) and stored there. Measured
/// once, so that every task of a sharded study renders the same spp.
pub(super) fn pilot_spps(
    study: &Study,
    out: &Path,
    ci: usize,
    scene: &mut Scene,
    bar: &Bar,
    measure: bool,
) -> Result<Vec<u32>> {
    let d = &study.desc;
    let c = &d.configurations[ci];
    let ladder = d.budget.ladder().1;
    let key = desc::fingerprint(
        &serde_json::json!({
            "shared": study.shared_key(),
            "estimators": c.estimators(),
            "ladder": ladder,
            "pilot_spp": d.budget.pilot_spp,
        })
        .to_string(),
    );
    let path = out.join("pilots.json");
    let mut all: BTreeMap<String, Pilot> = match std::fs::read(&path) {
        Ok(bytes) => serde_json::from_slice(&bytes).map_err(|e| Error::File {
            file: path.clone(),
            message: format!("cannot read the pilots of an earlier run ({e}); delete it"),
        })?,
        Err(_) => BTreeMap::new(),
    };
    let threads = rayon::current_num_threads();
    if let Some(p) = all.get(&c.name)
        && p.key == key
        && p.spp.len() == ladder.len()
    {
        if let Some(w) = thread_mismatch(&c.name, p.threads, threads) {
            crate::diag!("warning: {}: {w}", study.file.display());
        }
        warn_below_one_spp(study, ci, &c.name, &ladder, p.seconds_per_spp);
        return Ok(p.spp.clone());
    }
    if !measure {
        let what = if all.contains_key(&c.name) {
            "holds only a stale one for it (of another description of the study or ladder)"
        } else {
            "has none for it"
        };
        return Err(Error::File {
            file: study.file.clone(),
            message: format!(
                "configurations[{ci}] ({}): the spp of a time ladder come from a pilot render \
                 measured once for all tasks, and {} {what}: run `voltrace study {} \
                 --reference --merge` (or `--reference`) before the tasks",
                c.name,
                path.display(),
                study.file.display()
            ),
        });
    }
    scene.settings.spp = d.budget.pilot_spp;
    scene.settings.seed = d.budget.seed ^ 0x7069_6c6f_7400_0000;
    bar.add(pixels_samples(scene));
    bar.message(format!("{} pilot", c.name));
    let m = render_measured(scene, bar);
    let per_spp = (m.wall_s / d.budget.pilot_spp as f64).max(1e-9);
    let spps: Vec<u32> = ladder
        .iter()
        .map(|t| (t / per_spp).round().clamp(1.0, u32::MAX as f64) as u32)
        .collect();
    all.insert(
        c.name.clone(),
        Pilot {
            key,
            seconds_per_spp: per_spp,
            spp: spps.clone(),
            threads: Some(threads),
        },
    );
    let json = serde_json::to_vec_pretty(&all).map_err(|e| Error::File {
        file: path.clone(),
        message: e.to_string(),
    })?;
    output::write_atomic(&path, &json)?;
    warn_below_one_spp(study, ci, &c.name, &ladder, per_spp);
    Ok(spps)
}

/// A warning when the pilot of configuration `name` was measured with
/// `pilot` threads and this task renders with `task`: the time per spp, and
/// so every point's spp, is off by about their ratio (hostile round 20 F07:
/// a pilot on all cores and rows on one took 1.9-2.9x their budgets on 2
/// cores, about 32x on a 32-core node, silently).
fn thread_mismatch(name: &str, pilot: Option<usize>, task: usize) -> Option<String> {
    let pilot = pilot?;
    (pilot != task).then(|| {
        format!(
            "the pilot of {name} (pilots.json) was measured with {pilot} threads and this task \
             renders with {task}: its time budgets hold for {pilot} threads, so each point takes \
             about {:.2}x its budget here; give the pilot stage (`--reference --merge` or \
             `--reference`) the same --threads as the rows tasks",
            pilot as f64 / task as f64
        )
    })
}

/// Warns about time-ladder points shorter than half a sample per pixel,
/// which render one spp (and take about `per_spp` seconds, not their
/// budget): two such points measure the same render twice, and the
/// slope fit sees two points at one spp (hostile round 17 F03: 1e-5 s
/// took 17 times its budget, silently).
fn warn_below_one_spp(study: &Study, ci: usize, name: &str, ladder: &[f64], per_spp: f64) {
    let short: Vec<String> = below_one_spp(ladder, per_spp)
        .iter()
        .map(|t| format!("{t}"))
        .collect();
    if !short.is_empty() {
        crate::diag!(
            "warning: {}: configurations[{ci}] ({name}): budget.time_s point(s) {} s are below \
             one sample per pixel (its pilot measured {per_spp:.3e} s per spp): each renders 1 \
             spp and takes about {per_spp:.3e} s",
            study.file.display(),
            short.join(", ")
        );
    }
}

/// The time-ladder points that round to less than one spp at `per_spp`
/// seconds per spp (they render one: [`warn_below_one_spp`]).
fn below_one_spp(ladder: &[f64], per_spp: f64) -> Vec<f64> {
    ladder
        .iter()
        .copied()
        .filter(|&t| (t / per_spp).round() < 1.0)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{below_one_spp, thread_mismatch};

    /// Hostile round 20 F07: a pilot measured on more threads than the
    /// rows render with is named, with the factor; older pilots without a
    /// thread count, and equal counts, are not.
    #[test]
    fn a_pilot_of_other_threads_is_warned_about() {
        let w = thread_mismatch("ratio", Some(4), 1).unwrap();
        assert!(
            w.contains("4 threads") && w.contains("with 1") && w.contains("4.00x"),
            "{w}"
        );
        assert!(thread_mismatch("ratio", Some(2), 2).is_none());
        assert!(thread_mismatch("ratio", None, 1).is_none());
    }

    /// Hostile round 17 F03: at 1.7e-4 s per spp a 1e-5 s point renders one
    /// spp (17 times its budget) and was not reported; 2e-4 s rounds to one
    /// spp legitimately.
    #[test]
    fn points_below_one_spp_are_found() {
        assert_eq!(below_one_spp(&[1e-5, 2e-4, 0.01], 1.7e-4), vec![1e-5]);
        assert!(below_one_spp(&[0.5, 1.0], 0.01).is_empty());
    }
}
