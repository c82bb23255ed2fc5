//! Density fields of heterogeneous media, all defined on the medium's local unit
//! cube `[0, 1]^3` (density 0 outside it; the medium clips rays to the cube).
//!
//! Following Mitsuba 3's split of medium and volume data, the density is a
//! closed set of its own ([`Density`]): a voxel grid, a linear ramp, a sum of
//! Gaussian blobs, smooth value noise, or a constant. The ramp, the blobs and
//! the constant have optical depths in closed form (the blobs through `erf`);
//! the grid's optical depth is exact by Simpson's rule per interpolation cell;
//! the noise uses adaptive Simpson quadrature.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::erf::erf_diff;
use super::grid::VoxelGrid;
use crate::math::Vec3;
use glam::DVec3;

/// What the estimators and the majorant builder need from a density field.
/// Implemented by every concrete field so that the collision loops are
/// monomorphised per field (STYLE: choose the concrete type once per call).
pub trait DensityField {
    /// Density at the local point `p` (unit-cube coordinates, inside the cube). Dimensionless, >= 0.
    fn density(&self, p: Vec3) -> f32;
    /// Integral of the density along the local ray `o + t d` for `t` in
    /// `[ta, tb]` (already inside the cube), in density x (units of `t`), and the
    /// number of density lookups it took (0 for closed forms).
    fn optical_depth(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> (f64, u64);
    /// Conservative `(min, max)` of the density over the box `[lo, hi]`.
    fn bounds(&self, lo: Vec3, hi: Vec3) -> (f32, f32);
}

/// A linear ramp, clamped: `density(x) = v0 + (v1 - v0) s(x)` with
/// `s(x) = clamp(dot(x, gradient) + offset, 0, 1)` in local coordinates.
/// Built from two points ([`Ramp::between`]): `s = 0` at `start`, `s = 1` at
/// `end`, constant across planes perpendicular to `end - start` (in the space the
/// points are given in).
#[derive(Clone, Debug)]
pub struct Ramp {
    /// Gradient of `s` in local coordinates.
    pub gradient: Vec3,
    /// `s` at the local origin.
    pub offset: f32,
    /// Density where `s <= 0`, >= 0.
    pub v0: f32,
    /// Density where `s >= 1`, >= 0.
    pub v1: f32,
}

impl Ramp {
    /// The ramp from `start` (density `v0`) to `end` (`v1`), both given in
    /// medium space, for a medium whose local unit cube spans the medium-space
    /// box `[min, max]`. For local coordinates pass `min = 0`, `max = 1`.
    ///
    /// Computed in `f64` (`|end - start|^2` underflows `f32` for points closer
    /// than about 1e-19); `None` if the gradient or offset is not a finite
    /// `f32` (points so close that the ramp is steeper than `f32` holds).
    pub fn between(start: Vec3, end: Vec3, v0: f32, v1: f32, min: Vec3, max: Vec3) -> Option<Self> {
        let (start, end) = (start.as_dvec3(), end.as_dvec3());
        let (min, max) = (min.as_dvec3(), max.as_dvec3());
        let e = end - start;
        let e = e / e.length_squared();
        let gradient = ((max - min) * e).as_vec3();
        let offset = (min - start).dot(e) as f32;
        (gradient.is_finite() && offset.is_finite()).then_some(Self {
            gradient,
            offset,
            v0,
            v1,
        })
    }
}

impl Ramp {
    /// Where the local ray `o + t d` crosses the ramp's start (`s = 0`) and
    /// end (`s = 1`) planes for `t` strictly inside `[ta, tb]`, in
    /// increasing order, pushed onto `out`: the kinks of the clamped ramp
    /// along the ray (none if `v0 = v1`, where the density is constant).
    /// `s(t)` is evaluated in `f64` from the local ray as given.
    pub fn kinks(&self, o: DVec3, d: DVec3, ta: f64, tb: f64, out: &mut Vec<f64>) {
        if self.v0 == self.v1 || !(ta < tb) {
            return;
        }
        let g = self.gradient.as_dvec3();
        let alpha = o.dot(g) + self.offset as f64;
        let beta = d.dot(g);
        if beta == 0.0 || !beta.is_finite() {
            return;
        }
        let (a, b) = ((0.0 - alpha) / beta, (1.0 - alpha) / beta);
        for t in if a < b { [a, b] } else { [b, a] } {
            if t > ta && t < tb {
                out.push(t);
            }
        }
    }
}

/// Antiderivative of clamp(s, 0, 1).
fn clamp_antiderivative(s: f64) -> f64 {
    if s <= 0.0 {
        0.0
    } else if s < 1.0 {
        0.5 * s * s
    } else {
        s - 0.5
    }
}

impl DensityField for Ramp {
    #[inline]
    fn density(&self, p: Vec3) -> f32 {
        let s = (p.dot(self.gradient) + self.offset).clamp(0.0, 1.0);
        self.v0 + (self.v1 - self.v0) * s
    }

