//! Warnings for scenes that build but are probably not what was meant: no
//! light at all, a light with zero power, an emissive mesh with no area, a
//! medium nothing refers to, a camera that sees nothing. They are not
//! errors (a black test image can be intended); the built scene keeps them
//! in [`super::Scene::warnings`] and the CLI prints each as one
//! `warning:` line.

use super::Scene;
use super::desc::{DepthDesc, LightDesc, MaterialDesc, SceneDesc};
use crate::error::KeyError;
use crate::light::Light;
use crate::material::Material;
use crate::math::{Rgb, Vec2};
use std::collections::BTreeSet;

/// Camera rays cast to find out whether the camera sees anything: a grid of
/// pixel positions, at most 64 along an axis that leaves room for the other
/// and one per pixel where the image is narrower ([`camera_sees_nothing`]).
const PROBE_RAYS: u32 = 4096;

/// The warnings of a built scene and its description, each naming a key.
pub fn warnings(desc: &SceneDesc, scene: &Scene, ov: &super::Overrides) -> Vec<KeyError> {
    let mut out = Vec::new();
    zero_power_lights(desc, &mut out);
    let emitting_media = scene.media.iter().any(|m| emitted_source(m) != Rgb::ZERO);
    silent_emission(scene, &mut out);
    if scene.lights.is_empty() && !emitting_media {
        out.push(KeyError::new(
            "lights",
            "",
            "the scene has no light (no [[lights]] entry with power, no emissive mesh with \
             area, no emitting medium): the image will be black",
        ));
    }
    marched_depth(desc, scene, ov, &mut out);
    zero_area_lamps(desc, scene, &mut out);
    unused_media(desc, &mut out);
    dense_media_at_coarse_surfaces(scene, &mut out);
    if let Some(w) = coarse_coordinates(scene) {
        out.push(w);
    }
    if let Some(w) = camera_sees_nothing(scene) {
        out.push(w);
    }
    out
}

/// A file's `max_depth` other than 1 in a ray-marched render: the marcher
/// computes single scattering, whatever the depth (hostile round 19 F02:
/// `max_depth = 0` with `--integrator raymarch` gave a depth-1 image without
/// a word). A flag's depth other than 1 is refused instead (`flags::check`),
/// `single_scattering = true` is depth 1, and a depth flag overrides the
/// file's key anyway.
fn marched_depth(desc: &SceneDesc, scene: &Scene, ov: &super::Overrides, out: &mut Vec<KeyError>) {
    if scene.settings.integrator != crate::integrator::IntegratorKind::RayMarch
        || ov.max_depth.is_some()
        || ov.single_scattering.is_some()
    {
        return;
    }
    let shown = match &desc.render.max_depth {
        Some(DepthDesc::Count(1)) | None => return,
        Some(DepthDesc::Count(n)) => n.to_string(),
        Some(DepthDesc::Word(_)) => "\"unlimited\"".to_string(),
    };
    out.push(KeyError::new(
        "render.max_depth",
        shown,
        "is not used: the ray marcher computes single scattering (max depth 1), and the \
         image and its `voltrace.max_depth` are of depth 1; use --integrator volpath for \
         this depth",
    ));
}

fn is_zero(c: &super::desc::ColorDesc) -> bool {
    c.channels().iter().all(|&v| v == 0.0)
}

/// `[[lights]]` and emissive materials whose power is zero.
fn zero_power_lights(desc: &SceneDesc, out: &mut Vec<KeyError>) {
    for (i, l) in desc.lights.iter().enumerate() {
        let (key, c) = match l {
            LightDesc::Point(p) => ("intensity", &p.intensity),
            LightDesc::Directional(d) => ("irradiance", &d.irradiance),
            LightDesc::Environment(e) => ("radiance", &e.radiance),
        };
        if is_zero(c) {
            out.push(KeyError::new(
                format!("lights[{i}].{key}"),
                c.display(),
                "this light has zero power and lights nothing",
            ));
        }
    }
    for (name, m) in &desc.materials {
        let used = desc.meshes.iter().any(|mesh| mesh.material == *name);
        if let MaterialDesc::Emissive(e) = m
            && is_zero(&e.radiance)
            && used
        {
            out.push(KeyError::new(
                format!("materials.{name}.radiance"),
                e.radiance.display(),
                "an emissive material with zero radiance emits nothing",
            ));
        }
    }
}

