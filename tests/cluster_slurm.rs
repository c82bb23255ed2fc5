//! A real Slurm: `tests/cluster/install-slurm.sh` installs Slurm and munge
//! from the distribution when they are missing, `tests/cluster/slurm-test.sh`
//! starts a single-node cluster in a temp folder and submits, with the
//! shipped `scripts/slurm/` scripts, an 8-task job array of a small render
//! (`--shard auto`) plus a dependent merge job (the merged EXR must equal the
//! single render byte for byte, and a task re-run alone its part's bytes),
//! then `tests/cluster/study.toml` as the chain reference parts -> merge ->
//! rows -> collect. This test then checks that the study's rows, reference
//! and false-colour images equal the study run in one process, timing
//! columns excepted.
//!
//! When Slurm cannot be installed or started, the test fails, saying why,
//! unless `VOLTRACE_SKIP_SLURM=1` is set (then it passes with a note): it
//! must not pass silently in CI, which runs as root with apt.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The columns that depend on a clock (and the time-derived aggregates).
const TIMING: [&str; 10] = [
    "wall_s",
    "cpu_s",
    "setup_s",
    "efficiency",
    "point_wall_s",
    "point_efficiency",
    "point_efficiency_rel",
    "cfg_slope_time",
    "cfg_time_to_target_s",
    "cfg_time_to_target_how",
];

fn cluster_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cluster")
}

fn run_script(name: &str, args: &[&str]) -> Result<String, String> {
    let out = Command::new("bash")
        .arg(cluster_dir().join(name))
        .args(args)
        .output()
        .map_err(|e| format!("cannot run {name}: {e}"))?;
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    if out.status.success() {
        Ok(text)
    } else {
        Err(format!("{name} failed ({}):\n{text}", out.status))
    }
}

/// The rows of `results.json` without their timing columns.
fn rows_without_timings(path: &Path) -> Vec<Value> {
    let v: Value = serde_json::from_slice(
        &std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let mut r = r.clone();
            for c in TIMING {
                r.as_object_mut().unwrap().remove(c);
            }
            r
        })
        .collect()
}

/// Where two row lists differ, if they do.
fn rows_difference(a: &[Value], b: &[Value]) -> Option<String> {
    if a.len() != b.len() {
        return Some(format!("{} rows against {}", a.len(), b.len()));
    }
    for (x, y) in a.iter().zip(b) {
        if x != y {
            let col = x
                .as_object()
                .unwrap()
                .iter()
                .find(|(k, v)| y.get(k.as_str()) != Some(v))
                .map_or("?".to_string(), |(k, v)| {
                    format!("{k}: {v} against {}", y[k])
                });
            return Some(format!(
                "row {} {} {}: {col}",
                x["config"], x["point"], x["repeat"]
            ));
        }
    }
    None
}

#[test]
fn job_arrays_on_a_real_slurm_equal_the_single_machine_results() {
    if std::env::var("VOLTRACE_SKIP_SLURM").is_ok_and(|v| v == "1") {
        eprintln!("note: VOLTRACE_SKIP_SLURM=1: the Slurm test is skipped");
        return;
    }
    let skip = "set VOLTRACE_SKIP_SLURM=1 to skip this test where Slurm cannot run";
    if let Err(e) = run_script("install-slurm.sh", &[]) {
        panic!("Slurm is missing and could not be installed ({skip}):\n{e}");
    }
    let work = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cluster_slurm");
    let log = run_script(
        "slurm-test.sh",
        &[env!("CARGO_BIN_EXE_voltrace"), work.to_str().unwrap()],
    )
    .unwrap_or_else(|e| panic!("the Slurm test failed ({skip} if Slurm cannot start here):\n{e}"));
    eprintln!("{log}");

    let study = work.join("study");
    let (single, sharded) = (study.join("single"), study.join("sharded"));
    let a = rows_without_timings(&single.join("results.json"));
    let b = rows_without_timings(&sharded.join("results.json"));
    assert_eq!(a.len(), 12);
    assert!(a.iter().all(|r| r["point_variance_repeats"].is_number()));
    if let Some(d) = rows_difference(&a, &b) {
        panic!("the study's rows differ between one process and the Slurm jobs: {d}");
    }
    // The comparison sees a change in any other column.
    let mut c = b.clone();
    c[5]["mae"] = Value::from(c[5]["mae"].as_f64().unwrap() * 1.000_001);
    assert!(rows_difference(&a, &c).is_some());

    let (ra, _) = voltrace::output::read_exr(&single.join("cache/reference.exr")).unwrap();
    let (rb, attrs) = voltrace::output::read_exr(&sharded.join("cache/reference.exr")).unwrap();
    assert!(
        attrs
            .iter()
            .any(|(k, v)| k.ends_with("study_reference_parts") && v == "8"),
        "the Slurm reference was merged from 8 parts: {attrs:?}"
    );
    assert!(ra.mean == rb.mean && ra.variance == rb.variance && ra.samples == rb.samples);
    for f in [
        "images/relerr_ratio.png",
        "images/relerr_march-coarse.png",
        "images/variance_march-coarse.png",
        "reference.png",
    ] {
        assert!(
            std::fs::read(single.join(f)).unwrap() == std::fs::read(sharded.join(f)).unwrap(),
            "{f} differs"
        );
    }
}

/// The shipped scripts parse (`bash -n`), and every Kubernetes Indexed Job
/// passes `--shard auto/N` with `N` = its `completions` (pods get no count).
#[test]
fn shipped_scripts_parse_and_indexed_jobs_give_their_count() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut scripts = 0;
    for dir in ["scripts/slurm", "tests/cluster"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ext == "sh" || ext == "sbatch" {
                let out = Command::new("bash").arg("-n").arg(&p).output().unwrap();
                assert!(
                    out.status.success(),
                    "{}: {}",
                    p.display(),
                    String::from_utf8_lossy(&out.stderr)
                );
                scripts += 1;
            }
        }
    }
    assert!(scripts >= 10, "{scripts} scripts");
    let mut indexed = 0;
    for f in ["render-job.yaml", "study-jobs.yaml"] {
        let text = std::fs::read_to_string(root.join("scripts/k8s").join(f)).unwrap();
        for doc in text.split("\n---\n") {
            if !doc.contains("completionMode: Indexed") {
                continue;
            }
            let completions: u32 = doc
                .lines()
                .find_map(|l| l.trim().strip_prefix("completions:"))
                .unwrap_or_else(|| panic!("{f}: an Indexed Job without completions"))
                .trim()
                .parse()
                .unwrap();
            let shard = format!("\"auto/{completions}\"");
            assert!(
                doc.contains(&shard),
                "{f}: an Indexed Job of {completions} completions without {shard}"
            );
            indexed += 1;
        }
    }
    assert_eq!(indexed, 3);
}
