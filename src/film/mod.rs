//! Per-pixel accumulation of radiance samples, and the finished image.
//!
//! Each pixel keeps, per colour channel, the reproducible binned sum of its
//! samples and of their squares ([`binned`]), plus the number of finite
//! samples and of dropped non-finite ones. The statistics are exact integer
//! sums within a 64-bit-wide window below the largest sample, so they do not
//! depend on the order in which samples were added or on how partial results
//! were grouped and merged: passes, tiles, sample ranges and resumed renders
//! all give the same bits (see [`binned`] for the proof and the precision).
//! The mean and the variance of the mean are computed from them once, in
//! `f64`, when an image is made ([`Film::develop`]).
//!
//! Memory: a [`PixelStats`] is 160 bytes (6 windows of 3 `i64` bins, 6 tops,
//! 2 counts). A film is stored once, tile-major ([`Film`]), so that render
//! tasks own disjoint slices of whole tiles.

pub mod binned;

use glam::DVec3;
use rayon::prelude::*;

use crate::math::Rgb;
use binned::{BinnedSum, MAX_SAMPLES, Quantity, WINDOW};

/// Default tile edge in pixels.
pub const TILE: u32 = 16;

/// Window index of channel `c`'s sum (`2 c`) and sum of squares (`2 c + 1`).
const fn slot(c: usize, square: bool) -> usize {
    2 * c + square as usize
}

/// The quantity held by window `i`.
const fn quantity(i: usize) -> Quantity {
    if i % 2 == 0 {
        Quantity::Sum
    } else {
        Quantity::SumOfSquares
    }
}

/// Statistics of one pixel's samples: per channel the binned sum of the
/// samples and of their squares, the number of finite samples, and the number
/// of samples dropped because a component was NaN or infinite.
///
/// A sample with any non-finite component is dropped entirely and counted in
/// [`PixelStats::nonfinite`] (so the mean is over finite samples only: biased
/// if any were dropped, which `nonfinite > 0` flags).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelStats {
    bins: [[i64; WINDOW]; 6],
    tops: [u8; 6],
    count: u32,
    nonfinite: u32,
}

impl Default for PixelStats {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl PixelStats {
    /// No samples.
    pub const EMPTY: Self = Self {
        bins: [[0; WINDOW]; 6],
        tops: [u8::MAX; 6],
        count: 0,
        nonfinite: 0,
    };

    /// A pixel from stored parts (as in a part file): the binned sums of
    /// channels R, G, B, sums at even and sums of squares at odd indices, and
    /// the counts. `None` if a sum is inconsistent
    /// ([`BinnedSum::from_parts`]) or a count exceeds [`MAX_SAMPLES`].
    pub fn from_parts(sums: [BinnedSum; 6], count: u32, nonfinite: u32) -> Option<Self> {
        if count as u64 > MAX_SAMPLES || nonfinite as u64 > MAX_SAMPLES {
            return None;
        }
        let mut p = Self {
            count,
            nonfinite,
            ..Self::EMPTY
        };
        for (i, s) in sums.iter().enumerate() {
            p.bins[i] = s.bins();
            p.tops[i] = s.raw_top();
        }
        Some(p)
    }

    /// The raw fields, for readers of stored statistics (check the result
    /// with [`PixelStats::is_consistent`]).
    pub(crate) fn raw_mut(
        &mut self,
    ) -> (&mut [[i64; WINDOW]; 6], &mut [u8; 6], &mut u32, &mut u32) {
        (
            &mut self.bins,
            &mut self.tops,
            &mut self.count,
            &mut self.nonfinite,
        )
    }

    /// Whether every window is consistent ([`BinnedSum::from_parts`]) and the
    /// counts are within [`MAX_SAMPLES`].
    pub fn is_consistent(&self) -> bool {
        (0..6).all(|i| BinnedSum::from_parts(self.bins[i], self.tops[i], quantity(i)).is_some())
            && self.count as u64 <= MAX_SAMPLES
            && self.nonfinite as u64 <= MAX_SAMPLES
    }

