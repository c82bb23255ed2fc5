//! What makes two parts of a render (or a checkpoint and the run resuming
//! it) the same render: the built scene, the settings that change the image,
//! the seed, and the build of voltrace that took the samples.
//!
//! - **Scene hash**: BLAKE3 (the `blake3` crate; a fixed, documented hash,
//!   never `std`'s `DefaultHasher`, whose output may change between Rust
//!   releases) of the `Debug` rendering of the *built* scene: the camera, the
//!   camera's medium, every triangle (positions, normals, mesh of each), the
//!   surfaces (materials, interfaces), the lights, the media (coefficients,
//!   phase functions, density data and majorant grids) and the media names.
//!   `Debug` prints every `f32` in its shortest round-trip form, so two scenes
//!   hash alike only if every number is bitwise the same, and fields added to
//!   these types later are covered without touching this file. The scene
//!   file's path and the setup time are left out: the same scene loaded from
//!   another folder is the same scene. The BVH is left out (it is derived from
//!   the triangles; its `Debug` prints a summary).
//! - **Settings**: the pretty `Debug` lines of [`RenderSettings`] with `spp`,
//!   `seed` and `time_limit_s` cleared (the ceiling of samples and the time
//!   budget do not change the image, and the seed is compared on its own), so
//!   a mismatch names the key that differs. Threads, pass sizes, output paths
//!   and progress are not settings at all. Their hash is BLAKE3 of the lines.
//! - **Build id**: `voltrace <version> exe:<BLAKE3 of the running executable,
//!   64 bits>`. Hashing the executable catches any change that could change
//!   the samples: the source, a dependency, the compiler, the flags
//!   (`target-cpu`, profile). A build-script id of the source would miss the
//!   compiler and the flags. The consequence: every part of a render, and a
//!   resumed run, must use the same binary (on a cluster, one binary on a
//!   shared file system, not one build per node). `Debug` formatting is only
//!   stable within one build, which the build id guarantees anyway.

use std::fmt::Write as _;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::integrator::RenderSettings;
use crate::scene::Scene;

/// The identity of a render (see the module docs).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Identity {
    /// Build id of the voltrace that took the samples.
    pub build: String,
    /// BLAKE3 of the built scene, hex.
    pub scene_hash: String,
    /// BLAKE3 of the settings lines, hex.
    pub settings_hash: String,
    /// Settings that change the image, one `Debug` line each.
    pub settings: Vec<String>,
    /// Seed of the per-sample streams.
    pub seed: u64,
}

/// Feeds formatted text into a hasher without building the string.
struct HashWriter(blake3::Hasher);

impl std::fmt::Write for HashWriter {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.update(s.as_bytes());
        Ok(())
    }
}

fn hex(hash: blake3::Hash, bytes: usize) -> String {
    hash.as_bytes()[..bytes]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// BLAKE3 of the built scene (module docs), 128 bits as hex.
pub fn scene_hash(scene: &Scene) -> String {
    // Surface names are for messages and hold the mesh file's path as the
    // scene spelled it (`meshes/x.obj` or `./meshes/x.obj`): left out, so
    // that the same scene is the same however its paths are written
    // (hostile round 8: identical renders refused as "the scene differs").
    let surfaces: Vec<_> = scene
        .surfaces
        .iter()
        .map(|s| crate::scene::Surface {
            name: String::new(),
            ..s.clone()
        })
        .collect();
    let mut h = HashWriter(blake3::Hasher::new());
    // Writing to a hasher cannot fail.
    let _ = write!(
        h,
        "camera {:?}\ncamera_medium {:?}\ngeometry {:?}\nsurfaces {:?}\nlights {:?}\nmedia {:?}\nnames {:?}",
        scene.camera,
        scene.camera_medium,
        scene.geometry,
        surfaces,
        scene.lights,
        scene.media,
        scene.medium_names
    );
    hex(h.0.finalize(), 16)
}

/// The settings that change the image, one pretty-`Debug` line each, with
/// `spp`, `seed` and `time_limit_s` cleared, and without the two that never
/// change it: the preview's exposure (the PNG only) and, unless the
/// integrator is the ray marcher, the ray marcher's block (hostile round 9:
/// an unused `[raymarch]` table or another exposure made identical renders
/// unmergeable and checkpoints unresumable).
pub fn settings_lines(settings: &RenderSettings) -> Vec<String> {
    let mut s = settings.clone();
    s.spp = 0;
    s.seed = 0;
    s.time_limit_s = None;
    s.preview_exposure = 0.0;
    let marcher = s.integrator == crate::integrator::IntegratorKind::RayMarch;
    let mut lines = Vec::new();
    let mut skipping = false;
    for l in format!("{s:#?}").lines() {
        let t = l.trim_start();
        let depth = l.len() - t.len();
        if skipping {
            // The block ends at its closing brace, at its own indent.
            if depth == 4 && t.starts_with('}') {
                skipping = false;
            }
            continue;
        }
        if depth == 4
            && (t.starts_with("preview_exposure:") || (!marcher && t.starts_with("raymarch:")))
        {
            skipping = t.ends_with('{');
            continue;
        }
        lines.push(l.to_string());
    }
    lines
}

/// The build id (module docs), computed once per process.
pub fn build_id() -> &'static str {
    static ID: OnceLock<String> = OnceLock::new();
    ID.get_or_init(|| {
        let version = env!("CARGO_PKG_VERSION");
        let exe = std::env::current_exe().and_then(|p| {
            let mut h = blake3::Hasher::new();
            h.update_reader(std::fs::File::open(p)?)?;
            Ok(h.finalize())
        });
        match exe {
            Ok(hash) => format!("voltrace {version} exe:{}", hex(hash, 8)),
            Err(e) => format!("voltrace {version} exe:unreadable ({e})"),
        }
    })
}

