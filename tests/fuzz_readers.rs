//! Mutation fuzz of the four readers of user files: scene TOML, OBJ, `.vol`
//! and EXR. Each starts from a committed seed corpus (tests/fixtures/fuzz/),
//! applies a few random mutations (delete, duplicate or swap lines, replace
//! values and keys by hostile ones, insert, delete or flip bytes, overwrite
//! header words, truncate) and checks the one property every reader must
//! have: it never panics, and it returns either a value that holds together
//! or an error that names the file (for scenes: one line, no internal type
//! names). Scene mutations mostly keep the text valid TOML (a value replaced
//! by a hostile one of the same shape, an assignment inserted), so that the
//! type checks and the builder are reached, not only the TOML parser;
//! `the_scene_fuzz_reaches_every_stage` checks that they are.
//!
//! Bounded time: a fixed number of cases per reader and a fixed seed, so CI
//! runs the same cases every time (about 13 s in release on 2 cores).
//! Failures that proptest finds are kept in
//! `tests/fuzz_readers.proptest-regressions` (committed) and replayed first.

mod common;

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, RngSeed};
use std::path::{Path, PathBuf};
use std::sync::LazyLock;
use voltrace::geometry::{Geometry, parse_obj};
use voltrace::medium::{VoxelGrid, parse_vol, read_vol};
use voltrace::output::read_exr;
use voltrace::scene::{Overrides, build};

fn corpus(kind: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fuzz")
        .join(kind)
}

/// The seed files of one reader, sorted by name.
fn seeds(kind: &str, ext: &str) -> Vec<Vec<u8>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(corpus(kind))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no {ext} seeds in {kind}");
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// `cases` cases from a fixed seed; a longer hunt sets
/// `VOLTRACE_FUZZ_CASES=100000 VOLTRACE_FUZZ_SEED=<n>`.
fn config(cases: u32) -> Config {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    Config {
        cases: env("VOLTRACE_FUZZ_CASES").map_or(cases, |c| c as u32),
        rng_seed: RngSeed::Fixed(env("VOLTRACE_FUZZ_SEED").unwrap_or(0x766f_6c74)),
        // tests/fuzz_readers.proptest-regressions (committed, replayed first).
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        max_shrink_iters: 2000,
        ..Config::default()
    }
}

/// Values a mutation puts in place of a token of a text file.
const HOSTILE_TOKENS: &[&str] = &[
    "0",
    "-1",
    "1",
    "1.5",
    "-0.0",
    "1e-45",
    "1e39",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "2147483648",
    "4294967296",
    "9223372036854775807",
    "\"\"",
    "\"x\"",
    "\"unlimited\"",
    "\"null\"",
    "[]",
    "[1, 2]",
    "[0, 0, 0]",
    "[1, 1, 1, 1]",
    "{}",
    "{ type = \"hg\" }",
    "true",
    "=",
    "[",
    "]",
    "\"",
    "#",
    "\n",
    "//",
    "1/2/3",
    "-9",
    "f",
    "v",
];

/// Keys a mutation renames a key to (scene files).
const KEYS: &[&str] = &[
    "type",
    "width",
    "height",
    "spp",
    "max_depth",
    "from",
    "at",
    "up",
    "fov",
    "medium",
    "albedo",
    "radiance",
    "file",
    "shape",
    "material",
    "interior",
    "exterior",
    "sigma_a",
    "sigma_s",
    "sigma_t",
    "phase",
    "g",
    "k",
    "weight",
    "components",
    "density",
    "bounds",
    "majorant",
    "resolution",
    "data",
    "rings",
    "radius",
    "min",
    "max",
    "scale",
    "rotate",
    "translate",
    "step",
    "subpixels",
    "light_points",
    "blobs",
    "[render]",
    "[[meshes]]",
    "[media.x]",
    "[camera]",
];

