//! A reproducible sum of `f32` samples: the result is the same bits for any
//! order of the samples and any grouping of partial sums, so that a render
//! cut into passes, tiles, sample ranges or resumed runs gives the image of
//! one uninterrupted render bit for bit.
//!
//! Floating-point addition is not associative, so no merge of `f64` partial
//! sums (Welford, Chan et al., Kahan) is order-invariant. The idea used here
//! is the binned sum of Demmel and Nguyen (2015, "Parallel reproducible
//! summation", IEEE Trans. Computers 64(7)) and Ahrens, Demmel and Nguyen
//! (2020, "Algorithms for efficient reproducible floating point summation",
//! ACM TOMS 46(3)): cut the exponent range into fixed bins, sum each bin
//! exactly, and keep only the highest bins. This is an integer version of it,
//! written for this project.
//!
//! ## Samples as integers
//!
//! A finite `f32` is `x = +-m * 2^(L - 149)` with an integer `m < 2^24` and
//! `L = max(biased_exponent, 1) - 1` in `[0, 253]` (subnormals included:
//! their biased exponent is 0 and `m` is the bare mantissa). In units of
//! `2^-149` it is the integer `X = m << L`, whose bits lie in `[L, L + 24)`.
//! Its square is exact too: `x^2 = m^2 << 2L` in units of `2^-298`, with
//! `m^2 < 2^48`.
//!
//! The bit line is cut into bins of [`BIN_BITS`] = 32 bits; bin `j` holds
//! bits `[32 j, 32 j + 32)`. A sample contributes the signed slices
//! `s_j = +-((X >> 32 j) mod 2^32)`, `|s_j| < 2^32`, to at most two bins (a
//! sample, 24 bits wide, crosses at most one bin edge; bin indices 0 to 8) and
//! a square to at most three (48 bits; bin indices 0 to 17).
//!
//! ## The window
//!
//! A [`BinnedSum`] keeps the [`WINDOW`] = 3 highest bins `[top - 2, top]` as
//! `i64`, where `top` is the highest bin in which any sample so far had a
//! non-zero slice (or the sum is empty). Adding a sample whose own highest
//! non-zero bin `h` is above `top` moves the window up to `h`: bins that fall
//! below it are dropped. Slices below the window are dropped; the others are
//! added to their bin with an integer addition, and no carry ever moves
//! between bins. Merging two sums aligns both to the larger `top` (dropping
//! what falls below) and adds bin by bin.
//!
//! **Claim.** For any multiset of samples, added one by one in any order and
//! merged in any grouping, the result has `top` = the highest bin with a
//! non-zero slice of any sample, and each of the three window bins holds the
//! exact integer sum `T_j = sum over samples of s_j` of all samples' slices in
//! that bin. The result is therefore a function of the multiset alone.
//!
//! **Proof** (induction over the operations; the invariant holds for the
//! empty sum, whose bins are zero). *Add*, sample highest bin `h`: if
//! `h <= top`, the window does not move; the sample's slices inside it are
//! added exactly, and those below it belong to bins under the window, which
//! can never re-enter it because `top` only grows. If `h > top`, the new
//! window `[h - 2, h]` keeps the exact sums of old window bins that are still
//! in it; the bins above the old `top` had `T_j = 0` so far (no earlier sample
//! had a non-zero slice there), so starting them at 0 is exact; then the
//! sample is added as before. *Merge*: let `t = max(top_a, top_b)`. Every bin
//! `j` of the window `[t - 2, t]` is either inside a part's window (exact
//! partial sum) or above that part's `top` (partial sum 0): it cannot be below
//! a part's window, since that window's bottom `top_x - 2 <= t - 2`. So the
//! bin-wise sum is exact. `top` of the result is the larger of two maxima,
//! the maximum over the union. QED.
//!
//! **No overflow.** Each sample adds less than `2^32` in magnitude to a bin,
//! so a sum of at most [`MAX_SAMPLES`] = `2^30` samples keeps `|bin| < 2^62`,
//! and the window as one integer, `b2 * 2^64 + b1 * 2^32 + b0`, stays below
//! `2^127` in magnitude: it fits an `i128`.
//!
//! ## Precision
//!
//! What the window drops is, per sample, the part of `|X|` below bit
//! `32 (top - 2)`, truncated toward zero. The largest sample has a non-zero
//! slice in bin `top`, so `max |X| >= 2^(32 top)`: each sample loses less
//! than `2^-64 max|x|`, and the mean of `n` samples is off by less than
//! `2^-64 max|x|` from the exact mean (for non-negative samples, where
//! `mean >= max|x| / n`, a relative error below `n 2^-64 <= 2^-34`). Samples
//! within `2^64` of the largest one are not truncated at all. The single
//! rounding of the finished sum to `f64` (at most half an ulp, `2^-53`
//! relative) and the correctly rounded division by `n` dominate in practice.
//! Squares are truncated the same way, below `2^-64 max x^2`.
//!
//! ## Mean and variance
//!
//! [`mean_and_variance_of_mean`] turns the sum `S1`, the sum of squares `S2`
//! and the count `n` into `S1 / n` and `(S2 - S1^2 / n) / (n (n - 1))`.
//! The difference is computed in double-double arithmetic (about 104 bits), so
//! that the cancellation of two nearly equal numbers does not lose the
//! variance; a difference not larger than its own error bound (rounding plus
//! the truncation above) counts as 0, and a negative one is clamped to 0.
//! Both are pure functions of the bins and the count, so they are
//! reproducible too.