    /// Closed form: `s(t)` is linear, so the integral of the clamped ramp is the
    /// difference of the clamp's piecewise-quadratic antiderivative.
    fn optical_depth(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> (f64, u64) {
        if !(ta < tb) {
            return (0.0, 0);
        }
        let g = self.gradient.as_dvec3();
        let alpha = o.as_dvec3().dot(g) + self.offset as f64;
        let beta = d.as_dvec3().dot(g);
        let (ta, tb) = (ta as f64, tb as f64);
        let len = tb - ta;
        let int_s = if (beta * len).abs() < 1e-9 {
            (alpha + beta * 0.5 * (ta + tb)).clamp(0.0, 1.0) * len
        } else {
            (clamp_antiderivative(alpha + beta * tb) - clamp_antiderivative(alpha + beta * ta))
                / beta
        };
        (
            self.v0 as f64 * len + (self.v1 as f64 - self.v0 as f64) * int_s,
            0,
        )
    }

    /// Exact: the ramp is monotone along its gradient, so extremes are at corners.
    fn bounds(&self, lo: Vec3, hi: Vec3) -> (f32, f32) {
        let (mn, mx) = corner_bounds(lo, hi, |p| self.density(p));
        (mn * (1.0 - 1e-6), mx * (1.0 + 1e-6))
    }
}

fn corner_bounds(lo: Vec3, hi: Vec3, f: impl Fn(Vec3) -> f32) -> (f32, f32) {
    let mut mn = f32::INFINITY;
    let mut mx = 0.0f32;
    for c in 0..8 {
        let p = Vec3::new(
            if c & 1 == 0 { lo.x } else { hi.x },
            if c & 2 == 0 { lo.y } else { hi.y },
            if c & 4 == 0 { lo.z } else { hi.z },
        );
        let v = f(p);
        mn = mn.min(v);
        mx = mx.max(v);
    }
    (mn, mx)
}

/// One Gaussian, `amplitude * exp(-|(x - center) * inv_sigma|^2 / 2)` in local
/// coordinates (`inv_sigma` per axis, so that a blob that is round in medium
/// space stays round when the box is not a cube).
#[derive(Clone, Copy, Debug)]
pub struct Blob {
    /// Centre (local coordinates).
    pub center: Vec3,
    /// Inverse standard deviation per local axis, > 0.
    pub inv_sigma: Vec3,
    /// Peak density, >= 0.
    pub amplitude: f32,
}

impl Blob {
    /// A blob of centre `center` and standard deviation `radius` given in
    /// medium space, for a local unit cube spanning the medium-space box
    /// `[min, max]` (pass `0` and `1` for local coordinates).
    pub fn new(center: Vec3, radius: f32, amplitude: f32, min: Vec3, max: Vec3) -> Self {
        Self {
            center: (center - min) / (max - min),
            inv_sigma: (max - min) / radius,
            amplitude,
        }
    }
}

/// A sum of Gaussian blobs.
#[derive(Clone, Debug)]
pub struct Blobs {
    /// The blobs (a handful; cost per lookup is linear in their number).
    pub blobs: Vec<Blob>,
}

impl DensityField for Blobs {
    #[inline]
    fn density(&self, p: Vec3) -> f32 {
        self.blobs
            .iter()
            .map(|b| b.amplitude * (-0.5 * ((p - b.center) * b.inv_sigma).length_squared()).exp())
            .sum()
    }

