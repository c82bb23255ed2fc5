//! Interruption: the real binary, stopped by SIGINT or killed with SIGKILL
//! after a periodic checkpoint, resumes to an image bitwise equal to an
//! uninterrupted render, and never touches an existing output file; without
//! a checkpoint (tile at a time) SIGINT keeps whole tiles.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{bytes, exr_attribute, run_ok, scenes_dir, tmp_dir, voltrace};
use voltrace::output::attributes;

/// A render long enough to checkpoint a few times (a few seconds).
fn args(out: &str) -> Vec<String> {
    let scene = scenes_dir().join("sky-noon.toml");
    [
        "render",
        scene.to_str().unwrap(),
        "--resolution",
        "32,24",
        "--spp",
        "5000",
        "--threads",
        "2",
        "--no-timings",
        "-q",
        "--out",
        out,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// The uninterrupted render, once per test binary.
fn reference() -> &'static Vec<u8> {
    static REF: OnceLock<Vec<u8>> = OnceLock::new();
    REF.get_or_init(|| {
        let d = tmp_dir("interrupt_reference");
        let a = args("ref.exr");
        run_ok(&d, &a.iter().map(String::as_str).collect::<Vec<_>>());
        bytes(&d.join("ref.exr"))
    })
}

fn spawn(dir: &Path, args: &[String]) -> Child {
    voltrace(dir).args(args).spawn().expect("start voltrace")
}

/// Waits until `path` exists; panics (after killing the child) if the child
/// ends first or it takes a minute.
fn wait_for(child: &mut Child, path: &Path) {
    let start = Instant::now();
    while !path.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the render ended ({status}) before {} appeared",
                path.display()
            );
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("{} did not appear within a minute", path.display());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn kill(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("run kill")
        .success();
    assert!(ok, "kill {signal} failed");
}

fn wait(child: &mut Child) -> ExitStatus {
    child.wait().expect("wait for voltrace")
}

/// Pre-existing outputs that no interrupted run may touch, starting with
/// their formats' magic numbers (anything else at an image path is refused
/// as not an image).
fn old_outputs(d: &Path) -> [(PathBuf, Vec<u8>); 2] {
    let exr = d.join("out.exr");
    let png = d.join("out.png");
    let old_exr = b"v/1\x01 an older render".to_vec();
    let old_png = b"\x89PNG\r\n\x1a\n its preview".to_vec();
    std::fs::write(&exr, &old_exr).unwrap();
    std::fs::write(&png, &old_png).unwrap();
    [(exr, old_exr), (png, old_png)]
}

#[test]
fn sigint_writes_checkpoint_and_partial_image_and_resume_is_bit_identical() {
    let d = tmp_dir("interrupt_sigint");
    let old = old_outputs(&d);
    let mut a = args("out.exr");
    a.extend(["--checkpoint", "ck.npz", "--checkpoint-every", "0.2"].map(String::from));
    let mut child = spawn(&d, &a);
    wait_for(&mut child, &d.join("ck.npz"));
    kill(&child, "-INT");
    let status = wait(&mut child);
    assert_eq!(
        status.code(),
        Some(130),
        "exit status after SIGINT: {status}"
    );
    for (p, content) in &old {
        assert_eq!(&bytes(p), content, "{} was touched", p.display());
    }
    // The image so far, named as such, with its real sample counts.
    let partial = d.join("out.partial.exr");
    assert!(d.join("out.partial.png").exists());
    assert_eq!(
        exr_attribute(&partial, attributes::STATUS).unwrap(),
        "interrupted"
    );
    let lo: u32 = exr_attribute(&partial, attributes::SPP_REACHED)
        .unwrap()
        .parse()
        .unwrap();
    let hi: u32 = exr_attribute(&partial, attributes::SPP_REACHED_MAX)
        .unwrap()
        .parse()
        .unwrap();
    assert!(lo <= hi && hi < 5000, "{lo}..{hi}");
    let (im, _) = voltrace::output::read_exr(&partial).unwrap();
    assert!(im.samples.iter().all(|&n| (lo..=hi).contains(&n)));
    // Resume to the end: the same bytes as the uninterrupted render.
    let mut r = a.clone();
    r.extend(["--resume", "ck.npz"].map(String::from));
    run_ok(&d, &r.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        bytes(&d.join("out.exr")) == *reference(),
        "resumed render differs"
    );
}

/// Without a checkpoint an image render runs tile at a time: SIGINT keeps
/// the tiles that were finished (all their samples: the uninterrupted
/// render's pixels, bit for bit) and leaves the rest at 0 samples, in
/// `out.partial.exr`; `out.exr` is not touched.
#[test]
fn sigint_without_checkpoint_keeps_whole_tiles() {
    let d = tmp_dir("interrupt_tiles");
    let old = old_outputs(&d);
    let mut a: Vec<String> = args("out.exr").into_iter().filter(|s| s != "-q").collect();
    a.extend(["--progress", "json"].map(String::from));
    let mut child = voltrace(&d)
        .args(&a)
        .stderr(Stdio::piped())
        .spawn()
        .expect("start voltrace");
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // The start line comes before the first tile; 5000 spp take seconds.
    loop {
        let line = lines
            .next()
            .expect("stderr ended before the start")
            .unwrap();
        if line.contains("\"event\":\"start\"") {
            break;
        }
    }
    kill(&child, "-INT");
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let status = wait(&mut child);
    assert_eq!(status.code(), Some(130), "{status}: {rest:?}");
    for (p, content) in &old {
        assert_eq!(&bytes(p), content, "{} was touched", p.display());
    }
    let partial = d.join("out.partial.exr");
    assert_eq!(
        exr_attribute(&partial, attributes::STATUS).unwrap(),
        "interrupted"
    );
    let (im, _) = voltrace::output::read_exr(&partial).unwrap();
    std::fs::write(d.join("ref.exr"), reference()).unwrap();
    let (full, _) = voltrace::output::read_exr(&d.join("ref.exr")).unwrap();
    let (mut done, mut empty) = (0, 0);
    for (ty, tx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let tile: Vec<usize> = (ty * 16..(ty * 16 + 16).min(24))
            .flat_map(|y| (tx * 16..tx * 16 + 16).map(move |x| y * 32 + x))
            .collect();
        let n = im.samples[tile[0]];
        assert!(n == 0 || n == 5000, "tile ({tx}, {ty}): {n} samples");
        for &i in &tile {
            assert_eq!(im.samples[i], n, "tile ({tx}, {ty}) is not whole");
            if n > 0 {
                assert_eq!(im.mean[i], full.mean[i]);
                assert_eq!(im.variance[i], full.variance[i]);
            }
        }
        if n > 0 { done += 1 } else { empty += 1 }
    }
    assert!(
        empty > 0,
        "{done} tiles done, none skipped: the signal came too late"
    );
    assert_eq!(
        exr_attribute(&partial, attributes::SPP_REACHED).unwrap(),
        "0"
    );
}

#[test]
fn sigkill_resumes_from_the_last_periodic_checkpoint_bit_identically() {
    let d = tmp_dir("interrupt_sigkill");
    let old = old_outputs(&d);
    let mut a = args("out.exr");
    a.extend(["--checkpoint", "ck.npz", "--checkpoint-every", "0.2"].map(String::from));
    let mut child = spawn(&d, &a);
    let ck = d.join("ck.npz");
    wait_for(&mut child, &ck);
    // Let it overwrite the checkpoint at least once more.
    let first = std::fs::metadata(&ck).unwrap().modified().unwrap();
    let start = Instant::now();
    while std::fs::metadata(&ck).unwrap().modified().unwrap() == first
        && start.elapsed() < Duration::from_secs(30)
        && child.try_wait().unwrap().is_none()
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    kill(&child, "-KILL");
    let status = wait(&mut child);
    assert!(!status.success() && status.code().is_none(), "{status}");
    for (p, content) in &old {
        assert_eq!(&bytes(p), content, "{} was touched", p.display());
    }
    assert!(!d.join("out.partial.exr").exists());
    let (meta, _) = voltrace::render::part::read_header(&ck).unwrap();
    assert!(
        !meta.complete && meta.spp_done[0] > 0,
        "{:?}",
        meta.spp_done
    );
    let mut r = a.clone();
    r.extend(["--resume", "ck.npz"].map(String::from));
    run_ok(&d, &r.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        bytes(&d.join("out.exr")) == *reference(),
        "resumed render differs"
    );
}

#[test]
fn resuming_with_another_scene_or_seed_is_refused() {
    let d = tmp_dir("interrupt_mismatch");
    let base = [
        "render",
        "--resolution",
        "16,12",
        "--spp",
        "4",
        "-q",
        "--out",
        "o.exr",
    ];
    let mut a = base.to_vec();
    a.extend(["--checkpoint", "ck.npz"]);
    run_ok(&d, &a);
    let mut b = a.clone();
    b.extend(["--resume", "ck.npz", "--seed", "5"]);
    let e = common::run_err(&d, &b);
    assert!(
        e.contains("cannot resume") && e.contains("the seed differs"),
        "{e}"
    );
    let scene = scenes_dir().join("cornell.toml");
    let mut c = vec!["render", scene.to_str().unwrap()];
    c.extend(&base[1..]);
    c.extend(["--resume", "ck.npz"]);
    let e = common::run_err(&d, &c);
    assert!(e.contains("the scene differs"), "{e}");
    let mut t = a.clone();
    t.extend(["--resume", "ck.npz", "--transmittance", "delta"]);
    let e = common::run_err(&d, &t);
    assert!(e.contains("setting transmittance differs"), "{e}");
    // Raising the ceiling is allowed: the finished checkpoint continues.
    let mut up: Vec<&str> = a.iter().map(|s| if *s == "4" { "6" } else { s }).collect();
    up.extend(["--resume", "ck.npz", "--no-timings"]);
    run_ok(&d, &up);
    let direct = [
        "render",
        "--resolution",
        "16,12",
        "--spp",
        "6",
        "-q",
        "--no-timings",
        "--out",
        "d.exr",
    ];
    run_ok(&d, &direct);
    assert!(bytes(&d.join("o.exr")) == bytes(&d.join("d.exr")));
}