/// One edit of a file.
#[derive(Clone, Debug)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// Replace the i-th whitespace-separated token by a hostile one.
    ReplaceToken(usize, usize),
    /// Replace the i-th token by a key name.
    RenameToken(usize, usize),
    InsertByte(usize, u8),
    DeleteByte(usize),
    FlipBits(usize, u8),
    /// Overwrite a 4-byte little-endian word (binary headers).
    OverwriteWord(usize, i32),
    Truncate(usize),
    /// Append a copy of the first n bytes.
    AppendPrefix(usize),
    /// Replace the value of the i-th `key = value` line by a TOML value.
    SetValue(usize, usize),
    /// Insert `key = value` before the i-th line.
    InsertAssignment(usize, usize, usize),
    /// Replace the value of the i-th `key = value` line by a hostile value
    /// of the same shape (number, string, array), so that the type checks
    /// pass and the value checks of the builder are reached.
    ShapedValue(usize, usize),
}

/// Hostile numbers, strings and triples for [`Mutation::ShapedValue`].
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "1.5",
    "-0.0",
    "0.999",
    "1e-45",
    "1e-12",
    "1e39",
    "1e308",
    "nan",
    "inf",
    "-inf",
    "2147483648",
    "9223372036854775807",
    "65",
    "1025",
    "100000",
];
const STRINGS: &[&str] = &[
    "\"\"",
    "\"x\"",
    "\"unlimited\"",
    "\"null\"",
    "\"fog\"",
    "\"smoke\"",
    "\"air\"",
    "\"cube.obj\"",
    "\"grid.vol\"",
    "\"ratio\"",
    "\"delta\"",
    "\"ray-march\"",
    "\"raymarch\"",
    "\"exact\"",
    "\"orthographic\"",
    "\"min\"",
    "\"global\"",
    "\"white\"",
];
const TRIPLES: &[&str] = &[
    "[0, 0, 0]",
    "[1e39, 0, 0]",
    "[nan, 1, 1]",
    "[-1, -1, -1]",
    "[1e-30, 0, 0]",
    "[0, 1, 0]",
    "[1e30, 1e30, 1e30]",
    "[0, 0, 1e-30]",
    "[2, 2, 2]",
    "[0, -1, 0]",
];

/// Valid TOML values, hostile to the scene builder (set by [`Mutation::SetValue`]).
const VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "3",
    "1.5",
    "-0.0",
    "1e-45",
    "1e-12",
    "1e39",
    "1e308",
    "nan",
    "inf",
    "-inf",
    "2147483648",
    "4294967296",
    "9223372036854775807",
    "\"\"",
    "\"x\"",
    "\"unlimited\"",
    "\"null\"",
    "\"fog\"",
    "\"cube.obj\"",
    "\"grid.vol\"",
    "true",
    "[]",
    "[1, 2]",
    "[0, 0, 0]",
    "[0, 1, 0]",
    "[1e30, 1, 1]",
    "[1, 1, 1, 1]",
    "[\"a\", 1, 2]",
    "{}",
    "{ type = \"hg\", g = 0.999 }",
    "{ type = \"box\", min = [0, 0, 0], max = [0, 1, 1] }",
    "{ type = \"sphere\", center = [0, 0, 0], radius = 1e-30 }",
    "{ type = \"constant\", value = 1 }",
    "{ type = \"global\" }",
    "{ min = [0, 0, 0], max = [1, 1, 1] }",
];

