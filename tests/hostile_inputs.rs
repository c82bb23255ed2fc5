//! Hostile inputs: a table of broken scenes (every key kind: wrong types,
//! out-of-range and absurd values, unknown and duplicate keys, missing and
//! malformed OBJ and .vol files, undefined references, bad TOML), each run
//! through the real `voltrace` binary. Every case must:
//!
//! - exit with status 1;
//! - print exactly one line, `error: FILE: ...`, naming the file, the key
//!   path and the value, and saying what is accepted (the fragments listed
//!   per case);
//! - never panic (no `panicked`, no `RUST_BACKTRACE` hint);
//! - create no output file, and leave an existing output file untouched.
//!
//! Flag errors (`--step 0`) must be reported as the flag, not as the file.
//! The broken scenes are generated from one valid base scene by text edits,
//! so each case shows exactly what is wrong; the base scene itself must
//! render with exit 0 and no warning (else every case would pass trivially).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The valid scene every broken case is derived from. It uses every kind of
/// table: render and raymarch settings, both camera keys, diffuse, emissive
/// and null materials, an OBJ, the three shapes, a transform, point and
/// directional lights, a homogeneous medium with a phase function and a
/// heterogeneous one on a .vol grid with a majorant.
const BASE: &str = r#"[render]
width = 8
height = 6
spp = 1
seed = 3
max_depth = 4

[raymarch]
step = 0.05

[camera]
from = [0, 1, 4]
at = [0, 0.5, 0]
fov = 40

[materials.white]
type = "diffuse"
albedo = 0.5

[materials.lamp]
type = "emissive"
radiance = [4, 4, 4]

[[meshes]]
file = "meshes/unit_cube.obj"
material = "white"

[[meshes]]
shape = { type = "sphere", center = [-1.2, 0.5, 0], radius = 0.4, rings = 8 }
material = "null"
interior = "fog"

[[meshes]]
shape = { type = "quad", corner = [-0.5, 2.5, -0.5], u = [1, 0, 0], v = [0, 0, 1] }
material = "lamp"

[[meshes]]
shape = { type = "box", min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }
material = "null"
interior = "smoke"
transform = { translate = [0, 0, 0], rotate = [0, 0, 0], scale = 1 }

[[lights]]
type = "point"
position = [0, 3, 3]
intensity = 2

[[lights]]
type = "directional"
direction = [0, -1, 0]
irradiance = 1

[media.fog]
type = "homogeneous"
sigma_a = 0.1
sigma_s = [0.5, 0.6, 0.7]
phase = { type = "hg", g = 0.5 }

[media.smoke]
type = "heterogeneous"
density = { type = "vol", file = "grid.vol" }
sigma_s = 1
majorant = { type = "grid", resolution = 4 }
"#;