impl Identity {
    /// The identity of a render of `scene` by this build.
    pub fn of(scene: &Scene) -> Self {
        let settings = settings_lines(&scene.settings);
        let mut h = blake3::Hasher::new();
        for l in &settings {
            h.update(l.as_bytes());
            h.update(b"\n");
        }
        Self {
            build: build_id().to_string(),
            scene_hash: scene_hash(scene),
            settings_hash: hex(h.finalize(), 16),
            settings,
            seed: scene.settings.seed,
        }
    }

    /// `None` if `other` is the same render; otherwise what differs, each
    /// item naming the thing (scene, settings key, seed, build) and both
    /// values. `mine` and `theirs` label the two sides in the message.
    pub fn differences(&self, other: &Identity, mine: &str, theirs: &str) -> Option<String> {
        let mut d = Vec::new();
        // A setting first: a changed resolution also changes the camera
        // (its aspect), and the setting is the cause to name.
        if self.settings_hash != other.settings_hash || self.settings != other.settings {
            d.push(settings_difference(
                &self.settings,
                &other.settings,
                mine,
                theirs,
            ));
        }
        if self.scene_hash != other.scene_hash {
            d.push(format!(
                "the scene differs (geometry, materials, lights, media or camera; scene hash {} in {mine}, {} in {theirs})",
                self.scene_hash, other.scene_hash
            ));
        }
        if self.seed != other.seed {
            d.push(format!(
                "the seed differs ({} in {mine}, {} in {theirs})",
                self.seed, other.seed
            ));
        }
        if self.build != other.build {
            d.push(format!(
                "the build differs ({} in {mine}, {} in {theirs}; every part must come from the same voltrace binary)",
                self.build, other.build
            ));
        }
        (!d.is_empty()).then(|| d.join("; "))
    }
}

/// Names the first settings key whose line differs, e.g.
/// `setting transmittance differs (Ratio in a, Delta in b)`.
fn settings_difference(a: &[String], b: &[String], mine: &str, theirs: &str) -> String {
    let i = a
        .iter()
        .zip(b)
        .position(|(x, y)| x != y)
        .unwrap_or(a.len().min(b.len()));
    let key = key_path(a, i);
    let value = |lines: &[String]| setting_value(lines, i, &key);
    format!(
        "setting {key} differs ({} in {mine}, {} in {theirs})",
        value(a),
        value(b)
    )
}

/// The value on line `i` of a pretty-`Debug` rendering, for a message: an
/// `Option` spread over lines (`Some(`, `2,`, `),`) is read whole and shown
/// as its content, `None` as `unlimited` for `max_depth` and `none`
/// otherwise (hostile round 8: "Some( in this run, None in the checkpoint").
fn setting_value(lines: &[String], i: usize, key: &str) -> String {
    let Some(l) = lines.get(i) else {
        return "(nothing)".into();
    };
    let t = l.trim().trim_end_matches(',');
    let v = t.split_once(": ").map_or(t, |(_, v)| v);
    if v == "Some(" {
        let inner: Vec<&str> = lines[i + 1..]
            .iter()
            .map(|l| l.trim().trim_end_matches(','))
            .take_while(|t| *t != ")")
            .collect();
        return inner.join(" ");
    }
    if let Some(inner) = v.strip_prefix("Some(").and_then(|r| r.strip_suffix(')')) {
        return inner.to_string();
    }
    if v == "None" {
        return if key.ends_with("max_depth") {
            "unlimited"
        } else {
            "none"
        }
        .into();
    }
    v.trim_end_matches(" {").to_string()
}

