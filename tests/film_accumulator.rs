//! Property tests of the reproducible binned sum behind every pixel
//! (`film::binned`): any order and any grouping of any multiset of `f32`
//! samples (subnormals, values near `f32::MAX`, mixed signs, zeros) give the
//! same bits; the window holds the exact integer sums of its bins; the
//! finished mean and variance agree with exact or two-pass references within
//! the documented bounds. One test runs the same order-invariance harness on a
//! plain `f64` sum and shows that it fails there.

use glam::Vec3;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use voltrace::film::PixelStats;
use voltrace::film::binned::{BinnedSum, Quantity, decompose, mean_and_variance_of_mean};

/// Finite f32 values of every kind.
fn sample() -> impl Strategy<Value = f32> {
    prop_oneof![
        // Any finite value.
        any::<u32>()
            .prop_map(f32::from_bits)
            .prop_filter("finite", |x| x.is_finite()),
        // Subnormals of either sign.
        (1u32..0x80_0000, any::<bool>())
            .prop_map(|(m, neg)| f32::from_bits(m | if neg { 1 << 31 } else { 0 })),
        // Near f32::MAX.
        (0u32..1000, any::<bool>()).prop_map(|(d, neg)| {
            let x = f32::from_bits(f32::MAX.to_bits() - d);
            if neg { -x } else { x }
        }),
        Just(0.0f32),
        Just(-0.0f32),
        // Ordinary radiance-like values.
        (-1e3f32..1e3),
        (0f32..1e-3),
    ]
}

fn samples() -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(sample(), 0..120)
}

/// Sum and sum of squares of `xs` in the given order.
fn accumulate(xs: &[f32]) -> (BinnedSum, BinnedSum) {
    let (mut s, mut q) = (BinnedSum::EMPTY, BinnedSum::EMPTY);
    for &x in xs {
        s.add(x);
        q.add_square(x);
    }
    (s, q)
}

fn finished(s: &BinnedSum, q: &BinnedSum, n: usize) -> (u64, u64) {
    let (m, v) = mean_and_variance_of_mean(s, q, n as u64);
    (m.to_bits(), v.to_bits())
}

/// Splits `xs` at the (sorted, deduplicated) cut points.
fn groups(xs: &[f32], cuts: &[usize]) -> Vec<Vec<f32>> {
    let mut cuts: Vec<usize> = cuts.iter().map(|c| c % (xs.len() + 1)).collect();
    cuts.sort_unstable();
    cuts.dedup();
    let mut out = Vec::new();
    let mut start = 0;
    for c in cuts.into_iter().chain([xs.len()]) {
        out.push(xs[start..c].to_vec());
        start = c;
    }
    out
}