/// Emissive meshes with radiance but no area (every triangle degenerate).
fn zero_area_lamps(desc: &SceneDesc, scene: &Scene, out: &mut Vec<KeyError>) {
    for (i, s) in scene.surfaces.iter().enumerate() {
        if let Material::Emissive { radiance, .. } = s.material
            && radiance != Rgb::ZERO
            && s.light.is_none()
        {
            let m = &desc.meshes[i];
            out.push(KeyError::new(
                format!("meshes[{i}].material"),
                format!("\"{}\"", m.material),
                format!(
                    "{} is emissive but has zero area, so it emits nothing",
                    s.name
                ),
            ));
        }
    }
}

/// Media that no mesh (`interior`, `exterior`) and not the camera refer to.
/// The largest source term `sigma_a L_e`: a medium emits only in channels
/// that absorb, and a heterogeneous one only where its density (times
/// `density_scale`) is positive (round 11: `density_scale = 0` was not
/// warned about).
fn emitted_source(m: &crate::medium::Medium) -> Rgb {
    let sigma_a = match m {
        crate::medium::Medium::Homogeneous(h) => h.sigma_a,
        crate::medium::Medium::Heterogeneous(h) => h.k_a() * h.majorant().global_max(),
    };
    sigma_a * m.emission()
}

/// A medium given an emission that it cannot emit: the source term is
/// `sigma_a L_e`, and its `sigma_a` is 0 in every channel of the emission
/// (hostile round 10: such a medium counted as a light, and a black image
/// came without a word).
fn silent_emission(scene: &Scene, out: &mut Vec<KeyError>) {
    for (m, name) in scene.media.iter().zip(&scene.medium_names) {
        if m.has_emission() && emitted_source(m) == Rgb::ZERO {
            out.push(KeyError::new(
                format!("media.{name}.emission"),
                "",
                "emits nothing: the source term is sigma_a x density x emission, and it is 0 \
                 in every channel the emission has (sigma_a 0 there, or no density)",
            ));
        }
    }
}

fn unused_media(desc: &SceneDesc, out: &mut Vec<KeyError>) {
    let used: BTreeSet<&str> = desc
        .meshes
        .iter()
        .flat_map(|m| [m.interior.as_deref(), m.exterior.as_deref()])
        .chain([desc.camera.medium.as_deref()])
        .flatten()
        .collect();
    for name in desc.media.keys() {
        if !used.contains(name.as_str()) {
            out.push(KeyError::new(
                format!("media.{name}"),
                "",
                "no mesh (interior or exterior) and not camera.medium refers to this medium, \
                 so it has no effect",
            ));
        }
    }
}

