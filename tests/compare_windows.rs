//! `voltrace compare` refuses images of different windows of the scene
//! (hostile round 21 F01: two 16 x 16 crops of one render, different
//! windows, were compared without a word and read z 2.5 and 126 pixel
//! channels beyond the Sidak threshold).

mod common;

use common::{run_err, run_ok, tmp_dir, voltrace};

#[test]
fn crops_of_different_windows_are_refused() {
    let d = tmp_dir("compare-windows");
    let scene = common::scenes_dir().join("fog-box.toml");
    let scene = scene.to_str().unwrap();
    let render = |out: &str, resolution: &str, crop: &[&str], seed: &str| {
        let mut args = vec!["render", scene, "--resolution", resolution, "--spp", "4"];
        args.extend(["--seed", seed, "--quiet", "--out", out]);
        args.extend(crop);
        run_ok(&d, &args);
    };
    render("tl.exr", "16,16", &["--crop", "0,0,8,8"], "1");
    render("br.exr", "16,16", &["--crop", "8,8,16,16"], "2");
    render("tl2.exr", "16,16", &["--crop", "0,0,8,8"], "3");
    render("whole8.exr", "8,8", &[], "4");
    let e = run_err(&d, &["compare", "tl.exr", "br.exr"]);
    assert!(
        e.contains("the window 0,0,8,8 of a 16x16 image")
            && e.contains("the window 8,8,16,16 of a 16x16 image"),
        "{e}"
    );
    // A crop against the whole image of its size: another camera window.
    let e = run_err(&d, &["compare", "tl.exr", "whole8.exr"]);
    assert!(e.contains("the whole 8x8 image"), "{e}");
    // The same window of two renders is compared.
    let o = voltrace(&d)
        .args(["compare", "tl.exr", "tl2.exr"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("MSE"));
}
