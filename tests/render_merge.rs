//! Split and merge: sample ranges, crops (tiles) and a mix of both, merged in
//! any order, equal the render done in one go bit for bit; overlapping,
//! missing or mismatched parts (scene, seed, settings, build) are refused
//! with an error naming them; a re-run part has the same bytes; shards from
//! the scheduler's environment; Python reads a part with NumPy.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{bytes, run_err, run_ok, scenes_dir, tmp_dir, voltrace};

const RES: &str = "40,28";
const SPP: &str = "12";

fn render_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "render",
        "--resolution",
        RES,
        "--spp",
        SPP,
        "-q",
        "--no-timings",
    ];
    a.extend_from_slice(extra);
    a
}

/// The render done in one go, once per test binary.
fn reference() -> &'static Vec<u8> {
    static REF: OnceLock<Vec<u8>> = OnceLock::new();
    REF.get_or_init(|| {
        let d = tmp_dir("merge_reference");
        run_ok(&d, &render_args(&["--out", "full.exr"]));
        bytes(&d.join("full.exr"))
    })
}

fn merge(d: &Path, parts: &[&str], out: &str) -> String {
    let mut a = vec!["merge"];
    a.extend_from_slice(parts);
    a.extend(["--out", out]);
    run_ok(d, &a)
}

#[test]
fn four_sample_ranges_in_shuffled_order() {
    let d = tmp_dir("merge_ranges");
    for (r, name) in [
        ("0..3", "a.npz"),
        ("3..4", "b.npz"),
        ("4..9", "c.npz"),
        ("9..12", "d.npz"),
    ] {
        run_ok(&d, &render_args(&["--samples", r, "--out", name]));
    }
    merge(&d, &["c.npz", "a.npz", "d.npz", "b.npz"], "m1.exr");
    merge(&d, &["d.npz", "b.npz", "a.npz", "c.npz"], "m2.exr");
    assert!(
        bytes(&d.join("m1.exr")) == *reference(),
        "merged ranges differ from the full render"
    );
    assert!(bytes(&d.join("m2.exr")) == *reference());
    // A re-run part (a retried job) gives the same bytes.
    run_ok(
        &d,
        &render_args(&["--samples", "4..9", "--out", "c2.npz", "--threads", "1"]),
    );
    assert!(
        bytes(&d.join("c.npz")) == bytes(&d.join("c2.npz")),
        "re-run part differs"
    );
}

#[test]
fn six_crops_in_any_order() {
    let d = tmp_dir("merge_crops");
    let crops = [
        "0,0,13,10",
        "13,0,40,10",
        "0,10,20,28",
        "20,10,31,28",
        "31,10,40,20",
        "31,20,40,28",
    ];
    let mut names = Vec::new();
    for (i, c) in crops.iter().enumerate() {
        let n = format!("t{i}.npz");
        run_ok(&d, &render_args(&["--crop", c, "--out", &n]));
        names.push(n);
    }
    names.reverse();
    names.swap(1, 4);
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    merge(&d, &refs, "m.exr");
    assert!(
        bytes(&d.join("m.exr")) == *reference(),
        "merged crops differ from the full render"
    );
    // A crop written as an image equals that window of the full render.
    run_ok(
        &d,
        &render_args(&["--crop", "13,0,40,10", "--out", "c.exr"]),
    );
    let (c, _) = voltrace::output::read_exr(&d.join("c.exr")).unwrap();
    let (m, _) = voltrace::output::read_exr(&d.join("m.exr")).unwrap();
    for y in 0..10 {
        for x in 0..27 {
            assert_eq!(c.pixel(x, y), m.pixel(13 + x, y));
            assert_eq!(c.pixel_variance(x, y), m.pixel_variance(13 + x, y));
        }
    }
}

#[test]
fn a_mix_of_crops_and_sample_ranges() {
    let d = tmp_dir("merge_mix");
    run_ok(
        &d,
        &render_args(&["--crop", "0,0,17,28", "--out", "left.npz"]),
    );
    run_ok(
        &d,
        &render_args(&[
            "--crop",
            "17,0,40,28",
            "--samples",
            "0..5",
            "--out",
            "r1.npz",
        ]),
    );
    run_ok(
        &d,
        &render_args(&[
            "--crop",
            "17,0,40,15",
            "--samples",
            "5..12",
            "--out",
            "r2.npz",
        ]),
    );
    run_ok(
        &d,
        &render_args(&[
            "--crop",
            "17,15,40,28",
            "--samples",
            "5..12",
            "--out",
            "r3.npz",
        ]),
    );
    merge(&d, &["r2.npz", "left.npz", "r3.npz", "r1.npz"], "m.exr");
    assert!(bytes(&d.join("m.exr")) == *reference());
    // Merging into a part file, then that into an image, is the same.
    merge(&d, &["r1.npz", "r2.npz", "r3.npz", "left.npz"], "all.npz");
    merge(&d, &["all.npz"], "m2.exr");
    assert!(bytes(&d.join("m2.exr")) == *reference());
}