/// A camera in vacuum, without an environment light, whose rays across the
/// whole image all miss every surface.
fn camera_sees_nothing(scene: &Scene) -> Option<KeyError> {
    if scene.camera_medium.is_some()
        || scene
            .lights
            .iter()
            .any(|l| matches!(l, Light::Environment { .. }))
    {
        return None;
    }
    let cam = &scene.camera;
    // Up to 64 x 64 rays, and one per pixel along a thin image's long axis:
    // a 4096 x 1 image probed on a 16 x 16 grid (rays 256 pixels apart)
    // missed a box its middle pixels see and warned falsely (hostile round 5).
    let (w, h) = (scene.settings.width.max(1), scene.settings.height.max(1));
    let nx = w.min(64);
    let ny = h.min(PROBE_RAYS / nx);
    let nx = w.min(PROBE_RAYS / ny);
    for j in 0..ny {
        for i in 0..nx {
            let film = Vec2::new(
                (i as f32 + 0.5) / nx as f32 * cam.width as f32,
                (j as f32 + 0.5) / ny as f32 * cam.height as f32,
            );
            if scene
                .geometry
                .intersect(&cam.ray(film), 0.0, f32::INFINITY)
                .is_some()
            {
                return None;
            }
        }
    }
    // The grid missed: before warning, every pixel centre of an image of up
    // to [`PIXEL_PROBE_LIMIT`] pixels (hostile round 15: a small sphere
    // between the grid's rays drew the warning; only scenes the grid finds
    // nothing in pay for this, about a second per 4M pixels).
    let every_pixel = (w as u64) * (h as u64) <= PIXEL_PROBE_LIMIT;
    if every_pixel {
        let sees = (0..h).any(|y| {
            (0..w).any(|x| {
                let film = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                scene
                    .geometry
                    .intersect(&cam.ray(film), 0.0, f32::INFINITY)
                    .is_some()
            })
        });
        if sees {
            return None;
        }
    }
    let spacing = |n: u32, size: u32| size.div_ceil(n);
    let probe = if every_pixel {
        format!("none of the rays through the {w} x {h} pixel centres")
    } else {
        format!(
            "none of {nx} x {ny} rays across the image (one per {} x {} pixels)",
            spacing(nx, w),
            spacing(ny, h)
        )
    };
    Some(KeyError::new(
        "camera",
        "",
        format!(
            "sees nothing: {probe} meets a surface, and there is no environment light or medium \
             around the camera"
        ),
    ))
}

/// Images of at most this many pixels are probed at every pixel centre
/// before [`camera_sees_nothing`] warns.
const PIXEL_PROBE_LIMIT: u64 = 1 << 22;

/// Media whose mean free path is shorter than this many times the distance a
/// ray origin is moved off a surface get a warning
/// ([`dense_media_at_coarse_surfaces`]): an expected bias of about 4e-4.
const OFFSET_BIAS_WARNING: f32 = 0.05;

/// The measured relative bias over `(sigma_t delta)^2`
/// ([`dense_media_at_coarse_surfaces`]).
const OFFSET_BIAS_PER_SQUARE: f32 = 0.15;

/// A medium so dense that its mean free path is comparable to the `f32`
/// spacing of the coordinates of the surfaces it touches.
///
/// A ray leaving a surface starts a few `f32` ulps of the hit point's
/// coordinates off it ([`crate::geometry::offset_ray_origin`]; the hit's
/// error bound along the normal, doubled, plus one rounding away, and at
/// least 2^-100): `delta`, 3 ulps of 1000 (1.8e-4) on a face at y = 1000.
/// Medium segments are measured from the surface point, not the origin
/// ([`crate::geometry::SurfaceStart`]), so the optical depth is first-order
/// exact, but a collision next to the surface can only be placed on the
/// `f32` grid, and no representable point lies between the face and one
/// ulp from it: collisions there move by up to an ulp (a Seeliger slab with
/// its face at y = 1000: `sigma_t` 1000, `sigma_t delta` = 0.18, measured
/// -0.45% +- 0.11%; it was -19% while segments started at the origin;
/// `sigma_t` 300: -0.08% +- 0.11%). The bias is second order, about
/// [`OFFSET_BIAS_PER_SQUARE`] `(sigma_t delta)^2`, and meaningless beyond
/// `sigma_t delta` of about 1 (1e4 there: -24%). Positions are `f32`, so
/// such a scene cannot be rendered exactly; it is warned about (an estimate
/// per medium, from the largest `sigma_t` and the largest offset over the
/// medium's interface meshes and every non-interface mesh), not refused.
fn dense_media_at_coarse_surfaces(scene: &Scene, out: &mut Vec<KeyError>) {
    for (mi, offset) in super::offsets::origin_offsets(scene).iter().enumerate() {
        let Some(offset) = offset else {
            continue;
        };
        let (sigma, delta) = (offset.sigma, offset.delta);
        let skipped = sigma * delta;
        if skipped > OFFSET_BIAS_WARNING {
            let bias = OFFSET_BIAS_PER_SQUARE * skipped * skipped;
            out.push(KeyError::new(
                format!("media.{}", scene.medium_names[mi]),
                "",
                format!(
                    "is so dense (sigma_t up to {sigma:.3e} per unit) that its mean free path is only \
                     {:.0} times the f32 spacing of the coordinates of the surfaces it \
                     touches (ray origins moved up to {delta:.2e} off them, {skipped:.1e} mean \
                     free paths): collisions next to those surfaces cannot be placed exactly; \
                     expect a relative bias of about {:.1e} (0.15 x {skipped:.1e}^2, more at \
                     grazing angles) where rays cross them; scale the scene up and the density \
                     down, or move it toward the origin",
                    3.0 / skipped,
                    bias.min(1.0),
                ),
            ));
        }
    }
}