proptest! {
    // No regression files: tests never write into the source tree.
    #![proptest_config(Config { cases: 400, failure_persistence: None, ..Config::default() })]

    #[test]
    fn any_order_gives_the_same_bits(
        (xs, perm) in samples().prop_flat_map(|xs| {
            let p = Just(xs.clone()).prop_shuffle();
            (Just(xs), p)
        })
    ) {
        let (s, q) = accumulate(&xs);
        let (s2, q2) = accumulate(&perm);
        prop_assert_eq!(s, s2);
        prop_assert_eq!(q, q2);
        prop_assert_eq!(finished(&s, &q, xs.len()), finished(&s2, &q2, perm.len()));
    }

    #[test]
    fn any_grouping_and_merge_order_gives_the_same_bits(
        xs in samples(),
        cuts in prop::collection::vec(any::<usize>(), 0..8),
        order_seed in any::<u64>(),
    ) {
        let (s, q) = accumulate(&xs);
        let parts: Vec<(BinnedSum, BinnedSum)> =
            groups(&xs, &cuts).iter().map(|g| accumulate(g)).collect();
        // Merge in a scrambled order, one by one ...
        let mut idx: Vec<usize> = (0..parts.len()).collect();
        let mut r = order_seed;
        for i in (1..idx.len()).rev() {
            r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            idx.swap(i, (r >> 33) as usize % (i + 1));
        }
        let (mut ms, mut mq) = (BinnedSum::EMPTY, BinnedSum::EMPTY);
        for &i in &idx {
            ms.merge(&parts[i].0);
            mq.merge(&parts[i].1);
        }
        prop_assert_eq!(ms, s);
        prop_assert_eq!(mq, q);
        // ... and as a balanced tree.
        let mut level = parts.clone();
        while level.len() > 1 {
            level = level
                .chunks(2)
                .map(|c| {
                    let mut a = c[0];
                    if let Some(b) = c.get(1) {
                        a.0.merge(&b.0);
                        a.1.merge(&b.1);
                    }
                    a
                })
                .collect();
        }
        prop_assert_eq!(level[0], (s, q));
        prop_assert_eq!(finished(&ms, &mq, xs.len()), finished(&s, &q, xs.len()));
    }

    #[test]
    fn the_window_holds_the_exact_sums_of_its_bins(xs in samples()) {
        let (s, q) = accumulate(&xs);
        for (acc, square) in [(s, false), (q, true)] {
            let reference = exact_bins(&xs, square);
            let top = reference.iter().rposition(|&b| b != 0);
            let any_nonzero_slice = xs.iter().any(|&x| decompose(x).0 != 0);
            prop_assert_eq!(acc.top().is_some(), any_nonzero_slice);
            if let Some(t) = acc.top() {
                // `top` is the highest bin any sample reached, so the exact
                // bins above it are empty.
                prop_assert!(top.is_none_or(|r| r <= t as usize));
                for (i, &b) in acc.bins().iter().enumerate() {
                    let j = t as i64 - 2 + i as i64;
                    let want = if j < 0 { 0 } else { reference[j as usize] };
                    prop_assert_eq!(b as i128, want, "bin {} (square: {})", j, square);
                }
            } else {
                prop_assert!(reference.iter().all(|&b| b == 0));
            }
        }
    }

    #[test]
    fn the_mean_is_within_the_documented_bound_of_the_exact_mean(xs in samples()) {
        prop_assume!(!xs.is_empty());
        let (s, q) = accumulate(&xs);
        let (mean, _) = mean_and_variance_of_mean(&s, &q, xs.len() as u64);
        let exact = exact_value(&exact_bins(&xs, false), -149) / xs.len() as f64;
        let max = xs.iter().fold(0.0f64, |m, &x| m.max((x as f64).abs()));
        // Truncation below 2^-64 max|x|, one rounding of the sum and one of
        // the division, and the reference's own double-double error.
        let bound = 2f64.powi(-64) * max + 2.0 * 2f64.powi(-52) * exact.abs()
            + 2f64.powi(-95) * max;
        prop_assert!((mean - exact).abs() <= bound, "mean {mean} exact {exact} bound {bound}");
    }

    #[test]
    fn benign_inputs_agree_with_a_two_pass_reference(
        xs in prop::collection::vec(1e-3f32..1e3, 2..300)
    ) {
        let (s, q) = accumulate(&xs);
        let (mean, var) = mean_and_variance_of_mean(&s, &q, xs.len() as u64);
        let n = xs.len() as f64;
        let m = kahan(xs.iter().map(|&x| x as f64)) / n;
        let ss = kahan(xs.iter().map(|&x| (x as f64 - m).powi(2)));
        let v = ss / (n - 1.0) / n;
        prop_assert!((mean - m).abs() <= 4.0 * f64::EPSILON * m, "{mean} vs {m}");
        prop_assert!((var - v).abs() <= 1e-12 * v, "{var} vs {v}");
    }

    /// Samples a few ulps around a large value: `S2` and `S1^2 / n` agree to
    /// about 13 digits, so a plain f64 difference would lose the variance.
    #[test]
    fn cancelling_inputs_agree_with_a_two_pass_reference(
        c in 1e2f32..1e4,
        ks in prop::collection::vec(-60i32..60, 2..200),
    ) {
        let xs: Vec<f32> = ks.iter().map(|&k| f32::from_bits((c.to_bits() as i32 + k) as u32)).collect();
        let (s, q) = accumulate(&xs);
        let (_, var) = mean_and_variance_of_mean(&s, &q, xs.len() as u64);
        let n = xs.len() as f64;
        let m = kahan(xs.iter().map(|&x| x as f64)) / n;
        let v = kahan(xs.iter().map(|&x| (x as f64 - m).powi(2))) / (n - 1.0) / n;
        if v == 0.0 {
            prop_assert_eq!(var, 0.0);
        } else {
            prop_assert!((var - v).abs() <= 1e-10 * v, "{var} vs {v}");
        }
    }

    #[test]
    fn pixel_merges_are_exact(
        a in prop::collection::vec((sample(), sample(), sample()), 0..40),
        b in prop::collection::vec((sample(), sample(), sample()), 0..40),
    ) {
        let add = |p: &mut PixelStats, v: &[(f32, f32, f32)]| {
            v.iter().for_each(|&(r, g, b)| p.add(Vec3::new(r, g, b)))
        };
        let (mut pa, mut pb, mut all, mut rev) =
            (PixelStats::EMPTY, PixelStats::EMPTY, PixelStats::EMPTY, PixelStats::EMPTY);
        add(&mut pa, &a);
        add(&mut pb, &b);
        add(&mut all, &a);
        add(&mut all, &b);
        add(&mut rev, &b);
        add(&mut rev, &a);
        let mut merged = pb;
        merged.merge(&pa);
        prop_assert_eq!(merged, all);
        prop_assert_eq!(rev, all);
        prop_assert!(all.is_consistent());
    }
}

