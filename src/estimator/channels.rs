//! One estimator body for grey (`f32`) and chromatic (`Rgb`) weights.
//!
//! A grey medium runs the scalar instantiation (STYLE: a grey medium must not
//! pay for the chromatic machinery); a chromatic one carries one weight per
//! channel over a single walk with the max-channel majorant.

use crate::math::Rgb;

/// A weight or coefficient with one (grey) or three (RGB) channels.
pub trait Channels: Copy + std::fmt::Debug {
    /// Number of channels (1 grey, 3 RGB).
    const N: usize;
    /// Channel `i` (`i < N`).
    fn channel(self, i: usize) -> f32;
    /// All channels `v`.
    fn splat(v: f32) -> Self;
    /// Channel-wise product.
    fn mul(self, o: Self) -> Self;
    /// Channel-wise difference.
    fn sub(self, o: Self) -> Self;
    /// Product with a scalar.
    fn scale(self, s: f32) -> Self;
    /// Largest channel.
    fn max_channel(self) -> f32;
    /// Whether every channel is exactly zero.
    fn is_zero(self) -> bool;
    /// Apply `f` per channel.
    fn map(self, f: impl Fn(f32) -> f32) -> Self;
    /// As RGB (grey: all channels equal).
    fn to_rgb(self) -> Rgb;
    /// From RGB (grey: the first channel).
    fn from_rgb(c: Rgb) -> Self;
}

impl Channels for f32 {
    const N: usize = 1;
    #[inline]
    fn channel(self, _i: usize) -> f32 {
        self
    }
    #[inline]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline]
    fn scale(self, s: f32) -> Self {
        self * s
    }
    #[inline]
    fn max_channel(self) -> f32 {
        self
    }
    #[inline]
    fn is_zero(self) -> bool {
        self == 0.0
    }
    #[inline]
    fn map(self, f: impl Fn(f32) -> f32) -> Self {
        f(self)
    }
    #[inline]
    fn to_rgb(self) -> Rgb {
        Rgb::splat(self)
    }
    #[inline]
    fn from_rgb(c: Rgb) -> Self {
        c.x
    }
}

impl Channels for Rgb {
    const N: usize = 3;
    #[inline]
    fn channel(self, i: usize) -> f32 {
        self[i]
    }
    #[inline]
    fn splat(v: f32) -> Self {
        Rgb::splat(v)
    }
    #[inline]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline]
    fn scale(self, s: f32) -> Self {
        self * s
    }
    #[inline]
    fn max_channel(self) -> f32 {
        self.max_element()
    }
    #[inline]
    fn is_zero(self) -> bool {
        self == Rgb::ZERO
    }
    #[inline]
    fn map(self, f: impl Fn(f32) -> f32) -> Self {
        Rgb::new(f(self.x), f(self.y), f(self.z))
    }
    #[inline]
    fn to_rgb(self) -> Rgb {
        self
    }
    #[inline]
    fn from_rgb(c: Rgb) -> Self {
        c
    }
}
