//! End-to-end tests of `voltrace study`: a tiny study (16 x 16 pixels, single
//! scattering in a small density grid) runs inside the test suite, its CSV has the
//! expected rows, a rerun skips them, the same seeds give the same errors,
//! and a biased configuration (coarse fixed-step ray marching) is detected
//! as biased while an unbiased one (ratio tracking) is not.
//!
//! Everything is written under `CARGO_TARGET_TMPDIR`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use voltrace::study::plan::Stage;
use voltrace::study::{RunOptions, StudyRun, run::run};

/// The tiny scene: single scattering in an inline 4 x 8 x 4 density grid (a
/// dense block in the middle under a dense lid), lit by a point light above.
/// Shadow rays from the block cross the lid; fixed-step marching with one
/// step per segment samples the density at the segment's midpoint, below the
/// lid, and so sees the block as unshadowed: a large, plain bias.
fn scene() -> String {
    let mut data = Vec::new();
    for z in 0..4 {
        for y in 0..8 {
            for x in 0..4 {
                let block = (1..=2).contains(&x) && (1..=2).contains(&z) && (3..=4).contains(&y);
                data.push(if y == 7 {
                    "2.0"
                } else if block {
                    "4.0"
                } else {
                    "0.0"
                });
            }
        }
    }
    format!(
        r#"
[render]
width = 16
height = 16
spp = 4
max_depth = 1
integrator = "volpath"
free_flight = "delta"
transmittance = "ratio"

[camera]
from = [0.0, 0.0, 3.0]
at = [0.0, 0.0, 0.0]
fov = 40.0

[media.block]
type = "heterogeneous"
density = {{ type = "grid", resolution = [4, 8, 4], data = [{}] }}
bounds = {{ min = [-0.8, -0.8, -0.8], max = [0.8, 0.8, 0.8] }}
sigma_a = 0.5
sigma_s = 3.0
phase = {{ type = "isotropic" }}

[[lights]]
type = "point"
position = [0.0, 1.6, 0.0]
intensity = 4.0

[[meshes]]
shape = {{ type = "box", min = [-0.8, -0.8, -0.8], max = [0.8, 0.8, 0.8] }}
material = "null"
interior = "block"
"#,
        data.join(", ")
    )
}

/// The tiny study: the ray-march ground truth (pixel centres on both sides,
/// so the two estimate the same integral), three spp, two repeats.
const STUDY: &str = r#"
title = "tiny"
scene = "tiny-scene.toml"
scene_overrides = { render = { jitter = false }, raymarch = { subpixels = 1, edge_levels = 0, cutoff_transmittance = 0.0 } }

[reference]
type = "raymarch"
step = 0.005

[budget]
spp = [4, 16, 64]
repeats = 2

[metrics]
target_rel_mse = 0.05

[[configurations]]
name = "ratio"
transmittance = "ratio"

[[configurations]]
name = "march-coarse"
transmittance = "ray-march"
march_step = 4.0
"#;

/// The tiny study at one budget point (4 spp) and one repeat, with the
/// reference table's body `reference` in place of the ray marcher's.
fn one_point(reference: &str) -> String {
    STUDY
        .replace("type = \"raymarch\"\nstep = 0.005", reference)
        .replace("spp = [4, 16, 64]", "spp = [4]")
        .replace("repeats = 2", "repeats = 1")
}