/// Bits per bin.
pub const BIN_BITS: u32 = 32;

/// Number of bins kept (the window).
pub const WINDOW: usize = 3;

/// Largest number of samples one sum may take: `2^30` (see the module docs,
/// "No overflow").
pub const MAX_SAMPLES: u64 = 1 << 30;

/// Units of the integer sum of samples: `2^-149` (the smallest subnormal).
const SUM_UNIT_EXP: i32 = -149;

/// Units of the integer sum of squares: `2^-298`.
const SQUARE_UNIT_EXP: i32 = -298;

/// `top` of an empty sum.
const EMPTY: u8 = u8::MAX;

const SLICE_MASK: u128 = (1 << BIN_BITS) - 1;

/// Which quantity a sum holds: fixes its units.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Sum of the samples (units `2^-149`).
    Sum,
    /// Sum of the squares of the samples (units `2^-298`).
    SumOfSquares,
}

impl Quantity {
    /// Exponent of the unit of the integer sum.
    fn unit_exp(self) -> i32 {
        match self {
            Quantity::Sum => SUM_UNIT_EXP,
            Quantity::SumOfSquares => SQUARE_UNIT_EXP,
        }
    }

    /// Highest bin a sample of this quantity can reach (8 and 17).
    pub fn max_top(self) -> u8 {
        match self {
            // (253 + 23) / 32
            Quantity::Sum => 8,
            // (2 * 253 + 47) / 32
            Quantity::SumOfSquares => 17,
        }
    }
}

/// `|x| = m * 2^(L - 149)`: `(m, L, x < 0)` of a finite `f32` (also of
/// `-0.0`, whose `m` is 0).
#[inline]
pub fn decompose(x: f32) -> (u32, u32, bool) {
    let b = x.to_bits();
    let negative = b >> 31 != 0;
    let e = (b >> 23) & 0xFF;
    let f = b & 0x7F_FFFF;
    if e == 0 {
        (f, 0, negative)
    } else {
        (f | 0x80_0000, e - 1, negative)
    }
}