/// How a broken scene is made from [`BASE`].
#[derive(Clone, Copy)]
enum Edit {
    /// Replace the one occurrence of the first text by the second.
    Replace(&'static str, &'static str),
    /// Append text at the end.
    Append(&'static str),
    /// The whole file.
    Text(&'static str),
    /// The whole file as raw bytes.
    Bytes(&'static [u8]),
}

use Edit::{Append, Replace, Text};

/// One broken input.
struct Case {
    /// What is wrong.
    name: &'static str,
    /// Edits of [`BASE`].
    edits: Vec<Edit>,
    /// Extra files written beside the scene (name, bytes).
    files: Vec<(&'static str, Vec<u8>)>,
    /// Fragments the error line must contain (key path, value, what is
    /// accepted).
    expect: &'static [&'static str],
}

fn case(name: &'static str, edit: Edit, expect: &'static [&'static str]) -> Case {
    Case {
        name,
        edits: vec![edit],
        files: Vec::new(),
        expect,
    }
}

fn case2(name: &'static str, edits: [Edit; 2], expect: &'static [&'static str]) -> Case {
    Case {
        name,
        edits: edits.to_vec(),
        files: Vec::new(),
        expect,
    }
}

/// A case whose scene refers to `file`, written with `bytes`.
fn with_file(
    name: &'static str,
    edit: Edit,
    file: &'static str,
    bytes: Vec<u8>,
    expect: &'static [&'static str],
) -> Case {
    Case {
        name,
        edits: vec![edit],
        files: vec![(file, bytes)],
        expect,
    }
}

/// The smoke medium's grid, written as `grid.vol` beside every scene.
fn grid_bytes() -> Vec<u8> {
    let data: Vec<f32> = (0..64).map(|i| 0.5 + (i % 7) as f32 * 0.1).collect();
    voltrace::medium::vol::encode_vol(
        [4, 4, 4],
        1,
        glam::Vec3::new(0.8, 0.0, -0.5),
        glam::Vec3::new(1.6, 0.8, 0.3),
        &data,
    )
    .unwrap()
}

/// A .vol file's bytes with a hand-written header.
fn vol(dims: [i32; 4], bbox: [f32; 6], data: &[f32]) -> Vec<u8> {
    let mut b = b"VOL\x03".to_vec();
    b.extend_from_slice(&1i32.to_le_bytes());
    for d in dims {
        b.extend_from_slice(&d.to_le_bytes());
    }
    for v in bbox {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in data {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// The unit cube with every face's winding reversed: closed, inside out.
fn inside_out_cube() -> Vec<u8> {
    let text = std::fs::read_to_string(common::scenes_dir().join("meshes/unit_cube.obj")).unwrap();
    text.lines()
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.first() == Some(&"f") && w.len() == 4 {
                format!("f {} {} {}\n", w[1], w[3], w[2])
            } else {
                format!("{l}\n")
            }
        })
        .collect::<String>()
        .into_bytes()
}

/// The unit cube followed by a second cube, scaled by `scale` about
/// `centre` (each coordinate `centre + scale x`), wound inward if `inward`:
/// a medium boundary of two pieces (hostile round 13b F7).
fn cube_and_second_piece(centre: [f32; 3], scale: f32, inward: bool) -> Vec<u8> {
    let text = std::fs::read_to_string(common::scenes_dir().join("meshes/unit_cube.obj")).unwrap();
    let mut out = text.clone();
    out.push_str("o second\n");
    for l in text.lines() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.first() {
            Some(&"v") => {
                let c: Vec<f32> = w[1..4].iter().map(|x| x.parse().unwrap()).collect();
                out.push_str(&format!(
                    "v {} {} {}\n",
                    centre[0] + scale * c[0],
                    centre[1] + scale * c[1],
                    centre[2] + scale * c[2]
                ));
            }
            Some(&"f") => {
                let i: Vec<usize> = w[1..4]
                    .iter()
                    .map(|x| x.parse::<usize>().unwrap() + 8)
                    .collect();
                if inward {
                    out.push_str(&format!("f {} {} {}\n", i[0], i[2], i[1]));
                } else {
                    out.push_str(&format!("f {} {} {}\n", i[0], i[1], i[2]));
                }
            }
            _ => {}
        }
    }
    out.into_bytes()
}

const CUBE_AS_FOG: Edit = Replace(
    "file = \"meshes/unit_cube.obj\"\nmaterial = \"white\"",
    "file = \"meshes/broken.obj\"\nmaterial = \"null\"\ninterior = \"fog\"",
);
const BROKEN_OBJ: Edit = Replace("meshes/unit_cube.obj", "meshes/broken.obj");
const BROKEN_VOL: Edit = Replace("file = \"grid.vol\"", "file = \"broken.vol\"");
const SMOKE: &str = "density = { type = \"vol\", file = \"grid.vol\" }";

fn phase_mix_of(n: usize) -> &'static str {
    let parts: Vec<String> = (0..n)
        .map(|_| "{ weight = 1, type = \"isotropic\" }".to_string())
        .collect();
    let text = format!(
        "phase = {{ type = \"mix\", components = [{}] }}",
        parts.join(", ")
    );
    Box::leak(text.into_boxed_str())
}

/// Every broken input.
fn cases() -> Vec<Case> {
    let bbox = [0.8, 0.0, -0.5, 1.6, 0.8, 0.3];
    vec![
        // [render]
        case(
            "width 0",
            Replace("width = 8", "width = 0"),
            &["render.width = 0", ">= 1"],
        ),
        case(
            "width negative",
            Replace("width = 8", "width = -3"),
            &["render.width = -3", ">= 1"],
        ),
        case(
            "width absurd",
            Replace("width = 8", "width = 1000000000"),
            &["render.width = 1000000000", "16384"],
        ),
        case2(
            "too many pixels",
            [
                Replace("width = 8", "width = 16384"),
                Replace("height = 6", "height = 16384"),
            ],
            &["render.width = 16384", "33554432"],
        ),
        case(
            "width float",
            Replace("width = 8", "width = 1.5"),
            &["render.width = 1.5", "an integer"],
        ),
        case(
            "width string",
            Replace("width = 8", "width = \"8\""),
            &["render.width = \"8\"", "an integer"],
        ),
        case(
            "height bool",
            Replace("height = 6", "height = true"),
            &["render.height = true", "an integer"],
        ),
        case(
            "spp 0",
            Replace("spp = 1", "spp = 0"),
            &["render.spp = 0", ">= 1"],
        ),
        case(
            "spp negative",
            Replace("spp = 1", "spp = -1"),
            &["render.spp = -1", ">= 1"],
        ),
        case(
            "spp absurd",
            Replace("spp = 1", "spp = 100000000"),
            &["render.spp = 100000000", "16777216"],
        ),
        case(
            "spp string",
            Replace("spp = 1", "spp = \"many\""),
            &["render.spp = \"many\"", "an integer"],
        ),
        case(
            "spp float",
            Replace("spp = 1", "spp = 1e3"),
            &["render.spp = 1e3", "an integer"],
        ),
        case(
            "seed negative",
            Replace("seed = 3", "seed = -1"),
            &["render.seed = -1", ">= 0"],
        ),
        case(
            "max_depth beyond u32",
            Replace("max_depth = 4", "max_depth = 10000000000"),
            &[
                "render.max_depth = 10000000000",
                "too large",
                "0..=4294967295",
            ],
        ),
        case(
            "seed string",
            Replace("seed = 3", "seed = \"x\""),
            &["render.seed = \"x\"", "an integer"],
        ),
        case(
            "max_depth word",
            Replace("max_depth = 4", "max_depth = \"infinite\""),
            &["render.max_depth = \"infinite\"", "\"unlimited\""],
        ),
        case(
            "max_depth negative",
            Replace("max_depth = 4", "max_depth = -1"),
            &["render.max_depth = -1", ">= 0"],
        ),
        case(
            "max_depth float",
            Replace("max_depth = 4", "max_depth = 2.5"),
            &["render.max_depth = 2.5", "\"unlimited\""],
        ),
        case(
            "max_depth array",
            Replace("max_depth = 4", "max_depth = [4]"),
            &["render.max_depth = [4]", "\"unlimited\""],
        ),
        case(
            "rr_depth negative",
            Replace("max_depth = 4", "rr_depth = -2"),
            &["render.rr_depth = -2", ">= 0"],
        ),
        case(
            "unknown integrator",
            Replace("seed = 3", "integrator = \"bdpt\""),
            &["render.integrator = \"bdpt\"", "volpath"],
        ),
        case(
            "integrator number",
            Replace("seed = 3", "integrator = 3"),
            &["render.integrator = 3", "a string"],
        ),
        case(
            "unknown free flight",
            Replace("seed = 3", "free_flight = \"magic\""),
            &[
                "render.free_flight = \"magic\"",
                "delta, spectral or decomposition",
            ],
        ),
        case(
            "unknown transmittance",
            Replace("seed = 3", "transmittance = \"magic\""),
            &["render.transmittance = \"magic\"", "ratio"],
        ),
        case(
            "march_step 0",
            Replace("seed = 3", "march_step = 0"),
            &["render.march_step = 0", "> 0"],
        ),
        case(
            "march_step negative",
            Replace("seed = 3", "march_step = -1"),
            &["render.march_step = -1", "> 0"],
        ),
        case(
            "march_step nan",
            Replace("seed = 3", "march_step = nan"),
            &["render.march_step = nan", "finite"],
        ),
        case(
            "march_step absurdly small",
            Replace(
                "seed = 3",
                "march_step = 1e-12\ntransmittance = \"ray-march\"",
            ),
            &["render.march_step = ", "too small", "a million steps"],
        ),
        case(
            "unknown residual control",
            Replace("seed = 3", "residual_control = \"max\""),
            &["render.residual_control = \"max\"", "mean or min"],
        ),
        case(
            "jitter string",
            Replace("seed = 3", "jitter = \"yes\""),
            &["render.jitter = \"yes\"", "a boolean"],
        ),
        case(
            "exposure infinite",
            Replace("seed = 3", "preview_exposure = inf"),
            &["render.preview_exposure = inf", "finite"],
        ),
        case(
            "single_scattering number",
            Replace("seed = 3", "single_scattering = 1"),
            &["render.single_scattering = 1", "a boolean"],
        ),
        case(
            "unknown render key",
            Replace("seed = 3", "spq = 3"),
            &["render.spq = 3", "unknown key", "width"],
        ),
        case(
            "duplicate key",
            Replace("spp = 1", "spp = 1\nspp = 2"),
            &["render.spp", "duplicate key"],
        ),
        case(
            "duplicate table",
            Append("[render]\nwidth = 4\n"),
            &["[render]", "duplicate key"],
        ),
        case(
            "render not a table",
            Replace(
                "[render]\nwidth = 8\nheight = 6\nspp = 1\nseed = 3\nmax_depth = 4\n",
                "render = 5\n",
            ),
            &["render = 5", "a table"],
        ),
        // [raymarch]
        case(
            "raymarch step 0",
            Replace("step = 0.05", "step = 0"),
            &["raymarch.step = 0", "> 0"],
        ),
        case(
            "raymarch step negative",
            Replace("step = 0.05", "step = -0.1"),
            &["raymarch.step = -0.1", "> 0"],
        ),
        case2(
            "raymarch step absurdly small",
            [
                Replace("seed = 3", "integrator = \"raymarch\""),
                Replace("step = 0.05", "step = 1e-9"),
            ],
            &["raymarch.step = 1e-9", "too small", "a million steps"],
        ),
        case(
            "unknown rule",
            Replace("step = 0.05", "rule = \"simpson\""),
            &["raymarch.rule = \"simpson\"", "midpoint"],
        ),
        case(
            "unknown light transmittance",
            Replace("step = 0.05", "light_transmittance = \"magic\""),
            &["raymarch.light_transmittance = \"magic\"", "exact or march"],
        ),
        case(
            "subpixels 0",
            Replace("step = 0.05", "subpixels = 0"),
            &["raymarch.subpixels = 0", ">= 1"],
        ),
        case(
            "subpixels absurd",
            Replace("step = 0.05", "subpixels = 1000"),
            &["raymarch.subpixels = 1000", "at most 64"],
        ),
        case(
            "light_points absurd",
            Replace("step = 0.05", "light_points = 100000"),
            &["raymarch.light_points = 100000", "at most 64"],
        ),
        case(
            "environment directions absurd",
            Replace("step = 0.05", "environment_directions = 10000000"),
            &[
                "raymarch.environment_directions = 10000000",
                "at most 16384",
            ],
        ),
        case(
            "cutoff 1",
            Replace("step = 0.05", "cutoff_transmittance = 1"),
            &["raymarch.cutoff_transmittance = 1", "[0, 1)"],
        ),
        case(
            "cutoff negative",
            Replace("step = 0.05", "cutoff_transmittance = -0.5"),
            &["raymarch.cutoff_transmittance = -0.5", "[0, 1)"],
        ),
        case(
            "unknown raymarch key",
            Replace("step = 0.05", "steps = 0.05"),
            &["raymarch.steps = 0.05", "unknown key", "step"],
        ),
        // [camera]
        case(
            "no camera",
            Replace(
                "[camera]\nfrom = [0, 1, 4]\nat = [0, 0.5, 0]\nfov = 40\n",
                "",
            ),
            &["camera", "missing", "required"],
        ),
        case(
            "camera from missing",
            Replace("from = [0, 1, 4]\n", ""),
            &["camera.from", "missing"],
        ),
        case(
            "camera from short",
            Replace("from = [0, 1, 4]", "from = [0, 1]"),
            &["camera.from = [0, 1]", "2 elements", "length 3"],
        ),
        // Hostile round 14c F1: elements past the third were dropped.
        case(
            "camera from four elements",
            Replace("from = [0, 1, 4]", "from = [0, 1, 4, 7]"),
            &["camera.from = [0, 1, 4, 7]", "4 elements", "length 3"],
        ),
        case(
            "camera at with a NaN fourth element",
            Replace("at = [0, 0.5, 0]", "at = [0, 0.5, 0, nan]"),
            &["camera.at = [0, 0.5, 0, nan]", "4 elements", "length 3"],
        ),
        case(
            "camera up with a string fourth element",
            Replace("fov = 40", "fov = 40\nup = [0, 1, 0, \"x\"]"),
            &["camera.up = [0, 1, 0, \"x\"]", "4 elements", "length 3"],
        ),
        case(
            "camera up five elements",
            Replace("fov = 40", "fov = 40\nup = [0, 1, 0, 1, 2]"),
            &["camera.up = [0, 1, 0, 1, 2]", "5 elements", "length 3"],
        ),
        case(
            "camera from string element",
            Replace("from = [0, 1, 4]", "from = [0, 1, \"a\"]"),
            &["camera.from[2] = \"a\"", "a number"],
        ),
        case(
            "camera from infinite",
            Replace("from = [0, 1, 4]", "from = [0, inf, 4]"),
            &["camera.from = [0, inf, 4]", "finite"],
        ),
        case(
            "camera at equals from",
            Replace("at = [0, 0.5, 0]", "at = [0, 1, 4]"),
            &["camera.at = [0, 1, 4]", "equals camera.from"],
        ),
        case(
            "camera up along the view",
            Replace("fov = 40", "fov = 40\nup = [0, -0.125, -1]"),
            &[
                "camera.up = [0, -0.125, -1]",
                "degrees",
                "at least 1 degree",
            ],
        ),
        case(
            "camera up zero",
            Replace("fov = 40", "fov = 40\nup = [0, 0, 0]"),
            &["camera.up = [0, 0, 0]", "non-zero"],
        ),
        case(
            "fov 0",
            Replace("fov = 40", "fov = 0"),
            &["camera.fov = 0", "(0, 180)"],
        ),
        case(
            "fov 180",
            Replace("fov = 40", "fov = 180"),
            &["camera.fov = 180", "(0, 180)"],
        ),
        case(
            "fov string",
            Replace("fov = 40", "fov = \"wide\""),
            &["camera.fov = \"wide\"", "a number"],
        ),
        case(
            "camera type",
            Replace("fov = 40", "type = \"fisheye\""),
            &["camera.type = \"fisheye\"", "perspective or orthographic"],
        ),
        case(
            "width on perspective",
            Replace("fov = 40", "fov = 40\nwidth = 2"),
            &["camera.width", "only for orthographic"],
        ),
        case(
            "fov on orthographic",
            Replace("fov = 40", "fov = 40\ntype = \"orthographic\""),
            &["camera.fov", "only for perspective"],
        ),
        case(
            "orthographic width negative",
            Replace("fov = 40", "type = \"orthographic\"\nwidth = -1"),
            &["camera.width = -1", "> 0"],
        ),
        case(
            "camera medium unknown",
            Replace("fov = 40", "fov = 40\nmedium = \"smog\""),
            &["camera.medium = \"smog\"", "unknown medium", "fog, smoke"],
        ),
        case(
            "unknown camera key",
            Replace("fov = 40", "zoom = 2"),
            &["camera.zoom = 2", "unknown key", "from"],
        ),
        case2(
            "camera inside an undeclared medium",
            [
                Replace("from = [0, 1, 4]", "from = [-1.2, 0.5, 0.1]"),
                Replace("at = [0, 0.5, 0]", "at = [-1.2, 0.5, -1]"),
            ],
            &["camera.medium", "inside", "\"fog\""],
        ),
        // [materials]
        case(
            "albedo string",
            Replace("albedo = 0.5", "albedo = \"red\""),
            &[
                "materials.white.albedo = \"red\"",
                "a number or an [r, g, b] array",
            ],
        ),
        // Hostile round 14c F10: nonzero values below f32's normal range
        // became 0 (or subnormal) without a word.
        case(
            "radiance below f32's normal range",
            Replace("radiance = [4, 4, 4]", "radiance = 1e-46"),
            &[
                "materials.lamp.radiance = 1e-46",
                "1e-46 is below the smallest normal f32 (1.2e-38): use 0 for none",
            ],
        ),
        case(
            "albedo subnormal in f32",
            Replace("albedo = 0.5", "albedo = [0.5, 1e-39, 0.5]"),
            &[
                "materials.white.albedo = [0.5, 1e-39, 0.5]",
                "1e-39 is below the smallest normal f32",
            ],
        ),
        case(
            "light intensity below f32's normal range",
            Replace("intensity = 2", "intensity = 1e-40"),
            &[
                "lights[0].intensity = 1e-40",
                "below the smallest normal f32",
            ],
        ),
        case(
            "sigma_s below f32's normal range",
            Replace("sigma_s = [0.5, 0.6, 0.7]", "sigma_s = 1e-46"),
            &[
                "media.fog.sigma_s = 1e-46",
                "1e-46 is below the smallest normal f32 (1.2e-38): use 0 for none",
            ],
        ),
        case(
            "sigma_a subnormal in f32",
            Replace("sigma_a = 0.1", "sigma_a = [0.1, 0.1, 1e-39]"),
            &[
                "media.fog.sigma_a = [0.1, 0.1, 1e-39]",
                "1e-39 is below the smallest normal f32",
            ],
        ),
        case(
            "sigma_t below f32's normal range",
            Replace(
                "sigma_a = 0.1\nsigma_s = [0.5, 0.6, 0.7]",
                "sigma_t = 1e-45\nalbedo = 0.5",
            ),
            &["media.fog.sigma_t = 1e-45", "below the smallest normal f32"],
        ),
        case(
            "emission below f32's normal range",
            Replace("sigma_a = 0.1", "sigma_a = 0.1\nemission = 1e-50"),
            &[
                "media.fog.emission = 1e-50",
                "below the smallest normal f32",
            ],
        ),
        case(
            "density scale below f32's normal range",
            Replace("sigma_s = 1\n", "sigma_s = 1\ndensity_scale = 1e-42\n"),
            &[
                "media.smoke.density_scale = 1e-42",
                "below the smallest normal f32",
            ],
        ),
        case(
            "rayleigh sigma_s below f32's normal range",
            Replace(
                "sigma_s = [0.5, 0.6, 0.7]",
                "rayleigh = { sigma_s = 1e-46 }",
            ),
            &[
                "media.fog.rayleigh.sigma_s = 1e-46",
                "below the smallest normal f32",
            ],
        ),
        case(
            "albedo two elements",
            Replace("albedo = 0.5", "albedo = [1, 2]"),
            &["materials.white.albedo = [1, 2]", "2 elements", "[r, g, b]"],
        ),
        case(
            "albedo four elements",
            Replace("albedo = 0.5", "albedo = [0.5, 0.5, 0.5, 0.5]"),
            &[
                "materials.white.albedo = [0.5, 0.5, 0.5, 0.5]",
                "4 elements",
            ],
        ),
        case(
            "albedo string element",
            Replace("albedo = 0.5", "albedo = [0.5, 0.5, \"x\"]"),
            &[
                "materials.white.albedo[2] = \"x\"",
                "element 2 is not a number",
                "[r, g, b]",
            ],
        ),
        case(
            "albedo table",
            Replace("albedo = 0.5", "albedo = { r = 1 }"),
            &["materials.white.albedo", "a number or an [r, g, b] array"],
        ),
        case(
            "albedo above 1",
            Replace("albedo = 0.5", "albedo = 1.5"),
            &["materials.white.albedo = 1.5", "<= 1"],
        ),
        case(
            "albedo negative",
            Replace("albedo = 0.5", "albedo = -0.1"),
            &["materials.white.albedo = -0.1", ">= 0"],
        ),
        case(
            "albedo nan",
            Replace("albedo = 0.5", "albedo = nan"),
            &["materials.white.albedo = nan", "finite"],
        ),
        case(
            "albedo missing",
            Replace("albedo = 0.5\n", ""),
            &["materials.white.albedo", "missing", "required"],
        ),
        case(
            "unknown material type",
            Replace("type = \"diffuse\"", "type = \"glass\""),
            &[
                "materials.white.type = \"glass\"",
                "\"diffuse\", \"emissive\", \"null\"",
            ],
        ),
        case(
            "material type missing",
            Replace("type = \"diffuse\"\n", ""),
            &["materials.white", "missing key `type`", "\"diffuse\""],
        ),
        case(
            "material type number",
            Replace("type = \"diffuse\"", "type = 1"),
            &["materials.white.type = 1", "a string", "\"diffuse\""],
        ),
        case(
            "unknown material key",
            Replace("albedo = 0.5", "albedo = 0.5\nroughness = 0.2"),
            &["materials.white.roughness = 0.2", "unknown key", "albedo"],
        ),
        case(
            "duplicate albedo",
            Replace("albedo = 0.5", "albedo = 0.5\nalbedo = 0.3"),
            &["materials.white.albedo", "duplicate key"],
        ),
        case(
            "radiance negative",
            Replace("radiance = [4, 4, 4]", "radiance = -1"),
            &["materials.lamp.radiance = -1", ">= 0"],
        ),
        case(
            "radiance string",
            Replace("radiance = [4, 4, 4]", "radiance = \"bright\""),
            &["materials.lamp.radiance = \"bright\"", "[r, g, b]"],
        ),
        case(
            "two_sided string",
            Replace(
                "radiance = [4, 4, 4]",
                "radiance = [4, 4, 4]\ntwo_sided = \"yes\"",
            ),
            &["materials.lamp.two_sided = \"yes\"", "a boolean"],
        ),
        case(
            "emitter albedo above 1",
            Replace("radiance = [4, 4, 4]", "radiance = [4, 4, 4]\nalbedo = 2"),
            &["materials.lamp.albedo = 2", "<= 1"],
        ),
        case(
            "material named null",
            Append("[materials.null]\ntype = \"diffuse\"\nalbedo = 0.5\n"),
            &["materials.null", "reserved"],
        ),
        case(
            "material not a table",
            Append("[materials]\nred = 3\n"),
            &["materials.red = 3", "a table with a `type` key"],
        ),
        case(
            "null material with a key",
            Append("[materials.glass]\ntype = \"null\"\nior = 1.5\n"),
            &["materials.glass.ior = 1.5", "unknown key", "no other keys"],
        ),
        // [[meshes]]
        case(
            "missing OBJ",
            Replace("meshes/unit_cube.obj", "meshes/nope.obj"),
            &["meshes[0].file = \"meshes/nope.obj\"", "cannot read"],
        ),
        case(
            "file and shape",
            Replace(
                "file = \"meshes/unit_cube.obj\"",
                "file = \"meshes/unit_cube.obj\"\nshape = { type = \"box\", min = [0, 0, 0], max = [1, 1, 1] }",
            ),
            &["meshes[0]", "exactly one of `file` and `shape`"],
        ),
        case(
            "neither file nor shape",
            Replace("file = \"meshes/unit_cube.obj\"\n", ""),
            &["meshes[0]", "exactly one of `file` and `shape`"],
        ),
        case(
            "mesh material missing",
            Replace(
                "file = \"meshes/unit_cube.obj\"\nmaterial = \"white\"\n",
                "file = \"meshes/unit_cube.obj\"\n",
            ),
            &["meshes[0].material", "missing"],
        ),
        case(
            "unknown mesh material",
            Replace("material = \"white\"", "material = \"whit\""),
            &["meshes[0].material = \"whit\"", "unknown material", "white"],
        ),
        case(
            "mesh material number",
            Replace("material = \"white\"", "material = 3"),
            &["meshes[0].material = 3", "a string"],
        ),
        case(
            "unknown interior",
            Replace("interior = \"fog\"", "interior = \"smog\""),
            &[
                "meshes[1].interior = \"smog\"",
                "unknown medium",
                "fog, smoke",
            ],
        ),
        case(
            "unknown exterior",
            Replace(
                "material = \"white\"",
                "material = \"white\"\nexterior = \"smog\"",
            ),
            &["meshes[0].exterior = \"smog\"", "unknown medium"],
        ),
        case(
            "unknown mesh key",
            Replace("material = \"white\"", "material = \"white\"\ncolour = 1"),
            &["meshes[0].colour = 1", "unknown key", "material"],
        ),
        case(
            "scale 0",
            Replace("scale = 1 }", "scale = 0 }"),
            &["meshes[3].transform.scale", "non-zero"],
        ),
        case(
            "scale two elements",
            Replace("scale = 1 }", "scale = [1, 1] }"),
            &[
                "meshes[3].transform.scale = [1, 1]",
                "2 elements",
                "[x, y, z]",
            ],
        ),
        case(
            "scale string",
            Replace("scale = 1 }", "scale = \"big\" }"),
            &["meshes[3].transform.scale = \"big\"", "[x, y, z]"],
        ),
        case(
            "rotate nan",
            Replace("rotate = [0, 0, 0]", "rotate = [0, nan, 0]"),
            &["meshes[3].transform.rotate", "finite"],
        ),
        case(
            "translate short",
            Replace("translate = [0, 0, 0]", "translate = [0, 0]"),
            &["meshes[3].transform.translate = [0, 0]", "2 elements"],
        ),
        case(
            "unknown transform key",
            Replace("scale = 1 }", "scale = 1, shear = 2 }"),
            &["meshes[3].transform.shear = 2", "unknown key", "translate"],
        ),
        case(
            "unknown shape",
            Replace("type = \"sphere\"", "type = \"cone\""),
            &[
                "meshes[1].shape.type = \"cone\"",
                "\"box\", \"sphere\", \"quad\"",
            ],
        ),
        case(
            "shape type missing",
            Replace("shape = { type = \"sphere\", ", "shape = { "),
            &["meshes[1].shape", "missing key `type`", "\"sphere\""],
        ),
        case(
            "sphere radius 0",
            Replace("radius = 0.4", "radius = 0"),
            &["meshes[1].shape.radius = 0", "> 0"],
        ),
        case(
            "sphere radius negative",
            Replace("radius = 0.4", "radius = -1"),
            &["meshes[1].shape.radius = -1", "> 0"],
        ),
        case(
            "sphere rings 2",
            Replace("rings = 8", "rings = 2"),
            &["meshes[1].shape.rings = 2", ">= 3"],
        ),
        case(
            "sphere rings absurd",
            Replace("rings = 8", "rings = 1000000"),
            &["meshes[1].shape.rings = 1000000", "at most 1024"],
        ),
        case(
            "sphere rings float",
            Replace("rings = 8", "rings = 1.5"),
            &["meshes[1].shape.rings = 1.5", "an integer"],
        ),
        case(
            "sphere center short",
            Replace("center = [-1.2, 0.5, 0]", "center = [0, 1]"),
            &["meshes[1].shape.center = [0, 1]", "2 elements"],
        ),
        case(
            "unknown sphere key",
            Replace("rings = 8", "rings = 8, segments = 16"),
            &["meshes[1].shape.segments = 16", "unknown key", "rings"],
        ),
        case(
            "quad edges parallel",
            Replace("v = [0, 0, 1]", "v = [2, 0, 0]"),
            &["meshes[2].shape.v", "parallel"],
        ),
        case(
            "quad edge short",
            Replace("u = [1, 0, 0]", "u = [1, 0]"),
            &["meshes[2].shape.u = [1, 0]", "2 elements"],
        ),
        case(
            "box max below min",
            Replace("max = [1.6, 0.8, 0.3]", "max = [0.5, 0.8, 0.3]"),
            &["meshes[3].shape.max = [0.5, 0.8, 0.3]", "greater than min"],
        ),
        case(
            "box min missing",
            Replace("min = [0.8, 0, -0.5], ", ""),
            &["meshes[3].shape.min", "missing"],
        ),
        case(
            "meshes not an array",
            Text("meshes = 3\n[camera]\nfrom = [0, 0, 1]\nat = [0, 0, 0]\n"),
            &["meshes = 3", "expected an array"],
        ),
        case(
            "open medium boundary",
            Replace(
                "shape = { type = \"quad\", corner = [-0.5, 2.5, -0.5], u = [1, 0, 0], v = [0, 0, 1] }\nmaterial = \"lamp\"",
                "shape = { type = \"quad\", corner = [-0.5, 2.5, -0.5], u = [1, 0, 0], v = [0, 0, 1] }\nmaterial = \"lamp\"\ninterior = \"fog\"",
            ),
            &["meshes[2].interior", "closed", "boundary edges"],
        ),
        with_file(
            "inside-out medium boundary",
            CUBE_AS_FOG,
            "meshes/broken.obj",
            inside_out_cube(),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "inside out",
                "Reverse the winding",
            ],
        ),
        case(
            "orthographic camera wider than f32 geometry",
            Replace("fov = 40", "type = \"orthographic\"\nwidth = 1e20"),
            &["camera.width = 1e20", "image plane", "beyond 1e18"],
        ),
        case(
            "camera beyond the largest coordinate",
            Replace("from = [0, 1, 4]", "from = [0, 1, 4e18]"),
            &["camera.from = [0, 1, 4e18]", "beyond 1e18"],
        ),
        with_file(
            "medium boundary with a separate inside-out piece",
            CUBE_AS_FOG,
            "meshes/broken.obj",
            cube_and_second_piece([1.5, 0.0, 0.0], 0.5, true),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "2 closed pieces",
                "piece 2",
                "faces inward",
                "outside every outward-facing piece",
            ],
        ),
        with_file(
            "medium boundary with an outward piece inside another",
            CUBE_AS_FOG,
            "meshes/broken.obj",
            cube_and_second_piece([0.0, 0.0, 0.0], 0.5, false),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "piece 2",
                "faces outward but lies inside another piece",
                "winding number there is 1",
            ],
        ),
        with_file(
            "OBJ without triangles",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"# nothing\nv 0 0 0\n".to_vec(),
            &["meshes[0].file = \"meshes/broken.obj\"", "no triangles"],
        ),
        with_file(
            "OBJ empty",
            BROKEN_OBJ,
            "meshes/broken.obj",
            Vec::new(),
            &["meshes[0].file = \"meshes/broken.obj\"", "no triangles"],
        ),
        with_file(
            "OBJ index out of range",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n".to_vec(),
            &["meshes[0].file = \"meshes/broken.obj\"", "broken.obj"],
        ),
        with_file(
            "OBJ negative index out of range",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9\n".to_vec(),
            &["meshes[0].file = \"meshes/broken.obj\"", "broken.obj"],
        ),
        with_file(
            "OBJ NaN vertex",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec(),
            &["meshes[0].file = \"meshes/broken.obj\"", "broken.obj"],
        ),
        with_file(
            "OBJ huge vertex",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec(),
            &["meshes[0].file = \"meshes/broken.obj\"", "non-finite"],
        ),
        with_file(
            "OBJ garbage vertex",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v zero 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec(),
            &["meshes[0].file = \"meshes/broken.obj\"", "broken.obj"],
        ),
        // Hostile round 14c F9: a two-corner face was dropped, a NaN or zero
        // normal kept, a non-UTF-8 line reported without its number.
        with_file(
            "OBJ face of two corners",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n".to_vec(),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "broken.obj:5: invalid OBJ file",
                "at least 3 corners, has 2",
            ],
        ),
        with_file(
            "OBJ NaN normal",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn nan 0 0\nf 1//1 2//1 3//1\n".to_vec(),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "broken.obj:4: invalid OBJ file",
                "`vn NaN 0 0` is not finite",
                "face on line 5",
            ],
        ),
        with_file(
            "OBJ zero normal",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 0\nf 1//1 2//-1 3//1\n".to_vec(),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "broken.obj:5: invalid OBJ file",
                "`vn 0 0 0` has zero length",
                "renormalised",
            ],
        ),
        with_file(
            "OBJ line not UTF-8",
            BROKEN_OBJ,
            "meshes/broken.obj",
            b"v 0 0 0\nv 1 0 0\n\xff\xfe\nv 0 1 0\nf 1 2 3\n".to_vec(),
            &[
                "meshes[0].file = \"meshes/broken.obj\"",
                "broken.obj:3: invalid OBJ file",
                "not UTF-8",
            ],
        ),
        with_file(
            "OBJ binary garbage",
            BROKEN_OBJ,
            "meshes/broken.obj",
            (0..=255u8).cycle().take(2000).collect(),
            &["meshes[0].file = \"meshes/broken.obj\"", "broken.obj"],
        ),
        case(
            "OBJ is a folder",
            Replace("meshes/unit_cube.obj", "meshes"),
            &["meshes[0].file = \"meshes\"", "cannot read"],
        ),
        // [[lights]]
        case(
            "unknown light type",
            Replace("type = \"point\"", "type = \"spot\""),
            &[
                "lights[0].type = \"spot\"",
                "\"point\", \"directional\", \"environment\"",
            ],
        ),
        case(
            "light type missing",
            Replace("type = \"point\"\n", ""),
            &["lights[0]", "missing key `type`"],
        ),
        case(
            "intensity negative",
            Replace("intensity = 2", "intensity = -1"),
            &["lights[0].intensity = -1", ">= 0"],
        ),
        case(
            "intensity string",
            Replace("intensity = 2", "intensity = \"x\""),
            &["lights[0].intensity = \"x\"", "[r, g, b]"],
        ),
        case(
            "position short",
            Replace("position = [0, 3, 3]", "position = [0, 3]"),
            &["lights[0].position = [0, 3]", "2 elements"],
        ),
        case(
            "position missing",
            Replace("position = [0, 3, 3]\n", ""),
            &["lights[0].position", "missing"],
        ),
        case(
            "direction zero",
            Replace("direction = [0, -1, 0]", "direction = [0, 0, 0]"),
            &["lights[1].direction = [0, 0, 0]", "zero vector"],
        ),
        case(
            "irradiance two elements",
            Replace("irradiance = 1", "irradiance = [1, 1]"),
            &["lights[1].irradiance = [1, 1]", "2 elements"],
        ),
        case(
            "two environments",
            Append(
                "[[lights]]\ntype = \"environment\"\nradiance = 1\n[[lights]]\ntype = \"environment\"\nradiance = 1\n",
            ),
            &["lights[3]", "only one environment"],
        ),
        case(
            "environment radiance negative",
            Append("[[lights]]\ntype = \"environment\"\nradiance = -1\n"),
            &["lights[2].radiance = -1", ">= 0"],
        ),
        case(
            "unknown light key",
            Replace("intensity = 2", "intensity = 2\ncolour = 1"),
            &["lights[0].colour = 1", "unknown key", "position"],
        ),
        case(
            "lights as a table",
            Text("[lights]\ntype = \"point\"\n[camera]\nfrom = [0, 0, 1]\nat = [0, 0, 0]\n"),
            &["lights: expected an array"],
        ),
        // [media]
        // Each finite, the sum infinite (hostile round 10: the other
        // channels came out 8.9% low).
        case2(
            "sigma_a + sigma_s overflows",
            [
                Replace("sigma_a = 0.1", "sigma_a = [3e38, 0.1, 0.1]"),
                Replace("sigma_s = [0.5, 0.6, 0.7]", "sigma_s = [3e38, 0.6, 0.7]"),
            ],
            &["media.fog.sigma_a", "sigma_a + sigma_s", "must be finite"],
        ),
        case2(
            "rayleigh sigma_s overflows",
            [
                Replace("sigma_a = 0.1\n", ""),
                Replace(
                    "sigma_s = [0.5, 0.6, 0.7]",
                    "rayleigh = { sigma_s = 3e38, wavelength_nm = 1000 }",
                ),
            ],
            &["media.fog.rayleigh.sigma_s", "overflows f32"],
        ),
        // Beyond the f32 triangle test's range (hostile round 10: dropped).
        case(
            "vertex beyond 1e18",
            Replace("u = [1, 0, 0]", "u = [1e19, 0, 0]"),
            &["beyond 1e18", "scale the scene down"],
        ),
        case(
            "sigma_s negative",
            Replace("sigma_s = [0.5, 0.6, 0.7]", "sigma_s = -1"),
            &["media.fog.sigma_s = -1", ">= 0"],
        ),
        case(
            "sigma_s two elements",
            Replace("sigma_s = [0.5, 0.6, 0.7]", "sigma_s = [1, 2]"),
            &["media.fog.sigma_s = [1, 2]", "2 elements", "[r, g, b]"],
        ),
        case(
            "sigma_s string",
            Replace("sigma_s = [0.5, 0.6, 0.7]", "sigma_s = \"thick\""),
            &["media.fog.sigma_s = \"thick\"", "[r, g, b]"],
        ),
        case(
            "sigma_a nan",
            Replace("sigma_a = 0.1", "sigma_a = nan"),
            &["media.fog.sigma_a = nan", "finite"],
        ),
        case(
            "sigma_a beyond f32",
            Replace("sigma_a = 0.1", "sigma_a = 1e300"),
            &["media.fog.sigma_a", "finite"],
        ),
        case(
            "sigma_t without albedo",
            Replace("sigma_a = 0.1\nsigma_s = [0.5, 0.6, 0.7]", "sigma_t = 1"),
            &["media.fog.albedo", "required with sigma_t"],
        ),
        case(
            "albedo without sigma_t",
            Replace("sigma_a = 0.1\nsigma_s = [0.5, 0.6, 0.7]", "albedo = 0.5"),
            &["media.fog.sigma_t", "required with albedo"],
        ),
        case(
            "sigma_t with sigma_s",
            Replace("sigma_a = 0.1", "sigma_t = 1\nalbedo = 0.5"),
            &["media.fog.sigma_s", "cannot be combined"],
        ),
        case(
            "medium albedo above 1",
            Replace(
                "sigma_a = 0.1\nsigma_s = [0.5, 0.6, 0.7]",
                "sigma_t = 1\nalbedo = 1.5",
            ),
            &["media.fog.albedo = 1.5", "[0, 1]"],
        ),
        case(
            "emission negative",
            Replace("sigma_a = 0.1", "sigma_a = 0.1\nemission = -1"),
            &["media.fog.emission = -1", ">= 0"],
        ),
        case(
            "rayleigh wavelength",
            Replace(
                "sigma_s = [0.5, 0.6, 0.7]",
                "rayleigh = { sigma_s = 0.01, wavelength_nm = 100 }",
            ),
            &["media.fog.rayleigh.wavelength_nm = 100", "[300, 1000]"],
        ),
        case(
            "rayleigh with sigma_s",
            Replace("sigma_a = 0.1", "rayleigh = { sigma_s = 0.01 }"),
            &["media.fog.rayleigh", "cannot be combined with sigma_s"],
        ),
        case(
            "unknown medium type",
            Replace("type = \"homogeneous\"", "type = \"foggy\""),
            &[
                "media.fog.type = \"foggy\"",
                "\"homogeneous\", \"heterogeneous\"",
            ],
        ),
        case(
            "medium type missing",
            Replace("type = \"homogeneous\"\n", ""),
            &["media.fog", "missing key `type`"],
        ),
        case(
            "unknown medium key",
            Replace("sigma_a = 0.1", "sigma_a = 0.1\ncolour = 1"),
            &["media.fog.colour = 1", "unknown key", "sigma_a"],
        ),
        case(
            "phase g 1",
            Replace("g = 0.5 }", "g = 1 }"),
            &["media.fog.phase.g = 1", "(-1, 1)"],
        ),
        case(
            "phase g string",
            Replace("g = 0.5 }", "g = \"forward\" }"),
            &["media.fog.phase.g = \"forward\"", "a number"],
        ),
        case(
            "phase g missing",
            Replace("type = \"hg\", g = 0.5", "type = \"hg\""),
            &["media.fog.phase.g", "missing"],
        ),
        case(
            "unknown phase type",
            Replace("type = \"hg\"", "type = \"mie\""),
            &[
                "media.fog.phase.type = \"mie\"",
                "\"isotropic\", \"rayleigh\", \"hg\"",
            ],
        ),
        case(
            "phase type missing",
            Replace("type = \"hg\", ", ""),
            &["media.fog.phase", "missing key `type`", "\"hg\""],
        ),
        case(
            "phase not a table",
            Replace("phase = { type = \"hg\", g = 0.5 }", "phase = \"hg\""),
            &["media.fog.phase = \"hg\"", "a table with a `type` key"],
        ),
        case(
            "schlick with k and g",
            Replace(
                "type = \"hg\", g = 0.5",
                "type = \"schlick\", k = 0.1, g = 0.1",
            ),
            &["media.fog.phase", "exactly one of `k` or `g`"],
        ),
        case(
            "mix weight negative",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [ { weight = 1, type = \"hg\", g = 0.8 }, { weight = -1, type = \"isotropic\" } ] }",
            ),
            &["media.fog.phase.components[1].weight = -1", ">= 0"],
        ),
        case(
            "mix weight missing",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [ { type = \"hg\", g = 0.8 } ] }",
            ),
            &["media.fog.phase.components[0].weight", "missing"],
        ),
        case(
            "mix weight string",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [ { weight = \"a\", type = \"hg\", g = 0.8 } ] }",
            ),
            &["media.fog.phase.components[0].weight = \"a\"", "a number"],
        ),
        case(
            "mix component g out of range",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [ { weight = 1, type = \"hg\", g = 2 } ] }",
            ),
            &["media.fog.phase.components[0].g = 2", "(-1, 1)"],
        ),
        case(
            "mix component unknown key",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [ { weight = 1, type = \"hg\", g = 0.5, h = 1 } ] }",
            ),
            &["media.fog.phase.components[0].h = 1", "unknown key"],
        ),
        case(
            "mix nested",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [ { weight = 1, type = \"mix\", components = [] } ] }",
            ),
            &[
                "media.fog.phase.components[0].type = \"mix\"",
                "cannot be nested",
            ],
        ),
        case(
            "mix empty",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"mix\", components = [] }",
            ),
            &["media.fog.phase.components", "at least one component"],
        ),
        case(
            "mix too many components",
            Replace("phase = { type = \"hg\", g = 0.5 }", phase_mix_of(65)),
            &["media.fog.phase.components", "65 components", "at most 64"],
        ),
        case(
            "double-hg weight",
            Replace(
                "phase = { type = \"hg\", g = 0.5 }",
                "phase = { type = \"double-hg\", g1 = 0.8, g2 = -0.3, weight = 2 }",
            ),
            &["media.fog.phase.weight = 2", "[0, 1]"],
        ),
        case(
            "hg extra key",
            Replace("g = 0.5 }", "g = 0.5, k = 0.1 }"),
            &["media.fog.phase.k = 0.1", "unknown key", "g"],
        ),
        case(
            "isotropic extra key",
            Replace("type = \"hg\", g = 0.5", "type = \"isotropic\", g = 0.5"),
            &["media.fog.phase.g = 0.5", "unknown key", "no other keys"],
        ),
        case(
            "density missing",
            Replace(SMOKE, ""),
            &["media.smoke.density", "missing"],
        ),
        case(
            "unknown density type",
            Replace("type = \"vol\"", "type = \"cloud\""),
            &["media.smoke.density.type = \"cloud\"", "\"vol\", \"grid\""],
        ),
        case(
            "vol missing",
            Replace("file = \"grid.vol\"", "file = \"nope.vol\""),
            &["media.smoke.density.file = \"nope.vol\"", "cannot read"],
        ),
        with_file(
            "vol bad magic",
            BROKEN_VOL,
            "broken.vol",
            b"XYZ\x03hello".to_vec(),
            &["media.smoke.density.file = \"broken.vol\"", "bad magic"],
        ),
        with_file(
            "vol empty",
            BROKEN_VOL,
            "broken.vol",
            Vec::new(),
            &["media.smoke.density.file = \"broken.vol\"", "bad magic"],
        ),
        with_file(
            "vol version",
            BROKEN_VOL,
            "broken.vol",
            b"VOL\x02".to_vec(),
            &["media.smoke.density.file = \"broken.vol\"", "version 2"],
        ),
        with_file(
            "vol truncated header",
            BROKEN_VOL,
            "broken.vol",
            b"VOL\x03\x01\x00\x00\x00".to_vec(),
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "truncated header",
            ],
        ),
        with_file(
            "vol truncated data",
            BROKEN_VOL,
            "broken.vol",
            vol([4, 4, 4, 1], bbox, &[1.0; 10]),
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "truncated data",
            ],
        ),
        // Hostile round 14c F11: data past the header's size was ignored.
        with_file(
            "vol trailing bytes",
            BROKEN_VOL,
            "broken.vol",
            {
                let mut b = vol([4, 4, 4, 1], bbox, &[1.0; 64]);
                b.extend_from_slice(b"garbage");
                b
            },
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "trailing data: 311 bytes, expected 304",
                "4x4x4",
            ],
        ),
        with_file(
            "vol more data than the header's resolution",
            BROKEN_VOL,
            "broken.vol",
            vol([2, 2, 2, 1], bbox, &[1.0; 64]),
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "trailing data: 304 bytes, expected 80",
                "2x2x2",
            ],
        ),
        with_file(
            "vol huge header",
            BROKEN_VOL,
            "broken.vol",
            vol([100000, 100000, 100000, 1], bbox, &[]),
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "at most 268435456",
            ],
        ),
        with_file(
            "vol zero resolution",
            BROKEN_VOL,
            "broken.vol",
            vol([0, 4, 4, 1], bbox, &[]),
            &["media.smoke.density.file = \"broken.vol\"", "must be > 0"],
        ),
        with_file(
            "vol three channels",
            BROKEN_VOL,
            "broken.vol",
            vol([1, 1, 1, 3], bbox, &[1.0; 3]),
            &["media.smoke.density.file = \"broken.vol\"", "3 channels"],
        ),
        with_file(
            "vol NaN value",
            BROKEN_VOL,
            "broken.vol",
            vol([1, 1, 2, 1], bbox, &[1.0, f32::NAN]),
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "not a finite number >= 0",
            ],
        ),
        with_file(
            "vol negative value",
            BROKEN_VOL,
            "broken.vol",
            vol([1, 1, 2, 1], bbox, &[1.0, -2.0]),
            &[
                "media.smoke.density.file = \"broken.vol\"",
                "not a finite number >= 0",
            ],
        ),
        with_file(
            "vol empty box",
            BROKEN_VOL,
            "broken.vol",
            vol([1, 1, 1, 1], [0.0; 6], &[1.0]),
            &["media.smoke.bounds", "give bounds"],
        ),
        case(
            "grid data short",
            Replace(
                SMOKE,
                "density = { type = \"grid\", resolution = [2, 2, 2], data = [1, 2, 3] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.data", "3 values", "expected 8"],
        ),
        case(
            "grid resolution absurd",
            Replace(
                SMOKE,
                "density = { type = \"grid\", resolution = [100000, 100000, 100000], data = [] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &[
                "media.smoke.density.resolution = [100000, 100000, 100000]",
                "at most 268435456",
            ],
        ),
        case(
            "grid resolution overflow",
            Replace(
                SMOKE,
                "density = { type = \"grid\", resolution = [2147483648, 2147483648, 4], data = [] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.resolution", "at most 268435456"],
        ),
        case(
            "grid resolution negative",
            Replace(
                SMOKE,
                "density = { type = \"grid\", resolution = [-1, 2, 2], data = [] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &[
                "media.smoke.density.resolution[0] = -1",
                "from 0 to 4294967295",
            ],
        ),
        case(
            "grid negative value",
            Replace(
                SMOKE,
                "density = { type = \"grid\", resolution = [1, 1, 2], data = [1, -1] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.data", "not a finite number >= 0"],
        ),
        case(
            "grid zero axis",
            Replace(
                SMOKE,
                "density = { type = \"grid\", resolution = [0, 1, 2], data = [] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.data", "zero axis"],
        ),
        case(
            "ramp without bounds",
            Replace(
                SMOKE,
                "density = { type = \"ramp\", start = [0, 0, 0], end = [1, 1, 1], start_value = 0, end_value = 1 }",
            ),
            &["media.smoke.bounds", "required"],
        ),
        case(
            "ramp start equals end",
            Replace(
                SMOKE,
                "density = { type = \"ramp\", start = [1, 1, 1], end = [1, 1, 1], start_value = 0, end_value = 1 }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &[
                "media.smoke.density.end = [1, 1, 1]",
                "must differ from start",
            ],
        ),
        case(
            "blobs empty",
            Replace(
                SMOKE,
                "density = { type = \"blobs\", blobs = [] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.blobs = []", "at least one blob"],
        ),
        case(
            "blob radius 0",
            Replace(
                SMOKE,
                "density = { type = \"blobs\", blobs = [{ center = [1, 0.4, 0], radius = 0, amplitude = 1 }] }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.blobs[0].radius = 0", "> 0"],
        ),
        case(
            "noise octaves",
            Replace(
                SMOKE,
                "density = { type = \"noise\", base = 1, amplitude = 0.5, octaves = 9 }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.octaves = 9", "1..=8"],
        ),
        case(
            "noise frequency 0",
            Replace(
                SMOKE,
                "density = { type = \"noise\", base = 1, amplitude = 0.5, frequency = 0 }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.frequency = 0", "> 0"],
        ),
        case(
            "constant negative",
            Replace(
                SMOKE,
                "density = { type = \"constant\", value = -1 }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &["media.smoke.density.value = -1", ">= 0"],
        ),
        case(
            "bounds inverted",
            Replace(
                SMOKE,
                "density = { type = \"constant\", value = 1 }\nbounds = { min = [1.6, 0, -0.5], max = [0.8, 0.8, 0.3] }",
            ),
            &["media.smoke.bounds = ", "min must be < max"],
        ),
        case(
            "majorant resolution 0",
            Replace("resolution = 4 }", "resolution = 0 }"),
            &["media.smoke.majorant.resolution = 0", "1..=256"],
        ),
        case(
            "majorant resolution absurd",
            Replace("resolution = 4 }", "resolution = 100000 }"),
            &["media.smoke.majorant.resolution = 100000", "1..=256"],
        ),
        case(
            "unknown majorant",
            Replace("type = \"grid\", resolution = 4", "type = \"octree\""),
            &[
                "media.smoke.majorant.type = \"octree\"",
                "\"grid\", \"global\"",
            ],
        ),
        case(
            "global majorant with a key",
            Replace(
                "type = \"grid\", resolution = 4",
                "type = \"global\", resolution = 4",
            ),
            &["media.smoke.majorant.resolution = 4", "unknown key"],
        ),
        case(
            "ramp end a subnormal distance from start",
            Replace(
                SMOKE,
                "density = { type = \"ramp\", start = [0, 0, 0], end = [0, 0, 1e-44], start_value = 1, end_value = 2 }\nbounds = { min = [0.8, 0, -0.5], max = [1.6, 0.8, 0.3] }",
            ),
            &[
                "media.smoke.density.end",
                "too close to start",
                "overflows f32",
            ],
        ),
        case(
            "density_scale times sigma overflows f32",
            Replace("sigma_s = 1\n", "sigma_s = 10\ndensity_scale = 1e38\n"),
            &["media.smoke.density_scale = 1e38", "overflows f32"],
        ),
        case(
            "density_scale negative",
            Replace("sigma_s = 1\n", "sigma_s = 1\ndensity_scale = -1\n"),
            &["media.smoke.density_scale = -1", ">= 0"],
        ),
        case(
            "medium transform scale 0",
            Replace("sigma_s = 1\n", "sigma_s = 1\ntransform = { scale = 0 }\n"),
            &["media.smoke.transform.scale = 0", "non-zero"],
        ),
        // TOML syntax and whole files
        case(
            "unclosed array",
            Replace("fov = 40", "fov = [40"),
            &["invalid TOML", "(line "],
        ),
        case(
            "unquoted string",
            Replace("seed = 3", "integrator = volpath"),
            &["invalid TOML", "(line 5)"],
        ),
        case(
            "unclosed string",
            Replace("albedo = 0.5", "albedo = \"red"),
            &["invalid TOML", "(line "],
        ),
        case(
            "binary garbage",
            Edit::Bytes(b"\x00\x01\x02\xff\xfe garbage \x00"),
            &["scene.toml: not a text file", "TOML, in UTF-8"],
        ),
        case(
            "NUL bytes in text",
            Edit::Bytes(b"[render]\nwidth = 8\x00\n"),
            &["invalid TOML", "(line 2)"],
        ),
        case("empty file", Text(""), &["camera", "missing"]),
        case(
            "unknown table",
            Append("[renderer]\nspp = 4\n"),
            &["renderer", "unknown key", "render"],
        ),
        case(
            "duplicate camera table",
            Append("[camera]\nfrom = [0, 0, 1]\n"),
            &["[camera]", "duplicate key"],
        ),
    ]
}

