//! A study cut into cluster tasks gives the same results as the study run in
//! one process: the reference rendered as 4 parts (in shuffled order) and
//! merged is the one-piece reference bit for bit; the renders spread over 5
//! rows tasks (run in shuffled order) and collected give the same rows,
//! `results.json`, `results.csv`, false-colour images and report as the
//! single run, once the timing columns (the only values that may differ) are
//! made equal. A collect with a task missing fails and names that task; a
//! retried task does nothing; a plain rerun fills in what is missing. A time
//! ladder's tasks render the spp of the pilots measured once, in the
//! reference stage, and refuse to run without them.
//!
//! The study is `tests/cluster/study.toml` (12 renders of 16 x 16 pixels);
//! everything is written under `CARGO_TARGET_TMPDIR`.

mod common;

use std::path::{Path, PathBuf};
use voltrace::app::StudyOptions;
use voltrace::app::shard::ShardSpec;
use voltrace::study::{RunOptions, Stage, StudyRun, run::run};

/// The study files copied into a fresh folder `name`; returns the study file.
fn setup(name: &str) -> PathBuf {
    let d = common::tmp_dir(&format!("study_shards/{name}"));
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cluster");
    for f in ["study.toml", "study-scene.toml"] {
        std::fs::copy(src.join(f), d.join(f)).unwrap();
    }
    d.join("study.toml")
}

fn stage(study: &Path, out: &Path, stage: Stage) -> voltrace::error::Result<StudyRun> {
    run(
        study,
        &RunOptions {
            out: Some(out.to_path_buf()),
            threads: Some(2),
            quiet: true,
            stage,
            ..RunOptions::default()
        },
    )
}