#[test]
fn shards_by_hand_and_from_the_scheduler() {
    let d = tmp_dir("merge_shards");
    for i in 0..4 {
        let s = format!("{i}/4");
        run_ok(
            &d,
            &render_args(&["--shard", &s, "--out", &format!("s{i}.npz")]),
        );
    }
    merge(&d, &["s2.npz", "s0.npz", "s3.npz", "s1.npz"], "m.exr");
    assert!(bytes(&d.join("m.exr")) == *reference());
    // Slurm: --array=1-4 gives task ids 1..4.
    for id in 1..=4 {
        let out = voltrace(&d)
            .args(render_args(&[
                "--shard",
                "auto",
                "--out",
                &format!("slurm{id}.npz"),
            ]))
            .env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            bytes(&d.join(format!("slurm{id}.npz"))) == bytes(&d.join(format!("s{}.npz", id - 1)))
        );
    }
    // Kubernetes Indexed Job: the count must be given.
    let out = voltrace(&d)
        .args(render_args(&["--shard", "auto/4", "--out", "k.npz"]))
        .env("JOB_COMPLETION_INDEX", "2")
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(bytes(&d.join("k.npz")) == bytes(&d.join("s2.npz")));
    let out = voltrace(&d)
        .args(render_args(&["--shard", "auto", "--out", "k2.npz"]))
        .env("JOB_COMPLETION_INDEX", "2")
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("auto/N"), "{e}");
    // The default part name says what it holds.
    run_ok(&d, &render_args(&["--shard", "1/4"]));
    assert!(d.join("voltrace.samples-3-6.npz").exists());
    let e = run_err(&d, &render_args(&["--shard", "1/4", "--out", "x.exr"]));
    assert!(e.contains("write it as .npz"), "{e}");
}

#[test]
fn overlapping_missing_and_mismatched_parts_are_refused() {
    let d = tmp_dir("merge_refused");
    run_ok(&d, &render_args(&["--samples", "0..6", "--out", "a.npz"]));
    run_ok(&d, &render_args(&["--samples", "6..12", "--out", "b.npz"]));
    run_ok(
        &d,
        &render_args(&["--samples", "4..12", "--out", "over.npz"]),
    );
    let e = run_err(&d, &["merge", "a.npz", "over.npz", "--out", "m.exr"]);
    assert!(e.contains("in both a.npz and over.npz"), "{e}");
    let e = run_err(&d, &["merge", "a.npz", "--out", "m.exr"]);
    assert!(
        e.contains("sample indices 6..12") && e.contains("in no part"),
        "{e}"
    );
    let e = run_err(&d, &["merge", "a.npz", "a.npz", "b.npz", "--out", "m.exr"]);
    assert!(e.contains("overlapping"), "{e}");
    run_ok(
        &d,
        &render_args(&[
            "--samples",
            "6..12",
            "--crop",
            "0,0,20,28",
            "--out",
            "half.npz",
        ]),
    );
    let e = run_err(&d, &["merge", "a.npz", "half.npz", "--out", "m.exr"]);
    assert!(
        e.contains("pixels x 20..") && e.contains("in no part"),
        "{e}"
    );
    // The whole missing region, not only its first tile.
    assert!(
        e.contains("more cells") && e.contains("missing pixels lie in x 20.."),
        "{e}"
    );
    // Seed, settings, scene.
    run_ok(
        &d,
        &render_args(&["--samples", "6..12", "--seed", "3", "--out", "seed.npz"]),
    );
    let e = run_err(&d, &["merge", "a.npz", "seed.npz", "--out", "m.exr"]);
    assert!(
        e.contains("the seed differs (0 in a.npz, 3 in seed.npz)"),
        "{e}"
    );
    run_ok(
        &d,
        &render_args(&[
            "--samples",
            "6..12",
            "--max-depth",
            "3",
            "--out",
            "depth.npz",
        ]),
    );
    let e = run_err(&d, &["merge", "a.npz", "depth.npz", "--out", "m.exr"]);
    assert!(e.contains("setting max_depth differs"), "{e}");
    let cornell = scenes_dir().join("cornell.toml");
    let mut a = vec!["render", cornell.to_str().unwrap()];
    a.extend(&render_args(&["--samples", "6..12", "--out", "scene.npz"])[1..]);
    run_ok(&d, &a);
    let e = run_err(&d, &["merge", "a.npz", "scene.npz", "--out", "m.exr"]);
    assert!(e.contains("the scene differs"), "{e}");
    // Another build: the same program with one byte more.
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_voltrace"));
    let other = d.join("voltrace-other");
    let mut image = bytes(&exe);
    image.push(0);
    std::fs::write(&other, image).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&other, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let st = std::process::Command::new(&other)
        .current_dir(&d)
        .args(render_args(&["--samples", "6..12", "--out", "build.npz"]))
        .status()
        .unwrap();
    assert!(st.success());
    let e = run_err(&d, &["merge", "a.npz", "build.npz", "--out", "m.exr"]);
    assert!(e.contains("the build differs"), "{e}");
    // Not a part file at all.
    std::fs::write(d.join("junk.npz"), b"not a zip").unwrap();
    let e = run_err(&d, &["merge", "a.npz", "junk.npz", "--out", "m.exr"]);
    assert!(e.contains("junk.npz"), "{e}");
    assert!(!d.join("m.exr").exists());
    // The good pair merges.
    merge(&d, &["b.npz", "a.npz"], "m.exr");
    assert!(bytes(&d.join("m.exr")) == *reference());
}

