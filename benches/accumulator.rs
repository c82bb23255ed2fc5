//! Per-sample cost of the exact pixel accumulator (`film::PixelStats`:
//! binned sums of the samples and their squares) against the `f64` Welford
//! update it replaced, plus the cost of a merge and of turning a pixel into
//! its mean and variance.
//!
//! `cargo bench --bench accumulator -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{DVec3, Vec3};
use std::hint::black_box;
use voltrace::film::PixelStats;

/// The accumulator before the binned sums: Welford's running mean and M2 in
/// f64 (kept here only as the baseline).
#[derive(Clone, Copy, Default)]
struct Welford {
    mean: DVec3,
    m2: DVec3,
    count: u64,
    nonfinite: u64,
}

impl Welford {
    #[inline]
    fn add(&mut self, rgb: Vec3) {
        if !rgb.is_finite() {
            self.nonfinite += 1;
            return;
        }
        let x = rgb.as_dvec3();
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
    }
}

/// Radiance-like samples: mostly O(1), some zeros, a few fireflies.
fn samples(n: usize) -> Vec<Vec3> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    (0..n)
        .map(|i| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 40) as f32 / (1u64 << 24) as f32;
            match i % 16 {
                0 => Vec3::ZERO,
                7 => Vec3::splat(u * 1e4),
                _ => Vec3::new(u, u * 0.5, u * 0.25),
            }
        })
        .collect()
}

fn accumulate(c: &mut Criterion) {
    let xs = samples(4096);
    let mut g = c.benchmark_group("accumulator");
    g.throughput(Throughput::Elements(xs.len() as u64));
    g.bench_function("binned_add_4096", |b| {
        b.iter(|| {
            let mut p = PixelStats::EMPTY;
            for &x in black_box(&xs) {
                p.add(x);
            }
            black_box(p)
        })
    });
    g.bench_function("welford_add_4096", |b| {
        b.iter(|| {
            let mut p = Welford::default();
            for &x in black_box(&xs) {
                p.add(x);
            }
            black_box((p.mean, p.m2, p.count, p.nonfinite))
        })
    });
    g.finish();
    let mut a = PixelStats::EMPTY;
    let mut bb = PixelStats::EMPTY;
    xs[..2048].iter().for_each(|&x| a.add(x));
    xs[2048..].iter().for_each(|&x| bb.add(x));
    let mut g = c.benchmark_group("pixel");
    g.bench_function("merge", |b| {
        b.iter(|| {
            let mut m = black_box(a);
            m.merge(black_box(&bb));
            black_box(m)
        })
    });
    g.bench_function("mean_and_variance", |b| {
        b.iter(|| black_box(black_box(&a).mean_and_variance()))
    });
    g.finish();
}

#[path = "support/mod.rs"]
mod support;

criterion_group! {
    name = benches;
    config = support::config();
    targets = accumulate
}
criterion_main!(benches);