    /// Closed form: along a line each Gaussian is a 1D Gaussian in `t`. With
    /// `o' = (o - c) w`, `d' = d w` (`w = inv_sigma`), `A = |d'|^2`,
    /// `t0 = -o'.d' / A`, `h^2 = |o' + t0 d'|^2`:
    /// `a exp(-h^2 / 2) sqrt(pi / (2A)) (erf(sqrt(A/2)(t_b - t0)) - erf(sqrt(A/2)(t_a - t0)))`.
    fn optical_depth(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> (f64, u64) {
        if !(ta < tb) {
            return (0.0, 0);
        }
        let mut tau = 0.0;
        for b in &self.blobs {
            let w = b.inv_sigma.as_dvec3();
            let op = (o.as_dvec3() - b.center.as_dvec3()) * w;
            let dp = d.as_dvec3() * w;
            let a2 = dp.length_squared();
            if a2 == 0.0 {
                continue;
            }
            let t0 = -op.dot(dp) / a2;
            let h2 = (op + dp * t0).length_squared();
            let k = (0.5 * a2).sqrt();
            tau += b.amplitude as f64
                * (-0.5 * h2).exp()
                * (std::f64::consts::PI / (2.0 * a2)).sqrt()
                * erf_diff(k * (ta as f64 - t0), k * (tb as f64 - t0));
        }
        (tau, 0)
    }

    /// The max over a box of a sum is at most the sum of each Gaussian's max
    /// over the box (at the point of the box nearest its centre in the blob's
    /// diagonal metric: per-axis clamping); likewise the min is at least the
    /// sum of the values at the farthest corners.
    fn bounds(&self, lo: Vec3, hi: Vec3) -> (f32, f32) {
        let mut mn = 0.0f32;
        let mut mx = 0.0f32;
        for b in &self.blobs {
            let near = (b.center.clamp(lo, hi) - b.center) * b.inv_sigma;
            let far = (lo - b.center).abs().max((hi - b.center).abs()) * b.inv_sigma;
            mx += b.amplitude * (-0.5 * near.length_squared()).exp();
            mn += b.amplitude * (-0.5 * far.length_squared()).exp();
        }
        // exp in f32 is within a few ulps; a relative 1e-5 covers it.
        (mn * (1.0 - 1e-5), mx * (1.0 + 1e-5))
    }
}

/// Smooth value noise: `max(0, base + amplitude * N(q))` at lattice coordinates
/// `q = x * scale + offset` of the local point `x` (so that `frequency` lattice
/// cells span one medium-space unit, see [`Noise::new`]), with
/// `N(q) = sum_o 0.5^o V(2^o q) / sum_o 0.5^o` in [-1, 1], where `V` is
/// quintic-interpolated lattice noise of hashed values in [-1, 1] (Perlin 2002's
/// fade curve `6t^5 - 15t^4 + 10t^3`). Interpolation weights are convex, so `V`
/// never leaves the range of its lattice values: the majorant uses that bound.
#[derive(Clone, Debug)]
pub struct Noise {
    /// Mean density, >= 0.
    pub base: f32,
    /// Amplitude of the variation, >= 0 (density in [base - amplitude, base + amplitude], clamped at 0).
    pub amplitude: f32,
    /// Local-to-lattice scale per axis (first octave).
    pub scale: Vec3,
    /// Local-to-lattice offset (first octave).
    pub offset: Vec3,
    /// Number of octaves, 1..=8.
    pub octaves: u32,
    /// Hash seed.
    pub seed: u32,
}

impl Noise {
    /// Noise with `frequency` (> 0) lattice cells per medium-space unit, for a
    /// local unit cube spanning the medium-space box `[min, max]`.
    pub fn new(
        base: f32,
        amplitude: f32,
        frequency: f32,
        octaves: u32,
        seed: u32,
        min: Vec3,
        max: Vec3,
    ) -> Self {
        Self {
            base,
            amplitude,
            scale: (max - min) * frequency,
            offset: min * frequency,
            octaves: octaves.clamp(1, 8),
            seed,
        }
    }

    #[inline]
    fn lattice(&self, i: i32, j: i32, k: i32, octave: u32) -> f32 {
        let mut h = (i as u32).wrapping_mul(0x8da6_b343)
            ^ (j as u32).wrapping_mul(0xd816_3841)
            ^ (k as u32).wrapping_mul(0xcb1a_b31f)
            ^ self.seed.wrapping_mul(0x9e37_79b9)
            ^ octave.wrapping_mul(0x85eb_ca6b);
        h ^= h >> 16;
        h = h.wrapping_mul(0x7feb_352d);
        h ^= h >> 15;
        h = h.wrapping_mul(0x846c_a68b);
        h ^= h >> 16;
        (h >> 8) as f32 * (2.0 / 16_777_215.0) - 1.0
    }

