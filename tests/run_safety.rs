//! Long and split runs that could lose work or mislead (hostile round 8,
//! 2026-12-24): a `--checkpoint` path overwrote any file (the scene file, an
//! image) and any unfinished checkpoint; `merge` could write over one of its
//! parts; an interrupted shard's leftover `part-I.partial.npz` matched the
//! merge's glob after the task was re-run; a time limit that cannot act, or
//! `--spp` under the ray marcher, were ignored without a word; and settings
//! that change the image were missing from the EXR header. Each test fails
//! at the parent commit.

mod common;

use common::{bytes, exr_attribute, run_err, run_ok, run_unfinished, tmp_dir, with};
use voltrace::output::attributes;

const BASE: [&str; 8] = [
    "render",
    "--resolution",
    "8,6",
    "--threads",
    "1",
    "--no-timings",
    "--spp",
    "8",
];

#[test]
fn a_checkpoint_path_never_overwrites_what_is_not_a_finished_checkpoint() {
    let d = tmp_dir("run_safety_checkpoint");
    // Not a part file's extension: refused before rendering.
    let e = run_err(
        &d,
        &with(&BASE, &["--out", "a.exr", "--checkpoint", "scene.toml"]),
    );
    assert!(e.contains("extension .npz"), "{e}");
    // An existing file that is not a checkpoint stays as it was.
    std::fs::write(d.join("keep.npz"), b"precious").unwrap();
    let e = run_err(
        &d,
        &with(&BASE, &["--out", "a.exr", "--checkpoint", "keep.npz"]),
    );
    assert!(e.contains("not a voltrace checkpoint"), "{e}");
    assert_eq!(bytes(&d.join("keep.npz")), b"precious");
    // An unfinished checkpoint (a time limit stops after the first pass of
    // one sample) is kept for --resume, which then finishes it.
    run_ok(
        &d,
        &with(
            &BASE,
            &[
                "--out",
                "b.exr",
                "--checkpoint",
                "c.npz",
                "--time-limit",
                "1e-9",
                "--samples-per-pass",
                "1",
            ],
        ),
    );
    let before = bytes(&d.join("c.npz"));
    let e = run_err(
        &d,
        &with(&BASE, &["--out", "b.exr", "--checkpoint", "c.npz"]),
    );
    assert!(
        e.contains("unfinished render") && e.contains("--resume c.npz"),
        "{e}"
    );
    assert_eq!(bytes(&d.join("c.npz")), before);
    run_ok(&d, &with(&BASE, &["--out", "b.exr", "--resume", "c.npz"]));
    // A finished checkpoint may be replaced by a fresh run.
    run_ok(
        &d,
        &with(&BASE, &["--out", "b.exr", "--checkpoint", "c.npz"]),
    );
}

#[test]
fn merge_does_not_write_over_one_of_its_parts() {
    let d = tmp_dir("run_safety_merge");
    run_ok(&d, &with(&BASE, &["--samples", "0..4", "--out", "a.npz"]));
    run_ok(&d, &with(&BASE, &["--samples", "4..8", "--out", "b.npz"]));
    let a = bytes(&d.join("a.npz"));
    let e = run_err(&d, &["merge", "a.npz", "b.npz", "--out", "a.npz"]);
    assert!(e.contains("is one of the parts"), "{e}");
    assert_eq!(bytes(&d.join("a.npz")), a);
    run_ok(&d, &["merge", "a.npz", "b.npz", "--out", "m.exr"]);
}