/// Parts whose scenes differ only in `render.preview_exposure` are one render
/// (the exposure changes no statistic) but not one preview: refused, naming
/// both files and both values (hostile round 14a F1: the first part's
/// exposure was used without a word, so the merged PNG depended on the
/// order of the parts).
#[test]
fn parts_with_another_preview_exposure_are_refused() {
    let d = tmp_dir("merge_exposure");
    let scene = voltrace::scene::default::DEFAULT_SCENE;
    std::fs::write(d.join("s.toml"), scene).unwrap();
    let bright = scene.replacen("[render]\n", "[render]\npreview_exposure = 2.5\n", 1);
    assert_ne!(bright, scene);
    std::fs::write(d.join("bright.toml"), bright).unwrap();
    let part = |scene: &'static str, samples: &'static str, out: &'static str| {
        let mut a = vec!["render", scene];
        a.extend(&render_args(&["--samples", samples, "--out", out])[1..]);
        run_ok(&d, &a);
    };
    part("s.toml", "0..6", "a.npz");
    part("bright.toml", "6..12", "b.npz");
    part("s.toml", "6..12", "c.npz");
    for order in [["a.npz", "b.npz"], ["b.npz", "a.npz"]] {
        let e = run_err(&d, &["merge", order[0], order[1], "--out", "m.exr"]);
        assert!(
            e.contains(&format!("{} has render.preview_exposure", order[0]))
                && e.contains(order[1])
                && (e.contains("= 0 and") || e.contains("has 0:"))
                && e.contains("2.5"),
            "{e}"
        );
        assert!(!d.join("m.exr").exists() && !d.join("m.png").exists());
    }
    // The same exposure merges, whatever the scene file's name.
    merge(&d, &["c.npz", "a.npz"], "m.exr");
}