/// Kahan-compensated sum.
fn kahan(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for x in xs {
        let y = x - c;
        let t = s + y;
        c = (t - s) - y;
        s = t;
    }
    s
}

/// The exact sum of every sample's slice per 32-bit bin, over the whole bit
/// line (no window), computed independently of `film::binned`: a sample's
/// integer is `m << L` (sum) or `m^2 << 2L` (square).
fn exact_bins(xs: &[f32], square: bool) -> Vec<i128> {
    let mut bins = vec![0i128; 20];
    for &x in xs {
        let (m, l, neg) = decompose(x);
        let (mag, shift) = if square {
            (m as u128 * m as u128, 2 * l as i64)
        } else {
            (m as u128, l as i64)
        };
        for (j, bin) in bins.iter_mut().enumerate() {
            let lo = 32 * j as i64;
            let slice = if shift >= lo {
                let d = shift - lo;
                if d >= 32 { 0 } else { (mag << d) & 0xFFFF_FFFF }
            } else {
                let d = lo - shift;
                if d >= 64 { 0 } else { (mag >> d) & 0xFFFF_FFFF }
            };
            let sign = if neg && !square { -1 } else { 1 };
            *bin += sign * slice as i128;
        }
    }
    bins
}

/// `sum_j bins[j] 2^(32 j + unit_exp)` in double-double (about 2^-100 of the
/// largest term).
fn exact_value(bins: &[i128], unit_exp: i32) -> f64 {
    let (mut hi, mut lo) = (0.0f64, 0.0f64);
    for (j, &b) in bins.iter().enumerate().rev() {
        // |b| < 2^40 here: exact in f64, and the scaling is exact.
        let t = b as f64 * 2f64.powi(32 * j as i32 + unit_exp);
        let s = hi + t;
        let bb = s - hi;
        let e = (hi - (s - bb)) + (t - bb);
        hi = s;
        lo += e;
    }
    hi + lo
}

/// The harness above, on a plain `f64` running sum instead: some orders give
/// a different result, so the order-invariance test is able to fail.
#[test]
fn a_plain_f64_sum_fails_the_same_order_test() {
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let strategy = samples().prop_flat_map(|xs| {
        let p = Just(xs.clone()).prop_shuffle();
        (Just(xs), p)
    });
    let (mut f64_differs, mut binned_differs) = (0, 0);
    for _ in 0..200 {
        let (xs, perm) = strategy.new_tree(&mut runner).unwrap().current();
        let sum = |v: &[f32]| v.iter().fold(0.0f64, |s, &x| s + x as f64);
        if sum(&xs).to_bits() != sum(&perm).to_bits() {
            f64_differs += 1;
        }
        if accumulate(&xs) != accumulate(&perm) {
            binned_differs += 1;
        }
    }
    assert!(
        f64_differs > 0,
        "a plain f64 sum was order-invariant on every input"
    );
    assert_eq!(binned_differs, 0);
    // The same for a merge of two Welford/Chan partial means.
    let xs = [1e8f32, 1.0, -1e8, 3.0, 1e-3, 7e7];
    let mean = |v: &[f32]| {
        let (mut m, mut n) = (0.0f64, 0.0f64);
        for &x in v {
            n += 1.0;
            m += (x as f64 - m) / n;
        }
        (m, n)
    };
    let chan = |(ma, na): (f64, f64), (mb, nb): (f64, f64)| ma + (mb - ma) * (nb / (na + nb));
    let a = chan(mean(&xs[..3]), mean(&xs[3..]));
    let b = chan(mean(&xs[..2]), mean(&xs[2..]));
    assert_ne!(a.to_bits(), b.to_bits(), "Welford/Chan happened to agree");
    let (s1, q1) = accumulate(&xs);
    let (mut s2, mut q2) = accumulate(&xs[..2]);
    let (s3, q3) = accumulate(&xs[2..]);
    s2.merge(&s3);
    q2.merge(&q3);
    assert_eq!((s1, q1), (s2, q2));
    assert_eq!(
        s1.value(Quantity::Sum),
        1e8 + 1.0 - 1e8 + 3.0 + 1e-3f32 as f64 + 7e7
    );
}