    #[inline]
    fn value_noise(&self, p: Vec3, octave: u32) -> f32 {
        let f = p.floor();
        let t = p - f;
        let w = t * t * t * (t * (t * 6.0 - Vec3::splat(15.0)) + Vec3::splat(10.0));
        let (i, j, k) = (f.x as i32, f.y as i32, f.z as i32);
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let l = |di, dj, dk| self.lattice(i + di, j + dj, k + dk, octave);
        let x00 = lerp(l(0, 0, 0), l(1, 0, 0), w.x);
        let x10 = lerp(l(0, 1, 0), l(1, 1, 0), w.x);
        let x01 = lerp(l(0, 0, 1), l(1, 0, 1), w.x);
        let x11 = lerp(l(0, 1, 1), l(1, 1, 1), w.x);
        lerp(lerp(x00, x10, w.y), lerp(x01, x11, w.y), w.z)
    }

    fn norm(&self) -> f32 {
        (0..self.octaves).map(|o| 0.5f32.powi(o as i32)).sum()
    }

    fn raw(&self, p: Vec3) -> f32 {
        let q = p * self.scale + self.offset;
        let mut sum = 0.0;
        let mut f = 1.0;
        let mut amp = 1.0;
        for o in 0..self.octaves {
            sum += amp * self.value_noise(q * f, o);
            f *= 2.0;
            amp *= 0.5;
        }
        sum / self.norm()
    }
}

impl DensityField for Noise {
    #[inline]
    fn density(&self, p: Vec3) -> f32 {
        (self.base + self.amplitude * self.raw(p)).max(0.0)
    }

