//! Upper limits on every size a scene file (or a flag) sets that allocates
//! memory or sets a loop count, with the reason for each. A value beyond a
//! limit is refused at load with an error that quotes the limit, instead of
//! aborting on allocation or running for hours.
//!
//! | key | limit | why |
//! |---|---|---|
//! | `render.width`, `render.height`, `--resolution` | 16384 per side, 2^25 = 33,554,432 pixels | an image render peaks at about 41 bytes per pixel (1.4 GB at the limit); one with a checkpoint, part file or time limit keeps the film too, about 192 (6.4 GB); 8K UHD (7680 x 4320) fits |
//! | `render.spp`, `--spp` | 2^24 = 16,777,216 | the EXR `samples` layer stores counts as 32-bit floats, exact up to 2^24 |
//! | `raymarch.subpixels` | 64 per axis | 4096 rays per pixel; `subpixels^2` must also stay below the spp limit |
//! | `raymarch.edge_levels` | 8 | a sub-pixel cell on an edge is split into up to `4^8` = 65536 rays |
//! | `raymarch.light_points` | 64 per edge | `k^2` = 4096 shadow rays per light triangle at every step |
//! | `raymarch.environment_directions` | 16384 | shadow rays toward the environment at every step |
//! | sphere `rings` | 1024 | 4.2 million triangles; the silhouette is then within 1.2e-6 of the radius, a hundredth of a pixel on a sphere 16384 pixels wide |
//! | `.vol` and inline grids | 2^28 = 268,435,456 values | 1 GiB of `f32` (2 GiB while a file is read) |
//! | `majorant.resolution` | 256 per axis | 16.7 million cells, 64 MiB |
//! | blobs of a `blobs` density | 1024 | every density lookup sums all of them |
//! | phase mixture components | 64 | every phase evaluation sums all of them |
//! | `render.march_step`, `raymarch.step`, `--march-step`, `--step` | at least 1e-6 of the scene's size | at most a million steps across the scene per ray; the size is the diagonal of the box around the geometry and the bounded media, so the limit does not depend on the scene's scale |

use crate::error::KeyError;

/// Largest image width or height, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Largest number of pixels of an image.
pub const MAX_PIXELS: u64 = 1 << 25;
/// Largest number of samples per pixel.
pub const MAX_SPP: u32 = 1 << 24;
/// Largest `raymarch.subpixels` (per axis).
pub const MAX_SUBPIXELS: u32 = 64;
/// Largest `raymarch.edge_levels`.
pub const MAX_EDGE_LEVELS: u32 = 8;
/// Largest `raymarch.light_points` (per triangle edge).
pub const MAX_LIGHT_POINTS: u32 = 64;
/// Largest `raymarch.environment_directions`.
pub const MAX_ENVIRONMENT_DIRECTIONS: u32 = 16384;
/// Largest `rings` of a built-in sphere (it has twice as many segments).
pub const MAX_SPHERE_RINGS: u32 = 1024;
/// Largest number of values of a density grid (`.vol` file or inline).
pub const MAX_GRID_VALUES: u64 = crate::medium::vol::MAX_VALUES;
/// Largest majorant grid resolution per axis.
pub const MAX_MAJORANT_RESOLUTION: u32 = 256;
/// Largest number of blobs of a `blobs` density.
pub const MAX_BLOBS: usize = 1024;
/// Largest number of components of a phase-function mixture.
pub const MAX_PHASE_COMPONENTS: usize = 64;
/// Largest number of march steps across the scene's diagonal.
pub const MAX_STEPS_ACROSS_SCENE: f64 = 1e6;

/// An integer count `v` of `key` in `min..=max`, with an error that says
/// the range and, for values above it, the reason for the limit.
pub fn count(key: &str, v: i64, min: i64, max: u32, why: &str) -> Result<u32, KeyError> {
    if v < min {
        Err(KeyError::new(key, v, format!("must be >= {min}")))
    } else if v > max as i64 {
        Err(KeyError::new(
            key,
            v,
            format!("must be at most {max} ({why})"),
        ))
    } else {
        Ok(v as u32)
    }
}

/// Checks an image size: each side and the pixel count. `key` names the
/// width (or the flag) in the error.
pub fn image(key_w: &str, key_h: &str, w: u32, h: u32) -> Result<(), KeyError> {
    for (key, v) in [(key_w, w), (key_h, h)] {
        if v == 0 {
            return Err(KeyError::new(key, v, "must be >= 1"));
        }
        if v > MAX_IMAGE_SIDE {
            return Err(KeyError::new(
                key,
                v,
                format!("must be at most {MAX_IMAGE_SIDE} pixels"),
            ));
        }
    }
    let pixels = w as u64 * h as u64;
    if pixels > MAX_PIXELS {
        return Err(KeyError::new(
            key_w,
            w,
            format!(
                "{w} x {h} = {pixels} pixels; at most {MAX_PIXELS} are allowed (a render peaks at \
                 about 41 bytes per pixel, 192 with a checkpoint, part file or time limit; 8K \
                 UHD, 7680 x 4320, fits)"
            ),
        ));
    }
    Ok(())
}

/// Why spp is limited (for messages).
pub const SPP_WHY: &str =
    "the EXR samples layer stores counts as 32-bit floats, exact up to 2^24 = 16777216";

/// Checks a march step against the size of the scene: at most
/// [`MAX_STEPS_ACROSS_SCENE`] steps across `diagonal`.
pub fn step(key: &str, step: f32, diagonal: f32) -> Result<(), KeyError> {
    let min = diagonal as f64 / MAX_STEPS_ACROSS_SCENE;
    if diagonal.is_finite() && diagonal > 0.0 && (step as f64) < min {
        return Err(KeyError::new(
            key,
            step,
            format!(
                "too small for a scene {diagonal} units across: must be >= {:.3e} \
                 (at most a million steps across the scene)",
                min
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_are_in_the_messages() {
        let e = count("render.spp", 1 << 30, 1, MAX_SPP, SPP_WHY).unwrap_err();
        assert!(e.to_string().contains("16777216"), "{e}");
        let e = image("render.width", "render.height", 100000, 100000).unwrap_err();
        assert!(e.to_string().contains("16384"), "{e}");
        let e = image("render.width", "render.height", 16384, 16384).unwrap_err();
        assert!(e.to_string().contains("33554432"), "{e}");
        image("w", "h", 7680, 4320).unwrap();
        assert!(step("raymarch.step", 1e-9, 2.0).is_err());
        step("raymarch.step", 1e-5, 2.0).unwrap();
        // Scale invariance: the same scene scaled by 1e-4.
        step("raymarch.step", 1e-9, 2e-4).unwrap();
    }
}
