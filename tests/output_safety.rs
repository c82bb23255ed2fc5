//! Output safety and flag checking of `voltrace render`: the output folder is
//! checked before rendering, the format follows the extension (never two
//! files at one path), values that overflow f32 are counted and reported,
//! bad numbers get clear messages, and absurd thread counts are capped.

mod common;

use common::{bytes, exr_attribute, run_err, run_ok, tmp_dir, with};
use voltrace::output::attributes;

/// A small render reporting its passes as JSON lines: an error must come
/// before the first pass.
const HUGE: [&str; 7] = [
    "render",
    "--spp",
    "4",
    "--resolution",
    "16,12",
    "--progress",
    "json",
];

/// Fails unless the binary failed without rendering a single pass.
fn err_before_rendering(d: &std::path::Path, args: &[&str]) -> String {
    let e = run_err(d, args);
    assert!(
        !e.contains("\"event\":\"pass\""),
        "{args:?} rendered before failing: {e}"
    );
    e
}

#[test]
fn a_missing_or_unwritable_folder_fails_before_rendering() {
    let d = tmp_dir("safety_folder");
    let e = err_before_rendering(&d, &with(&HUGE, &["--out", "/no/such/dir/x.exr"]));
    assert!(
        e.contains("/no/such/dir") && e.contains("does not exist"),
        "{e}"
    );
    std::fs::write(d.join("file"), b"").unwrap();
    let e = err_before_rendering(&d, &with(&HUGE, &["--out", "file/x.exr"]));
    assert!(e.contains("is not a folder"), "{e}");
    let e = err_before_rendering(
        &d,
        &with(
            &HUGE,
            &["--out", "x.exr", "--checkpoint", "/no/such/dir/c.npz"],
        ),
    );
    assert!(
        e.contains("--checkpoint") && e.contains("does not exist"),
        "{e}"
    );
    // A read-only folder (only testable without root's override of
    // permissions).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let ro = d.join("ro");
        std::fs::create_dir(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        if std::fs::write(ro.join("probe"), b"").is_ok() {
            eprintln!(
                "note: running with permission to write into a read-only folder (root?): skipping that case"
            );
        } else {
            let e = err_before_rendering(&d, &with(&HUGE, &["--out", "ro/x.exr"]));
            assert!(e.contains("not writable"), "{e}");
        }
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    assert!(!d.join("x.exr").exists() && !d.join("x.png").exists());
}

#[test]
fn the_extension_chooses_the_format() {
    let d = tmp_dir("safety_format");
    std::fs::write(d.join("render.exr"), b"keep me").unwrap();
    let e = run_ok(
        &d,
        &[
            "render",
            "--resolution",
            "16,12",
            "--spp",
            "2",
            "--out",
            "render.png",
        ],
    );
    assert!(
        e.contains("wrote render.png\n") || e.trim_end().ends_with("wrote render.png"),
        "{e}"
    );
    let png = bytes(&d.join("render.png"));
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "render.png is not a PNG");
    assert_eq!(bytes(&d.join("render.exr")), b"keep me");
    let e = run_ok(
        &d,
        &[
            "render",
            "--resolution",
            "16,12",
            "--spp",
            "2",
            "--out",
            "UPPER.EXR",
        ],
    );
    assert!(e.contains("wrote UPPER.EXR and UPPER.png"), "{e}");
    assert_eq!(&bytes(&d.join("UPPER.EXR"))[..4], &[0x76, 0x2f, 0x31, 0x01]);
    for bad in ["render.tiff", "render"] {
        let e = err_before_rendering(&d, &with(&HUGE, &["--out", bad]));
        assert!(e.contains("unknown output format"), "{e}");
    }
    let e = run_err(&d, &["render", "--out", "c.npz", "--checkpoint", "c.npz"]);
    assert!(e.contains("the same file as the output"), "{e}");
}