/// Reads a part with Python and NumPy, if this machine has them (CI does).
#[test]
fn python_reads_a_part_with_numpy() {
    let has_numpy = std::process::Command::new("python3")
        .args(["-c", "import numpy"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !has_numpy {
        eprintln!("note: python3 with numpy not found: skipping the NumPy reading test");
        return;
    }
    let d = tmp_dir("merge_numpy");
    run_ok(
        &d,
        &render_args(&["--samples", "2..7", "--crop", "3,4,30,20", "--out", "p.npz"]),
    );
    run_ok(
        &d,
        &render_args(&["--samples", "2..7", "--crop", "3,4,30,20", "--out", "q.npz"]),
    );
    let script = r#"
import json, sys
import numpy as np
f = np.load(sys.argv[1])
meta = json.loads(f["meta.json"])
assert meta["format"] == "voltrace-part" and meta["version"] == 1, meta
assert meta["samples"] == [2, 7] and meta["crop"] == [3, 4, 30, 20], meta
h, w = 16, 27
bins, tops = f["bins"], f["tops"]
count, nonfinite = f["count"], f["nonfinite"]
assert bins.shape == (h, w, 3, 2, 3) and bins.dtype == np.int64
assert tops.shape == (h, w, 3, 2) and tops.dtype == np.uint8
assert (count + nonfinite == 5).all()
mean, var, s, s2 = f["mean"], f["variance"], f["sum"], f["sum_sq"]
assert mean.shape == (h, w, 3) and var.dtype == np.float64
# The exact sums from the bins, with Python integers and fractions.
from fractions import Fraction
worst = 0.0
for y in range(h):
    for x in range(w):
        for c in range(3):
            for q, unit in ((0, 149), (1, 298)):
                t = int(tops[y, x, c, q])
                if t == 255:
                    exact = Fraction(0)
                else:
                    a = sum(int(bins[y, x, c, q, i]) << (32 * i) for i in range(3))
                    exact = Fraction(a) * Fraction(2) ** (32 * (t - 2) - unit)
                got = (s if q == 0 else s2)[y, x, c]
                assert float(exact) == got, (y, x, c, q, float(exact), got)
            n = int(count[y, x])
            if n > 0:
                assert abs(mean[y, x, c] - s[y, x, c] / n) <= 1e-15 * abs(mean[y, x, c])
print("ok", meta["spp_done"])
"#;
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(d.join("p.npz"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("ok [5, 5]"));
    assert!(bytes(&d.join("p.npz")) == bytes(&d.join("q.npz")));
}

/// A `raymarch` render (the deterministic ray marcher, with its default
/// `raymarch.error_estimate = true`) of the point-lit fog, 2 x 2 sub-pixel
/// cells: 4 sample indices per pixel.
fn raymarch_args<'a>(scene: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "render",
        scene,
        "--integrator",
        "raymarch",
        "--resolution",
        "40,28",
        "-q",
        "--no-timings",
    ];
    a.extend_from_slice(extra);
    a
}

/// `part` as a build before 2026-12-25 wrote it: no `raymarch_companion`
/// in `meta.json`, no `coarse_*` arrays.
fn strip_companion(part: &Path, out: &Path) {
    use std::io::{Read, Write};
    let mut zin = zip::ZipArchive::new(std::fs::File::open(part).unwrap()).unwrap();
    let mut zout = zip::ZipWriter::new(std::fs::File::create(out).unwrap());
    let options =
        zip::write::SimpleFileOptions::DEFAULT.compression_method(zip::CompressionMethod::Stored);
    let mut found = false;
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().to_string();
        let mut data = Vec::new();
        f.read_to_end(&mut data).unwrap();
        if name.starts_with("coarse_") {
            found = true;
            continue;
        }
        if name == "meta.json" {
            let mut meta: serde_json::Value = serde_json::from_slice(&data).unwrap();
            assert!(
                meta.as_object_mut()
                    .unwrap()
                    .remove("raymarch_companion")
                    .is_some(),
                "{} has no raymarch_companion",
                part.display()
            );
            data = serde_json::to_vec_pretty(&meta).unwrap();
        }
        zout.start_file(name, options).unwrap();
        zout.write_all(&data).unwrap();
    }
    zout.finish().unwrap();
    assert!(found, "{} has no coarse_* arrays", part.display());
}