/// `2^e` for `e` in the normal range of `f64`, exactly.
#[inline]
fn pow2(e: i32) -> f64 {
    debug_assert!((-1022..=1023).contains(&e));
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// Moves a window up by `d` bins: bins that fall below it are dropped.
#[inline]
fn shift_up(bins: &mut [i64; WINDOW], d: u32) {
    match d {
        0 => {}
        1 => *bins = [bins[1], bins[2], 0],
        2 => *bins = [bins[2], 0, 0],
        _ => *bins = [0; WINDOW],
    }
}

/// Adds the integer `+-(mag << shift)` (in the sum's units) to the window
/// `(bins, top)`. `mag < 2^48`, so the sample spans at most three bins.
///
/// The sample's highest bin is `h = (shift + bit_length(mag) - 1) / 32`; once
/// the window `[t - 2, t]` is at or above it, the part of the sample inside
/// the window is `Y = |X| >> 32 (t - 2)`, below `2^96`, and its three 32-bit
/// slices go to the three bins: the same slices as cutting `X` at every bin
/// edge and dropping those below the window (the module docs), computed with
/// one shift and no per-bin branch.
#[inline]
pub(crate) fn add_raw(
    bins: &mut [i64; WINDOW],
    top: &mut u8,
    mag: u64,
    shift: u32,
    negative: bool,
) {
    if mag == 0 {
        return;
    }
    debug_assert!(mag < 1 << 48);
    let h = (shift + 63 - mag.leading_zeros()) / BIN_BITS;
    // An empty sum's `top` (255) is above every real `h`; its bins are zero.
    if *top == EMPTY || h > *top as u32 {
        if *top != EMPTY {
            shift_up(bins, h - *top as u32);
        }
        *top = h as u8;
    }
    let t = *top as i32;
    // Position of the sample's lowest bit above the window's lowest bit,
    // `32 (t - 2)`: at most 95, since the sample ends at or below bin `t`.
    let r = shift as i32 - BIN_BITS as i32 * (t - 2);
    let y: u128 = if r >= 0 {
        (mag as u128) << r
    } else {
        mag.checked_shr(r.unsigned_abs()).unwrap_or(0) as u128
    };
    // Two's complement of the slices when negative: `(s ^ m) - m`.
    let m = -(negative as i64);
    for (k, bin) in bins.iter_mut().enumerate() {
        let s = ((y >> (BIN_BITS as usize * k)) & SLICE_MASK) as i64;
        *bin += (s ^ m) - m;
    }
}

/// Merges the window `(b, tb)` into `(a, ta)`.
#[inline]
pub(crate) fn merge_raw(a: &mut [i64; WINDOW], ta: &mut u8, b: &[i64; WINDOW], tb: u8) {
    if tb == EMPTY {
        return;
    }
    if *ta == EMPTY {
        *a = *b;
        *ta = tb;
        return;
    }
    if tb > *ta {
        shift_up(a, (tb - *ta) as u32);
        *ta = tb;
    }
    let d = (*ta - tb) as usize;
    for i in d..WINDOW {
        a[i - d] += b[i];
    }
}

/// The reproducible sum of one quantity of one channel (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BinnedSum {
    bins: [i64; WINDOW],
    top: u8,
}

impl Default for BinnedSum {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl BinnedSum {
    /// The empty sum.
    pub const EMPTY: Self = Self {
        bins: [0; WINDOW],
        top: EMPTY,
    };

    /// A sum from its stored parts (as in a part file); `None` if they are
    /// inconsistent: an empty sum must have zero bins, a `top` must not exceed
    /// what `quantity` can reach, and each bin must be below `2^62` in
    /// magnitude (the bound for [`MAX_SAMPLES`] samples).
    pub fn from_parts(bins: [i64; WINDOW], top: u8, quantity: Quantity) -> Option<Self> {
        let bound = 1i64 << 62;
        let ok = if top == EMPTY {
            bins == [0; WINDOW]
        } else {
            top <= quantity.max_top() && bins.iter().all(|b| b.abs() < bound)
        };
        ok.then_some(Self { bins, top })
    }

    /// The window bins `[top - 2, top - 1, top]` (all 0 when empty).
    pub fn bins(&self) -> [i64; WINDOW] {
        self.bins
    }

    /// The highest bin with a non-zero slice; `None` if no non-zero sample
    /// was added.
    pub fn top(&self) -> Option<u8> {
        (self.top != EMPTY).then_some(self.top)
    }

    /// `top` as stored: 255 for an empty sum.
    pub fn raw_top(&self) -> u8 {
        self.top
    }

