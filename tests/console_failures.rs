//! Unwritable stdout or stderr (hostile round 14c F3): `println!` and
//! `eprintln!` panicked on `> /dev/full`, `2> /dev/full` or a closed pipe,
//! and the binary exited with status 101 even after writing its image. A
//! command's result that cannot be written is now an error (exit 1, said on
//! stderr; a reader that has gone is a quiet exit 141), and diagnostics that
//! cannot be written never change what a render writes or how it exits.

mod common;

use std::fs::File;
use std::path::Path;
use std::process::{Output, Stdio};

use common::{bytes, run_ok, scenes_dir, tmp_dir, voltrace, with};

/// A tiny render; the thread count is given separately (the image does not
/// depend on it).
const BASE: [&str; 6] = [
    "render",
    "--resolution",
    "8,6",
    "--no-timings",
    "--spp",
    "8",
];

/// A one-pixel estimate of `scene` (`--no-timings` is of the EXR header,
/// and `--pixel` writes none: the flag would be refused).
fn pixel_args(scene: &str) -> Vec<&str> {
    let mut v: Vec<&str> = BASE
        .iter()
        .copied()
        .filter(|a| *a != "--no-timings")
        .collect();
    v.extend_from_slice(&[scene, "--pixel", "3,3"]);
    v
}

fn full() -> File {
    File::options()
        .write(true)
        .open("/dev/full")
        .expect("open /dev/full")
}

/// Runs the binary in `dir` with stdout (`out`) and/or stderr (`err`) on
/// /dev/full; the other streams are captured.
fn run_full(dir: &Path, args: &[&str], out: bool, err: bool) -> Output {
    let mut c = voltrace(dir);
    c.args(args).stdin(Stdio::null());
    c.stdout(if out { full().into() } else { Stdio::piped() });
    c.stderr(if err { full().into() } else { Stdio::piped() });
    c.output().expect("run voltrace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_result_that_cannot_be_written_is_an_error_not_a_panic() {
    let d = tmp_dir("console_stdout_full");
    let fog = scenes_dir().join("fog-box.toml");
    let fog = fog.to_str().unwrap();
    let pixel = pixel_args(fog);
    let o = run_full(&d, &pixel, true, false);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("cannot write the result to stdout") && e.contains("No space left"),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");

    run_ok(&d, &with(&BASE, &[fog, "--out", "a.exr"]));
    let o = run_full(&d, &["compare", "a.exr", "a.exr"], true, false);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("cannot write the result to stdout"), "{e}");

    // Help is a result too (clap's own exit ignored the failed write, exit 0).
    let o = run_full(&d, &["--help"], true, false);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    // Both streams full: still a failure, still no panic.
    let o = run_full(&d, &pixel, true, true);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn a_reader_that_has_gone_ends_the_command_quietly() {
    let d = tmp_dir("console_broken_pipe");
    let fog = scenes_dir().join("fog-box.toml");
    // Enough samples of the one pixel that the read end is closed long
    // before the estimate is printed.
    let args = [
        "render",
        fog.to_str().unwrap(),
        "--resolution",
        "8,6",
        "--spp",
        "200000",
        "--pixel",
        "3,3",
    ];
    let mut child = voltrace(&d)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start voltrace");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("wait for voltrace");
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(141), "{e}");
    assert!(!e.contains("panicked") && !e.contains("error"), "{e}");
}

#[test]
fn diagnostics_that_cannot_be_written_do_not_change_the_render() {
    let d = tmp_dir("console_stderr_full");
    let fog = scenes_dir().join("fog-box.toml");
    let fog = fog.to_str().unwrap();
    run_ok(
        &d,
        &with(&BASE, &[fog, "--out", "ref.exr", "--threads", "1"]),
    );
    // The summary, a warning (the capped thread count), the JSON progress
    // lines and the periodic checkpoint's note all go to a full stderr.
    for (i, extra) in [
        &["--out", "a.exr", "--threads", "1"][..],
        &["--out", "b.exr", "--threads", "100000"],
        &["--out", "c.exr", "--threads", "1", "--progress", "json"],
        &[
            "--out",
            "d.exr",
            "--threads",
            "1",
            "--checkpoint",
            "d.npz",
            "--samples-per-pass",
            "2",
        ],
    ]
    .into_iter()
    .enumerate()
    {
        let o = run_full(&d, &with(&with(&BASE, &[fog]), extra), false, true);
        assert_eq!(o.status.code(), Some(0), "run {i}: {extra:?}");
        let exr = d.join(extra[1]);
        assert_eq!(bytes(&exr), bytes(&d.join("ref.exr")), "{extra:?}");
        assert_eq!(
            bytes(&exr.with_extension("png")),
            bytes(&d.join("ref.png")),
            "{extra:?}"
        );
    }
    // The pixel estimate still reaches stdout.
    let o = run_full(&d, &pixel_args(fog), false, true);
    assert_eq!(o.status.code(), Some(0));
    assert!(text(&o.stdout).starts_with("pixel (3, 3):"));
    // A failing command keeps its status (1, not 101) when its error
    // message cannot be written.
    let o = run_full(&d, &with(&BASE, &["missing.toml"]), false, true);
    assert_eq!(o.status.code(), Some(1));
    // `voltrace phase` says `wrote ...` on stderr.
    let o = run_full(
        &d,
        &[
            "phase",
            "{ type = \"hg\", g = 0.5 }",
            "--samples",
            "1000",
            "--out",
            "p.png",
        ],
        false,
        true,
    );
    assert_eq!(o.status.code(), Some(0));
    assert!(bytes(&d.join("p.png")).starts_with(b"\x89PNG"));
}