/// Writes a 16 x 16 reference file of value 0.1 and `spp` samples in every
/// pixel, with header `meta` (its `spp` set to `spp`).
fn write_flat_reference(path: &Path, spp: u32, meta: voltrace::output::RenderMetadata) {
    let mut img = voltrace::film::Image::new(16, 16);
    img.mean.fill([0.1; 3]);
    img.samples.fill(spp);
    voltrace::output::write_exr(
        path,
        &img,
        &voltrace::output::RenderMetadata { spp, ..meta },
    )
    .unwrap();
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("study")
        .join(name);
    if d.exists() {
        std::fs::remove_dir_all(&d).unwrap();
    }
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes the scene and `study` text into a fresh folder `name`; returns
/// the study file.
fn setup(name: &str, study: &str) -> PathBuf {
    let d = dir(name);
    std::fs::write(d.join("tiny-scene.toml"), scene()).unwrap();
    let f = d.join("tiny.toml");
    std::fs::write(&f, study).unwrap();
    f
}

fn run_quiet(study: &Path, out: &Path) -> StudyRun {
    run(
        study,
        &RunOptions {
            out: Some(out.to_path_buf()),
            threads: None,
            quiet: true,
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("study failed: {e}"))
}

/// The tiny study, run once for all tests.
fn tiny() -> &'static (PathBuf, StudyRun) {
    static RUN: OnceLock<(PathBuf, StudyRun)> = OnceLock::new();
    RUN.get_or_init(|| {
        let f = setup("tiny", STUDY);
        let out = f.parent().unwrap().join("out");
        let r = run_quiet(&f, &out);
        (f, r)
    })
}

#[test]
fn tiny_study_writes_the_expected_rows_and_files() {
    let (_, run) = tiny();
    assert_eq!(run.measured, 2 * 3 * 2);
    let csv = std::fs::read_to_string(run.out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines.len(),
        1 + 12,
        "header + 2 configurations x 3 points x 2 repeats"
    );
    let header: Vec<&str> = lines[0].split(',').collect();
    for col in [
        "config",
        "spp",
        "repeat",
        "seed",
        "wall_s",
        "cpu_s",
        "setup_s",
        "paths",
        "rays",
        "density_lookups",
        "rmse",
        "rel_mse",
        "mae",
        "efficiency",
        "point_bias2_repeats",
        "point_variance_repeats",
        "cfg_slope_spp",
        "cfg_time_to_target_s",
        "cfg_biased",
    ] {
        assert!(
            header.contains(&col),
            "column {col} missing from {header:?}"
        );
    }
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut keys: Vec<(String, String, String)> = lines[1..]
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[col("config")].into(),
                f[col("spp")].into(),
                f[col("repeat")].into(),
            )
        })
        .collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), 12, "rows are distinct");
    for r in &run.rows {
        assert!(r.paths > 0 && r.density_lookups > 0, "{r:?}");
        assert!(r.wall_s > 0.0 && r.mse.is_finite());
        assert!(
            r.point_variance_repeats.is_some(),
            "repeat statistics filled"
        );
    }
    for f in [
        "results.json",
        "report.md",
        "error_time.png",
        "error_spp.png",
        "efficiency.png",
        "reference.png",
        "images/relerr_ratio.png",
        "images/variance_march-coarse.png",
    ] {
        assert!(run.out.join(f).is_file(), "{f} missing");
    }
    let report = std::fs::read_to_string(run.out.join("report.md")).unwrap();
    assert!(report.contains("## Time to reach relative MSE 0.05"));
    assert!(report.contains("![relative MSE against time](error_time.png)"));
}

#[test]
fn rerun_skips_finished_rows_and_same_seeds_give_same_errors() {
    let (f, first) = tiny();
    let again = run_quiet(f, &first.out);
    assert_eq!((again.measured, again.skipped), (0, 12));
    // Without the cache (reference and kept renders) nothing is re-measured
    // either; the figures are redrawn from deterministic re-renders.
    std::fs::remove_dir_all(first.out.join("cache")).unwrap();
    let again = run_quiet(f, &first.out);
    assert_eq!((again.measured, again.skipped), (0, 12));
    // Values come back from results.json (serde_json's float parsing is
    // exact to an ulp or so, not bitwise).
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
    for (a, b) in again.rows.iter().zip(&first.rows) {
        assert!(
            a.seed == b.seed && close(a.mse, b.mse) && close(a.wall_s, b.wall_s),
            "{} spp {} repeat {} changed on a rerun: mse {} / {}, wall {} / {}",
            a.config,
            a.spp,
            a.repeat,
            a.mse,
            b.mse,
            a.wall_s,
            b.wall_s
        );
    }
    assert!(first.out.join("images/relerr_march-coarse.png").is_file());
    let fresh = run_quiet(f, &f.parent().unwrap().join("out-again"));
    assert_eq!(fresh.measured, 12);
    for (a, b) in first.rows.iter().zip(&fresh.rows) {
        assert_eq!(
            (&a.config, a.point, a.repeat, a.seed),
            (&b.config, b.point, b.repeat, b.seed)
        );
        assert_eq!(
            a.mse, b.mse,
            "{} spp {} repeat {}",
            a.config, a.spp, a.repeat
        );
        assert_eq!(a.rel_mse, b.rel_mse);
    }
    // Repeats use distinct seeds and so differ.
    let r0 = &first.rows[0];
    let r1 = &first.rows[1];
    assert_eq!((r0.point, r1.point), (0, 0));
    assert_ne!(r0.seed, r1.seed);
    assert_ne!(r0.mse, r1.mse);
}