    /// Adds the sample `x` (finite; debug builds assert it).
    #[inline]
    pub fn add(&mut self, x: f32) {
        debug_assert!(x.is_finite());
        let (m, l, neg) = decompose(x);
        add_raw(&mut self.bins, &mut self.top, m as u64, l, neg);
    }

    /// Adds the square of the sample `x` (finite), exactly.
    #[inline]
    pub fn add_square(&mut self, x: f32) {
        debug_assert!(x.is_finite());
        let (m, l, _) = decompose(x);
        add_raw(
            &mut self.bins,
            &mut self.top,
            m as u64 * m as u64,
            2 * l,
            false,
        );
    }

    /// Adds another sum of the same quantity.
    #[inline]
    pub fn merge(&mut self, other: &BinnedSum) {
        merge_raw(&mut self.bins, &mut self.top, &other.bins, other.top);
    }

    /// The window as one integer `A` and the exponent `e` of its unit in the
    /// sum's own units (`2^-149` for sums, `2^-298` for squares): the sum is
    /// `A * 2^e` of those units, exactly. `(0, 0)` when empty.
    pub fn exact(&self) -> (i128, i32) {
        if self.top == EMPTY {
            return (0, 0);
        }
        let [b0, b1, b2] = self.bins.map(i128::from);
        let a = (b2 << (2 * BIN_BITS)) + (b1 << BIN_BITS) + b0;
        (a, BIN_BITS as i32 * (self.top as i32 - 2))
    }

    /// The sum as `f64` (one rounding to nearest, then an exact scaling).
    pub fn value(&self, quantity: Quantity) -> f64 {
        let (a, e) = self.exact();
        if a == 0 {
            return 0.0;
        }
        a as f64 * pow2(e + quantity.unit_exp())
    }

    /// The sum as a double-double `(hi, lo)`, `hi + lo` within about `2^-106`
    /// relative of the exact window value.
    fn value_dd(&self, quantity: Quantity) -> Dd {
        let (a, e) = self.exact();
        if a == 0 {
            return Dd::ZERO;
        }
        let hi = a as f64;
        // |a| < 2^127 and hi is a as rounded, so hi is an integer in i128 range.
        let lo = (a - hi as i128) as f64;
        let s = pow2(e + quantity.unit_exp());
        Dd::new(hi * s, lo * s)
    }

    /// The value of one unit of the lowest window bin, `2^(32 (top - 2))`
    /// sum units, as `f64`: each sample lost less than this to truncation.
    fn lsb(&self, quantity: Quantity) -> f64 {
        if self.top == EMPTY {
            0.0
        } else {
            pow2(BIN_BITS as i32 * (self.top as i32 - 2) + quantity.unit_exp())
        }
    }
}

/// A double-double number `hi + lo`, `|lo| <= ulp(hi) / 2` (Dekker 1971, "A
/// floating-point technique for extending the available precision", Numer.
/// Math. 18).
#[derive(Clone, Copy, Debug)]
struct Dd {
    hi: f64,
    lo: f64,
}

impl Dd {
    const ZERO: Dd = Dd { hi: 0.0, lo: 0.0 };

    fn new(hi: f64, lo: f64) -> Dd {
        let (s, e) = two_sum(hi, lo);
        Dd { hi: s, lo: e }
    }

    /// `self * self`, error below about `2^-104 |self|^2`.
    fn square(self) -> Dd {
        let (p, e) = two_prod(self.hi, self.hi);
        Dd::new(p, e + 2.0 * self.hi * self.lo)
    }

    /// `self / n`, error below about `2^-104 |self / n|`.
    fn div(self, n: f64) -> Dd {
        let q1 = self.hi / n;
        let (p, pe) = two_prod(q1, n);
        let r = ((self.hi - p) - pe) + self.lo;
        Dd::new(q1, r / n)
    }

    /// `self - b`, error below about `2^-104 (|self| + |b|)`.
    fn sub(self, b: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, -b.hi);
        let (t, f) = two_sum(self.lo, -b.lo);
        let (s, e) = fast_two_sum(s, e + t);
        Dd::new(s, e + f)
    }
}