/// The scene text or bytes of a case.
fn scene_bytes(c: &Case) -> Vec<u8> {
    let mut text = BASE.to_string();
    for e in &c.edits {
        match *e {
            Replace(find, by) => {
                assert_eq!(
                    text.matches(find).count(),
                    1,
                    "{}: `{find}` must occur exactly once",
                    c.name
                );
                text = text.replacen(find, by, 1);
            }
            Append(t) => text.push_str(t),
            Text(t) => text = t.to_string(),
            Edit::Bytes(b) => return b.to_vec(),
        }
    }
    text.into_bytes()
}

/// A scratch folder with the base scene's files.
fn folder(name: &str) -> PathBuf {
    let dir = common::tmp_dir(name);
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::copy(
        common::scenes_dir().join("meshes/unit_cube.obj"),
        dir.join("meshes/unit_cube.obj"),
    )
    .unwrap();
    std::fs::write(dir.join("grid.vol"), grid_bytes()).unwrap();
    dir
}

/// The binary under test: this build's, or `VOLTRACE_BIN` (to measure how
/// an older build fares on the corpus).
fn binary() -> PathBuf {
    std::env::var_os("VOLTRACE_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_voltrace")))
}

fn voltrace(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(binary())
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("run voltrace")
}

fn render(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "render".as_ref(),
        scene.as_os_str(),
        "--quiet".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
    voltrace(&args)
}