/// Largest rounding of a coordinate, relative to the scene's extent, that
/// goes without a warning ([`coarse_coordinates`]).
const COORDINATE_ROUNDING_WARNING: f64 = 1e-3;

/// The f32 rounding of the scene's coordinates against its size: the
/// largest magnitude of a coordinate of the geometry and the camera, half
/// the f32 spacing there (the most a vertex or a ray origin is moved by
/// rounding) and the extent (the diagonal of their box). `None` without
/// geometry.
pub(super) fn coordinate_rounding(scene: &Scene) -> Option<(f64, f64, f64)> {
    let (lo, hi) = scene.geometry.bounds()?;
    let eye = scene.camera.position;
    let (lo, hi) = (lo.min(eye).as_dvec3(), hi.max(eye).as_dvec3());
    let far = lo.abs().max(hi.abs()).max_element();
    let f = far as f32;
    let half_spacing = if f.is_finite() {
        f64::from(f32::from_bits(f.to_bits() + 1) - f) / 2.0
    } else {
        f64::INFINITY
    };
    Some((far, half_spacing, (hi - lo).length()))
}

/// A warning when the coordinates' f32 rounding moves vertices and ray
/// origins by more than [`COORDINATE_ROUNDING_WARNING`] of the scene's
/// extent (hostile round 22 F03: cornell moved 1e6 from the origin read 5%
/// bright, 564 pixel channels off, without a word; a medium there was
/// warned about).
fn coarse_coordinates(scene: &Scene) -> Option<KeyError> {
    let (far, half, extent) = coordinate_rounding(scene)?;
    (extent > 0.0 && half > COORDINATE_ROUNDING_WARNING * extent).then(|| {
        KeyError::new(
            "meshes",
            "",
            format!(
                "the scene's coordinates reach {far:.3e}, where f32 rounds a vertex, the camera \
                 or a ray origin by up to {half:.2e}, {:.2}% of the scene's extent {extent:.3e}: \
                 shapes, contacts and shadows move by that much; move the scene toward the origin",
                100.0 * half / extent
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use crate::scene::{Overrides, build};
    use std::path::Path;

    fn warnings(text: &str) -> Vec<String> {
        build::from_str(
            text,
            Path::new("."),
            Path::new("t.toml"),
            &Overrides::default(),
        )
        .unwrap()
        .warnings
    }

    /// Hostile round 22 F03: a scene far from the origin, where f32 rounds
    /// its coordinates by more than 0.1% of its size, is warned about (cornell
    /// at 1e6 read 5% bright without a word); at 1e4 it is not.
    #[test]
    fn coordinates_rounded_coarsely_are_warned_about() {
        let scene = |o: f64| {
            format!(
                "[render]\nwidth = 4\nheight = 4\n[camera]\nfrom = [{o}, {o}, {}]\n\
                 at = [{o}, {o}, {o}]\n[materials.lamp]\ntype = \"emissive\"\nradiance = 1.0\n\
                 [[meshes]]\nshape = {{ type = \"quad\", corner = [{}, {}, {o}], \
                 u = [2.0, 0.0, 0.0], v = [0.0, 2.0, 0.0] }}\nmaterial = \"lamp\"\n",
                o + 3.0,
                o - 1.0,
                o - 1.0,
            )
        };
        let coarse = |o: f64| {
            warnings(&scene(o))
                .iter()
                .any(|w| w.contains("move the scene toward the origin"))
        };
        assert!(!coarse(0.0));
        assert!(!coarse(1e4));
        assert!(coarse(1e6));
        let w = warnings(&scene(1e6));
        assert!(w.iter().any(|w| w.contains("reach 1.000e6")), "{w:?}");
    }

    /// Hostile round 10: emission on channels whose sigma_a is 0 emits
    /// nothing, and counted as a light: a black image came without a word.
    #[test]
    fn a_medium_that_cannot_emit_its_emission_is_named() {
        let scene = |sigma_a: &str| {
            format!(
                r#"
[render]
width = 4
height = 4
[camera]
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
[media.m]
type = "homogeneous"
sigma_a = {sigma_a}
emission = [0.0, 1.0, 0.0]
[[meshes]]
shape = {{ type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
material = "null"
interior = "m"
"#
            )
        };
        let w = warnings(&scene("[0.5, 0.0, 0.0]"));
        assert!(
            w.iter()
                .any(|w| w.contains("media.m.emission") && w.contains("emits nothing")),
            "{w:?}"
        );
        assert!(w.iter().any(|w| w.contains("no light")), "{w:?}");
        let w = warnings(&scene("[0.5, 0.5, 0.0]"));
        assert!(
            !w.iter()
                .any(|w| w.contains("emits nothing") || w.contains("no light")),
            "{w:?}"
        );
        // A heterogeneous medium with no density.
        let empty = scene("[0.5, 0.5, 0.0]").replace(
            "type = \"homogeneous\"",
            "type = \"heterogeneous\"\ndensity = { type = \"constant\", value = 1.0 }\n\
             density_scale = 0.0\nbounds = { min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }",
        );
        assert!(empty.contains("density_scale = 0.0"));
        let w = warnings(&empty);
        assert!(w.iter().any(|w| w.contains("emits nothing")), "{w:?}");
    }

    /// Hostile round 19 F02: a ray-marched render of a file with
    /// `max_depth = 0` (or unlimited) was single scattering, labelled with
    /// the file's depth, without a word. Now it is labelled depth 1 and the
    /// file's depth is warned about, with or without `--integrator`.
    #[test]
    fn a_ray_marched_render_says_it_is_single_scattering() {
        let scene = |render: &str| {
            format!(
                "[render]\nwidth = 4\nheight = 4\n{render}\n[camera]\nfrom = [0.0, 0.0, 3.0]\n\
                 at = [0.0, 0.0, 0.0]\n[materials.lamp]\ntype = \"emissive\"\nradiance = 1.0\n\
                 [[meshes]]\nshape = {{ type = \"quad\", corner = [-1.0, -1.0, 0.0], \
                 u = [2.0, 0.0, 0.0], v = [0.0, 2.0, 0.0] }}\nmaterial = \"lamp\"\n"
            )
        };
        let marched = Overrides {
            integrator: Some("raymarch".into()),
            ..Overrides::default()
        };
        let build = |text: &str, ov: &Overrides| {
            build::from_str(text, Path::new("."), Path::new("t.toml"), ov).unwrap()
        };
        for (depth, shown) in [
            ("max_depth = 0", "0"),
            ("max_depth = \"unlimited\"", "\"unlimited\""),
        ] {
            for (text, ov) in [
                (scene(depth), &marched),
                (
                    scene(&format!("{depth}\nintegrator = \"raymarch\"")),
                    &Overrides::default(),
                ),
            ] {
                let s = build(&text, ov);
                assert_eq!(s.settings.max_depth, Some(1), "{text}");
                assert!(
                    s.warnings
                        .iter()
                        .any(|w| w.contains(&format!("render.max_depth = {shown}"))
                            && w.contains("single scattering")),
                    "{:?}",
                    s.warnings
                );
            }
            // volpath keeps the file's depth, without a warning.
            let s = build(&scene(depth), &Overrides::default());
            assert_ne!(s.settings.max_depth, Some(1));
            assert!(!s.warnings.iter().any(|w| w.contains("render.max_depth")));
        }
        // A depth flag overrides the file's key whatever the integrator.
        let single = Overrides {
            single_scattering: Some(true),
            ..marched.clone()
        };
        let s = build(&scene("max_depth = 0"), &single);
        assert_eq!(s.settings.max_depth, Some(1));
        assert!(
            !s.warnings.iter().any(|w| w.contains("render.max_depth")),
            "{:?}",
            s.warnings
        );
        for text in [scene("max_depth = 1"), scene("")] {
            let s = build(&text, &marched);
            assert_eq!(s.settings.max_depth, Some(1));
            assert!(
                !s.warnings.iter().any(|w| w.contains("render.max_depth")),
                "{:?}",
                s.warnings
            );
        }
    }

    #[test]
    fn a_thin_image_probes_every_pixel_of_its_long_axis() {
        // A 4096 x 1 image whose middle pixel or two see a thin box: the
        // 16 x 16 probe grid (rays 256 pixels apart) missed it and warned.
        let scene = |w: u32, h: u32, x: f32| {
            format!(
                r#"
[render]
width = {w}
height = {h}
spp = 1
[camera]
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
fov = 0.05
[materials.m]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = {{ type = "box", min = [{lo}, -0.5, -0.5], max = [{hi}, 0.5, 0.5] }}
material = "m"
[[lights]]
type = "point"
position = [0.0, 0.0, 3.0]
intensity = 1.0
"#,
                lo = x - 0.002,
                hi = x + 0.002
            )
        };
        let sees_nothing = |text: &str| warnings(text).iter().any(|w| w.contains("sees nothing"));
        assert!(!sees_nothing(&scene(4096, 1, 0.0)));
        // Far out of view: warned, naming the probe.
        let far = warnings(&scene(4096, 1, 1e3));
        assert!(
            far.iter().any(|w| w.contains("sees nothing")
                && w.contains("the rays through the 4096 x 1 pixel centres")),
            "{far:?}"
        );
    }

    #[test]
    fn a_small_object_between_the_probe_grid_rays_is_seen() {
        // A 512 x 512 image (the grid: one ray per 8 x 8 pixels) whose only
        // surface is a box about 2 pixels wide off the grid's rays (hostile
        // round 15: a small visible sphere drew the warning).
        let text = r#"
[render]
width = 512
height = 512
spp = 1
[camera]
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
fov = 30.0
[materials.m]
type = "diffuse"
albedo = 0.5
[[meshes]]
shape = { type = "box", min = [0.0095, 0.0095, -0.005], max = [0.0195, 0.0195, 0.005] }
material = "m"
[[lights]]
type = "point"
position = [0.0, 0.0, 3.0]
intensity = 1.0
"#;
        let w = warnings(text);
        assert!(!w.iter().any(|w| w.contains("sees nothing")), "{w:?}");
        let gone = text
            .replace("0.0095, 0.0095", "50.0, 50.0")
            .replace("0.0195, 0.0195", "50.01, 50.01");
        let w = warnings(&gone);
        assert!(
            w.iter()
                .any(|w| w.contains("sees nothing") && w.contains("512 x 512 pixel centres")),
            "{w:?}"
        );
    }
}
