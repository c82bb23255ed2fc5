//! Flags that cannot act on the render they are given to are refused before
//! anything is rendered or written, naming the flag and what the render
//! uses instead; flags the scene gives nothing to act on are warned about
//! (hostile round 14c F4: `--step` with volpath, `--march-step` with ratio
//! tracking, `--free-flight` with the ray marcher, `-q --progress json`,
//! `--pixel --samples-per-pass` were all dropped without a word).

mod common;

use common::{run_err, run_ok, tmp_dir, with};

/// A tiny render to `x.exr`; the scene and the flags under test follow.
const BASE: [&str; 7] = [
    "render",
    "--resolution",
    "8,8",
    "--spp",
    "2",
    "--out",
    "x.exr",
];

fn scene(name: &str) -> String {
    common::scenes_dir().join(name).display().to_string()
}

#[test]
fn flags_the_render_never_reads_are_refused_and_write_nothing() {
    let d = tmp_dir("flags_refused");
    let fog = scene("fog-box.toml");
    let smoke = scene("smoke.toml");
    let base = BASE;
    let cases: [(&str, &[&str], &[&str]); 11] = [
        (&fog, &["--step", "0.1"], &["--step 0.1", "volpath"]),
        (&fog, &["--rule", "left"], &["--rule left", "raymarch"]),
        (
            &smoke,
            &["--march-step", "0.1"],
            &["--march-step 0.1", "ratio", "--transmittance ray-march"],
        ),
        (
            &smoke,
            &["--transmittance", "delta", "--march-step", "0.1"],
            &["--march-step 0.1", "delta", "--transmittance"],
        ),
        (
            &smoke,
            &["--integrator", "raymarch", "--free-flight", "delta"],
            &["--free-flight delta", "ray marcher"],
        ),
        (
            &smoke,
            &["--integrator", "raymarch", "--transmittance", "ratio"],
            &["--transmittance ratio", "raymarch"],
        ),
        (
            &fog,
            &["--integrator", "raymarch", "--march-step", "0.1"],
            &["--march-step 0.1", "raymarch"],
        ),
        (
            &fog,
            &["--integrator", "path", "--nee-mis", "null-scattering"],
            &[
                "--nee-mis null-scattering",
                "path integrator ignores every medium",
            ],
        ),
        (
            &fog,
            &["--integrator", "path", "--distance-sampling", "mis"],
            &["--distance-sampling mis", "path"],
        ),
        (
            &fog,
            &["--integrator", "raymarch", "--max-depth", "5"],
            &["--max-depth 5", "single scattering"],
        ),
        (
            &fog,
            &["--integrator", "raymarch", "--max-depth", "unlimited"],
            &["--max-depth unlimited", "single scattering"],
        ),
    ];
    for (scene, extra, expect) in cases {
        let mut args = with(&base, &[scene]);
        args.extend_from_slice(extra);
        let e = run_err(&d, &args);
        for want in expect {
            assert!(e.contains(want), "{extra:?}: lacks {want:?}: {e}");
        }
        assert_eq!(e.lines().count(), 1, "{extra:?}: {e}");
        assert!(!d.join("x.exr").exists(), "{extra:?} wrote an image");
    }
    // The same flags where they apply render.
    for (scene, extra) in [
        (&fog, &["--integrator", "raymarch", "--step", "0.2"][..]),
        (
            &smoke,
            &["--transmittance", "ray-march", "--march-step", "0.2"][..],
        ),
        (&smoke, &["--free-flight", "spectral"][..]),
        (&fog, &["--integrator", "raymarch", "--max-depth", "1"][..]),
        (
            &fog,
            &["--integrator", "raymarch", "--single-scattering"][..],
        ),
    ] {
        let mut args = with(&base, &[scene]);
        args.extend_from_slice(extra);
        let e = run_ok(&d, &args);
        assert!(!e.contains("changes nothing"), "{extra:?}: {e}");
        assert!(d.join("x.exr").exists(), "{extra:?}");
        std::fs::remove_file(d.join("x.exr")).unwrap();
        std::fs::remove_file(d.join("x.png")).unwrap();
    }
}

#[test]
fn flags_the_scene_gives_nothing_to_act_on_are_warned_about() {
    let d = tmp_dir("flags_moot");
    let fog = scene("fog-box.toml");
    let cornell = scene("cornell.toml");
    let base = BASE;
    let cases: [(&str, &[&str], &str); 4] = [
        (
            &fog,
            &["--free-flight", "delta"],
            "--free-flight delta: changes nothing: the scene has no heterogeneous medium",
        ),
        (
            &fog,
            &["--transmittance", "delta"],
            "--transmittance delta: changes nothing: the scene has no heterogeneous medium",
        ),
        (
            &cornell,
            &["--nee-mis", "null-scattering"],
            "--nee-mis null-scattering: changes nothing: the scene has no medium",
        ),
        (
            &fog,
            &["--integrator", "raymarch", "--seed", "3"],
            "--seed 3: does not apply to the ray marcher",
        ),
    ];
    for (scene, extra, want) in cases {
        let mut args = with(&base, &[scene]);
        args.extend_from_slice(extra);
        let e = run_ok(&d, &args);
        assert!(
            e.lines()
                .any(|l| l.starts_with("warning:") && l.contains(want)),
            "{extra:?}: lacks {want:?}: {e}"
        );
    }
}

#[test]
fn flags_that_do_not_apply_to_a_pixel_or_a_quiet_run_are_refused() {
    let d = tmp_dir("flags_pixel");
    let fog = scene("fog-box.toml");
    let base = ["render", "--resolution", "8,8", "--spp", "2", &fog];
    for (extra, want) in [
        (
            &["--pixel", "1,1", "--samples-per-pass", "1"][..],
            "--samples-per-pass",
        ),
        (
            &["--pixel", "1,1", "--checkpoint-every", "5"][..],
            "--checkpoint-every",
        ),
        (&["--pixel", "1,1", "--no-timings"][..], "--no-timings"),
        (
            &["--pixel", "1,1", "--progress", "json"][..],
            "--progress json",
        ),
        (&["-q", "--progress", "json"][..], "--progress"),
        (&["--quiet", "--progress", "none"][..], "--progress"),
    ] {
        let e = run_err(&d, &with(&base, extra));
        assert!(e.contains(want), "{extra:?}: {e}");
        assert!(!d.join("fog-box.exr").exists(), "{extra:?} wrote an image");
    }
    // A time limit from the file does not apply to one pixel: said so.
    let text = std::fs::read_to_string(&fog)
        .unwrap()
        .replace("[render]", "[render]\ntime_limit = 30");
    let limited = d.join("limited.toml");
    std::fs::write(
        &limited,
        text.replace(
            "\"meshes/",
            &format!("\"{}/meshes/", common::scenes_dir().display()),
        ),
    )
    .unwrap();
    let out = common::voltrace(&d)
        .args([
            "render",
            limited.to_str().unwrap(),
            "--pixel",
            "1,1",
            "--spp",
            "2",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{e}");
    assert!(
        e.contains("warning:") && e.contains("render.time_limit") && e.contains("--pixel"),
        "{e}"
    );
    // --spp with the marcher's --pixel is warned about as in a whole render
    // (round 15 F06: it was not).
    let e = run_ok(
        &d,
        &with(&base, &["--integrator", "raymarch", "--pixel", "1,1"]),
    );
    assert!(
        e.contains("warning: --spp 2 does not apply to the ray marcher"),
        "{e}"
    );
}
