//! The running weight of the ratio-type trackers (ratio and residual ratio
//! tracking): a product of per-collision factors `1 - k_c x` (and, for
//! residual tracking, control transmittances `exp(-k_c depth)`), carried in
//! `f64` per channel so that it neither overflows nor sticks at an `f32`
//! subnormal (`2^-149 * 0.98` rounds back to `2^-149`, so an `f32` product of
//! factors below 1 can stay non-zero forever and the walk never stops early).
//!
//! **Russian roulette.** When the largest channel falls below
//! [`ROULETTE_BELOW`] (2^-126, the smallest normal `f32`), the walk survives
//! with probability `q = max_c |w_c| / ROULETTE_BELOW` and is divided by `q`
//! (unbiased). `q` is rounded up to the 2^-53 grid of the uniform number it is
//! compared with, so it is the exact survival probability. The added variance
//! is at most `ROULETTE_BELOW` times the estimate's mean, negligible against
//! `T^2` for any `T` that is a normal `f32`; the gain is a cost that no longer
//! grows with the optical depth: a tracker that plays the roulette before
//! each density lookup, with rate `sigma` and a weight whose mean at `t` is
//! `T(ta, t)` (factors >= 0, i.e. bounds that hold), makes in expectation at
//! most `int sigma(t) min(1, T(ta, t) / ROULETTE_BELOW) dt` lookups, about
//! `(sigma / sigma_t) (ln(2^126) + 1) = 88.3 sigma / sigma_t` in a uniform
//! medium however deep. (A walk alive at a lookup has weight >=
//! `ROULETTE_BELOW`, and the roulette keeps the weight's mean.)
//!
//! A weight that would exceed 2^1000 (only possible when the majorant bounds
//! are violated, which the trackers count) saturates there; the result
//! saturates at `+-f32::MAX`. Never NaN, never infinite.

use super::channels::Channels;
use crate::math::Rgb;
use crate::sampling::Sampler;

/// Russian roulette threshold of the running weight (the smallest normal `f32`, 2^-126).
pub const ROULETTE_BELOW: f64 = f32::MIN_POSITIVE as f64;

/// Saturation of the running weight, 2^1000.
const SATURATE: f64 = 1.0715086071862673e301;

/// 2^53: the uniform `f64` of [`Sampler::next_f64`] is a multiple of 2^-53.
const GRID: f64 = 9_007_199_254_740_992.0;

/// A per-channel `f64` product, started at 1. `C` fixes the channel count.
#[derive(Clone, Copy, Debug)]
pub struct RunningWeight<C: Channels> {
    k: [f64; 3],
    w: [f64; 3],
    _c: std::marker::PhantomData<C>,
}

impl<C: Channels> RunningWeight<C> {
    /// Weight 1; `k` is the per-channel coefficient the factors scale with
    /// (extinction per unit density).
    #[inline]
    pub fn new(k: C) -> Self {
        let mut kk = [0.0f64; 3];
        for (i, ki) in kk.iter_mut().enumerate().take(C::N) {
            *ki = k.channel(i) as f64;
        }
        Self {
            k: kk,
            w: [1.0; 3],
            _c: std::marker::PhantomData,
        }
    }

    /// Multiply channel `c` by `exp(-k_c depth)` (`depth` >= 0, density x distance).
    #[inline]
    pub fn attenuate(&mut self, depth: f64) {
        for i in 0..C::N {
            // `e < 0` also skips NaN (`0 * inf` for a zero coefficient).
            let e = -self.k[i] * depth;
            if e < 0.0 {
                self.w[i] *= e.exp();
            }
        }
    }

    /// Multiply channel `c` by `1 - k_c x`. Returns whether every channel is now exactly 0.
    #[inline]
    pub fn apply(&mut self, x: f64) -> bool {
        let mut zero = true;
        for i in 0..C::N {
            self.w[i] = (self.w[i] * (1.0 - self.k[i] * x)).clamp(-SATURATE, SATURATE);
            zero &= self.w[i] == 0.0;
        }
        zero
    }

    /// Largest `|w_c|`.
    #[inline]
    pub fn max_abs(&self) -> f64 {
        let mut m = 0.0f64;
        for wi in self.w.iter().take(C::N) {
            m = m.max(wi.abs());
        }
        m
    }