    /// Adds one sample, or counts it as non-finite. At most [`MAX_SAMPLES`]
    /// samples may be added (the render checks its sample counts against it).
    #[inline]
    pub fn add(&mut self, rgb: Rgb) {
        if !rgb.is_finite() {
            self.nonfinite += 1;
            return;
        }
        debug_assert!((self.count as u64) < MAX_SAMPLES);
        self.count += 1;
        for (c, x) in rgb.to_array().into_iter().enumerate() {
            let (m, l, neg) = binned::decompose(x);
            let (s, q) = (slot(c, false), slot(c, true));
            binned::add_raw(&mut self.bins[s], &mut self.tops[s], m as u64, l, neg);
            binned::add_raw(
                &mut self.bins[q],
                &mut self.tops[q],
                m as u64 * m as u64,
                2 * l,
                false,
            );
        }
    }

    /// Combines the statistics of a disjoint set of samples. Exact: the
    /// result is the same bits as adding all samples to one pixel, in any
    /// order.
    #[inline]
    pub fn merge(&mut self, other: &PixelStats) {
        self.count += other.count;
        self.nonfinite += other.nonfinite;
        for i in 0..6 {
            binned::merge_raw(
                &mut self.bins[i],
                &mut self.tops[i],
                &other.bins[i],
                other.tops[i],
            );
        }
    }

    /// Number of finite samples.
    #[inline]
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Number of samples dropped because a component was NaN or infinite.
    #[inline]
    pub fn nonfinite(&self) -> u32 {
        self.nonfinite
    }

    /// The binned sum of channel `c` (0, 1, 2 = R, G, B).
    pub fn sum(&self, c: usize) -> BinnedSum {
        self.window(slot(c, false))
    }

    /// The binned sum of squares of channel `c`.
    pub fn sum_of_squares(&self, c: usize) -> BinnedSum {
        self.window(slot(c, true))
    }

    /// The six windows in storage order (R sum, R squares, G sum, ...).
    pub fn windows(&self) -> [BinnedSum; 6] {
        std::array::from_fn(|i| self.window(i))
    }

    fn window(&self, i: usize) -> BinnedSum {
        BinnedSum::from_parts(self.bins[i], self.tops[i], quantity(i)).unwrap_or(BinnedSum::EMPTY)
    }

    /// Sample mean per channel (0 if no finite sample).
    pub fn mean(&self) -> DVec3 {
        self.mean_and_variance().0
    }

    /// Estimated variance of the pixel mean per channel: unbiased sample
    /// variance / `count` (squared radiance units); 0 if `count < 2`. Its
    /// square root is the standard error of [`PixelStats::mean`].
    pub fn variance_of_mean(&self) -> DVec3 {
        self.mean_and_variance().1
    }

    /// Unbiased sample variance per channel; 0 if `count < 2`.
    pub fn sample_variance(&self) -> DVec3 {
        self.variance_of_mean() * self.count as f64
    }

    /// Mean and variance of the mean per channel
    /// ([`binned::mean_and_variance_of_mean`]).
    pub fn mean_and_variance(&self) -> (DVec3, DVec3) {
        let mut m = [0.0; 3];
        let mut v = [0.0; 3];
        for c in 0..3 {
            (m[c], v[c]) = binned::mean_and_variance_of_mean(
                &self.sum(c),
                &self.sum_of_squares(c),
                self.count as u64,
            );
        }
        (DVec3::from_array(m), DVec3::from_array(v))
    }

    /// The pixel as the image stores it: mean and variance of the mean in
    /// `f32` (a finite `f64` value too large for `f32` becomes infinity and
    /// sets [`DevelopedPixel::overflow`]), and the counts. Every way of
    /// making an image ([`Film::develop`], the tile-at-a-time render of
    /// [`crate::render::stream`]) develops pixels with this one function.
    pub fn develop(&self) -> DevelopedPixel {
        let (m, v) = self.mean_and_variance();
        let (mean, variance) = (m.as_vec3().to_array(), v.as_vec3().to_array());
        DevelopedPixel {
            mean,
            variance,
            samples: self.count,
            nonfinite: self.nonfinite,
            overflow: mean.iter().chain(&variance).any(|c| c.is_infinite()),
        }
    }