    /// Adaptive Simpson quadrature (Kuncir 1962) in `f64`, tolerance 1e-7 of the
    /// segment's majorant optical depth, depth at most 24.
    fn optical_depth(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> (f64, u64) {
        if !(ta < tb) {
            return (0.0, 0);
        }
        let f = |t: f64| self.density(o + d * t as f32) as f64;
        let (a, b) = (ta as f64, tb as f64);
        let tol = 1e-7 * ((self.base + self.amplitude) as f64 * (b - a)).max(1e-12);
        let mut lookups = 3u64;
        let fa = f(a);
        let fm = f(0.5 * (a + b));
        let fb = f(b);
        let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
        let tau = adaptive_simpson(&f, a, b, fa, fm, fb, whole, tol, 24, &mut lookups);
        (tau, lookups)
    }

    /// Per octave, the max (min) of the lattice values whose cells touch the box;
    /// octaves with more than 8 lattice cells per box axis use the bound +-1.
    fn bounds(&self, lo: Vec3, hi: Vec3) -> (f32, f32) {
        let mut smax = 0.0;
        let mut smin = 0.0;
        // The local box in lattice coordinates (scale > 0 per axis).
        let (qlo, qhi) = (lo * self.scale + self.offset, hi * self.scale + self.offset);
        let mut scale = 1.0;
        let mut amp = 1.0;
        for o in 0..self.octaves {
            let a = (qlo * scale).floor();
            let b = (qhi * scale).floor() + Vec3::ONE;
            let (mut mn, mut mx) = (-1.0f32, 1.0f32);
            if (b - a).max_element() <= 9.0 {
                mn = f32::INFINITY;
                mx = f32::NEG_INFINITY;
                for k in a.z as i32..=b.z as i32 {
                    for j in a.y as i32..=b.y as i32 {
                        for i in a.x as i32..=b.x as i32 {
                            let v = self.lattice(i, j, k, o);
                            mn = mn.min(v);
                            mx = mx.max(v);
                        }
                    }
                }
            }
            smax += amp * mx;
            smin += amp * mn;
            scale *= 2.0;
            amp *= 0.5;
        }
        let n = self.norm();
        let hi_v = (self.base + self.amplitude * smax / n).max(0.0);
        let lo_v = (self.base + self.amplitude * smin / n).max(0.0);
        (
            lo_v * (1.0 - 1e-5),
            hi_v * (1.0 + 1e-5) + 1e-7 * self.amplitude,
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn adaptive_simpson(
    f: &impl Fn(f64) -> f64,
    a: f64,
    b: f64,
    fa: f64,
    fm: f64,
    fb: f64,
    whole: f64,
    tol: f64,
    depth: u32,
    lookups: &mut u64,
) -> f64 {
    let m = 0.5 * (a + b);
    let lm = 0.5 * (a + m);
    let rm = 0.5 * (m + b);
    let flm = f(lm);
    let frm = f(rm);
    *lookups += 2;
    let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
    let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
    let diff = left + right - whole;
    if depth == 0 || diff.abs() <= 15.0 * tol {
        left + right + diff / 15.0
    } else {
        adaptive_simpson(f, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1, lookups)
            + adaptive_simpson(f, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1, lookups)
    }
}

/// A constant density inside the unit cube.
#[derive(Clone, Copy, Debug)]
pub struct ConstantDensity(pub f32);

impl DensityField for ConstantDensity {
    #[inline]
    fn density(&self, _p: Vec3) -> f32 {
        self.0
    }
    fn optical_depth(&self, _o: Vec3, _d: Vec3, ta: f32, tb: f32) -> (f64, u64) {
        if !(ta < tb) {
            return (0.0, 0);
        }
        (self.0 as f64 * (tb as f64 - ta as f64), 0)
    }
    fn bounds(&self, _lo: Vec3, _hi: Vec3) -> (f32, f32) {
        (self.0, self.0)
    }
}

/// The closed set of density fields.
#[derive(Clone, Debug)]
pub enum Density {
    /// Trilinear voxel grid (e.g. read from a Mitsuba 3 `.vol` file).
    Grid(VoxelGrid),
    /// Linear ramp.
    Ramp(Ramp),
    /// Sum of Gaussian blobs.
    Blobs(Blobs),
    /// Smooth value noise.
    Noise(Noise),
    /// Constant.
    Constant(ConstantDensity),
}

/// Run `$body` with `$d` bound to the concrete field inside `$density`: the
/// dispatch happens once, and `$body` is monomorphised per field.
#[macro_export]
#[doc(hidden)]
macro_rules! with_density {
    ($density:expr, $d:ident => $body:expr) => {
        match $density {
            $crate::medium::density::Density::Grid($d) => $body,
            $crate::medium::density::Density::Ramp($d) => $body,
            $crate::medium::density::Density::Blobs($d) => $body,
            $crate::medium::density::Density::Noise($d) => $body,
            $crate::medium::density::Density::Constant($d) => $body,
        }
    };
}

impl Density {
    /// Density at a local point (0 outside the unit cube).
    pub fn density(&self, p: Vec3) -> f32 {
        if !(p.cmpge(Vec3::ZERO).all() && p.cmple(Vec3::ONE).all()) {
            return 0.0;
        }
        with_density!(self, d => d.density(p))
    }

    /// Local optical depth (see [`DensityField::optical_depth`]).
    pub fn optical_depth(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> (f64, u64) {
        with_density!(self, f => f.optical_depth(o, d, ta, tb))
    }

    /// Conservative bounds over a local box.
    pub fn bounds(&self, lo: Vec3, hi: Vec3) -> (f32, f32) {
        with_density!(self, d => d.bounds(lo, hi))
    }

    /// Where the density along the local ray `o + t d` (`t` in `(ta, tb)`,
    /// inside the cube) has a kink, in increasing order, pushed onto `out`:
    /// a grid's planes through sample centres ([`VoxelGrid::kinks`]), a
    /// ramp's start and end planes ([`Ramp::kinks`]); none for the smooth
    /// fields (blobs, noise, constant). `o64`, `d64`: the same ray in `f64`.
    /// (Noise clamped at 0 has kinks where it crosses 0; they are not
    /// found.)
    pub fn kinks(
        &self,
        (o, d): (Vec3, Vec3),
        (o64, d64): (DVec3, DVec3),
        ta: f32,
        tb: f32,
        out: &mut Vec<f64>,
    ) {
        match self {
            Density::Grid(g) => g.kinks(o, d, ta, tb, out),
            Density::Ramp(r) => r.kinks(o64, d64, ta as f64, tb as f64, out),
            Density::Blobs(_) | Density::Noise(_) | Density::Constant(_) => {}
        }
    }

    /// The most kinks [`Density::kinks`] can find along one line.
    pub fn max_kinks(&self) -> u64 {
        match self {
            Density::Grid(g) => g.max_kinks(),
            Density::Ramp(_) => 2,
            Density::Blobs(_) | Density::Noise(_) | Density::Constant(_) => 0,
        }
    }

    /// Short name for reports: "grid", "ramp", "blobs", "noise", "constant".
    pub fn kind_name(&self) -> &'static str {
        match self {
            Density::Grid(_) => "grid",
            Density::Ramp(_) => "ramp",
            Density::Blobs(_) => "blobs",
            Density::Noise(_) => "noise",
            Density::Constant(_) => "constant",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fine_integral(f: &impl DensityField, o: Vec3, d: Vec3, ta: f32, tb: f32) -> f64 {
        let n = 100_000;
        let h = (tb - ta) as f64 / n as f64;
        (0..n)
            .map(|i| f.density(o + d * (ta as f64 + (i as f64 + 0.5) * h) as f32) as f64 * h)
            .sum()
    }

    #[test]
    fn closed_forms_match_quadrature() {
        // A medium-space box that is not a cube, so the local metric is anisotropic.
        let (min, max) = (Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 0.5, 3.0));
        let ramp = Ramp::between(
            Vec3::new(-0.6, 0.0, 2.0),
            Vec3::new(0.6, 0.15, 2.0),
            0.5,
            3.0,
            min,
            max,
        )
        .unwrap();
        let blobs = Blobs {
            blobs: vec![
                Blob::new(Vec3::new(0.0, 0.25, 2.5), 0.1, 4.0, min, max),
                Blob::new(Vec3::new(-0.6, 0.35, 2.4), 0.05, 10.0, min, max),
            ],
        };
        let noise = Noise::new(1.0, 0.8, 4.0, 3, 7, min, max);
        let o = Vec3::new(0.0, 0.45, 0.52);
        // non-unit local direction, as under a scaling transform
        let d = Vec3::new(1.7, 0.2, -0.1);
        let (ta, tb) = crate::medium::dda::clip_unit_cube(o, d, 0.0, 10.0).unwrap();
        for (name, got, want) in [
            (
                "ramp",
                ramp.optical_depth(o, d, ta, tb).0,
                fine_integral(&ramp, o, d, ta, tb),
            ),
            (
                "blobs",
                blobs.optical_depth(o, d, ta, tb).0,
                fine_integral(&blobs, o, d, ta, tb),
            ),
            (
                "noise",
                noise.optical_depth(o, d, ta, tb).0,
                fine_integral(&noise, o, d, ta, tb),
            ),
        ] {
            assert!(
                (got - want).abs() < 1e-5 * want.max(1e-3),
                "{name}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn procedural_bounds_hold() {
        let fields: Vec<Density> = vec![
            Density::Ramp(
                Ramp::between(Vec3::ZERO, Vec3::ONE, 2.0, 0.0, Vec3::ZERO, Vec3::ONE).unwrap(),
            ),
            Density::Blobs(Blobs {
                blobs: vec![Blob::new(
                    Vec3::new(0.3, 0.6, 0.5),
                    0.08,
                    5.0,
                    Vec3::ZERO,
                    Vec3::new(1.0, 2.0, 1.0),
                )],
            }),
            Density::Noise(Noise::new(
                0.5,
                0.5,
                3.0,
                4,
                1,
                Vec3::splat(-1.0),
                Vec3::ONE,
            )),
        ];
        let mut s = crate::sampling::Sampler::from_seed(11);
        for f in &fields {
            for _ in 0..3000 {
                let c = Vec3::new(s.next_f32(), s.next_f32(), s.next_f32()) * 0.9;
                let (lo, hi) = (c, c + Vec3::splat(0.1));
                let (mn, mx) = f.bounds(lo, hi);
                let p = lo + (hi - lo) * Vec3::new(s.next_f32(), s.next_f32(), s.next_f32());
                let v = f.density(p);
                assert!(
                    v <= mx && v >= mn,
                    "{}: {v} not in [{mn}, {mx}]",
                    f.kind_name()
                );
            }
        }
    }
}