#[test]
fn coarse_ray_marching_is_detected_as_biased_and_ratio_tracking_is_not() {
    let (_, run) = tiny();
    let verdict = |c: &str| {
        let r = run.rows.iter().find(|r| r.config == c).unwrap();
        (r.cfg_biased, r.cfg_bias_z, r.cfg_slope_tail)
    };
    let (ratio, ratio_z, _) = verdict("ratio");
    let (march, march_z, _) = verdict("march-coarse");
    assert_eq!(
        ratio,
        Some(false),
        "ratio tracking flagged as biased (z = {ratio_z:?})"
    );
    assert_eq!(
        march,
        Some(true),
        "coarse marching not flagged (z = {march_z:?})"
    );
    let report = std::fs::read_to_string(run.out.join("report.md")).unwrap();
    assert!(report.contains("| **yes** |"));
}

#[test]
fn a_time_ladder_chooses_spp_from_a_pilot() {
    let study = STUDY.replace(
        "spp = [4, 16, 64]\nrepeats = 2",
        "time_s = [0.02, 0.05]\nrepeats = 1\npilot_spp = 2",
    );
    let f = setup("time", &study);
    let run = run_quiet(&f, &f.parent().unwrap().join("out"));
    assert_eq!(run.rows.len(), 2 * 2);
    for r in &run.rows {
        assert_eq!(r.budget_kind, "time");
        assert!(r.spp >= 1);
    }
    let spp = |c: &str, p: usize| {
        run.rows
            .iter()
            .find(|r| r.config == c && r.point == p)
            .unwrap()
            .spp
    };
    assert!(spp("ratio", 1) >= spp("ratio", 0));
}