    /// Mean over the channels with a positive mean of a cheap estimate of
    /// the relative standard error, and the number of such channels (for
    /// progress reports).
    pub fn relative_error_estimate(&self) -> (f64, u32) {
        let mut sum = 0.0;
        let mut n = 0;
        for c in 0..3 {
            if let Some(r) = binned::relative_error_estimate(
                &self.sum(c),
                &self.sum_of_squares(c),
                self.count as u64,
            ) {
                sum += r;
                n += 1;
            }
        }
        (sum, n)
    }
}

/// One pixel of an [`Image`], developed from its [`PixelStats`]
/// ([`PixelStats::develop`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DevelopedPixel {
    /// Mean radiance per channel.
    pub mean: [f32; 3],
    /// Variance of the mean per channel.
    pub variance: [f32; 3],
    /// Finite samples.
    pub samples: u32,
    /// Dropped non-finite samples.
    pub nonfinite: u32,
    /// Whether a finite `f64` mean or variance overflowed `f32`.
    pub overflow: bool,
}

/// A rectangle of pixels `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rect {
    /// Left column (inclusive).
    pub x0: u32,
    /// Top row (inclusive).
    pub y0: u32,
    /// Right column (exclusive).
    pub x1: u32,
    /// Bottom row (exclusive).
    pub y1: u32,
}

impl Rect {
    /// The whole `width x height` image.
    pub fn full(width: u32, height: u32) -> Self {
        Self {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }

    /// Number of pixels.
    pub fn area(&self) -> u64 {
        self.width() as u64 * self.height() as u64
    }

    /// Whether `(x, y)` is inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }

    /// Whether `other` lies entirely inside.
    pub fn contains_rect(&self, other: &Rect) -> bool {
        other.x0 >= self.x0 && other.y0 >= self.y0 && other.x1 <= self.x1 && other.y1 <= self.y1
    }

    /// The rectangle moved by `(dx, dy)`.
    pub fn offset(&self, dx: u32, dy: u32) -> Rect {
        Rect {
            x0: self.x0 + dx,
            y0: self.y0 + dy,
            x1: self.x1 + dx,
            y1: self.y1 + dy,
        }
    }
}

impl std::fmt::Display for Rect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// One tile of a film, borrowed mutably: its rectangle (film coordinates),
/// its index, and its pixels (row-major inside the tile).
pub struct FilmTile<'a> {
    /// Tile index, row-major over the tile grid.
    pub index: usize,
    /// The tile's pixels in film coordinates.
    pub rect: Rect,
    /// The pixels, row-major inside the tile.
    pub pixels: &'a mut [PixelStats],
}

/// A `width x height` grid of [`PixelStats`], stored tile-major: tiles of
/// `tile x tile` pixels (smaller at the right and bottom edges) in row-major
/// tile order, each tile's pixels row-major inside it. Coordinates are film
/// coordinates, `(0, 0)` the top-left pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    width: u32,
    height: u32,
    tile: u32,
    pixels: Vec<PixelStats>,
}

/// A film turned into an image, with the number of pixels whose mean or
/// variance does not fit `f32` (written as infinity).
#[derive(Clone, Debug, PartialEq)]
pub struct Developed {
    /// The image.
    pub image: Image,
    /// Pixels with a channel whose finite `f64` mean or variance of the mean
    /// overflowed to infinity in `f32`.
    pub overflow_pixels: u64,
}

impl Film {
    /// An empty film with [`TILE`]-pixel tiles.
    pub fn new(width: u32, height: u32) -> Self {
        Self::with_tile(width, height, TILE)
    }

    /// An empty film with `tile`-pixel tiles (`tile >= 1`).
    pub fn with_tile(width: u32, height: u32, tile: u32) -> Self {
        assert!(tile >= 1, "tile edge must be >= 1");
        Self {
            width,
            height,
            tile,
            pixels: vec![PixelStats::EMPTY; width as usize * height as usize],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Tile edge in pixels.
    pub fn tile(&self) -> u32 {
        self.tile
    }

    /// Tiles per row.
    pub fn tiles_x(&self) -> u32 {
        self.width.div_ceil(self.tile)
    }

    /// Tiles per column.
    pub fn tiles_y(&self) -> u32 {
        self.height.div_ceil(self.tile)
    }

    /// Number of tiles.
    pub fn tile_count(&self) -> usize {
        self.tiles_x() as usize * self.tiles_y() as usize
    }

    /// The rectangle of tile `i` (row-major over the tile grid).
    pub fn tile_rect(&self, i: usize) -> Rect {
        let tx = i as u32 % self.tiles_x();
        let ty = i as u32 / self.tiles_x();
        Rect {
            x0: tx * self.tile,
            y0: ty * self.tile,
            x1: ((tx + 1) * self.tile).min(self.width),
            y1: ((ty + 1) * self.tile).min(self.height),
        }
    }

    /// Index of the tile holding pixel `(x, y)`.
    pub fn tile_of(&self, x: u32, y: u32) -> usize {
        (y / self.tile * self.tiles_x() + x / self.tile) as usize
    }

    /// Storage offset of pixel `(x, y)`. Panics if out of range.
    #[inline]
    pub fn offset(&self, x: u32, y: u32) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside the film"
        );
        let t = self.tile as usize;
        let (tx, ty) = (x as usize / t, y as usize / t);
        let (w, h) = (self.width as usize, self.height as usize);
        let th = t.min(h - ty * t);
        let tw = t.min(w - tx * t);
        ty * t * w + tx * t * th + (y as usize - ty * t) * tw + (x as usize - tx * t)
    }