/// Checks one failed run: exit 1, one `error:` line with `expect`, no panic.
fn check_failure(what: &str, out: &Output, expect: &[&str]) -> Result<String, String> {
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    if out.status.code() != Some(1) {
        return Err(format!("{what}: exit status {:?}: {stderr}", out.status));
    }
    if stderr.contains("panicked") || stderr.contains("RUST_BACKTRACE") {
        return Err(format!("{what}: panic: {stderr}"));
    }
    if lines.len() != 1 || !lines[0].starts_with("error: ") {
        return Err(format!("{what}: expected one `error:` line, got: {stderr}"));
    }
    for e in expect {
        if !lines[0].contains(e) {
            return Err(format!("{what}: error lacks {e:?}: {}", lines[0]));
        }
    }
    Ok(lines[0].to_string())
}

/// An existing output that a failed render must not touch: it starts with
/// the format's magic number, since a file that is no such image is refused
/// as an output before the scene is read.
const SENTINEL_EXR: &[u8] =
    b"\x76\x2f\x31\x01 an existing output that a failed render must not touch";
const SENTINEL_PNG: &[u8] =
    b"\x89PNG\r\n\x1a\n an existing preview that a failed render must not touch";

#[test]
fn the_base_scene_renders_without_warnings() {
    let dir = folder("hostile_base");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, BASE).unwrap();
    let out = render(&scene, &dir.join("out.exr"), &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "the base scene warns: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("out.exr").exists() && dir.join("out.png").exists());
}

