//! Unbiased ray marching.
//!
//! Kettunen, d'Eon, Pantaleoni, Novak 2021, "An unbiased ray-marching
//! transmittance estimator" (ACM TOG 40(4)), sections 5-6 (their Algorithms
//! 4-5), implemented from the paper's mathematics:
//!
//! `T = exp(-tau) = exp(-tau_c) sum_k (tau_c - tau)^k / k!`, a power series
//! about a control optical depth `tau_c`.
//!
//! 1. **Tuple size.** `N = ceil(cbrt((0.015 + tau_m)(0.65 + tau_m)(60.3 + tau_m)))`
//!    density lookups per optical-depth estimate, with `tau_m` the segment's
//!    majorant optical depth (from the majorant grid, no lookups; max channel),
//!    clamped to `[1, 1024]`.
//! 2. **Control.** `tau_c` is a pilot estimate: a jittered equidistant comb
//!    ("sampling comb") of `N` points, `tau_hat = (L/N) sum_i sigma_t(a + (i + u) L/N)`,
//!    the paper's online control variate from a sampled mean density.
//! 3. **Expansion order.** `K` with `P(K >= k) = q^k`, `q = 1/2` (Russian
//!    roulette on the order; mean 1), truncated at 64 (probability 2^-64).
//!    This schedule is voltrace's choice (any `P(K >= k) > 0` is unbiased);
//!    the paper tunes its own, which may differ, as may its way of choosing
//!    the tuple size's `tau` (here: the majorant optical depth).
//! 4. **Terms.** `K` further independent combs give `X_j = tau_c - tau_hat_j`,
//!    unbiased for `tau_c - tau` given the pilot; the k-th power is estimated by
//!    the U-statistic `e_k(X_1..X_K) / C(K, k)` (elementary symmetric means,
//!    the paper's section 5.1), so
//!    `T_hat = exp(-tau_c) sum_{k=0}^{K} e_k / (C(K, k) k! q^k)`.
//!
//! Order 0 is jittered ray marching (`exp(-tau_c)`); the rarely evaluated
//! higher orders remove its bias.
//!
//! - **Estimates:** `T_c` per channel (`sigma_t,c = k_t,c density`, so one set
//!   of combs serves all channels: `X_{j,c} = k_t,c X_j`).
//! - **Bias:** none (up to the order truncation at 64).
//! - **Variance:** zero when the extinction is constant along the segment;
//!   single estimates may fall outside [0, 1].
//! - **Cost:** `N (1 + K)` lookups, `2N` on average.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::MediumStats;
use super::channels::Channels;
use crate::medium::DensityField;
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::sampling::Sampler;

/// Largest tuple size.
pub const MAX_TUPLE: u32 = 1024;
/// Continuation probability of the expansion order, `P(K >= k) = Q^k`.
pub const Q: f64 = 0.5;
/// Largest expansion order.
pub const MAX_ORDER: usize = 64;

/// The paper's tuple size for a control optical depth `tau`.
pub fn tuple_size(tau: f64) -> u32 {
    let tau = tau.max(0.0);
    let n = ((0.015 + tau) * (0.65 + tau) * (60.3 + tau)).cbrt().ceil();
    if n.is_finite() {
        (n as u32).clamp(1, MAX_TUPLE)
    } else {
        MAX_TUPLE
    }
}

/// Unbiased ray marching over `[ta, tb]` of the local ray.
#[allow(clippy::too_many_arguments)]
pub fn transmittance<D: DensityField, C: Channels>(
    het: &Heterogeneous,
    field: &D,
    k_t: C,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> C {
    let len = (tb - ta) as f64;
    if !(len > 0.0) {
        return C::splat(1.0);
    }
    if !len.is_finite() {
        // Not reached through `transmittance`, which clips to the medium's
        // finite box: an unbounded segment is an invalid query (0, no lookups).
        return C::splat(0.0);
    }
    let grid = het.majorant();
    let k_max = k_t.max_channel() as f64;
    let tau_m = grid.integrate(&grid.max, lr.o, lr.d, ta, tb) * k_max;
    let n = tuple_size(tau_m);
    let h = len / n as f64;
    let mut lookups = 0u64;
    let mut comb = |u: f64| {
        let mut s = 0.0f64;
        for i in 0..n {
            let t = ta as f64 + (i as f64 + u) * h;
            s += field.density(lr.at(t as f32)) as f64;
        }
        lookups += n as u64;
        s * h
    };
    let tau_c = comb(sampler.next_f64());
    let mut order = 0usize;
    while order < MAX_ORDER && sampler.next_f64() < Q {
        order += 1;
    }
    // Elementary symmetric polynomials e_0..e_K of the X_j (density units).
    let mut e = [0.0f64; MAX_ORDER + 1];
    e[0] = 1.0;
    for j in 1..=order {
        let x = tau_c - comb(sampler.next_f64());
        for k in (1..=j).rev() {
            e[k] += e[k - 1] * x;
        }
    }
    stats.density_lookups += lookups;
    let kk = order as f64;
    k_t.map(|k| {
        let k = k as f64;
        // sum_k e_k (k/q)^k / (K (K-1) ... (K-k+1))
        let mut coef = 1.0f64;
        let mut sum = e[0];
        for (i, ek) in e.iter().enumerate().take(order + 1).skip(1) {
            coef *= k / Q / (kk - i as f64 + 1.0);
            sum += ek * coef;
        }
        // exp(-tau_c) below the f64 range: T is far below f32's; and a series
        // that overflows (never seen in practice) is reported as 0, not NaN.
        let pre = (-k * tau_c).exp();
        let r = if pre == 0.0 { 0.0 } else { pre * sum };
        if r.is_finite() { r as f32 } else { 0.0 }
    })
}