#[test]
fn values_that_overflow_f32_are_counted_and_reported() {
    let d = tmp_dir("safety_overflow");
    let scene =
        voltrace::scene::default::DEFAULT_SCENE.replace("radiance = 12.0", "radiance = 1e20");
    assert_ne!(scene, voltrace::scene::default::DEFAULT_SCENE);
    std::fs::write(d.join("hot.toml"), scene).unwrap();
    let e = run_ok(
        &d,
        &[
            "render",
            "hot.toml",
            "--resolution",
            "32,24",
            "--spp",
            "4",
            "--out",
            "hot.exr",
        ],
    );
    let (im, _) = voltrace::output::read_exr(&d.join("hot.exr")).unwrap();
    let inf = (0..im.len())
        .filter(|&i| {
            im.mean[i]
                .iter()
                .chain(&im.variance[i])
                .any(|v| v.is_infinite())
        })
        .count();
    assert!(inf > 0, "the test scene overflows nothing");
    assert_eq!(
        exr_attribute(&d.join("hot.exr"), attributes::F32_OVERFLOW).unwrap(),
        inf.to_string()
    );
    assert!(
        e.contains(&format!(
            "warning: {inf} pixels have a mean or variance too large for f32"
        )),
        "{e}"
    );
    // No NaN, and the non-finite layer stays honest (no sample was dropped).
    assert!(im.variance.iter().flatten().all(|v| !v.is_nan()));
    assert_eq!(
        exr_attribute(&d.join("hot.exr"), attributes::NONFINITE_SAMPLES).unwrap(),
        "0"
    );
}

#[test]
fn bad_numbers_get_clear_messages() {
    let d = tmp_dir("safety_numbers");
    for (args, want) in [
        (vec!["render", "--spp", "-1"], "must be an integer >= 1"),
        (vec!["render", "--spp", "0"], "must be an integer >= 1"),
        (vec!["render", "--threads", "-2"], "must be an integer >= 1"),
        (vec!["render", "--seed", "-1"], "must be an integer >= 0"),
        (
            vec!["render", "--time-limit", "-5"],
            "must be a number of seconds > 0",
        ),
        (vec!["render", "--samples", "5..3"], "expected A..B"),
        (
            vec!["render", "--spp", "8", "--samples", "0..9"],
            "B <= spp = 8",
        ),
        (
            vec!["render", "--resolution", "10,10", "--crop", "0,0,11,5"],
            "inside the 10x10 image",
        ),
        (vec!["render", "--spp", "16777217"], "at most 16777216"),
        (vec!["render", "--shard", "4/4"], "below the count"),
        (
            vec!["render", "--checkpoint-every", "5"],
            "needs --checkpoint",
        ),
    ] {
        let e = run_err(&d, &args);
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!e.contains("unexpected argument"), "{args:?}: {e}");
    }
}

#[test]
fn absurd_thread_counts_are_capped() {
    let d = tmp_dir("safety_threads");
    let e = run_ok(
        &d,
        &[
            "render",
            "--resolution",
            "8,8",
            "--spp",
            "1",
            "--threads",
            "3000",
            "--out",
            "t.exr",
        ],
    );
    assert!(e.contains("capped at"), "{e}");
}

/// A render whose EXR cannot be written (here a file-size limit, as on a
/// full disk) fails and leaves both the old EXR and its old PNG preview:
/// both files are written in full before either is renamed into place
/// (hostile round 14a F2: the new preview replaced the old one, then the
/// EXR's write failed, leaving a preview of another image beside the EXR).
#[cfg(unix)]
#[test]
fn a_failed_exr_write_leaves_the_old_preview_too() {
    let d = tmp_dir("safety_staged");
    let args = [
        "render",
        "--resolution",
        "64,64",
        "--spp",
        "2",
        "-q",
        "--out",
        "x.exr",
    ];
    run_ok(&d, &args);
    let (exr, png) = (bytes(&d.join("x.exr")), bytes(&d.join("x.png")));
    // The limit lies between the two files' sizes: the PNG's write would
    // succeed, the EXR's fails.
    assert!(
        png.len() < 30 * 1024 && exr.len() > 40 * 1024,
        "{} {}",
        png.len(),
        exr.len()
    );
    let bin = env!("CARGO_BIN_EXE_voltrace");
    let out = std::process::Command::new("bash")
        .current_dir(&d)
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 35; exec '{bin}' {} --seed 5",
            args.join(" ")
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("x.exr"), "{err}");
    assert_eq!(bytes(&d.join("x.exr")), exr);
    assert_eq!(bytes(&d.join("x.png")), png, "the preview was replaced");
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "temporary files left: {left:?}");
}