/// `a + b = s + e` exactly (Knuth's TwoSum).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// `a + b = s + e` exactly, for `|a| >= |b|` or `a = 0`.
#[inline]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    (s, b - (s - a))
}

/// `a * b = p + e` exactly (with a fused multiply-add).
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// Mean `S1 / n` and estimated variance of the mean
/// `(S2 - S1^2 / n) / (n (n - 1))` of `n` samples from their sum `sum` and sum
/// of squares `squares`. The variance is 0 for `n < 2`, and whenever
/// `S2 - S1^2 / n` is not larger than its error bound
///
/// `E = n u2 + 2 |S1| u1 + n u1^2 + 2^-100 (|S2| + S1^2 / n)`,
///
/// where `u1`, `u2` are the values of one unit of the lowest window bin of
/// the two sums (each sample lost less than that to truncation, module docs)
/// and the last term bounds the double-double rounding with a margin of 16.
/// The mean is `(S1 as f64) / n`: two correctly rounded operations.
pub fn mean_and_variance_of_mean(sum: &BinnedSum, squares: &BinnedSum, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 0.0);
    }
    let nf = n as f64;
    let mean = sum.value(Quantity::Sum) / nf;
    if n < 2 {
        return (mean, 0.0);
    }
    let s1 = sum.value_dd(Quantity::Sum);
    let s2 = squares.value_dd(Quantity::SumOfSquares);
    let q = s1.square().div(nf);
    let d = s2.sub(q);
    let m2 = d.hi + d.lo;
    let u1 = sum.lsb(Quantity::Sum);
    let u2 = squares.lsb(Quantity::SumOfSquares);
    let bound =
        nf * u2 + 2.0 * s1.hi.abs() * u1 + nf * u1 * u1 + pow2(-100) * (s2.hi.abs() + q.hi.abs());
    if m2 <= bound {
        return (mean, 0.0);
    }
    (mean, m2 / (nf - 1.0) / nf)
}