#[test]
fn every_broken_scene_gives_one_clear_error_and_touches_no_output() {
    let dir = folder("hostile_broken");
    let cases = cases();
    assert!(cases.len() >= 150, "only {} broken inputs", cases.len());
    let mut failures = Vec::new();
    let mut report = String::new();
    for (i, c) in cases.iter().enumerate() {
        let sub = dir.join(format!("case{i:03}"));
        std::fs::create_dir_all(sub.join("meshes")).unwrap();
        for f in ["meshes/unit_cube.obj", "grid.vol"] {
            std::fs::copy(dir.join(f), sub.join(f)).unwrap();
        }
        for (name, bytes) in &c.files {
            std::fs::write(sub.join(name), bytes).unwrap();
        }
        let scene = sub.join("scene.toml");
        std::fs::write(&scene, scene_bytes(c)).unwrap();
        let file = scene.display().to_string();
        let mut expect: Vec<&str> = vec![&file];
        expect.extend(c.expect.iter().copied());
        // A fresh output path: nothing may appear.
        let fresh = sub.join("fresh.exr");
        let out = render(&scene, &fresh, &[]);
        match check_failure(c.name, &out, &expect) {
            Ok(line) => report.push_str(&format!("{}\t{line}\n", c.name)),
            Err(e) => failures.push(e),
        }
        let leftovers: Vec<_> = std::fs::read_dir(&sub)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("fresh") || n.contains(".tmp"))
            .collect();
        if !leftovers.is_empty() {
            failures.push(format!("{}: left files behind: {leftovers:?}", c.name));
        }
        // An existing output (and its preview) must stay as it was.
        let existing = sub.join("existing.exr");
        std::fs::write(&existing, SENTINEL_EXR).unwrap();
        std::fs::write(sub.join("existing.png"), SENTINEL_PNG).unwrap();
        let out = render(&scene, &existing, &[]);
        if let Err(e) = check_failure(c.name, &out, &expect) {
            failures.push(format!("(existing output) {e}"));
        }
        for (f, sentinel) in [
            ("existing.exr", SENTINEL_EXR),
            ("existing.png", SENTINEL_PNG),
        ] {
            if std::fs::read(sub.join(f)).unwrap() != sentinel {
                failures.push(format!("{}: {f} was modified", c.name));
            }
        }
    }
    // The error lines, for reading (under target/, never the source tree).
    std::fs::write(dir.join("errors.tsv"), report).unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} broken inputs misbehaved:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn a_missing_or_unreadable_scene_file_is_named() {
    let dir = folder("hostile_missing");
    for (what, path) in [
        ("missing scene", dir.join("no/such/scene.toml")),
        ("scene is a folder", dir.join("meshes")),
    ] {
        let out = render(&path, &dir.join("out.exr"), &[]);
        let p = path.display().to_string();
        check_failure(what, &out, &[&p]).unwrap();
        assert!(!dir.join("out.exr").exists());
    }
}