/// An existing file at an image output path that is not an image of that
/// format is never replaced (hostile round 14a F3: the default output of a
/// scene named `scene.exr` overwrote the scene, `--out mesh.png` the OBJ
/// the scene loads). An image of the right format, or an empty file, is.
#[test]
fn an_output_path_holding_another_kind_of_file_is_refused() {
    let d = tmp_dir("safety_kind");
    let scene = "[render]\nwidth = 4\nheight = 4\nspp = 1\n[camera]\nfrom = [0, 0, 4]\nat = [0, 0, 0]\n[[meshes]]\nfile = \"mesh.png\"\nmaterial = \"null\"\n";
    std::fs::write(d.join("scene.exr"), scene).unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    std::fs::write(d.join("mesh.png"), obj).unwrap();
    let e = run_err(&d, &["render", "scene.exr", "-q"]);
    assert!(
        e.contains("scene.exr") && e.contains("is not an OpenEXR image"),
        "{e}"
    );
    let e = run_err(&d, &["render", "scene.exr", "-q", "--out", "mesh.png"]);
    assert!(
        e.contains("mesh.png") && e.contains("is not a PNG image"),
        "{e}"
    );
    assert_eq!(std::fs::read_to_string(d.join("scene.exr")).unwrap(), scene);
    assert_eq!(std::fs::read_to_string(d.join("mesh.png")).unwrap(), obj);
    // Images are replaced, and so are empty files.
    std::fs::write(d.join("empty.exr"), b"").unwrap();
    run_ok(&d, &["render", "scene.exr", "-q", "--out", "empty.exr"]);
    run_ok(
        &d,
        &[
            "render",
            "scene.exr",
            "-q",
            "--out",
            "empty.exr",
            "--seed",
            "2",
        ],
    );
    assert!(bytes(&d.join("empty.exr")).starts_with(&[0x76, 0x2f, 0x31, 0x01]));
}

/// An output path that is a symbolic link is written through, as any
/// program opening the path for writing does: the file it points to is
/// replaced and the link stays (hostile round 14a F6: the render replaced
/// the link by a regular file). A dangling link's target is created when its
/// folder exists; a link into a missing folder fails before rendering.
#[cfg(unix)]
#[test]
fn an_output_symlink_is_written_through() {
    use std::os::unix::fs::symlink;
    let d = tmp_dir("safety_symlink");
    let base = [
        "render",
        "--resolution",
        "8,6",
        "--spp",
        "4",
        "--threads",
        "1",
        "--no-timings",
        "-q",
    ];
    run_ok(&d, &with(&base, &["--out", "ref.exr"]));
    run_ok(&d, &with(&base, &["--out", "ref.npz", "--samples", "0..4"]));
    std::fs::create_dir(d.join("real")).unwrap();
    // Existing targets (an older image and preview), relative links.
    run_ok(&d, &with(&base, &["--out", "real/t.exr", "--seed", "7"]));
    symlink("real/t.exr", d.join("out.exr")).unwrap();
    symlink("real/t.png", d.join("out.png")).unwrap();
    // Dangling links, to a target in an existing folder: a part file and an
    // image whose preview is a plain path.
    symlink("real/p.npz", d.join("part.npz")).unwrap();
    symlink(d.join("real/n.exr"), d.join("new.exr")).unwrap();
    run_ok(&d, &with(&base, &["--out", "out.exr"]));
    run_ok(&d, &with(&base, &["--out", "new.exr"]));
    run_ok(
        &d,
        &with(&base, &["--out", "part.npz", "--samples", "0..4"]),
    );
    for (link, target, reference) in [
        ("out.exr", "real/t.exr", "ref.exr"),
        ("out.png", "real/t.png", "ref.png"),
        ("new.exr", "real/n.exr", "ref.exr"),
        ("part.npz", "real/p.npz", "ref.npz"),
    ] {
        let m = std::fs::symlink_metadata(d.join(link)).unwrap();
        assert!(m.file_type().is_symlink(), "{link} is no longer a link");
        assert_eq!(
            bytes(&d.join(target)),
            bytes(&d.join(reference)),
            "{target}"
        );
    }
    assert_eq!(bytes(&d.join("new.png")), bytes(&d.join("ref.png")));
    let leftovers: Vec<_> = std::fs::read_dir(d.join("real"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // A link into a folder that does not exist: a clear error, at once.
    symlink("nowhere/x.exr", d.join("bad.exr")).unwrap();
    let e = err_before_rendering(&d, &with(&HUGE, &["--out", "bad.exr"]));
    assert!(
        e.contains("bad.exr")
            && e.contains("nowhere")
            && e.contains("does not exist")
            && e.contains("symbolic link"),
        "{e}"
    );
    // The image checks look through the link: a link to a scene file is
    // not an image to replace.
    std::fs::write(d.join("real/scene.toml"), "[render]\n").unwrap();
    symlink("real/scene.toml", d.join("s.exr")).unwrap();
    let e = err_before_rendering(&d, &with(&HUGE, &["--out", "s.exr"]));
    assert!(e.contains("is not an OpenEXR image"), "{e}");
    assert_eq!(
        std::fs::read_to_string(d.join("real/scene.toml")).unwrap(),
        "[render]\n"
    );
}