fn ok(study: &Path, out: &Path, s: Stage) -> StudyRun {
    stage(study, out, s).unwrap_or_else(|e| panic!("{s:?} failed: {e}"))
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The columns measured with a clock (and the efficiency, 1 / (MSE x time)).
const TIMING: [&str; 4] = ["wall_s", "cpu_s", "setup_s", "efficiency"];

/// Copies the timing columns of `from` (rows of the single run) into every
/// rows file under `out/shards`, matching rows by configuration, point and
/// repeat.
fn copy_timings(from: &serde_json::Value, out: &Path) {
    let key =
        |r: &serde_json::Value| (r["config"].clone(), r["point"].clone(), r["repeat"].clone());
    for e in std::fs::read_dir(out.join("shards")).unwrap() {
        let path = e.unwrap().path();
        let mut rows = json(&path);
        for r in rows.as_array_mut().unwrap() {
            let src = from
                .as_array()
                .unwrap()
                .iter()
                .find(|s| key(s) == key(r))
                .unwrap_or_else(|| panic!("row {:?} is not in the single run", key(r)));
            for c in TIMING {
                r[c] = src[c].clone();
            }
        }
        std::fs::write(&path, serde_json::to_vec_pretty(&rows).unwrap()).unwrap();
    }
}

#[test]
fn a_sharded_study_equals_the_study_run_in_one_process() {
    let f = setup("equal");
    let dir = f.parent().unwrap();
    let (a, b) = (dir.join("single"), dir.join("sharded"));
    let single = ok(&f, &a, Stage::All);
    assert_eq!(single.measured, 12);

    // The reference: 4 parts in shuffled order, then the merge.
    for index in [2, 0, 3, 1] {
        let r = ok(&f, &b, Stage::ReferencePart { index, count: 4 });
        assert_eq!(r.measured, 1, "part {index} rendered");
    }
    // A retried part is not rendered again.
    let r = ok(&f, &b, Stage::ReferencePart { index: 3, count: 4 });
    assert_eq!(r.measured, 0);
    ok(&f, &b, Stage::ReferenceMerge);
    let (ra, _) = voltrace::output::read_exr(&a.join("cache/reference.exr")).unwrap();
    let (rb, _) = voltrace::output::read_exr(&b.join("cache/reference.exr")).unwrap();
    assert!(ra.samples.iter().all(|&s| s == 32));
    assert_eq!(ra.mean, rb.mean, "merged reference = one-piece reference");
    assert_eq!(ra.variance, rb.variance);
    assert_eq!(ra.samples, rb.samples);

    // The renders: 5 tasks, shuffled; every render measured exactly once.
    let mut measured = 0;
    for index in [3, 0, 4, 1, 2] {
        let r = ok(&f, &b, Stage::Rows { index, count: 5 });
        assert!(r.measured > 0, "task {index} has renders");
        measured += r.measured;
    }
    assert_eq!(measured, 12);
    assert!(!b.join("report.md").exists(), "tasks write no report");
    // A retried task finds its rows and does nothing.
    assert_eq!(ok(&f, &b, Stage::Rows { index: 1, count: 5 }).measured, 0);

    // Same timings as the single run, then the collect: every file equal.
    copy_timings(&json(&a.join("results.json")), &b);
    let collected = ok(&f, &b, Stage::Collect);
    assert_eq!((collected.measured, collected.skipped), (0, 12));
    for file in [
        "results.json",
        "results.csv",
        "reference.png",
        "images/relerr_ratio.png",
        "images/relerr_march-coarse.png",
        "images/variance_ratio.png",
        "error_spp.png",
    ] {
        assert!(
            std::fs::read(a.join(file)).unwrap() == std::fs::read(b.join(file)).unwrap(),
            "{file} differs between the single and the sharded run"
        );
    }
    // The report: equal but for the reference's line (its render time, and
    // that it was rendered in parts).
    let ta = std::fs::read_to_string(a.join("report.md")).unwrap();
    let tb = std::fs::read_to_string(b.join("report.md")).unwrap();
    let (la, lb): (Vec<&str>, Vec<&str>) = (ta.lines().collect(), tb.lines().collect());
    assert_eq!(la.len(), lb.len());
    let mut reference_lines = 0;
    for (x, y) in la.iter().zip(&lb) {
        if x.starts_with("| reference |") {
            reference_lines += 1;
            assert!(y.contains("rendered in 4 parts"), "{y}");
            continue;
        }
        assert_eq!(x, y, "report lines differ");
    }
    assert_eq!(reference_lines, 1);

    // A plain rerun after the collect measures nothing either.
    assert_eq!(ok(&f, &b, Stage::All).measured, 0);
}

#[test]
fn missing_tasks_and_parts_are_named_and_a_plain_run_fills_them_in() {
    let f = setup("missing");
    let out = f.parent().unwrap().join("out");
    // Rows before the reference: refused, saying which stage to run.
    let e = stage(&f, &out, Stage::Rows { index: 0, count: 3 })
        .expect_err("a task without a reference")
        .to_string();
    assert!(e.contains("study.toml") && e.contains("--reference"), "{e}");
    // A merge with a part missing names it.
    ok(&f, &out, Stage::ReferencePart { index: 0, count: 2 });
    let e = stage(&f, &out, Stage::ReferenceMerge)
        .expect_err("a merge with part 1/2 missing")
        .to_string();
    assert!(e.contains("parts 1/2 of 2 are missing"), "{e}");
    ok(&f, &out, Stage::ReferencePart { index: 1, count: 2 });
    // Tasks 0 and 2 of 3 without a merge: they merge the parts in memory.
    let n0 = ok(&f, &out, Stage::Rows { index: 0, count: 3 }).measured;
    let n2 = ok(&f, &out, Stage::Rows { index: 2, count: 3 }).measured;
    let e = stage(&f, &out, Stage::Collect)
        .expect_err("a collect with task 1/3 missing")
        .to_string();
    assert!(
        e.contains("with 3 tasks they are those of --shard 1/3") && e.contains("no row yet"),
        "{e}"
    );
    // A plain run renders exactly task 1's share, then writes the report.
    let r = ok(&f, &out, Stage::All);
    assert_eq!(r.measured, 12 - n0 - n2);
    assert!(out.join("report.md").is_file());
}

#[test]
fn study_flags_choose_the_stage_and_shard_auto_reads_the_scheduler() {
    let opts = |shard: Option<&str>, reference: bool, merge: bool, collect: bool| StudyOptions {
        study: "s.toml".into(),
        shard: shard.map(|s| ShardSpec::parse(s).unwrap()),
        reference,
        merge,
        collect,
        ..StudyOptions::default()
    };
    let slurm = |k: &str| match k {
        "SLURM_ARRAY_TASK_ID" => Some("6".to_string()),
        "SLURM_ARRAY_TASK_MIN" => Some("1".to_string()),
        "SLURM_ARRAY_TASK_COUNT" => Some("8".to_string()),
        _ => None,
    };
    let k8s = |k: &str| (k == "JOB_COMPLETION_INDEX").then(|| "3".to_string());
    let none = |_: &str| None;
    let s = |o: StudyOptions, env: &dyn Fn(&str) -> Option<String>| {
        o.stage(env).map_err(|e| e.to_string())
    };
    assert_eq!(s(opts(None, false, false, false), &none), Ok(Stage::All));
    assert_eq!(
        s(opts(Some("auto"), false, false, false), &slurm),
        Ok(Stage::Rows { index: 5, count: 8 })
    );
    assert_eq!(
        s(opts(Some("auto/4"), true, false, false), &k8s),
        Ok(Stage::ReferencePart { index: 3, count: 4 })
    );
    assert_eq!(
        s(opts(None, true, false, false), &none),
        Ok(Stage::Reference)
    );
    assert_eq!(
        s(opts(None, true, true, false), &none),
        Ok(Stage::ReferenceMerge)
    );
    assert_eq!(s(opts(None, false, false, true), &none), Ok(Stage::Collect));
    for (o, env, what) in [
        (
            opts(Some("auto"), false, false, false),
            &none as &dyn Fn(&str) -> Option<String>,
            "no scheduler task index",
        ),
        (opts(Some("auto"), false, false, false), &k8s, "auto/N"),
        (opts(None, false, true, false), &none, "--reference"),
        (opts(Some("1/2"), false, false, true), &none, "--collect"),
        (
            opts(Some("1/2"), true, true, false),
            &none,
            "without --shard",
        ),
    ] {
        let e = s(o, env).expect_err(what);
        assert!(e.contains(what), "{e}");
    }
}

#[test]
fn a_time_ladder_is_sharded_with_pilots_measured_once() {
    let f = setup("time");
    let text = std::fs::read_to_string(&f).unwrap();
    let text = text.replace("spp = [2, 4, 8]", "time_s = [0.01, 0.02]\npilot_spp = 2");
    assert!(text.contains("time_s"));
    std::fs::write(&f, text).unwrap();
    let out = f.parent().unwrap().join("out");
    // The reference stage measures the pilots.
    ok(&f, &out, Stage::Reference);
    let pilots = json(&out.join("pilots.json"));
    for index in [1, 0] {
        ok(&f, &out, Stage::Rows { index, count: 2 });
    }
    let r = ok(&f, &out, Stage::Collect);
    assert_eq!(r.rows.len(), 2 * 2 * 2);
    for row in &r.rows {
        let spp = &pilots[&row.config]["spp"][row.point];
        assert_eq!(Some(row.spp as u64), spp.as_u64(), "{row:?}");
    }
    // Without the pilots a task refuses to guess, and says what to run.
    std::fs::remove_file(out.join("pilots.json")).unwrap();
    std::fs::remove_dir_all(out.join("shards")).unwrap();
    std::fs::remove_file(out.join("results.json")).unwrap();
    let e = stage(&f, &out, Stage::Rows { index: 0, count: 2 })
        .expect_err("a time ladder without pilots")
        .to_string();
    assert!(
        e.contains("pilots.json") && e.contains("--reference --merge"),
        "{e}"
    );
}

/// The study of [`setup`] with a reference long enough to be caught
/// mid-render (seconds); returns the study's folder.
fn long_reference(name: &str) -> PathBuf {
    let f = setup(name);
    let text = std::fs::read_to_string(&f)
        .unwrap()
        .replace("spp = 32\n", "spp = 12000\n");
    assert!(text.contains("spp = 12000"));
    std::fs::write(&f, text).unwrap();
    f.parent().unwrap().to_path_buf()
}

/// `voltrace study --reference --shard 0/2` into `d/out`, one thread, its
/// state written every `every` seconds.
fn reference_task(d: &Path, out: &str, every: &str) -> std::process::Command {
    let mut c = common::voltrace(d);
    c.args([
        "study",
        "study.toml",
        "--out",
        out,
        "--reference",
        "--shard",
        "0/2",
        "--quiet",
    ])
    .args(["--threads", "1"])
    .env("VOLTRACE_CHECKPOINT_EVERY", every);
    c
}

/// The folder of the reference's parts under `d/out` (one reference).
fn parts_folder(d: &Path, out: &str) -> Option<PathBuf> {
    let dir = d.join(out).join("cache").join("reference-parts");
    std::fs::read_dir(&dir)
        .ok()?
        .next()
        .map(|k| k.unwrap().path())
}

/// A reference-part task killed after a periodic write of its state
/// (`I-of-N.partial.npz`, every `VOLTRACE_CHECKPOINT_EVERY` seconds)
/// continues from it when run again, to the bytes of the part rendered in
/// one go (hostile round 10: such a task started over from sample 0, so one
/// longer than its Slurm `--time` never finished). Fails at the parent.
#[test]
fn a_killed_reference_part_task_continues_its_state() {
    use std::time::{Duration, Instant};
    let d = long_reference("reference_resume");
    let task = |out: &str| reference_task(&d, out, "0.05");
    let status = task("whole").status().unwrap();
    assert!(status.success());
    let whole = parts_folder(&d, "whole").unwrap().join("0-of-2.npz");
    let mut child = task("cut").spawn().unwrap();
    let start = Instant::now();
    let state = loop {
        let found = parts_folder(&d, "cut")
            .map(|k| k.join("0-of-2.partial.npz"))
            .filter(|p| p.is_file());
        if let Some(p) = found {
            break p;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the task ended before its state appeared"
        );
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no state within a minute"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    let cut = state.with_file_name("0-of-2.npz");
    assert!(
        !cut.exists(),
        "the task finished before the kill: make the reference longer"
    );
    let (meta, _) = voltrace::render::part::read_header(&state).unwrap();
    assert!(
        !meta.complete && meta.spp_done[0] > 0,
        "{:?}",
        meta.spp_done
    );
    assert!(task("cut").status().unwrap().success());
    assert_eq!(std::fs::read(&cut).unwrap(), std::fs::read(&whole).unwrap());
    assert!(
        !state.exists(),
        "the state was left beside the finished part"
    );
}

/// A reference-part task stopped by SIGTERM (a Slurm time limit, `scancel`)
/// between its periodic state writes saves its state first, exits with 143
/// (128 + SIGTERM), and the same command continues it to the bytes of the
/// part rendered in one go (before, the study ended at the signal and lost
/// everything since the last periodic write: here, with one write an hour,
/// all of it; fails at the parent: no state file).
#[cfg(unix)]
#[test]
fn a_reference_part_task_stopped_by_sigterm_saves_its_state() {
    use std::time::{Duration, Instant};
    let d = long_reference("reference_sigterm");
    let task = |out: &str| reference_task(&d, out, "3600");
    assert!(task("whole").status().unwrap().success());
    let whole = parts_folder(&d, "whole").unwrap().join("0-of-2.npz");
    let mut child = task("cut").spawn().unwrap();
    let start = Instant::now();
    // The parts' folder is made just before the render starts.
    let dir = loop {
        if let Some(k) = parts_folder(&d, "cut") {
            break k;
        }
        assert!(child.try_wait().unwrap().is_none(), "the task ended early");
        assert!(start.elapsed() < Duration::from_secs(60), "no render");
        std::thread::sleep(Duration::from_millis(5));
    };
    std::thread::sleep(Duration::from_millis(300));
    let ok = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    let status = child.wait().unwrap();
    let (state, cut) = (dir.join("0-of-2.partial.npz"), dir.join("0-of-2.npz"));
    assert!(
        !cut.exists(),
        "the task finished before the signal: make the reference longer"
    );
    assert_eq!(status.code(), Some(143), "{status:?}");
    let (meta, _) = voltrace::render::part::read_header(&state)
        .unwrap_or_else(|e| panic!("no state after SIGTERM: {e}"));
    // Some pixel has samples (the tiles in flight were finished); under a
    // heavy load the fewest may still be 0.
    assert!(
        !meta.complete && meta.spp_done[1] > 0,
        "{:?}",
        meta.spp_done
    );
    assert!(task("cut").status().unwrap().success());
    assert_eq!(std::fs::read(&cut).unwrap(), std::fs::read(&whole).unwrap());
    assert!(!state.exists());
}