/// `--pixel` reports what the counters found, as a full render's summary
/// does (it printed nothing; the full render warned).
#[test]
fn pixel_mode_prints_the_medium_mismatch_warning() {
    let dir = folder("hostile_pixel_mismatch");
    let scene = dir.join("scene.toml");
    // Two media boxes sharing the face x = 1 (each declares vacuum
    // outside it): a ray crossing that face is in `a` where `b`'s side of
    // it says vacuum, or the other way round.
    std::fs::write(
        &scene,
        r#"
[render]
width = 4
height = 4
spp = 16
max_depth = 0
[camera]
type = "orthographic"
from = [-5.0, 0.0, 0.0]
at = [0.0, 0.0, 0.0]
width = 0.5
[materials.lamp]
type = "emissive"
radiance = 1.0
[media.a]
type = "homogeneous"
sigma_a = 0.5
[media.b]
type = "homogeneous"
sigma_a = 2.0
[[meshes]]
shape = { type = "box", min = [0.0, -10.0, -10.0], max = [1.0, 10.0, 10.0] }
material = "null"
interior = "a"
[[meshes]]
shape = { type = "box", min = [1.0, -10.0, -10.0], max = [2.0, 10.0, 10.0] }
material = "null"
interior = "b"
[[meshes]]
shape = { type = "quad", corner = [3.0, -20.0, -20.0], u = [0.0, 0.0, 40.0], v = [0.0, 40.0, 0.0] }
material = "lamp"
"#,
    )
    .unwrap();
    let out = voltrace(&[
        "render".as_ref(),
        scene.as_os_str(),
        "--pixel".as_ref(),
        "2,2".as_ref(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("found the ray in a medium other than")
            && stderr.contains("declarations contradict each other"),
        "{stderr}"
    );
}

/// Command-line values are checked as flags: the error names the flag and
/// its value, not the scene file.
#[test]
fn bad_flags_are_reported_as_flags() {
    let dir = folder("hostile_flags");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, BASE).unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["--step", "0", "--integrator", "raymarch"],
            &["--step 0", "> 0"],
        ),
        (&["--step=-1"], &["--step -1", "> 0"]),
        (&["--step", "nan"], &["--step NaN", "finite"]),
        (&["--step", "1e300"], &["--step 1e300", "f32's range"]),
        (&["--pixel", "1,1"], &["--pixel", "writes no file", "--out"]),
        (
            &["--step", "1e-12", "--integrator", "raymarch"],
            &["--step 0.000000000001", "too small"],
        ),
        (&["--march-step", "0"], &["--march-step 0", "> 0"]),
        (&["--resolution", "0,5"], &["--resolution 0,5", ">= 1"]),
        (
            &["--resolution", "100000,100000"],
            &["--resolution 100000,100000", "16384"],
        ),
        (
            &["--resolution", "16384,16384"],
            &["--resolution 16384,16384", "33554432"],
        ),
        (&["--spp", "100000000"], &["--spp 100000000", "16777216"]),
        (&["--integrator", "bdpt"], &["--integrator bdpt", "volpath"]),
        (
            &["--free-flight", "magic"],
            &["--free-flight magic", "delta, spectral or decomposition"],
        ),
        (
            &["--transmittance", "magic"],
            &["--transmittance magic", "ratio"],
        ),
        (&["--rule", "simpson"], &["--rule simpson", "midpoint"]),
    ];
    let file = scene.display().to_string();
    for (args, expect) in cases {
        let what = args.join(" ");
        let out = render(&scene, &dir.join("out.exr"), args);
        let line = check_failure(&what, &out, expect).unwrap();
        assert!(
            !line.contains(&file),
            "{what}: reported as an error of the scene file: {line}"
        );
        assert!(!dir.join("out.exr").exists());
    }
}