/// The merged EXR of a ray-marched render split by sample ranges, by crops
/// and by both is byte for byte the single render's, its
/// `voltrace.raymarch_error` included (each part renders the coarse
/// companion of its pixels and samples into exact binned sums, merged like
/// the film; before 2026-12-25 the merged file had no estimate). A merged
/// part keeps the companion. Parts of an older build, without it, still
/// merge: the same pixels, no attribute, and a warning naming them.
#[test]
fn raymarch_parts_merge_with_the_error_estimate() {
    let d = tmp_dir("merge_raymarch");
    let scene = scenes_dir().join("point-fog.toml");
    let scene = scene.to_str().unwrap();
    let ra = |extra: &[&str]| {
        run_ok(&d, &raymarch_args(scene, extra));
    };
    ra(&["--out", "full.exr"]);
    let full = bytes(&d.join("full.exr"));
    let estimate = common::exr_attribute(&d.join("full.exr"), "voltrace.raymarch_error")
        .expect("the single render has voltrace.raymarch_error");
    assert!(estimate.starts_with("mean="), "{estimate}");
    let same = |name: &str, what: &str| {
        let got = common::exr_attribute(&d.join(name), "voltrace.raymarch_error");
        assert_eq!(got.as_deref(), Some(estimate.as_str()), "{what}");
        assert!(
            bytes(&d.join(name)) == full,
            "{what}: the merged EXR differs from the single render's"
        );
    };
    // Sample ranges (the sub-pixel cells), shuffled.
    for (r, name) in [("0..1", "s0.npz"), ("1..3", "s1.npz"), ("3..4", "s2.npz")] {
        ra(&["--samples", r, "--out", name]);
    }
    merge(&d, &["s2.npz", "s0.npz", "s1.npz"], "m_ranges.exr");
    same("m_ranges.exr", "sample ranges");
    // A re-run part (one thread) has the same bytes, companion included; so
    // has the single render on one thread.
    ra(&["--samples", "1..3", "--threads", "1", "--out", "s1b.npz"]);
    assert!(bytes(&d.join("s1.npz")) == bytes(&d.join("s1b.npz")));
    ra(&["--threads", "1", "--out", "full1.exr"]);
    same("full1.exr", "the single render on one thread");
    // Crops, not on tile edges.
    for (c, name) in [
        ("0,0,23,11", "c0.npz"),
        ("23,0,40,11", "c1.npz"),
        ("0,11,40,28", "c2.npz"),
    ] {
        ra(&["--crop", c, "--out", name]);
    }
    merge(&d, &["c1.npz", "c2.npz", "c0.npz"], "m_crops.exr");
    same("m_crops.exr", "crops");
    // Both, with one pass per sample (--samples-per-pass 1).
    ra(&[
        "--crop",
        "0,0,40,17",
        "--samples",
        "0..2",
        "--out",
        "x0.npz",
    ]);
    ra(&[
        "--crop",
        "0,0,40,17",
        "--samples",
        "2..4",
        "--samples-per-pass",
        "1",
        "--out",
        "x1.npz",
    ]);
    ra(&["--crop", "0,17,40,28", "--out", "x2.npz"]);
    merge(&d, &["x2.npz", "x1.npz", "x0.npz"], "m_mix.exr");
    same("m_mix.exr", "crops and sample ranges");
    // A merged part keeps the companion: merged again, the same EXR.
    merge(&d, &["s1.npz", "s0.npz", "s2.npz"], "merged.npz");
    assert!(entries(&d.join("merged.npz")).contains(&"coarse_bins.npy".to_string()));
    merge(&d, &["merged.npz"], "m_part.exr");
    same("m_part.exr", "a merged part merged again");
    // Parts of an older build: merged without the estimate, with a warning.
    strip_companion(&d.join("s0.npz"), &d.join("old0.npz"));
    strip_companion(&d.join("s1.npz"), &d.join("old1.npz"));
    let err = merge(&d, &["old0.npz", "old1.npz", "s2.npz"], "m_old.exr");
    assert!(
        err.contains("hold no coarse companion")
            && err.contains("old0.npz")
            && err.contains("old1.npz")
            && !err.contains("s2.npz"),
        "{err}"
    );
    assert!(common::exr_attribute(&d.join("m_old.exr"), "voltrace.raymarch_error").is_none());
    let (a, _) = voltrace::output::read_exr(&d.join("m_old.exr")).unwrap();
    let (b, _) = voltrace::output::read_exr(&d.join("full.exr")).unwrap();
    assert!(a == b, "the pixels of old parts merged differ");
    // A render without the estimate (other integrators) says nothing.
    run_ok(&d, &render_args(&["--samples", "0..6", "--out", "v0.npz"]));
    run_ok(&d, &render_args(&["--samples", "6..12", "--out", "v1.npz"]));
    let err = merge(&d, &["v0.npz", "v1.npz"], "v.exr");
    assert!(!err.contains("companion"), "{err}");
    assert!(
        !entries(&d.join("v0.npz"))
            .iter()
            .any(|e| e.starts_with("coarse_"))
    );
}

/// The entry names of a part file.
fn entries(part: &Path) -> Vec<String> {
    let z = zip::ZipArchive::new(std::fs::File::open(part).unwrap()).unwrap();
    z.file_names().map(str::to_string).collect()
}