    /// Adds a sample to pixel `(x, y)`. Panics if out of range.
    #[inline]
    pub fn add(&mut self, x: u32, y: u32, rgb: Rgb) {
        let i = self.offset(x, y);
        self.pixels[i].add(rgb);
    }

    /// Statistics of pixel `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> &PixelStats {
        &self.pixels[self.offset(x, y)]
    }

    /// Statistics of pixel `(x, y)`, mutable.
    pub fn pixel_mut(&mut self, x: u32, y: u32) -> &mut PixelStats {
        let i = self.offset(x, y);
        &mut self.pixels[i]
    }

    /// All pixels in storage (tile-major) order.
    pub fn pixels(&self) -> &[PixelStats] {
        &self.pixels
    }

    /// All pixels in storage order, mutable (for readers of stored
    /// statistics).
    pub(crate) fn pixels_mut_raw(&mut self) -> &mut [PixelStats] {
        &mut self.pixels
    }

    /// The tiles, each owning a disjoint slice of the pixels (for rendering
    /// them in parallel).
    pub fn tiles_mut(&mut self) -> Vec<FilmTile<'_>> {
        let rects: Vec<Rect> = (0..self.tile_count()).map(|i| self.tile_rect(i)).collect();
        let mut rest: &mut [PixelStats] = &mut self.pixels;
        let mut tiles = Vec::with_capacity(rects.len());
        for (index, rect) in rects.into_iter().enumerate() {
            let (pixels, tail) = rest.split_at_mut(rect.area() as usize);
            rest = tail;
            tiles.push(FilmTile {
                index,
                rect,
                pixels,
            });
        }
        tiles
    }

    /// Merges another film of the same size pixel by pixel
    /// ([`PixelStats::merge`]); `Err` if the sizes differ.
    pub fn merge(&mut self, other: &Film) -> Result<(), String> {
        if (self.width, self.height) != (other.width, other.height) {
            return Err(format!(
                "cannot merge a {}x{} film into a {}x{} one",
                other.width, other.height, self.width, self.height
            ));
        }
        if self.tile == other.tile {
            for (a, b) in self.pixels.iter_mut().zip(&other.pixels) {
                a.merge(b);
            }
        } else {
            for y in 0..self.height {
                for x in 0..self.width {
                    let b = *other.pixel(x, y);
                    self.pixel_mut(x, y).merge(&b);
                }
            }
        }
        Ok(())
    }

    /// The image of means, variances of the mean and counts, in `f32`/`u32`.
    pub fn to_image(&self) -> Image {
        self.develop().image
    }

    /// The image (row-major `f32`), and the number of pixels whose mean or
    /// variance overflowed `f32`. Rows are developed in parallel, each
    /// straight into its place in the image: the only per-pixel memory
    /// beside the film is the image itself (32 bytes per pixel; an earlier
    /// version built the rows apart and copied them, a second image's worth
    /// at the peak of every render).
    pub fn develop(&self) -> Developed {
        let n = self.pixels.len();
        let w = (self.width as usize).max(1);
        let mut image = Image {
            width: self.width,
            height: self.height,
            mean: vec![[0.0; 3]; n],
            variance: vec![[0.0; 3]; n],
            samples: vec![0; n],
            nonfinite: vec![0; n],
        };
        let overflow_pixels = image
            .mean
            .par_chunks_mut(w)
            .zip(image.variance.par_chunks_mut(w))
            .zip(image.samples.par_chunks_mut(w))
            .zip(image.nonfinite.par_chunks_mut(w))
            .enumerate()
            .map(|(y, (((mean, variance), samples), nonfinite))| {
                let mut overflow = 0u64;
                for x in 0..mean.len() {
                    let p = self.pixel(x as u32, y as u32).develop();
                    overflow += p.overflow as u64;
                    mean[x] = p.mean;
                    variance[x] = p.variance;
                    samples[x] = p.samples;
                    nonfinite[x] = p.nonfinite;
                }
                overflow
            })
            .sum();
        Developed {
            image,
            overflow_pixels,
        }
    }
}

