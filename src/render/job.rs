//! What to render: a window of the image and a range of sample indices.
//!
//! A full render of `spp` samples per pixel takes sample indices `[0, spp)`
//! of every pixel. A job takes `[A, B)` of every pixel inside a crop window;
//! parts with disjoint ranges and windows that together cover
//! `[0, spp) x image` merge into the full render bit for bit.

use std::ops::Range;

use crate::film::Rect;
use crate::film::binned::MAX_SAMPLES;
use crate::scene::Scene;

/// A render job. Pixel coordinates are global (image) coordinates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Job {
    /// Image width in pixels (the full image).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel of the full render: sample indices are `[0, spp)`.
    /// With a time limit, the ceiling.
    pub spp: u32,
    /// Sample indices this job takes, `[A, B)` with `A < B <= spp`.
    pub samples: Range<u32>,
    /// The window of pixels this job renders.
    pub crop: Rect,
}

impl Job {
    /// The whole image, every sample.
    pub fn full(scene: &Scene) -> Result<Job, String> {
        Job::new(scene, None, None)
    }

    /// A job for `scene` (its resolution and samples per pixel): the sample
    /// range `samples` (default all) and the window `crop` (default the whole
    /// image). Errors name the flag and the problem.
    pub fn new(
        scene: &Scene,
        samples: Option<Range<u32>>,
        crop: Option<Rect>,
    ) -> Result<Job, String> {
        let (width, height) = (scene.settings.width, scene.settings.height);
        let spp = super::samples_per_pixel(scene);
        Job::with_size(width, height, spp, samples, crop)
    }

    /// [`Job::new`] from the image size and the full render's spp.
    pub fn with_size(
        width: u32,
        height: u32,
        spp: u32,
        samples: Option<Range<u32>>,
        crop: Option<Rect>,
    ) -> Result<Job, String> {
        if spp as u64 > MAX_SAMPLES {
            return Err(format!(
                "spp = {spp}: at most 2^30 = {MAX_SAMPLES} samples per pixel are supported \
                 (the limit of the exact pixel accumulator)"
            ));
        }
        if spp == 0 {
            return Err("spp = 0: must be >= 1".into());
        }
        let samples = samples.unwrap_or(0..spp);
        if samples.start >= samples.end || samples.end > spp {
            return Err(format!(
                "--samples {}..{}: must be a non-empty range A..B with B <= spp = {spp}",
                samples.start, samples.end
            ));
        }
        let full = Rect::full(width, height);
        let crop = crop.unwrap_or(full);
        if crop.x0 >= crop.x1 || crop.y0 >= crop.y1 || !full.contains_rect(&crop) {
            return Err(format!(
                "--crop {crop}: must be a non-empty window X0,Y0,X1,Y1 (X0 < X1 <= {width}, \
                 Y0 < Y1 <= {height}) inside the {width}x{height} image"
            ));
        }
        Ok(Job {
            width,
            height,
            spp,
            samples,
            crop,
        })
    }

    /// Whether the job covers the whole image.
    pub fn is_full_image(&self) -> bool {
        self.crop == Rect::full(self.width, self.height)
    }

    /// Whether the job is the whole render (every pixel, every sample).
    pub fn is_full(&self) -> bool {
        self.is_full_image() && self.samples == (0..self.spp)
    }

    /// Samples per pixel in the job's range.
    pub fn range_len(&self) -> u32 {
        self.samples.end - self.samples.start
    }

    /// Pixel samples of the whole job.
    pub fn total_samples(&self) -> u64 {
        self.crop.area() * self.range_len() as u64
    }
}

/// Shard `index` of `count` of the sample range `[0, spp)`: contiguous and
/// as equal as possible, `[floor(i spp / n), floor((i + 1) spp / n))`. Errors
/// if the shard would be empty (more shards than samples per pixel).
pub fn shard_range(index: u32, count: u32, spp: u32) -> Result<Range<u32>, String> {
    if count == 0 || index >= count {
        return Err(format!(
            "shard {index}/{count}: the index must be below the count (indices start at 0)"
        ));
    }
    // Every task of such a split fails alike, not only those left empty: in
    // a job array the others would spend their compute on a render whose
    // merge can never run (hostile round 8: 8 of 9 tasks succeeded).
    if count > spp {
        return Err(format!(
            "shard {index}/{count}: {count} shards of {spp} samples per pixel leave some \
             empty; use at most {spp} shards"
        ));
    }
    let a = (index as u64 * spp as u64 / count as u64) as u32;
    let b = ((index as u64 + 1) * spp as u64 / count as u64) as u32;
    Ok(a..b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn more_shards_than_samples_fail_in_every_task() {
        for i in 0..9 {
            let e = shard_range(i, 9, 8).unwrap_err();
            assert!(e.contains("at most 8 shards"), "{e}");
        }
        assert_eq!(shard_range(7, 8, 8), Ok(7..8));
    }

    #[test]
    fn shards_partition_the_range() {
        for (n, spp) in [(1, 5), (3, 10), (8, 64), (7, 7), (4, 1000)] {
            let mut next = 0;
            for i in 0..n {
                let r = shard_range(i, n, spp).unwrap();
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, spp);
        }
        assert!(shard_range(2, 8, 4).is_err());
        assert!(shard_range(3, 8, 4).is_err());
        assert!(shard_range(8, 8, 64).is_err());
        assert!(shard_range(0, 0, 64).is_err());
    }

    #[test]
    fn job_checks_its_range_and_window() {
        assert!(Job::with_size(10, 10, 8, Some(2..8), None).is_ok());
        assert!(Job::with_size(10, 10, 8, Some(2..9), None).is_err());
        assert!(Job::with_size(10, 10, 8, Some(3..3), None).is_err());
        let r = |x0, y0, x1, y1| Rect { x0, y0, x1, y1 };
        assert!(Job::with_size(10, 10, 8, None, Some(r(0, 0, 10, 10))).is_ok());
        assert!(Job::with_size(10, 10, 8, None, Some(r(0, 0, 11, 10))).is_err());
        assert!(Job::with_size(10, 10, 8, None, Some(r(4, 0, 4, 10))).is_err());
        assert!(Job::with_size(10, 10, (1 << 30) + 1, None, None).is_err());
        assert!(Job::with_size(10, 10, 1 << 30, None, None).is_ok());
    }
}
