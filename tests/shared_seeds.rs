//! Renders that share random numbers are named as such by `voltrace compare`
//! (hostile round 16 F02: two renders of one seed over overlapping sample
//! indices read a too-small difference, and for the same estimator MSE 0,
//! with no word about it). The study's refusal of such a reference file is
//! tested in tests/study.rs.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("shared-seeds");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn render(out: &Path, seed: &str) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fog-box.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_voltrace"));
    cmd.arg("render")
        .arg(&scene)
        .args([
            "--resolution",
            "8,8",
            "--spp",
            "8",
            "--seed",
            seed,
            "--quiet",
        ])
        .arg("--out")
        .arg(out);
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn compare(a: &Path, b: &Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_voltrace"))
        .arg("compare")
        .args([a, b])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn compare_names_images_that_share_random_numbers() {
    let d = dir();
    let (a, b, c) = (d.join("a.exr"), d.join("b.exr"), d.join("c.exr"));
    render(&a, "5");
    render(&b, "5");
    render(&c, "6");
    let same = compare(&a, &b);
    assert!(
        same.contains("both images were rendered with seed 5") && same.contains("0..8 and 0..8"),
        "{same}"
    );
    let other = compare(&a, &c);
    assert!(!other.contains("share random numbers"), "{other}");
}