/// Mutations of scene text: mostly edits that keep it valid TOML, so that
/// the type checks and the builder are reached, and a few byte edits.
fn scene_mutation() -> impl Strategy<Value = Mutation> {
    let i = any::<usize>();
    prop_oneof![
        6 => (i, i).prop_map(|(a, b)| Mutation::ShapedValue(a, b)),
        3 => (i, 0..VALUES.len()).prop_map(|(a, b)| Mutation::SetValue(a, b)),
        3 => (i, 0..KEYS.len(), 0..VALUES.len())
            .prop_map(|(a, k, v)| Mutation::InsertAssignment(a, k, v)),
        2 => i.prop_map(Mutation::DeleteLine),
        1 => i.prop_map(Mutation::DuplicateLine),
        1 => (i, i).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        1 => (i, 0..KEYS.len()).prop_map(|(a, b)| Mutation::RenameToken(a, b)),
        1 => (i, 0..HOSTILE_TOKENS.len()).prop_map(|(a, b)| Mutation::ReplaceToken(a, b)),
        1 => (i, 1..=255u8).prop_map(|(a, b)| Mutation::FlipBits(a, b)),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let i = any::<usize>();
    prop_oneof![
        i.prop_map(Mutation::DeleteLine),
        i.prop_map(Mutation::DuplicateLine),
        (i, i).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        (i, 0..HOSTILE_TOKENS.len()).prop_map(|(a, b)| Mutation::ReplaceToken(a, b)),
        (i, 0..KEYS.len()).prop_map(|(a, b)| Mutation::RenameToken(a, b)),
        (i, any::<u8>()).prop_map(|(a, b)| Mutation::InsertByte(a, b)),
        i.prop_map(Mutation::DeleteByte),
        (i, 1..=255u8).prop_map(|(a, b)| Mutation::FlipBits(a, b)),
        (
            i,
            prop_oneof![
                Just(0i32),
                Just(-1),
                Just(1),
                Just(3),
                Just(i32::MAX),
                Just(i32::MIN),
                Just(1 << 16),
                Just(1 << 20),
                any::<i32>()
            ]
        )
            .prop_map(|(a, b)| Mutation::OverwriteWord(a, b)),
        i.prop_map(Mutation::Truncate),
        i.prop_map(Mutation::AppendPrefix),
    ]
}

/// Applies `m` to `bytes`; indices are taken modulo the sizes.
fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let lines =
        |b: &[u8]| -> Vec<Vec<u8>> { b.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect() };
    let join = |l: Vec<Vec<u8>>| l.join(&b'\n');
    match *m {
        Mutation::DeleteLine(i) => {
            let mut l = lines(bytes);
            let n = l.len();
            l.remove(i % n);
            *bytes = join(l);
        }
        Mutation::DuplicateLine(i) => {
            let mut l = lines(bytes);
            let k = i % l.len();
            let copy = l[k].clone();
            l.insert(k, copy);
            *bytes = join(l);
        }
        Mutation::SwapLines(a, b) => {
            let mut l = lines(bytes);
            let n = l.len();
            l.swap(a % n, b % n);
            *bytes = join(l);
        }
        Mutation::ReplaceToken(i, t) => replace_token(bytes, i, HOSTILE_TOKENS[t]),
        Mutation::RenameToken(i, k) => replace_token(bytes, i, KEYS[k]),
        Mutation::InsertByte(i, b) => {
            let at = i % (bytes.len() + 1);
            bytes.insert(at, b);
        }
        Mutation::DeleteByte(i) => {
            if !bytes.is_empty() {
                let at = i % bytes.len();
                bytes.remove(at);
            }
        }
        Mutation::FlipBits(i, mask) => {
            if !bytes.is_empty() {
                let at = i % bytes.len();
                bytes[at] ^= mask;
            }
        }
        Mutation::OverwriteWord(i, w) => {
            if bytes.len() >= 4 {
                // Aligned words of the first 64 bytes (the headers) most often.
                let span = if i % 4 == 0 {
                    bytes.len() - 3
                } else {
                    bytes.len().min(64) - 3
                };
                let at = (i / 4 % span) & !3;
                let at = at.min(bytes.len() - 4);
                bytes[at..at + 4].copy_from_slice(&w.to_le_bytes());
            }
        }
        Mutation::Truncate(i) => {
            let n = i % (bytes.len() + 1);
            bytes.truncate(n);
        }
        Mutation::AppendPrefix(i) => {
            let n = i % (bytes.len() + 1);
            let prefix = bytes[..n].to_vec();
            bytes.extend_from_slice(&prefix);
        }
        Mutation::SetValue(i, v) => {
            let mut l = lines(bytes);
            let assignments: Vec<usize> = (0..l.len())
                .filter(|&k| l[k].windows(3).any(|w| w == b" = ") && l[k].first() != Some(&b'['))
                .collect();
            if let Some(&k) = assignments.get(i % assignments.len().max(1)) {
                let at = l[k].windows(3).position(|w| w == b" = ").unwrap() + 3;
                l[k].truncate(at);
                l[k].extend_from_slice(VALUES[v].as_bytes());
                *bytes = join(l);
            }
        }
        Mutation::ShapedValue(i, v) => {
            let mut l = lines(bytes);
            let assignments: Vec<usize> = (0..l.len())
                .filter(|&k| l[k].windows(3).any(|w| w == b" = ") && l[k].first() != Some(&b'['))
                .collect();
            if let Some(&k) = assignments.get(i % assignments.len().max(1)) {
                let at = l[k].windows(3).position(|w| w == b" = ").unwrap() + 3;
                let list = match l[k].get(at) {
                    Some(b'"') => STRINGS,
                    Some(b'[') => TRIPLES,
                    Some(b't' | b'f' | b'{') | None => return,
                    Some(_) => NUMBERS,
                };
                l[k].truncate(at);
                l[k].extend_from_slice(list[v % list.len()].as_bytes());
                *bytes = join(l);
            }
        }
        Mutation::InsertAssignment(i, k, v) => {
            let mut l = lines(bytes);
            let at = i % (l.len() + 1);
            let key = KEYS[k].trim_matches(|c| c == '[' || c == ']');
            l.insert(at, format!("{key} = {}", VALUES[v]).into_bytes());
            *bytes = join(l);
        }
    }
}