/// A finished image: per pixel the mean radiance, the variance of that mean,
/// the number of finite samples and the number of dropped non-finite samples.
/// All vectors are row-major from the top-left pixel and have `width * height`
/// entries ([`Image::check`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Mean linear RGB radiance per pixel.
    pub mean: Vec<[f32; 3]>,
    /// Variance of the pixel mean per channel (squared radiance units).
    pub variance: Vec<[f32; 3]>,
    /// Number of finite samples per pixel.
    pub samples: Vec<u32>,
    /// Number of dropped non-finite samples per pixel.
    pub nonfinite: Vec<u32>,
}

impl Image {
    /// An all-zero image.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            mean: vec![[0.0; 3]; n],
            variance: vec![[0.0; 3]; n],
            samples: vec![0; n],
            nonfinite: vec![0; n],
        }
    }

    /// Number of pixels, `width * height`.
    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// True if the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks that every per-pixel vector has `width * height` entries.
    pub fn check(&self) -> Result<(), String> {
        let n = self.len();
        for (name, len) in [
            ("mean", self.mean.len()),
            ("variance", self.variance.len()),
            ("samples", self.samples.len()),
            ("nonfinite", self.nonfinite.len()),
        ] {
            if len != n {
                return Err(format!(
                    "image {}x{}: {name} has {len} entries, expected {n}",
                    self.width, self.height
                ));
            }
        }
        Ok(())
    }

    /// Row-major index of pixel `(x, y)`. Panics if out of range.
    #[inline]
    pub fn index(&self, x: u32, y: u32) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside the image"
        );
        y as usize * self.width as usize + x as usize
    }

    /// Mean radiance of pixel `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [f32; 3] {
        self.mean[self.index(x, y)]
    }

    /// Variance of the mean of pixel `(x, y)`.
    pub fn pixel_variance(&self, x: u32, y: u32) -> [f32; 3] {
        self.variance[self.index(x, y)]
    }

    /// Finite sample count of pixel `(x, y)`.
    pub fn pixel_samples(&self, x: u32, y: u32) -> u32 {
        self.samples[self.index(x, y)]
    }

    /// Non-finite (dropped) sample count of pixel `(x, y)`.
    pub fn pixel_nonfinite(&self, x: u32, y: u32) -> u32 {
        self.nonfinite[self.index(x, y)]
    }

    /// Total dropped non-finite samples over the image.
    pub fn total_nonfinite(&self) -> u64 {
        self.nonfinite.iter().map(|&n| u64::from(n)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn pixel_stats_are_160_bytes() {
        assert_eq!(std::mem::size_of::<PixelStats>(), 160);
    }

    #[test]
    fn mean_and_variance_match_two_pass() {
        let xs: Vec<Vec3> = (0..1000)
            .map(|i| {
                let f = i as f32;
                Vec3::new(1e4 + (f * 0.37).sin(), f * 0.001, (f * 1.3).cos() * 5.0)
            })
            .collect();
        let mut p = PixelStats::default();
        xs.iter().for_each(|&x| p.add(x));
        let n = xs.len() as f64;
        let mean = xs.iter().map(|x| x.as_dvec3()).sum::<DVec3>() / n;
        let var = xs
            .iter()
            .map(|x| (x.as_dvec3() - mean).powf(2.0))
            .sum::<DVec3>()
            / (n - 1.0);
        assert_eq!(p.count(), 1000);
        assert!((p.mean() - mean).abs().max_element() < 1e-9);
        assert!(
            ((p.variance_of_mean() - var / n) / (var / n))
                .abs()
                .max_element()
                < 1e-9
        );
    }

    #[test]
    fn nonfinite_samples_are_dropped_and_counted() {
        let mut p = PixelStats::default();
        p.add(Vec3::ONE);
        p.add(Vec3::new(f32::NAN, 0.0, 0.0));
        p.add(Vec3::new(0.0, f32::INFINITY, 0.0));
        p.add(Vec3::splat(3.0));
        assert_eq!((p.count(), p.nonfinite()), (2, 2));
        assert_eq!(p.mean(), DVec3::splat(2.0));
        // Sample variance 2, variance of the mean 1.
        assert_eq!(p.variance_of_mean(), DVec3::splat(1.0));
    }

    #[test]
    fn fewer_than_two_samples_have_zero_variance() {
        let mut p = PixelStats::default();
        assert_eq!(p.variance_of_mean(), DVec3::ZERO);
        p.add(Vec3::splat(7.0));
        assert_eq!(p.variance_of_mean(), DVec3::ZERO);
        assert_eq!(p.mean(), DVec3::splat(7.0));
    }

    #[test]
    fn merge_equals_sequential_bit_for_bit() {
        let xs: Vec<Vec3> = (0..57)
            .map(|i| {
                Vec3::new(
                    (i * i % 13) as f32 * 0.1,
                    1e-3 * i as f32,
                    1e7 / (1 + i) as f32,
                )
            })
            .collect();
        let mut all = PixelStats::default();
        xs.iter().for_each(|&x| all.add(x));
        let (mut a, mut b) = (PixelStats::default(), PixelStats::default());
        xs[..20].iter().for_each(|&x| a.add(x));
        xs[20..].iter().for_each(|&x| b.add(x));
        b.add(Vec3::NAN);
        a.merge(&b);
        all.add(Vec3::NAN);
        assert_eq!(a, all);
        assert_eq!(a.mean_and_variance(), all.mean_and_variance());
    }

    #[test]
    fn tile_major_offsets_are_a_bijection() {
        for (w, h, t) in [(7, 5, 3), (16, 16, 16), (33, 17, 16), (1, 9, 4)] {
            let f = Film::with_tile(w, h, t);
            let mut seen = vec![false; (w * h) as usize];
            for y in 0..h {
                for x in 0..w {
                    let o = f.offset(x, y);
                    assert!(!seen[o]);
                    seen[o] = true;
                    let r = f.tile_rect(f.tile_of(x, y));
                    assert!(r.contains(x, y));
                }
            }
            let mut g = f.clone();
            let tiles = g.tiles_mut();
            assert_eq!(tiles.len(), f.tile_count());
            let total: usize = tiles.iter().map(|t| t.pixels.len()).sum();
            assert_eq!(total, (w * h) as usize);
        }
    }

    #[test]
    fn film_to_image() {
        let mut f = Film::new(3, 2);
        f.add(2, 1, Vec3::new(1.0, 2.0, 3.0));
        f.add(2, 1, Vec3::new(3.0, 2.0, 1.0));
        f.add(0, 0, Vec3::NAN);
        let im = f.to_image();
        im.check().unwrap();
        assert_eq!(im.pixel(2, 1), [2.0, 2.0, 2.0]);
        assert_eq!(im.pixel_variance(2, 1), [1.0, 0.0, 1.0]);
        assert_eq!(im.pixel_samples(2, 1), 2);
        assert_eq!(im.pixel_nonfinite(0, 0), 1);
        assert_eq!(im.total_nonfinite(), 1);
        assert_eq!(im.index(2, 1), 5);
        let mut g = Film::new(3, 2);
        assert!(g.merge(&f).is_ok());
        assert_eq!(g, f);
        assert!(g.merge(&Film::new(1, 1)).is_err());
    }

    #[test]
    fn f32_overflow_is_counted() {
        let mut f = Film::new(2, 1);
        // Variance of the mean about 1e40: finite in f64, infinite in f32.
        f.add(0, 0, Vec3::splat(1e20));
        f.add(0, 0, Vec3::ZERO);
        f.add(1, 0, Vec3::ONE);
        f.add(1, 0, Vec3::ONE);
        let d = f.develop();
        assert_eq!(d.overflow_pixels, 1);
        assert!(d.image.variance[0][0].is_infinite());
        assert_eq!(d.image.mean[0][0], 5e19);
    }
}