/// A cheap `f64` estimate of the relative standard error `sqrt(var) / mean`
/// of one channel (for progress reports only: no double-double, no error
/// bound); `None` if the mean is not positive or `n < 2`.
pub fn relative_error_estimate(sum: &BinnedSum, squares: &BinnedSum, n: u64) -> Option<f64> {
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let mean = sum.value(Quantity::Sum) / nf;
    if mean <= 0.0 {
        return None;
    }
    let var = (squares.value(Quantity::SumOfSquares) / nf - mean * mean).max(0.0) / (nf - 1.0);
    Some(var.sqrt() / mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decompose_covers_normals_and_subnormals() {
        assert_eq!(decompose(1.0), (1 << 23, 126, false));
        assert_eq!(decompose(-2.0), (1 << 23, 127, true));
        assert_eq!(decompose(f32::from_bits(1)), (1, 0, false));
        assert_eq!(decompose(f32::MIN_POSITIVE), (1 << 23, 0, false));
        assert_eq!(decompose(f32::MAX), ((1 << 24) - 1, 253, false));
        assert_eq!(decompose(-0.0), (0, 0, true));
    }

    #[test]
    fn small_sums_are_exact() {
        let mut s = BinnedSum::EMPTY;
        for x in [1.0f32, 2.5, -0.25, 3.0] {
            s.add(x);
        }
        assert_eq!(s.value(Quantity::Sum), 6.25);
        let mut q = BinnedSum::EMPTY;
        for x in [1.0f32, 2.5, -0.25, 3.0] {
            q.add_square(x);
        }
        assert_eq!(q.value(Quantity::SumOfSquares), 1.0 + 6.25 + 0.0625 + 9.0);
        // Extremes: the largest and the smallest f32, and their squares.
        let mut big = BinnedSum::EMPTY;
        big.add(f32::MAX);
        big.add(f32::MAX);
        assert_eq!(big.value(Quantity::Sum), 2.0 * f32::MAX as f64);
        assert_eq!(big.top(), Some(8));
        let mut sq = BinnedSum::EMPTY;
        sq.add_square(f32::MAX);
        assert_eq!(sq.value(Quantity::SumOfSquares), (f32::MAX as f64).powi(2));
        assert_eq!(sq.top(), Some(17));
        let mut tiny = BinnedSum::EMPTY;
        tiny.add(f32::from_bits(1));
        tiny.add(f32::from_bits(3));
        assert_eq!(tiny.value(Quantity::Sum), 4.0 * (f32::from_bits(1) as f64));
        let mut tq = BinnedSum::EMPTY;
        tq.add_square(f32::from_bits(1));
        assert_eq!(tq.value(Quantity::SumOfSquares), 2f64.powi(-298));
    }

    #[test]
    fn window_drops_what_is_far_below_the_top() {
        let mut s = BinnedSum::EMPTY;
        s.add(1e-30);
        s.add(1e30);
        let mut t = BinnedSum::EMPTY;
        t.add(1e30);
        // 1e-30 is 2^-199 below 1e30: far below the 64-bit window.
        assert_eq!(s, t);
        // Within 2^64 of the top: kept exactly.
        let mut u = BinnedSum::EMPTY;
        u.add(1.0);
        u.add(2f32.powi(-20));
        assert_eq!(u.value(Quantity::Sum), 1.0 + 2f64.powi(-20));
    }

    #[test]
    fn cancellation_and_zero() {
        let mut s = BinnedSum::EMPTY;
        s.add(3.0);
        s.add(-3.0);
        s.add(0.0);
        s.add(-0.0);
        assert_eq!(s.value(Quantity::Sum), 0.0);
        assert!(s.top().is_some());
        let mut e = BinnedSum::EMPTY;
        e.add(0.0);
        assert_eq!(e, BinnedSum::EMPTY);
    }

    #[test]
    fn from_parts_rejects_inconsistent_windows() {
        assert!(BinnedSum::from_parts([0; 3], EMPTY, Quantity::Sum).is_some());
        assert!(BinnedSum::from_parts([1, 0, 0], EMPTY, Quantity::Sum).is_none());
        assert!(BinnedSum::from_parts([0, 0, 1], 9, Quantity::Sum).is_none());
        assert!(BinnedSum::from_parts([0, 0, 1], 17, Quantity::SumOfSquares).is_some());
        assert!(BinnedSum::from_parts([1 << 62, 0, 1], 3, Quantity::Sum).is_none());
    }

    fn stats(xs: &[f32]) -> (f64, f64) {
        let (mut s, mut q) = (BinnedSum::EMPTY, BinnedSum::EMPTY);
        for &x in xs {
            s.add(x);
            q.add_square(x);
        }
        mean_and_variance_of_mean(&s, &q, xs.len() as u64)
    }

    #[test]
    fn variance_survives_cancellation() {
        // Mean 1e4, standard deviation about 1e-3: S2 and S1^2/n agree to 14
        // digits, which a plain f64 formula would lose.
        let xs: Vec<f32> = (0..1000)
            .map(|i| {
                1e4 + if i % 2 == 0 {
                    1.0 / 1024.0
                } else {
                    -1.0 / 1024.0
                }
            })
            .collect();
        let (mean, var) = stats(&xs);
        assert_eq!(mean, 1e4);
        let d = 1.0f64 / 1024.0;
        let expect = d * d * 1000.0 / 999.0 / 1000.0;
        assert!(((var - expect) / expect).abs() < 1e-12, "{var} vs {expect}");
    }

    #[test]
    fn constant_samples_have_zero_variance() {
        for x in [0.1f32, 3.0e38, 1e-40, -7.25] {
            let (mean, var) = stats(&[x; 37]);
            assert_eq!(mean, x as f64);
            assert_eq!(var, 0.0, "x = {x}");
        }
        assert_eq!(stats(&[5.0]), (5.0, 0.0));
        assert_eq!(stats(&[]), (0.0, 0.0));
    }
}