    /// Russian roulette below [`ROULETTE_BELOW`]. Returns `false` when the
    /// walk ends here with estimate 0 (the weight is exactly 0, or the
    /// roulette killed it); a survivor is divided by its survival probability.
    /// Draws one uniform number only when the weight is below the threshold.
    #[inline]
    pub fn survives(&mut self, sampler: &mut Sampler) -> bool {
        let m = self.max_abs();
        if m == 0.0 {
            return false;
        }
        if m < ROULETTE_BELOW {
            let q = (m / ROULETTE_BELOW * GRID).ceil() / GRID;
            #[allow(
                clippy::neg_cmp_op_on_partial_ord,
                reason = "the comparison is NaN-safe"
            )]
            if !(sampler.next_f64() < q) {
                return false;
            }
            for wi in self.w.iter_mut().take(C::N) {
                *wi /= q;
            }
        }
        true
    }

    /// The weight as `C`, each channel saturating at `+-f32::MAX`.
    #[inline]
    pub fn value(&self) -> C {
        let narrow = |x: f64| x.clamp(-(f32::MAX as f64), f32::MAX as f64) as f32;
        if C::N == 1 {
            C::splat(narrow(self.w[0]))
        } else {
            C::from_rgb(Rgb::new(
                narrow(self.w[0]),
                narrow(self.w[1]),
                narrow(self.w[2]),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roulette_is_exact_and_keeps_the_mean() {
        // A weight of 0.3 * threshold survives with probability 0.3 exactly
        // (0.3 * 2^53 is not an integer: rounded up) and comes back as 0.3 / q.
        let mut s = Sampler::from_seed(3);
        let n = 200_000;
        let (mut sum, mut alive) = (0.0f64, 0u64);
        for _ in 0..n {
            let mut w = RunningWeight::<f32>::new(1.0);
            w.w[0] = 0.3 * ROULETTE_BELOW;
            if w.survives(&mut s) {
                alive += 1;
                sum += w.w[0];
            }
        }
        let p = alive as f64 / n as f64;
        let se = (0.3f64 * 0.7 / n as f64).sqrt();
        assert!((p - 0.3).abs() < 4.0 * se, "{p}");
        let mean = sum / n as f64 / ROULETTE_BELOW;
        assert!((mean - 0.3).abs() < 4.0 * se, "{mean}");
        // At or above the threshold: no random number, no change.
        let mut w = RunningWeight::<Rgb>::new(Rgb::ONE);
        let before = s.clone().next_f64();
        assert!(w.survives(&mut s) && w.w == [1.0; 3]);
        assert_eq!(s.next_f64(), before);
    }

    #[test]
    fn saturates_instead_of_overflowing_and_never_nan() {
        let mut w = RunningWeight::<f32>::new(1.0);
        for _ in 0..2000 {
            w.apply(-1e10);
        }
        assert_eq!(w.value(), f32::MAX);
        w.attenuate(f64::INFINITY);
        assert_eq!(w.value(), 0.0);
        let mut w = RunningWeight::<Rgb>::new(Rgb::new(0.5, 1.0, 2.0));
        assert!(!w.apply(0.5));
        assert_eq!(w.value(), Rgb::new(0.75, 0.5, 0.0));
        assert!(!w.apply(1.0));
        assert_eq!(w.value(), Rgb::new(0.375, 0.0, 0.0));
        w.attenuate(f64::INFINITY);
        assert!(w.apply(0.0));
        let mut grey_zero_k = RunningWeight::<f32>::new(0.0);
        grey_zero_k.attenuate(f64::INFINITY);
        assert_eq!(grey_zero_k.value(), 1.0);
    }
}

/// The control transmittance of residual ratio tracking, folded into a
/// [`RunningWeight`] lazily as the walk passes it (Novak et al. 2014's
/// `T = T_c T_r`, with `T_c` applied piecewise instead of once at the end).
///
/// Control depth (density x distance) accumulates from event to event; it is
/// folded once it reaches `1 / k_max` (one nat in the largest channel), and
/// whenever the unfolded weight (an upper bound of the folded one) is below
/// [`ROULETTE_BELOW`]. So a walk costs about one `exp` per unit of control
/// optical depth, never overflows while the control underflows (no `inf *
/// 0`), stops once the folded estimate is negligible, and a walk alive at a
/// lookup has a folded weight >= `ROULETTE_BELOW / e`.
#[derive(Clone, Copy, Debug)]
pub struct LazyControl {
    pending: f64,
    t_last: f32,
    fold_at: f64,
}

impl LazyControl {
    /// A walk starting at distance `ta`, `k_max` the largest channel's
    /// extinction per unit density.
    #[inline]
    pub fn new(ta: f32, k_max: f32) -> Self {
        Self {
            pending: 0.0,
            t_last: ta,
            fold_at: 1.0 / k_max as f64,
        }
    }

    /// The walk has reached distance `t` through a stretch of control
    /// density `control` (constant since the last event). Folds when due and
    /// plays the roulette of [`RunningWeight::survives`] then; `false` when
    /// the walk ends here with estimate 0.
    #[inline]
    pub fn advance<C: Channels>(
        &mut self,
        w: &mut RunningWeight<C>,
        control: f32,
        t: f32,
        sampler: &mut Sampler,
    ) -> bool {
        self.pending += control as f64 * (t as f64 - self.t_last as f64);
        self.t_last = t;
        if self.pending >= self.fold_at || w.max_abs() < ROULETTE_BELOW {
            w.attenuate(self.pending);
            self.pending = 0.0;
            if !w.survives(sampler) {
                return false;
            }
        }
        true
    }

    /// Folds what is left at the end of the walk.
    #[inline]
    pub fn finish<C: Channels>(self, w: &mut RunningWeight<C>) {
        w.attenuate(self.pending);
    }
}