#[test]
fn phase_plot_into_a_missing_folder_is_a_clear_error() {
    let dir = common::tmp_dir("hostile_phase");
    let out_path = dir.join("no-such-folder/hg.png");
    let out = voltrace(&[
        "phase".as_ref(),
        "{ type = \"hg\", g = 0.5 }".as_ref(),
        "--samples".as_ref(),
        "1000".as_ref(),
        "--out".as_ref(),
        out_path.as_os_str(),
    ]);
    let folder = dir.join("no-such-folder").display().to_string();
    let line = check_failure("phase --out", &out, &["does not exist", &folder]).unwrap();
    assert!(!line.contains("Os {"), "a debug dump: {line}");
    let out = voltrace(&["phase".as_ref(), "{ type = \"hg\", g = 2 }".as_ref()]);
    check_failure("phase g = 2", &out, &["phase.g = 2", "(-1, 1)"]).unwrap();
}

/// Hostile round 14c F6, F7: `--samples` 2^64-1 ran for ever and 0 was
/// accepted; `-o ph.exr` (or no extension) got PNG bytes. Nothing is written.
#[test]
fn phase_plot_refuses_bad_sample_counts_and_extensions() {
    let dir = common::tmp_dir("hostile_phase_flags");
    let spec = "{ type = \"hg\", g = 0.5 }";
    let png = dir.join("ok.png");
    for n in ["0", "18446744073709551615", "1000000001"] {
        let out = voltrace(&[
            "phase".as_ref(),
            spec.as_ref(),
            "--samples".as_ref(),
            n.as_ref(),
            "-o".as_ref(),
            png.as_os_str(),
        ]);
        let flag = format!("--samples {n}");
        check_failure(&flag, &out, &[&flag, "from 1 to 1000000000"]).unwrap();
        assert!(!png.exists());
    }
    for name in ["ph.exr", "ph", "ph.png.txt"] {
        let path = dir.join(name);
        let out = voltrace(&[
            "phase".as_ref(),
            spec.as_ref(),
            "--samples".as_ref(),
            "1000".as_ref(),
            "-o".as_ref(),
            path.as_os_str(),
        ]);
        let shown = path.display().to_string();
        check_failure(name, &out, &[&shown, "--out", "use .png"]).unwrap();
        assert!(!path.exists(), "{name} written");
    }
}