/// The dotted key of line `i` of a pretty-`Debug` rendering: the keys of the
/// enclosing blocks and the line's own key.
fn key_path(lines: &[String], i: usize) -> String {
    let mut stack: Vec<String> = Vec::new();
    let key = |t: &str| t.split_once(':').map(|(k, _)| k.trim().to_string());
    for l in lines.iter().take(i) {
        let t = l.trim();
        if t.starts_with(['}', ')', ']']) {
            stack.pop();
        }
        if t.ends_with(['{', '(', '[']) {
            stack.push(key(t).unwrap_or_default());
        }
    }
    let own = lines.get(i).and_then(|l| key(l.trim()));
    let mut parts: Vec<String> = stack.into_iter().filter(|k| !k.is_empty()).collect();
    if let Some(k) = own {
        parts.push(k);
    }
    if parts.is_empty() {
        "(unnamed)".into()
    } else {
        parts.join(".")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Overrides, build};
    use std::path::Path;

    fn scene(ov: &Overrides) -> Scene {
        build::from_str(
            crate::scene::default::DEFAULT_SCENE,
            Path::new("."),
            Path::new("<default scene>"),
            ov,
        )
        .unwrap()
    }

    #[test]
    fn identity_ignores_spp_and_names_what_differs() {
        let a = Identity::of(&scene(&Overrides::default()));
        let b = Identity::of(&scene(&Overrides {
            spp: Some(3),
            ..Default::default()
        }));
        assert_eq!(a.differences(&b, "x", "y"), None);
        let c = Identity::of(&scene(&Overrides {
            seed: Some(9),
            transmittance: Some("delta".into()),
            ..Default::default()
        }));
        let d = a.differences(&c, "x", "y").unwrap();
        assert!(d.contains("setting transmittance differs"), "{d}");
        assert!(d.contains("the seed differs (0 in x, 9 in y)"), "{d}");
        assert!(!d.contains("scene differs"), "{d}");
        // The ray marcher's settings count only for the ray marcher (given
        // in the file: the `--step` flag is refused without the marcher).
        let e = Identity::of(
            &build::from_str(
                &format!(
                    "{}\n[raymarch]\nstep = 0.5\n",
                    crate::scene::default::DEFAULT_SCENE
                ),
                Path::new("."),
                Path::new("<default scene>"),
                &Overrides::default(),
            )
            .unwrap(),
        );
        assert_eq!(a.differences(&e, "x", "y"), None);
        let marcher = |step| {
            Identity::of(&scene(&Overrides {
                integrator: Some("raymarch".into()),
                raymarch_step: step,
                ..Default::default()
            }))
        };
        let d = marcher(None)
            .differences(&marcher(Some(0.5)), "x", "y")
            .unwrap();
        assert!(
            d.contains("setting raymarch.step differs (0.02 in x, 0.5 in y)"),
            "{d}"
        );
        // An Option spread over lines is read whole (hostile round 8).
        let f = Identity::of(&scene(&Overrides {
            max_depth: Some(Some(2)),
            ..Default::default()
        }));
        let g = Identity::of(&scene(&Overrides {
            max_depth: Some(None),
            ..Default::default()
        }));
        let d = f.differences(&g, "x", "y").unwrap();
        assert!(
            d.contains("setting max_depth differs (2 in x, unlimited in y)"),
            "{d}"
        );
    }

    #[test]
    fn scene_hash_sees_the_built_scene() {
        let a = scene(&Overrides::default());
        let mut b = scene(&Overrides::default());
        assert_eq!(scene_hash(&a), scene_hash(&b));
        b.file = "elsewhere.toml".into();
        assert_eq!(scene_hash(&a), scene_hash(&b));
        if let crate::light::Light::Area(l) = &mut b.lights[0] {
            l.radiance *= 1.0 + f32::EPSILON;
        } else {
            panic!("the default scene's first light is an area light");
        }
        assert_ne!(scene_hash(&a), scene_hash(&b));
        let mut c = scene(&Overrides::default());
        c.surfaces[0].name = "meshes[0] (./elsewhere/x.obj)".into();
        assert_eq!(scene_hash(&a), scene_hash(&c));
    }
}
