//! Signals never leave temporary files (hostile rounds 14a F4 and 14c F1):
//! a second SIGINT while the checkpoint or the image so far was being
//! written ended the render at once and left `.NAME.tmp-PID` (25 files,
//! 65 MB in 61 runs); `voltrace phase` stopped by SIGTERM while sampling
//! left its empty temporary PNG. Existing files stay as they were, and what
//! is written is complete or absent.
#![cfg(unix)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{bytes, scenes_dir, tmp_dir, voltrace};

/// Names of the temporary files in `dir`.
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect()
}

fn kill(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("run kill")
        .success();
    assert!(ok, "kill {signal} failed");
}

/// Old outputs no signalled run may touch, with their formats' magic numbers
/// (anything else is refused as not an image).
fn old_outputs(d: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    let files = [
        ("out.exr", b"v/1\x01 an older render".to_vec()),
        ("out.png", b"\x89PNG\r\n\x1a\n its preview".to_vec()),
    ];
    files
        .into_iter()
        .map(|(name, content)| {
            let p = d.join(name);
            std::fs::write(&p, &content).unwrap();
            (p, content)
        })
        .collect()
}

/// Sends SIGINT once a pass is done, then a second SIGINT as soon as a
/// temporary file appears (the checkpoint's or the image's write after the
/// first); returns whether the second signal met a write in flight.
fn interrupt_twice(d: &Path) -> bool {
    let scene = scenes_dir().join("sky-noon.toml");
    let mut child = voltrace(d)
        .args([
            "render",
            scene.to_str().unwrap(),
            "--resolution",
            "320,240",
            "--spp",
            "100000",
            "--threads",
            "2",
            "--progress",
            "json",
            "--checkpoint",
            "c.npz",
            "--out",
            "out.exr",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .expect("start voltrace");
    // The JSON progress lines: the first pass line means rendering is under
    // way. The rest of stderr is drained on that thread.
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("\"event\":\"pass\"") {
                let _ = tx.send(());
            }
            text.push_str(&line);
            text.push('\n');
        }
        text
    });
    if rx.recv_timeout(Duration::from_secs(120)).is_err() {
        let _ = child.kill();
        panic!("no pass within two minutes: {}", reader.join().unwrap());
    }
    kill(&child, "-INT");
    let start = Instant::now();
    let mut hit = false;
    while start.elapsed() < Duration::from_secs(120) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if !temporaries(d).is_empty() {
            kill(&child, "-INT");
            hit = true;
            break;
        }
    }
    let status = child.wait().unwrap();
    let err = reader.join().unwrap();
    assert_eq!(status.code(), Some(130), "{status}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    hit
}

#[test]
fn a_second_signal_during_a_write_leaves_no_temporary_file() {
    let mut hits = 0;
    for attempt in 0..6 {
        let d = tmp_dir(&format!("signal_twice_{attempt}"));
        let old = old_outputs(&d);
        hits += usize::from(interrupt_twice(&d));
        assert_eq!(temporaries(&d), Vec::<String>::new(), "attempt {attempt}");
        for (p, content) in &old {
            assert_eq!(&bytes(p), content, "{} was touched", p.display());
        }
        // What exists is whole: the checkpoint reads back in full, the image
        // so far is a readable EXR.
        let c = d.join("c.npz");
        if c.exists() {
            voltrace::render::part::read(&c).expect("the checkpoint is whole");
        }
        let partial = d.join("out.partial.exr");
        if partial.exists() {
            voltrace::output::read_exr(&partial).expect("the image so far is whole");
        }
        if hits >= 2 {
            break;
        }
    }
    assert!(
        hits >= 1,
        "the second signal never met a write in flight: the test tested nothing"
    );
}

/// CPU time used by process `pid` so far, in clock ticks (Linux /proc).
#[cfg(target_os = "linux")]
fn cpu_ticks(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command name (which may hold spaces) in parentheses:
    // utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let at = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    at(11) + at(12)
}

#[cfg(target_os = "linux")]
#[test]
fn sigterm_while_plotting_a_phase_function_leaves_no_temporary_file() {
    let d = tmp_dir("signal_phase");
    let old = b"\x89PNG\r\n\x1a\n an older plot".to_vec();
    std::fs::write(d.join("p.png"), &old).unwrap();
    let mut child = voltrace(&d)
        .args([
            "phase",
            "{ type = \"hg\", g = 0.7 }",
            "--samples",
            "1000000000",
            "--out",
            "p.png",
        ])
        .spawn()
        .expect("start voltrace");
    // Wait until it is sampling: a fifth of a second of CPU time (20 ticks
    // at the usual 100 Hz), far past start-up, far before 1e9 samples.
    let start = Instant::now();
    while cpu_ticks(child.id()) < 20 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "phase ended before sampling"
        );
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    kill(&child, "-TERM");
    let status = child.wait().unwrap();
    assert_eq!(temporaries(&d), Vec::<String>::new());
    assert_eq!(bytes(&d.join("p.png")), old);
    assert_eq!(status.code(), Some(128 + 15), "{status}");
}