#[test]
fn a_missing_study_reference_names_the_study_file_and_key() {
    let dir = folder("hostile_study");
    std::fs::write(dir.join("scene.toml"), BASE).unwrap();
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        "scene = \"scene.toml\"\n[reference]\ntype = \"exr\"\nfile = \"missing-reference.exr\"\n\
         [budget]\nspp = [1]\n[[configurations]]\nname = \"a\"\nintegrator = \"volpath\"\n",
    )
    .unwrap();
    let out = voltrace(&[
        "study".as_ref(),
        study.as_os_str(),
        "--quiet".as_ref(),
        "--out".as_ref(),
        dir.join("study-out").as_os_str(),
    ]);
    let s = study.display().to_string();
    check_failure(
        "missing reference",
        &out,
        &[
            &s,
            "reference.file = \"missing-reference.exr\"",
            "does not exist",
        ],
    )
    .unwrap();
    // A reference that exists but is not an EXR.
    std::fs::write(dir.join("missing-reference.exr"), b"not an exr").unwrap();
    let out = voltrace(&[
        "study".as_ref(),
        study.as_os_str(),
        "--quiet".as_ref(),
        "--out".as_ref(),
        dir.join("study-out").as_os_str(),
    ]);
    check_failure(
        "unreadable reference",
        &out,
        &[
            &s,
            "reference.file = \"missing-reference.exr\"",
            "invalid EXR",
        ],
    )
    .unwrap();
}

/// The warnings of item 20: each likely mistake gives one `warning:` line
/// naming the key, the scene still renders (exit 0), and the built scene
/// keeps them for tests.
#[test]
fn likely_mistakes_give_warnings_not_errors() {
    let dir = folder("hostile_warnings");
    let cases: &[(&str, &[Edit], &str)] = &[
        (
            "no lights",
            &[
                Replace(
                    "[[lights]]\ntype = \"point\"\nposition = [0, 3, 3]\nintensity = 2\n\n[[lights]]\ntype = \"directional\"\ndirection = [0, -1, 0]\nirradiance = 1\n",
                    "",
                ),
                Replace("radiance = [4, 4, 4]", "radiance = 0"),
            ],
            "lights: the scene has no light",
        ),
        (
            "zero-power point light",
            &[Replace("intensity = 2", "intensity = 0")],
            "lights[0].intensity = 0: this light has zero power",
        ),
        (
            "zero-power directional light",
            &[Replace("irradiance = 1", "irradiance = [0, 0, 0]")],
            "lights[1].irradiance = [0, 0, 0]: this light has zero power",
        ),
        (
            "zero-radiance emitter",
            &[Replace("radiance = [4, 4, 4]", "radiance = 0")],
            "materials.lamp.radiance = 0: an emissive material with zero radiance",
        ),
        (
            "unused medium",
            &[Append(
                "[media.haze]\ntype = \"homogeneous\"\nsigma_s = 0.1\n",
            )],
            "media.haze: no mesh (interior or exterior) and not camera.medium refers to this medium",
        ),
        (
            "zero-area lamp",
            &[Replace(
                "shape = { type = \"quad\", corner = [-0.5, 2.5, -0.5], u = [1, 0, 0], v = [0, 0, 1] }",
                "shape = { type = \"sphere\", center = [1, 2.5, 1], radius = 1e-30 }",
            )],
            "meshes[2].material = \"lamp\": meshes[2] is emissive but has zero area",
        ),
        (
            "camera sees nothing",
            &[Replace("at = [0, 0.5, 0]", "at = [0, 1, 8]")],
            "camera: sees nothing",
        ),
    ];
    for (what, edits, expect) in cases {
        let mut text = BASE.to_string();
        for e in *edits {
            match *e {
                Replace(a, b) => {
                    assert_eq!(text.matches(a).count(), 1, "{what}: {a}");
                    text = text.replacen(a, b, 1);
                }
                Append(t) => text.push_str(t),
                _ => unreachable!(),
            }
        }
        let scene_path = dir.join("scene.toml");
        std::fs::write(&scene_path, &text).unwrap();
        let scene = voltrace::scene::build::load(&scene_path, &Default::default())
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(
            scene.warnings.iter().any(|w| w.contains(expect)),
            "{what}: warnings {:?}",
            scene.warnings
        );
        let out = render(&scene_path, &dir.join("out.exr"), &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{what}: {stderr}");
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), scene.warnings.len(), "{what}: {stderr}");
        assert!(
            lines
                .iter()
                .all(|l| l.starts_with(&format!("warning: {}: ", scene_path.display()))),
            "{what}: {stderr}"
        );
        assert!(lines.iter().any(|l| l.contains(expect)), "{what}: {stderr}");
    }
    // Every shipped scene and the default scene are free of warnings.
    for entry in std::fs::read_dir(common::scenes_dir()).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let s = voltrace::scene::build::load(&p, &Default::default()).unwrap();
            assert!(s.warnings.is_empty(), "{}: {:?}", p.display(), s.warnings);
        }
    }
    let d = voltrace::app::load_scene(None, &Default::default()).unwrap();
    assert!(d.warnings.is_empty(), "default scene: {:?}", d.warnings);
}