/// A finished re-run of a task removes what an interrupted run of the same
/// output left (`NAME.partial.npz`), so the merge's `part-*.npz` sees one
/// part per task. The leftover is made here by copying a part (an
/// interrupted run writes the same kind of file).
#[test]
fn a_finished_rerun_removes_the_interrupted_runs_leftover() {
    let d = tmp_dir("run_safety_partial");
    run_ok(&d, &with(&BASE, &["--shard", "0/2", "--out", "part-0.npz"]));
    run_ok(&d, &with(&BASE, &["--shard", "1/2", "--out", "part-1.npz"]));
    std::fs::copy(d.join("part-1.npz"), d.join("part-1.partial.npz")).unwrap();
    let e = run_err(
        &d,
        &[
            "merge",
            "part-0.npz",
            "part-1.npz",
            "part-1.partial.npz",
            "--out",
            "m.exr",
        ],
    );
    assert!(e.contains("overlapping") && e.contains("delete it"), "{e}");
    run_ok(&d, &with(&BASE, &["--shard", "1/2", "--out", "part-1.npz"]));
    assert!(!d.join("part-1.partial.npz").exists());
    run_ok(&d, &["merge", "part-0.npz", "part-1.npz", "--out", "m.exr"]);
}

#[test]
fn flags_that_cannot_act_are_said_to_or_refused() {
    let d = tmp_dir("run_safety_flags");
    let e = run_ok(
        &d,
        &with(
            &BASE,
            &[
                "--out",
                "a.exr",
                "--time-limit",
                "1",
                "--samples-per-pass",
                "all",
            ],
        ),
    );
    assert!(e.contains("warning: the time limit"), "{e}");
    let e = run_ok(
        &d,
        &with(
            &BASE,
            &[
                "--out",
                "b.exr",
                "--integrator",
                "raymarch",
                "--step",
                "0.2",
            ],
        ),
    );
    assert!(
        e.contains("--spp 8 does not apply to the ray marcher"),
        "{e}"
    );
    let e = run_err(&d, &["render", "--pixel", "0,0", "--time-limit", "1"]);
    assert!(e.contains("do not apply"), "{e}");
}

#[test]
fn the_header_records_every_setting_that_changes_the_image() {
    let d = tmp_dir("run_safety_header");
    let scene = common::scenes_dir().join("smoke.toml");
    let scene = scene.to_str().unwrap();
    let mut settings = Vec::new();
    for (name, extra) in [
        ("a.exr", &[][..]),
        ("b.exr", &["--distance-sampling", "equiangular"][..]),
        ("c.exr", &["--nee-mis", "null-scattering"][..]),
        (
            "d.exr",
            &["--transmittance", "ray-march", "--march-step", "0.2"][..],
        ),
    ] {
        let mut args = with(&BASE, &[scene, "--out", name]);
        args.extend_from_slice(extra);
        run_ok(&d, &args);
        let s = exr_attribute(&d.join(name), attributes::SETTINGS).expect("settings attribute");
        assert!(
            exr_attribute(&d.join(name), attributes::SETTINGS_HASH).is_some(),
            "{name}"
        );
        settings.push(s);
    }
    assert!(
        settings[1].contains("distance_sampling: Equiangular"),
        "{}",
        settings[1]
    );
    assert!(settings[3].contains("step: 0.2"), "{}", settings[3]);
    for i in 0..settings.len() {
        for j in 0..i {
            assert_ne!(settings[i], settings[j], "renders {i} and {j}");
        }
    }
}