#[test]
fn bad_study_files_name_the_file_and_key() {
    let cases = [
        (STUDY.replace("repeats = 2", "repeats = 2\nrepeat = 3"), "repeat"),
        (STUDY.replace("spp = [4, 16, 64]", "spp = [4, 0]"), "budget.spp[1] = 0"),
        (
            STUDY.replace(
                "march_step = 4.0",
                "march_step = 4.0\nmedium_overrides = { smoke = { majorant = { type = \"global\" } } }",
            ),
            "configurations[1].medium_overrides.smoke",
        ),
        (STUDY.replace("name = \"march-coarse\"", "name = \"ratio\""), "configurations[1].name = ratio: duplicated"),
        // A key the configuration's estimator never reads (round 14c F4),
        // named as the study file names it, not as the flag.
        (
            STUDY.replace("transmittance = \"ray-march\"", "transmittance = \"ratio\""),
            "configurations[1]: march_step = 4: is the step of the ray-march transmittance",
        ),
        // A scene key the study sets is named where it is set (hostile
        // round 21 F02: blamed on the scene file, which does not hold it).
        (
            STUDY.replace("render = { jitter = false }", "render = { jitter = false, rr_depth = -1 }"),
            "render.rr_depth is set by the study's scene_overrides",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let f = setup(&format!("bad{i}"), text);
        let e = run(
            &f,
            &RunOptions {
                out: Some(f.parent().unwrap().join("out")),
                threads: Some(1),
                quiet: true,
                ..RunOptions::default()
            },
        )
        .err()
        .unwrap_or_else(|| panic!("case {i} was accepted"))
        .to_string();
        assert!(e.contains("tiny.toml") && e.contains(key), "case {i}: {e}");
        assert!(!e.contains("--"), "case {i} names a flag: {e}");
    }
}

/// `[breakdown]`: `breakdown.csv` has one row per Monte Carlo configuration
/// and depth bucket, the variance shares
/// of each configuration add up to 1, single scattering has nothing at
/// depth 2 or 3+ and nothing at depth 0 (a point light is never seen), and
/// the report has the section.
#[test]
fn a_breakdown_pass_writes_shares_by_depth() {
    let study = STUDY.replace("[metrics]", "[breakdown]\nspp = 8\n\n[metrics]");
    let f = setup("breakdown", &study);
    let out = f.parent().unwrap().join("out");
    run_quiet(&f, &out);
    let csv = std::fs::read_to_string(out.join("breakdown.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (cfg, ev, share, mean) = (
        col("config"),
        col("scattering_events"),
        col("variance_share"),
        col("mean_share"),
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 8, "{csv}");
    for name in ["ratio", "march-coarse"] {
        let mine: Vec<&Vec<String>> = rows.iter().filter(|r| r[cfg] == name).collect();
        assert_eq!(mine.len(), 4, "{csv}");
        let total: f64 = mine.iter().map(|r| r[share].parse::<f64>().unwrap()).sum();
        assert!((total - 1.0).abs() < 1e-9, "{name}: {total}");
        for r in &mine {
            let m: f64 = r[mean].parse().unwrap();
            let want_nonzero = r[ev] == "1";
            assert_eq!(m != 0.0, want_nonzero, "{name}: {r:?}");
        }
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("## Variance by scattering depth"),
        "{report}"
    );
}

/// A reference EXR of the wrong size is reported on `reference.file` (it
/// was reported on the first configuration, whose metrics failed).
#[test]
fn a_reference_file_of_the_wrong_size_names_reference_file() {
    let text = STUDY.replace(
        "type = \"raymarch\"\nstep = 0.005",
        "type = \"exr\"\nfile = \"ref.exr\"",
    );
    let f = setup("badref", &text);
    let small = voltrace::film::Image::new(2, 2);
    voltrace::output::write_exr(
        &f.parent().unwrap().join("ref.exr"),
        &small,
        &voltrace::output::RenderMetadata::default(),
    )
    .unwrap();
    let result = run(
        &f,
        &RunOptions {
            out: Some(f.parent().unwrap().join("out")),
            threads: Some(1),
            quiet: true,
            ..RunOptions::default()
        },
    );
    let Err(e) = result else {
        panic!("a 2x2 reference for a larger study must be refused");
    };
    let e = e.to_string();
    assert!(
        e.contains("tiny.toml") && e.contains("reference.file") && e.contains("2x2"),
        "{e}"
    );
    // A crop of a larger render, of the study's size: another camera
    // window (hostile round 20: accepted without a word).
    write_flat_reference(
        &f.parent().unwrap().join("ref.exr"),
        64,
        voltrace::output::RenderMetadata {
            extra: vec![
                ("crop".into(), "0,0,16,16".into()),
                ("image_size".into(), "32,32".into()),
            ],
            ..voltrace::output::RenderMetadata::default()
        },
    );
    let e = run_quiet_err(&f, &f.parent().unwrap().join("out-crop"));
    assert!(
        e.contains("reference.file") && e.contains("window 0,0,16,16 of a 32x32 render"),
        "{e}"
    );
}

fn run_quiet_err(study: &Path, out: &Path) -> String {
    match run(
        study,
        &RunOptions {
            out: Some(out.to_path_buf()),
            threads: Some(1),
            quiet: true,
            ..RunOptions::default()
        },
    ) {
        Ok(_) => panic!("the study must be refused"),
        Err(e) => e.to_string(),
    }
}

/// A Monte Carlo reference file rendered with a budget render's seed over
/// sample indices that render takes is refused: the budget render repeats
/// its random numbers (hostile round 16 F02: the same estimator read MSE 0,
/// efficiency inf; before the fix this study ran). Seed 3 is point 1 (16
/// spp), repeat 0 of the tiny study's budget (seed 1 + point x 2 + repeat):
/// a reference over samples 0..1024 shares 0..16 with it; one over
/// 16..1040 shares nothing and is accepted.
#[test]
fn a_reference_file_with_a_budget_renders_seed_is_refused() {
    let text = STUDY
        .replace(
            "type = \"raymarch\"\nstep = 0.005",
            "type = \"exr\"\nfile = \"ref.exr\"",
        )
        .replace("spp = [4, 16, 64]", "spp = [4, 16]");
    let f = setup("seedref", &text);
    let write_ref = |range: &str| {
        write_flat_reference(
            &f.parent().unwrap().join("ref.exr"),
            1024,
            voltrace::output::RenderMetadata {
                seed: 3,
                extra: vec![("sample_range".into(), range.into())],
                ..voltrace::output::RenderMetadata::default()
            },
        );
    };
    let options = RunOptions {
        out: Some(f.parent().unwrap().join("out")),
        threads: Some(1),
        quiet: true,
        ..RunOptions::default()
    };
    write_ref("0..1024");
    let Err(e) = run(&f, &options) else {
        panic!("a reference sharing a budget render's random numbers must be refused");
    };
    let e = e.to_string();
    assert!(
        e.contains("reference.file")
            && e.contains("seed 3")
            && e.contains("point 1, repeat 0")
            && e.contains("--seed"),
        "{e}"
    );
    write_ref("16..1040");
    let r = run(&f, &options).unwrap_or_else(|e| panic!("disjoint samples: {e}"));
    assert_eq!(r.measured, 2 * 2 * 2);
}

/// A reference file of another path depth than the study's renders is
/// warned about in the report (hostile round 17 F02: a single-scattering
/// study against a 64-bounce file read every unbiased configuration biased,
/// z 343, and the report said nothing of why; before the fix no warning).
/// The tiny scene has `max_depth = 1`.
#[test]
fn a_reference_file_of_another_depth_is_warned_about() {
    let text = one_point("type = \"exr\"\nfile = \"ref.exr\"");
    let f = setup("depthref", &text);
    let d = f.parent().unwrap().to_path_buf();
    let report = |depth: &str| {
        write_flat_reference(
            &d.join("ref.exr"),
            64,
            voltrace::output::RenderMetadata {
                seed: 1000,
                extra: vec![("max_depth".into(), depth.into())],
                ..voltrace::output::RenderMetadata::default()
            },
        );
        let out = d.join(format!("out-{depth}"));
        let r = run_quiet(&f, &out);
        std::fs::read_to_string(r.out.join("report.md")).unwrap()
    };
    let same = report("1");
    assert!(!same.contains("**warning**: reference.file"), "{same}");
    let deep = report("64");
    assert!(
        deep.contains("was rendered with max_depth 64") && deep.contains("take max_depth 1"),
        "{deep}"
    );
}

/// A study's fingerprints cover the files its scene reads (hostile round 5:
/// they hashed the scene's TOML text alone, so after an edited mesh a rerun
/// kept the old reference and every row: "0 renders measured").
#[test]
fn an_edited_asset_re_measures_the_study() {
    let f = setup(
        "edited-asset",
        r#"
title = "edited asset"
scene = "tiny-scene.toml"
[reference]
type = "render"
spp = 8
[budget]
spp = [2]
repeats = 1
[[configurations]]
name = "ratio"
transmittance = "ratio"
"#,
    );
    let d = f.parent().unwrap();
    // The tiny scene plus an opaque floor read from an OBJ file.
    let floor =
        |y: f32| format!("v -2 {y} -2\nv 2 {y} -2\nv 2 {y} 2\nv -2 {y} 2\nf 1 3 2\nf 1 4 3\n");
    std::fs::write(d.join("floor.obj"), floor(-1.0)).unwrap();
    let text = scene()
        + "\n[materials.floor]\ntype = \"diffuse\"\nalbedo = 0.5\n\
           [[meshes]]\nfile = \"floor.obj\"\nmaterial = \"floor\"\n";
    std::fs::write(d.join("tiny-scene.toml"), text).unwrap();
    let out = d.join("out");
    let first = run_quiet(&f, &out);
    assert_eq!((first.measured, first.skipped), (1, 0));
    assert_eq!(run_quiet(&f, &out).skipped, 1, "unchanged: kept");
    // The same scene text, the floor moved.
    std::fs::write(d.join("floor.obj"), floor(-0.9)).unwrap();
    let again = run_quiet(&f, &out);
    assert_eq!(
        (again.measured, again.skipped),
        (1, 0),
        "the floor moved: the reference and the row are measured again"
    );
    assert_ne!(again.rows[0].key, first.rows[0].key);
}

/// A configuration's label is not part of what it measures: a rerun after a
/// relabel re-measures nothing and writes the new label into every table
/// (hostile round 20 F04: results.csv and results.json kept the old one,
/// the report the new one).
#[test]
fn a_relabelled_configuration_is_relabelled_in_every_table() {
    let text = one_point("type = \"raymarch\"\nstep = 0.005");
    let f = setup("relabel", &text);
    let out = f.parent().unwrap().join("out");
    let first = run_quiet(&f, &out);
    assert_eq!(first.measured, 2);
    std::fs::write(
        &f,
        text.replace(
            "name = \"ratio\"\n",
            "name = \"ratio\"\nlabel = \"ratio tracking, relabelled\"\n",
        ),
    )
    .unwrap();
    let again = run_quiet(&f, &out);
    assert_eq!((again.measured, again.skipped), (0, 2));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    for table in [&csv, &json] {
        assert!(table.contains("ratio tracking, relabelled"), "{table}");
    }
    assert!(
        again
            .rows
            .iter()
            .filter(|r| r.config == "ratio")
            .all(|r| r.label == "ratio tracking, relabelled")
    );
}

/// The study's cached reference carries the header a render writes
/// (hostile round 20 F03: six `voltrace.*` attributes, so that, reused as
/// an `exr` reference, it escaped the depth check), whether rendered in
/// one piece or merged from parts.
#[test]
fn the_cached_reference_has_a_renders_header() {
    let text = one_point("type = \"render\"\nspp = 16\nseed = 999");
    let f = setup("cached-header", &text);
    let d = f.parent().unwrap().to_path_buf();
    let attrs = |file: &Path| {
        let (_, attrs) = voltrace::output::read_exr(file).unwrap();
        attrs
            .into_iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
    };
    let has = |a: &[String], s: &str| a.iter().any(|x| x == s);
    // One piece.
    let one = run_quiet(&f, &d.join("one"));
    assert!(one.measured > 0);
    let a = attrs(&d.join("one/cache/reference.exr"));
    for want in [
        "voltrace.max_depth=1",
        "voltrace.integrator=volpath",
        "voltrace.status=complete",
        "voltrace.f32_overflow_pixels=0",
        "voltrace.sample_range=0..16",
    ] {
        assert!(has(&a, want), "{want} not in {a:?}");
    }
    assert!(
        a.iter().any(|x| x.starts_with("voltrace.scene_hash=")),
        "{a:?}"
    );
    assert!(
        a.iter()
            .any(|x| x.starts_with("voltrace.study_reference_key=")),
        "{a:?}"
    );
    // Merged from two parts: the same pixels and attributes.
    let parts = d.join("parts");
    let stage = |stage: Stage| {
        run(
            &f,
            &RunOptions {
                out: Some(parts.clone()),
                quiet: true,
                stage,
                ..RunOptions::default()
            },
        )
        .unwrap_or_else(|e| panic!("{stage:?}: {e}"));
    };
    for index in 0..2 {
        stage(Stage::ReferencePart { index, count: 2 });
    }
    stage(Stage::ReferenceMerge);
    let b = attrs(&parts.join("cache/reference.exr"));
    for want in [
        "voltrace.max_depth=1",
        "voltrace.sample_range=0..16",
        "voltrace.study_reference_parts=2",
    ] {
        assert!(has(&b, want), "{want} not in {b:?}");
    }
    // Reused as an `exr` reference of a study of another depth: warned.
    std::fs::copy(d.join("one/cache/reference.exr"), d.join("ref.exr")).unwrap();
    let deeper = text
        .replace(
            "type = \"render\"\nspp = 16\nseed = 999",
            "type = \"exr\"\nfile = \"ref.exr\"",
        )
        .replace("[metrics]", "[render]\nmax_depth = 3\n\n[metrics]");
    std::fs::write(&f, deeper).unwrap();
    let r = run_quiet(&f, &d.join("deeper"));
    let report = std::fs::read_to_string(r.out.join("report.md")).unwrap();
    assert!(report.contains("was rendered with max_depth 1"), "{report}");
}