/// Replaces the `i`-th token (maximal run of non-whitespace bytes, with
/// `=`, `,`, brackets and braces as separators) by `by`.
fn replace_token(bytes: &mut Vec<u8>, i: usize, by: &str) {
    let is_sep = |c: u8| c.is_ascii_whitespace() || b"=,[]{}".contains(&c);
    let mut tokens = Vec::new();
    let mut start = None;
    for (k, &c) in bytes.iter().enumerate() {
        match (start, is_sep(c)) {
            (None, false) => start = Some(k),
            (Some(s), true) => {
                tokens.push(s..k);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        tokens.push(s..bytes.len());
    }
    if tokens.is_empty() {
        return;
    }
    let r = tokens[i % tokens.len()].clone();
    bytes.splice(r, by.bytes());
}

/// A seed index and the mutations applied to it.
fn mutated(n_seeds: usize) -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    (0..n_seeds, proptest::collection::vec(mutation(), 1..6))
}

/// [`mutated`] for scene text.
fn mutated_scene(n_seeds: usize) -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    (
        0..n_seeds,
        proptest::collection::vec(scene_mutation(), 1..4),
    )
}

fn mutate(seed: &[u8], ms: &[Mutation]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for m in ms {
        apply(&mut b, m);
    }
    b
}

/// A per-thread scratch file for a reader that takes a path.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz_readers");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", std::process::id()))
}

static SCENES: LazyLock<Vec<Vec<u8>>> = LazyLock::new(|| seeds("scene", "toml"));
static OBJS: LazyLock<Vec<Vec<u8>>> = LazyLock::new(|| seeds("obj", "obj"));
static VOLS: LazyLock<Vec<Vec<u8>>> = LazyLock::new(|| seeds("vol", "vol"));
static EXRS: LazyLock<Vec<Vec<u8>>> = LazyLock::new(|| seeds("exr", "exr"));

fn scene_case(seed: usize, ms: &[Mutation]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(&mutate(&SCENES[seed], ms)).into_owned();
    let file = Path::new("fuzzed-scene.toml");
    match build::from_str(&text, &corpus("scene"), file, &Overrides::default()) {
        Ok(scene) => {
            // A scene that builds holds together: finite camera, sizes in limits.
            prop_assert!(scene.camera.forward.is_finite());
            prop_assert!(scene.settings.width >= 1 && scene.settings.height >= 1);
        }
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(msg.starts_with("fuzzed-scene.toml: "), "{msg}");
            prop_assert!(!msg.contains('\n'), "multi-line error: {msg}");
            for internal in [
                "untagged enum",
                "did not match any variant",
                "ColorDesc",
                "ScalarOrRgb",
            ] {
                prop_assert!(!msg.contains(internal), "internal names: {msg}");
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(3000))]

    #[test]
    fn fuzz_scene_reader((seed, ms) in mutated_scene(SCENES.len())) {
        scene_case(seed, &ms)?;
    }
}

