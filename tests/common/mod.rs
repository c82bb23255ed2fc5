//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use voltrace::render::{self, NoProgress, RenderOutput};
use voltrace::scene::{Overrides, Scene, build};

/// The repository's scenes folder.
pub fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// A scratch folder under target/ for this test binary.
pub fn tmp_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create tmp dir");
    d
}

/// Builds scene text whose relative paths resolve against scenes/.
pub fn scene_from_str(text: &str, ov: &Overrides) -> Scene {
    build::from_str(text, &scenes_dir(), Path::new("<test scene>"), ov)
        .unwrap_or_else(|e| panic!("scene failed to build: {e}"))
}

/// Renders a scene on the current thread pool without progress output.
pub fn render(scene: &Scene) -> RenderOutput {
    render::render(scene, &NoProgress)
}

/// Builds and renders scene text.
pub fn render_str(text: &str, ov: &Overrides) -> (Scene, RenderOutput) {
    let scene = scene_from_str(text, ov);
    let out = render(&scene);
    (scene, out)
}

/// The mean over an image's pixels of channel `c` and its standard error,
/// from the pixels' variance layers (independent pixels).
pub fn image_mean_and_se(img: &voltrace::film::Image, c: usize) -> (f64, f64) {
    let n = img.mean.len() as f64;
    let mean = img.mean.iter().map(|p| p[c] as f64).sum::<f64>() / n;
    let var = img.variance.iter().map(|v| v[c] as f64).sum::<f64>() / (n * n);
    (mean, var.sqrt())
}

/// Writes (once per test binary) a 16^3 trilinear grid whose density varies
/// smoothly between about 0.3 and 1.7, with no empty regions, and returns its
/// path. Used where every camera ray through the medium must see it (a
/// rare-event pixel has a sample variance of zero that says nothing).
pub fn smooth_grid() -> PathBuf {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("smooth_grid.vol");
    let n = 16u32;
    let mut data = Vec::with_capacity((n * n * n) as usize);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|v| (v as f32 + 0.5) / n as f32);
                let d = 1.0
                    + 0.4 * (6.0 * p[0]).sin() * (5.0 * p[1] + 1.0).cos()
                    + 0.3 * (7.0 * p[2] + 2.0).sin();
                data.push(d);
            }
        }
    }
    // Unique per process and thread: tests of one binary run in parallel
    // threads and may all build the grid at once.
    let tmp = path.with_extension(format!(
        "tmp{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    voltrace::medium::write_vol(&tmp, [n; 3], 1, glam::Vec3::ZERO, glam::Vec3::ONE, &data)
        .expect("write grid");
    std::fs::rename(&tmp, &path).expect("rename grid");
    path
}

/// The `voltrace` binary, run in `dir`.
pub fn voltrace(dir: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_voltrace"));
    c.current_dir(dir);
    c
}

/// Runs the binary with `args` in `dir`; panics with its stderr unless it
/// succeeds. Returns stderr.
pub fn run_ok(dir: &Path, args: &[&str]) -> String {
    let out = voltrace(dir).args(args).output().expect("run voltrace");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "voltrace {args:?} failed: {err}");
    err
}

/// Runs the binary with `args` in `dir`; panics unless it fails. Returns
/// stderr.
pub fn run_err(dir: &Path, args: &[&str]) -> String {
    let out = voltrace(dir).args(args).output().expect("run voltrace");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "voltrace {args:?} succeeded: {err}");
    err
}

/// Runs the binary with `args` in `dir`; panics unless it ends with a part
/// stopped by its time limit (exit 75, `voltrace::app::EXIT_UNFINISHED`).
/// Returns stderr.
pub fn run_unfinished(dir: &Path, args: &[&str]) -> String {
    let out = voltrace(dir).args(args).output().expect("run voltrace");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(i32::from(voltrace::app::EXIT_UNFINISHED)),
        "voltrace {args:?}: {err}"
    );
    err
}

/// `base` followed by `extra` (command lines).
pub fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = base.to_vec();
    v.extend_from_slice(extra);
    v
}

/// The bytes of a file (panics with its name).
pub fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A header attribute of an EXR file.
pub fn exr_attribute(path: &Path, name: &str) -> Option<String> {
    let (_, attrs) = voltrace::output::read_exr(path).expect("read EXR");
    attrs.into_iter().find(|(k, _)| k == name).map(|(_, v)| v)
}

/// The closed-form transmittance `e^{-sigma_t t}` of homogeneous medium `m`
/// over a segment of length `t` (the shadow-walk tests' exact segments).
pub fn homogeneous_transmittance(scene: &Scene, m: u32, t: f32) -> voltrace::math::Rgb {
    match &scene.media[m as usize] {
        voltrace::medium::Medium::Homogeneous(h) => {
            let s = h.sigma_t();
            voltrace::math::Rgb::new((-s.x * t).exp(), (-s.y * t).exp(), (-s.z * t).exp())
        }
        _ => unreachable!("the shadow-walk test scenes are homogeneous"),
    }
}
