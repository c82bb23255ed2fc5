//! `--resume auto`, the part's own state file and the time-limited part's
//! exit status (hostile round 10, 2026-12-24): the shipped Slurm array
//! script re-ran an interrupted or timed-out task from sample 0 (and a
//! second interruption replaced 15090 spp of saved work with 7511), a
//! time-limited part exited 0 so that the `afterok` merge started and
//! failed, a re-run without `SHARDS` in its environment replaced a finished
//! part with the whole render, and a part damaged on disk merged into a
//! wrong pixel without a word. Each test fails at the parent commit.

mod common;

use common::{bytes, run_err, run_ok, tmp_dir, voltrace, with};

const BASE: [&str; 10] = [
    "render",
    "--resolution",
    "8,6",
    "--threads",
    "1",
    "--no-timings",
    "--spp",
    "8",
    "--samples-per-pass",
    "1",
];

/// Exit status and stderr.
fn run(d: &std::path::Path, args: &[&str]) -> (Option<i32>, String) {
    let out = voltrace(d).args(args).output().expect("run voltrace");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_same_command_continues_a_part_until_it_is_finished_and_then_does_nothing() {
    let d = tmp_dir("resume_auto_part");
    let task = with(
        &BASE,
        &["--shard", "0/2", "--out", "p.npz", "--resume", "auto"],
    );
    // The whole shard in one go, for the bytes.
    run_ok(&d, &with(&BASE, &["--shard", "0/2", "--out", "whole.npz"]));
    // A time limit stops after the first pass: written, resumable, and not a
    // success (75, EX_TEMPFAIL), so that an `afterok` merge does not start.
    let (code, e) = run(&d, &with(&task, &["--time-limit", "1e-9"]));
    assert_eq!(code, Some(75), "{e}");
    assert!(
        e.contains("unfinished: p.npz holds 1 of its 4 samples per pixel")
            && e.contains("--resume auto"),
        "{e}"
    );
    let (meta, _) = voltrace::render::part::read_header(&d.join("p.npz")).unwrap();
    assert!(
        !meta.complete && meta.spp_done == [1, 1],
        "{:?}",
        meta.spp_done
    );
    // So does a part with a checkpoint of its own.
    let (code, e) = run(
        &d,
        &with(
            &BASE,
            &[
                "--shard",
                "0/2",
                "--out",
                "q.npz",
                "--checkpoint",
                "qc.npz",
                "--time-limit",
                "1e-9",
            ],
        ),
    );
    assert_eq!(code, Some(75), "{e}");
    // The same command again continues it (before: started from sample 0,
    // or was refused) and finishes it bit for bit.
    let e = run_ok(&d, &task);
    assert!(e.contains("--resume auto: continuing p.npz"), "{e}");
    assert_eq!(bytes(&d.join("p.npz")), bytes(&d.join("whole.npz")));
    // Once more: a finished part of this render is left as it is.
    let e = run_ok(&d, &task);
    assert!(
        e.contains("p.npz: already holds this render's samples 0..4: nothing to do"),
        "{e}"
    );
    assert_eq!(bytes(&d.join("p.npz")), bytes(&d.join("whole.npz")));
}

#[test]
fn an_interrupted_attempt_is_continued_into_the_proper_name() {
    let d = tmp_dir("resume_auto_partial");
    run_ok(&d, &with(&BASE, &["--shard", "1/2", "--out", "whole.npz"]));
    // An interrupted attempt's state is a part file named NAME.partial.npz
    // (a time-limited part stands in for it here: the same kind of file).
    let (code, e) = run(
        &d,
        &with(
            &BASE,
            &[
                "--shard",
                "1/2",
                "--out",
                "early.npz",
                "--time-limit",
                "1e-9",
            ],
        ),
    );
    assert_eq!(code, Some(75), "{e}");
    std::fs::rename(d.join("early.npz"), d.join("p.partial.npz")).unwrap();
    let e = run_ok(
        &d,
        &with(
            &BASE,
            &["--shard", "1/2", "--out", "p.npz", "--resume", "auto"],
        ),
    );
    assert!(e.contains("continuing p.partial.npz"), "{e}");
    assert_eq!(bytes(&d.join("p.npz")), bytes(&d.join("whole.npz")));
    assert!(
        !d.join("p.partial.npz").exists(),
        "the superseded state is left"
    );
}

#[test]
fn another_render_at_the_output_is_never_replaced() {
    let d = tmp_dir("resume_auto_other");
    run_ok(&d, &with(&BASE, &["--shard", "0/2", "--out", "p.npz"]));
    let before = bytes(&d.join("p.npz"));
    // Another shard (an array whose numbering changed), the whole range (a
    // re-run whose environment lost SHARDS), another seed: each an error
    // naming the file, and the part stays.
    for (extra, want) in [
        (&["--shard", "1/2"][..], "it holds sample indices 0..4"),
        (&[][..], "this run renders 0..8"),
        (&["--shard", "0/2", "--seed", "9"][..], "seed"),
    ] {
        let mut a = with(&BASE, &["--out", "p.npz", "--resume", "auto"]);
        a.extend_from_slice(extra);
        let e = run_err(&d, &a);
        assert!(
            e.contains("p.npz") && e.contains("--resume auto: ") && e.contains(want),
            "{extra:?}: {e}"
        );
        assert_eq!(bytes(&d.join("p.npz")), before, "{extra:?}");
    }
    // The same sample indices of a render of another spp (round 11: taken
    // as "nothing to do", or extended past its range).
    let other_spp: Vec<&str> = BASE
        .iter()
        .map(|&a| if a == "8" { "16" } else { a })
        .chain(["--samples", "0..4", "--out", "p.npz", "--resume", "auto"])
        .collect();
    assert!(other_spp.windows(2).any(|w| w == ["--spp", "16"]));
    let e = run_err(&d, &other_spp);
    assert!(e.contains("8-spp render") && e.contains("at 16 spp"), "{e}");
    assert_eq!(bytes(&d.join("p.npz")), before);
    std::fs::write(d.join("q.npz"), b"not a part").unwrap();
    let e = run_err(
        &d,
        &with(
            &BASE,
            &["--shard", "0/2", "--out", "q.npz", "--resume", "auto"],
        ),
    );
    assert!(e.contains("not a voltrace checkpoint or part file"), "{e}");
    // An image render without a checkpoint has nothing to continue.
    let e = run_err(&d, &with(&BASE, &["--out", "a.exr", "--resume", "auto"]));
    assert!(e.contains("has neither"), "{e}");
}

#[test]
fn an_image_render_continues_its_checkpoint() {
    let d = tmp_dir("resume_auto_checkpoint");
    run_ok(&d, &with(&BASE, &["--out", "whole.exr"]));
    let task = with(
        &BASE,
        &[
            "--out",
            "a.exr",
            "--checkpoint",
            "c.npz",
            "--resume",
            "auto",
        ],
    );
    // A first run stopped by a time limit writes its image and checkpoint
    // (an image render stopped by its limit is a finished render: exit 0).
    run_ok(&d, &with(&task, &["--time-limit", "1e-9"]));
    let e = run_ok(&d, &task);
    assert!(e.contains("continuing c.npz"), "{e}");
    let (a, _) = voltrace::output::read_exr(&d.join("a.exr")).unwrap();
    let (b, _) = voltrace::output::read_exr(&d.join("whole.exr")).unwrap();
    assert_eq!(a.mean, b.mean);
}

/// One bit flipped in a part's data (a flaky shared file system): the zip
/// entry's stored CRC-32 was never checked, and the merge wrote a wrong
/// pixel with exit 0.
#[test]
fn a_damaged_part_is_refused() {
    let d = tmp_dir("resume_auto_damaged");
    for i in ["0", "1"] {
        run_ok(
            &d,
            &with(
                &BASE,
                &["--shard", &format!("{i}/2"), "--out", &format!("p{i}.npz")],
            ),
        );
    }
    run_ok(&d, &["merge", "p0.npz", "p1.npz", "--out", "good.exr"]);
    let mut b = bytes(&d.join("p1.npz"));
    let name = b"bins.npy";
    let at = b
        .windows(name.len())
        .position(|w| w == name)
        .expect("bins.npy entry");
    let data = at + b[at..].windows(6).position(|w| w == b"\x93NUMPY").unwrap() + 200;
    b[data] ^= 0x40;
    std::fs::write(d.join("p1.npz"), &b).unwrap();
    let e = run_err(&d, &["merge", "p0.npz", "p1.npz", "--out", "bad.exr"]);
    assert!(e.contains("p1.npz") && e.contains("damaged"), "{e}");
    assert!(!d.join("bad.exr").exists());
}