proptest! {
    #![proptest_config(config(3000))]

    #[test]
    fn fuzz_obj_reader((seed, ms) in mutated(OBJS.len())) {
        let bytes = mutate(&OBJS[seed], &ms);
        let path = Path::new("fuzzed.obj");
        match parse_obj(&bytes, path) {
            Ok(meshes) => {
                prop_assert!(!meshes.is_empty());
                for m in &meshes {
                    prop_assert!(m.validate().is_ok(), "{:?}", m.validate());
                    let _ = m.is_closed();
                    let v = m.signed_volume();
                    prop_assert!(!v.volume.is_nan() || m.positions.is_empty());
                }
                let _ = Geometry::new(&meshes);
            }
            // `fuzzed.obj: ...`, or `fuzzed.obj:LINE: ...` where the line is known.
            Err(e) => {
                let rest = e.strip_prefix("fuzzed.obj:").unwrap_or("");
                let after_line = rest.trim_start_matches(|c: char| c.is_ascii_digit());
                prop_assert!(
                    rest.starts_with(' ') || (after_line.len() < rest.len() && after_line.starts_with(": ")),
                    "{e}"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(config(3000))]

    #[test]
    fn fuzz_vol_reader((seed, ms) in mutated(VOLS.len())) {
        let bytes = mutate(&VOLS[seed], &ms);
        match parse_vol(&bytes) {
            Ok(g) => {
                let n: u64 = g.res.iter().map(|&r| r as u64).product::<u64>() * g.channels as u64;
                prop_assert_eq!(g.data.len() as u64, n);
                if g.channels == 1 {
                    let _ = VoxelGrid::new(g.res, g.data);
                }
            }
            Err(e) => prop_assert!(!e.is_empty()),
        }
        // Through a file: the error names it.
        let path = scratch("fuzzed.vol");
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = read_vol(&path) {
            prop_assert!(e.starts_with(&path.display().to_string()), "{e}");
        }
    }
}

proptest! {
    #![proptest_config(config(1500))]

    #[test]
    fn fuzz_exr_reader((seed, ms) in mutated(EXRS.len())) {
        let bytes = mutate(&EXRS[seed], &ms);
        let path = scratch("fuzzed.exr");
        std::fs::write(&path, &bytes).unwrap();
        match read_exr(&path) {
            Ok((image, _)) => {
                let n = image.width as usize * image.height as usize;
                prop_assert_eq!(image.mean.len(), n);
                prop_assert_eq!(image.variance.len(), n);
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with(&path.display().to_string()), "{msg}");
            }
        }
    }
}

/// Every seed is valid: the fuzz mutates working files, not broken ones.
#[test]
fn the_seeds_are_valid() {
    for s in seeds("scene", "toml") {
        let text = String::from_utf8(s).unwrap();
        build::from_str(
            &text,
            &corpus("scene"),
            Path::new("seed.toml"),
            &Overrides::default(),
        )
        .unwrap();
    }
    for s in seeds("obj", "obj") {
        parse_obj(&s, Path::new("seed.obj")).unwrap();
    }
    for s in seeds("vol", "vol") {
        parse_vol(&s).unwrap();
    }
    let dir = common::tmp_dir("fuzz_seeds");
    for (i, s) in seeds("exr", "exr").iter().enumerate() {
        let p = dir.join(format!("seed{i}.exr"));
        std::fs::write(&p, s).unwrap();
        read_exr(&p).unwrap();
    }
}

/// The mutations do change files (a fuzz whose edits were no-ops would pass
/// trivially): every kind changes a typical seed.
#[test]
fn every_mutation_kind_edits_a_seed() {
    let seed = seeds("scene", "toml")[0].clone();
    for m in [
        Mutation::DeleteLine(3),
        Mutation::DuplicateLine(3),
        Mutation::SwapLines(1, 2),
        Mutation::ReplaceToken(5, 0),
        Mutation::RenameToken(5, 0),
        Mutation::InsertByte(10, b'x'),
        Mutation::DeleteByte(10),
        Mutation::FlipBits(10, 1),
        Mutation::OverwriteWord(8, 7),
        Mutation::Truncate(100),
        Mutation::AppendPrefix(10),
        Mutation::SetValue(2, 0),
        Mutation::InsertAssignment(2, 0, 0),
        Mutation::ShapedValue(5, 0),
    ] {
        assert_ne!(mutate(&seed, std::slice::from_ref(&m)), seed, "{m:?}");
    }
}

/// Writes the binary seeds (`.vol`, `.exr`) with the project's own writers.
/// Run by hand after a format change: `cargo test --release --test
/// fuzz_readers -- --ignored write_binary_seeds`.
#[test]
#[ignore = "writes the committed seed corpus; run by hand"]
fn write_binary_seeds() {
    use glam::Vec3;
    use voltrace::film::Image;
    use voltrace::medium::write_vol;
    use voltrace::output::{RenderMetadata, write_exr};
    let data: Vec<f32> = (0..8).map(|i| i as f32 * 0.5).collect();
    write_vol(
        corpus("scene").join("grid.vol"),
        [2, 2, 2],
        1,
        Vec3::new(0.8, 0.0, -0.5),
        Vec3::new(1.6, 0.8, 0.3),
        &data,
    )
    .unwrap();
    write_vol(
        corpus("vol").join("cube-2x2x2.vol"),
        [2, 2, 2],
        1,
        Vec3::ZERO,
        Vec3::ONE,
        &data,
    )
    .unwrap();
    write_vol(
        corpus("vol").join("single-voxel.vol"),
        [1, 1, 1],
        1,
        Vec3::splat(-1.0),
        Vec3::ONE,
        &[3.0],
    )
    .unwrap();
    write_vol(
        corpus("vol").join("rgb-3x1x1.vol"),
        [3, 1, 1],
        3,
        Vec3::ZERO,
        Vec3::new(3.0, 1.0, 1.0),
        &[0.1; 9],
    )
    .unwrap();
    let mut image = Image::new(3, 2);
    for (i, p) in image.mean.iter_mut().enumerate() {
        *p = [i as f32, 0.5, 1.0 / (i as f32 + 1.0)];
    }
    image.variance[1] = [0.01, 0.02, 0.03];
    image.samples.iter_mut().for_each(|s| *s = 4);
    let meta = RenderMetadata {
        seed: 7,
        spp: 4,
        version: "fuzz".into(),
        extra: vec![("scene".into(), "seed.toml".into())],
        ..RenderMetadata::default()
    };
    write_exr(&corpus("exr").join("small-3x2.exr"), &image, &meta).unwrap();
    write_exr(
        &corpus("exr").join("single-pixel.exr"),
        &Image::new(1, 1),
        &RenderMetadata::default(),
    )
    .unwrap();
}

/// A 2.9 KB EXR whose header claims 131072 x 131072 pixels in 256 tiles of
/// 8192^2 (a patched `small-3x2.exr`, every tile offset pointing to the one
/// real tile): the exr crate allocated the whole image up front and the
/// process aborted on a 64 GiB allocation. It must be refused from its
/// header, naming the file and the size.
#[test]
fn an_exr_claiming_a_huge_image_is_refused_from_its_header() {
    let path = corpus("regressions").join("huge-window.exr");
    let e = read_exr(&path).unwrap_err().to_string();
    assert!(e.starts_with(&path.display().to_string()), "{e}");
    assert!(
        e.contains("131072 x 131072") && e.contains("33554432"),
        "{e}"
    );
}

/// The scene fuzz reaches past the TOML parser: of 300 mutated scenes from
/// the same generator, some still build, some fail in the type checks of
/// deserialization and some in the value checks of the builder (a fuzz
/// whose every case died in the parser would test little).
#[test]
fn the_scene_fuzz_reaches_every_stage() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::new(config(300));
    let strategy = mutated_scene(SCENES.len());
    let (mut built, mut syntax, mut typed, mut checked) = (0, 0, 0, 0);
    for _ in 0..300 {
        let (seed, ms) = strategy.new_tree(&mut runner).unwrap().current();
        let text = String::from_utf8_lossy(&mutate(&SCENES[seed], &ms)).into_owned();
        let file = Path::new("f.toml");
        match build::from_str(&text, &corpus("scene"), file, &Overrides::default()) {
            Ok(_) => built += 1,
            Err(e) => {
                let m = e.to_string();
                if m.contains("invalid TOML") || m.contains("duplicate key") {
                    syntax += 1;
                } else if build::parse(&text, file).is_err() {
                    typed += 1;
                } else {
                    checked += 1;
                }
            }
        }
    }
    eprintln!("built {built}, syntax {syntax}, types {typed}, values {checked}");
    for (stage, n) in [
        ("built", built),
        ("syntax", syntax),
        ("types", typed),
        ("values", checked),
    ] {
        assert!(
            n >= 15,
            "only {n} of 300 mutated scenes ended at stage {stage}"
        );
    }
}
