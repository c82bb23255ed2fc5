//! `voltrace compare` refuses images of different windows of the scene
//! (hostile round 21 F01: two 16 x 16 crops of one render, different
//! windows, were compared without a word and read z 2.5 and 126 pixel
//! channels beyond the Sidak threshold).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("compare-windows");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn render(out: &Path, resolution: &str, crop: Option<&str>, seed: &str) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fog-box.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_voltrace"));
    cmd.arg("render")
        .arg(&scene)
        .args([
            "--resolution",
            resolution,
            "--spp",
            "4",
            "--seed",
            seed,
            "--quiet",
        ])
        .arg("--out")
        .arg(out);
    if let Some(c) = crop {
        cmd.args(["--crop", c]);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn compare(a: &Path, b: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_voltrace"))
        .arg("compare")
        .args([a, b])
        .output()
        .unwrap()
}

#[test]
fn crops_of_different_windows_are_refused() {
    let d = dir();
    let (tl, br, tl2, whole) = (
        d.join("tl.exr"),
        d.join("br.exr"),
        d.join("tl2.exr"),
        d.join("whole8.exr"),
    );
    render(&tl, "16,16", Some("0,0,8,8"), "1");
    render(&br, "16,16", Some("8,8,16,16"), "2");
    render(&tl2, "16,16", Some("0,0,8,8"), "3");
    render(&whole, "8,8", None, "4");
    let o = compare(&tl, &br);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{e}");
    assert!(
        e.contains("the window 0,0,8,8 of a 16x16 image")
            && e.contains("the window 8,8,16,16 of a 16x16 image"),
        "{e}"
    );
    // A crop against the whole image of its size: another camera window.
    let o = compare(&tl, &whole);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("the whole 8x8 image"),
        "{e}"
    );
    // The same window of two renders is compared.
    let o = compare(&tl, &tl2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("MSE"));
}