/// The output and the checkpoint are compared as files, not as strings, and
/// a time-limited part is named by the merge as incomplete, finished in
/// place by `--resume P --out P`, and then merges to the one-piece render.
#[test]
fn paths_are_compared_as_files_and_incomplete_parts_are_named() {
    let d = tmp_dir("run_safety_same_file");
    let e = run_err(
        &d,
        &with(&BASE, &["--out", "p.npz", "--checkpoint", "./p.npz"]),
    );
    assert!(e.contains("the same file as the output"), "{e}");
    let shard = |i: &'static str, extra: &[&'static str]| {
        let mut a = with(&BASE, &["--shard", i, "--samples-per-pass", "1"]);
        a.extend_from_slice(extra);
        a
    };
    run_unfinished(
        &d,
        &shard("0/2", &["--out", "p0.npz", "--time-limit", "1e-9"]),
    );
    run_ok(&d, &shard("1/2", &["--out", "p1.npz"]));
    let e = run_err(&d, &["merge", "p0.npz", "p1.npz", "--out", "m.exr"]);
    assert!(
        e.contains("incomplete parts: p0.npz holds 1 of its 4")
            && e.contains("--resume p0.npz --out p0.npz"),
        "{e}"
    );
    run_ok(&d, &with(&BASE, &["--resume", "p0.npz", "--out", "p0.npz"]));
    run_ok(&d, &["merge", "p0.npz", "p1.npz", "--out", "m.exr"]);
    run_ok(&d, &with(&BASE, &["--out", "whole.exr"]));
    let (a, _) = voltrace::output::read_exr(&d.join("m.exr")).unwrap();
    let (b, _) = voltrace::output::read_exr(&d.join("whole.exr")).unwrap();
    assert_eq!(a.mean, b.mean);
    let e = run_ok(
        &d,
        &with(
            &BASE,
            &[
                "--out",
                "w.exr",
                "--checkpoint",
                "w.npz",
                "--checkpoint-every",
                "1",
                "--samples-per-pass",
                "all",
            ],
        ),
    );
    assert!(e.contains("warning: periodic checkpoints"), "{e}");
}

/// `--time-limit none` switches off a limit the scene file sets (only a huge
/// number could before).
#[test]
fn a_scene_time_limit_can_be_switched_off() {
    let d = tmp_dir("run_safety_time_limit_none");
    let text = voltrace::scene::default::DEFAULT_SCENE.replacen(
        "[render]",
        "[render]\ntime_limit = 1e-9",
        1,
    );
    std::fs::write(d.join("limited.toml"), text).unwrap();
    let args = |out: &'static str, extra: &[&'static str]| {
        let mut a = vec![
            "render",
            "limited.toml",
            "--resolution",
            "8,6",
            "--threads",
            "1",
            "--spp",
            "8",
            "--samples-per-pass",
            "1",
            "--out",
            out,
        ];
        a.extend_from_slice(extra);
        a
    };
    run_ok(&d, &args("a.exr", &[]));
    assert_eq!(
        exr_attribute(&d.join("a.exr"), attributes::STATUS).as_deref(),
        Some("time_limit")
    );
    run_ok(&d, &args("b.exr", &["--time-limit", "none"]));
    assert_eq!(
        exr_attribute(&d.join("b.exr"), attributes::STATUS).as_deref(),
        Some("complete")
    );
    assert_eq!(
        exr_attribute(&d.join("b.exr"), attributes::TIME_LIMIT).as_deref(),
        Some("none")
    );
    run_err(&d, &args("c.exr", &["--time-limit", "inf"]));
}

/// Round 9 on the guards: a finished run removes only its own render's
/// leftover (another render's resumable `NAME.partial.npz` was deleted); a
/// fresh run refuses to replace an unfinished part, and `--checkpoint` a
/// finished part; an interrupted part's leftover resumes into its proper
/// name; warnings are printed under --quiet; settings that never change the
/// image (the preview's exposure) do not split a render's identity.
#[test]
fn guards_keep_other_renders_and_unfinished_parts() {
    let d = tmp_dir("run_safety_round9");
    // Another render's leftover (other seed) is left in place, with a warning.
    run_ok(
        &d,
        &with(
            &BASE,
            &["--samples", "0..4", "--seed", "5", "--out", "other.npz"],
        ),
    );
    std::fs::rename(d.join("other.npz"), d.join("p.partial.npz")).unwrap();
    let e = run_ok(
        &d,
        &with(&BASE, &["--samples", "0..4", "--out", "p.npz", "-q"]),
    );
    assert!(e.contains("left p.partial.npz in place"), "{e}");
    assert!(d.join("p.partial.npz").exists());
    // An unfinished part is not replaced by a fresh run; a finished part is
    // not taken as a checkpoint.
    run_unfinished(
        &d,
        &with(
            &BASE,
            &[
                "--samples",
                "0..4",
                "--samples-per-pass",
                "1",
                "--time-limit",
                "1e-9",
                "--out",
                "u.npz",
            ],
        ),
    );
    let e = run_err(&d, &with(&BASE, &["--samples", "0..4", "--out", "u.npz"]));
    assert!(e.contains("unfinished render"), "{e}");
    let e = run_err(
        &d,
        &with(&BASE, &["--out", "x.exr", "--checkpoint", "p.npz"]),
    );
    assert!(e.contains("finished part file, not a checkpoint"), "{e}");
    // A part's leftover resumes into its proper name, which then merges.
    std::fs::rename(d.join("u.npz"), d.join("v.partial.npz")).unwrap();
    run_ok(
        &d,
        &with(&BASE, &["--resume", "v.partial.npz", "--out", "v.npz"]),
    );
    assert!(!d.join("v.partial.npz").exists());
    run_ok(&d, &with(&BASE, &["--samples", "4..8", "--out", "w.npz"]));
    run_ok(&d, &["merge", "v.npz", "w.npz", "--out", "vw.exr"]);
    // Warnings under --quiet.
    let e = run_ok(
        &d,
        &with(
            &BASE,
            &[
                "--out",
                "q.exr",
                "-q",
                "--time-limit",
                "1",
                "--samples-per-pass",
                "all",
            ],
        ),
    );
    assert!(e.contains("warning: the time limit"), "{e}");
    // Another preview exposure is the same render (the exposure is not in
    // its identity), but not the same preview: merge refuses the pair for
    // that reason alone, naming both values (hostile round 14a F1: the
    // first part's exposure was used without a word).
    let text = voltrace::scene::default::DEFAULT_SCENE.replacen(
        "[render]",
        "[render]\npreview_exposure = 2.0",
        1,
    );
    std::fs::write(d.join("bright.toml"), text).unwrap();
    let mut args = with(
        &BASE,
        &["bright.toml", "--samples", "4..8", "--out", "b.npz"],
    );
    args.remove(0);
    args.insert(0, "render");
    run_ok(&d, &args);
    let e = run_err(&d, &["merge", "v.npz", "b.npz", "--out", "vb.exr"]);
    assert!(
        e.contains("v.npz has render.preview_exposure = 0 and b.npz has 2")
            && !e.contains("not parts of the same render"),
        "{e}"
    );
}

/// A leftover `o.partial.exr` of the same render is removed only if it holds
/// no more samples per pixel than the output just written (hostile round
/// 14a F5: a render whose own `--out` was `o.partial.exr`, stopped by its
/// time limit at 804 samples per pixel, was deleted by a 45-sample run of
/// the same render to `o.exr`). One with fewer is removed, as before.
#[test]
fn a_partial_image_with_more_samples_is_not_removed() {
    let d = tmp_dir("run_safety_finished_partial");
    let timed = |out: &'static str, limit: &'static str| {
        with(
            &BASE[..6],
            &[
                "--spp",
                "1000000",
                "--samples-per-pass",
                "1",
                "--time-limit",
                limit,
                "--out",
                out,
            ],
        )
    };
    run_ok(&d, &timed("o.partial.exr", "1"));
    let kept = bytes(&d.join("o.partial.exr"));
    let e = run_ok(&d, &timed("o.exr", "0.001"));
    assert!(e.contains("left o.partial.exr in place"), "{e}");
    assert_eq!(bytes(&d.join("o.partial.exr")), kept);
    assert!(d.join("o.partial.png").exists());
    // The longer run supersedes the shorter one's image.
    std::fs::rename(d.join("o.exr"), d.join("o.partial.exr")).unwrap();
    run_ok(&d, &timed("o.exr", "1"));
    assert!(!d.join("o.partial.exr").exists() && !d.join("o.partial.png").exists());
}
