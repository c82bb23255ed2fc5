//! Shared fields and statistics for the estimator and medium tests.
#![allow(dead_code)]

use voltrace::estimator::MediumStats;
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::erf::erfc;
use voltrace::medium::{
    Blob, Blobs, ConstantDensity, Density, Heterogeneous, MajorantKind, Medium, MediumParams,
    Placement, Ramp, VoxelGrid,
};

/// A test case: a medium and a ray segment through it.
pub struct Case {
    pub name: &'static str,
    pub medium: Medium,
    pub ray: Ray,
    pub t0: f32,
    pub t1: f32,
}

impl Case {
    pub fn truth(&self) -> Rgb {
        (-self.medium.optical_depth(&self.ray, self.t0, self.t1)).exp()
    }
}

pub fn het(density: Density, k_t: Rgb, placement: Placement) -> Medium {
    // albedo 0.7 per channel
    Medium::Heterogeneous(Heterogeneous::new(
        density,
        1.0,
        MediumParams::new(k_t * 0.3, k_t * 0.7),
        placement,
        MajorantKind::default(),
    ))
}

pub fn unit_box() -> Placement {
    Placement::from_bounds(Vec3::ZERO, Vec3::ONE)
}

pub fn ramp() -> Density {
    Density::Ramp(
        Ramp::between(
            Vec3::new(0.0, 0.5, 0.5),
            Vec3::new(1.0, 0.5, 0.5),
            0.2,
            3.0,
            Vec3::ZERO,
            Vec3::ONE,
        )
        .unwrap(),
    )
}

pub fn blob() -> Density {
    Density::Blobs(Blobs {
        blobs: vec![Blob::new(
            Vec3::new(0.5, 0.45, 0.5),
            0.15,
            6.0,
            Vec3::ZERO,
            Vec3::ONE,
        )],
    })
}

/// 8^3 grid of 0.3 with one voxel of 16.
pub fn dense_voxel() -> Density {
    let mut data = vec![0.3f32; 512];
    data[(4 * 8 + 4) * 8 + 4] = 16.0;
    Density::Grid(VoxelGrid::new([8, 8, 8], data).unwrap())
}

/// A smooth 6x5x7 grid.
pub fn smooth_grid() -> Density {
    let (nx, ny, nz) = (6usize, 5usize, 7usize);
    let mut data = Vec::with_capacity(nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                data.push(
                    1.0 + 0.8 * ((i as f32 * 0.9).sin() * (j as f32 * 1.3 + k as f32 * 0.4).cos()),
                );
            }
        }
    }
    Density::Grid(VoxelGrid::new([nx as u32, ny as u32, nz as u32], data).unwrap())
}

fn diag_ray() -> Ray {
    let o = Vec3::new(-0.3, 0.05, 0.1);
    let d = (Vec3::new(1.2, 0.93, 0.85) - o).normalize();
    Ray::new(o, d)
}

/// The fields of issue 4: constant, ramp, blob, dense voxel, chromatic, a
/// segment starting inside and ending outside, and a rotated/scaled grid.
pub fn cases() -> Vec<Case> {
    let grey = Rgb::splat(1.0);
    let through_voxel = {
        let target = Vec3::new(4.6 / 8.0, 4.4 / 8.0, 4.5 / 8.0);
        let o = Vec3::new(-0.1, 0.2, 0.3);
        Ray::new(o, (target - o).normalize())
    };
    let l2w = glam::Affine3A::from_scale_rotation_translation(
        Vec3::new(2.0, 0.5, 1.5),
        glam::Quat::from_rotation_y(0.6) * glam::Quat::from_rotation_x(-0.3),
        Vec3::new(1.0, -2.0, 0.5),
    );
    let transformed = Placement::from_local_to_world(l2w);
    let centre = l2w.transform_point3(Vec3::splat(0.5));
    vec![
        Case {
            name: "constant",
            medium: het(Density::Constant(ConstantDensity(1.5)), grey, unit_box()),
            ray: Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X),
            t0: 0.0,
            t1: f32::INFINITY,
        },
        Case {
            name: "ramp",
            medium: het(ramp(), grey, unit_box()),
            ray: diag_ray(),
            t0: 0.0,
            t1: 3.0,
        },
        Case {
            name: "blob",
            medium: het(blob(), grey, unit_box()),
            ray: diag_ray(),
            t0: 0.0,
            t1: 3.0,
        },
        Case {
            name: "dense-voxel",
            medium: het(dense_voxel(), grey, unit_box()),
            ray: through_voxel,
            t0: 0.0,
            t1: 3.0,
        },
        Case {
            name: "chromatic",
            medium: het(blob(), Rgb::new(0.3, 0.7, 1.5), unit_box()),
            ray: diag_ray(),
            t0: 0.0,
            t1: 3.0,
        },
        Case {
            name: "inside-out",
            medium: het(smooth_grid(), grey, unit_box()),
            ray: Ray::new(
                Vec3::new(0.45, 0.5, 0.55),
                Vec3::new(1.0, 0.3, -0.2).normalize(),
            ),
            t0: 0.0,
            t1: 5.0,
        },
        Case {
            name: "transformed-grid",
            medium: het(smooth_grid(), grey, transformed),
            ray: Ray::new(
                centre - Vec3::new(3.0, 0.2, 0.4),
                Vec3::new(3.0, 0.2, 0.4).normalize(),
            ),
            t0: 0.5,
            t1: 5.0,
        },
    ]
}

/// Running mean, variance and fourth central moment, in f64.
#[derive(Clone, Debug, Default)]
pub struct Moments {
    pub n: u64,
    pub sum: f64,
    pub values: Vec<f64>,
}

impl Moments {
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        self.sum += x;
        self.values.push(x);
    }
    pub fn mean(&self) -> f64 {
        self.sum / self.n as f64
    }
    pub fn var(&self) -> f64 {
        let m = self.mean();
        self.values.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (self.n as f64 - 1.0)
    }
    pub fn stderr(&self) -> f64 {
        (self.var() / self.n as f64).sqrt()
    }
    /// Standard error of the sample variance: sqrt((m4 - s^4 (n-3)/(n-1)) / n).
    pub fn var_stderr(&self) -> f64 {
        let m = self.mean();
        let n = self.n as f64;
        let m4 = self.values.iter().map(|x| (x - m).powi(4)).sum::<f64>() / n;
        let s2 = self.var();
        ((m4 - s2 * s2 * (n - 3.0) / (n - 1.0)).max(0.0) / n).sqrt()
    }
}

/// `|mean - truth| <= 4 stderr + float32 rounding of one estimate`
/// (2e-5 relative + 1e-7 absolute: a handful of f32 operations per estimate;
/// needed where the estimator has zero variance).
pub fn agrees(m: &Moments, truth: f64) -> bool {
    (m.mean() - truth).abs() <= 4.0 * m.stderr() + 2e-5 * truth.abs() + 1e-7
}

/// One-sided test of `var(a) <= var(b)`: passes unless `var(a) - var(b)`
/// exceeds 4 standard errors of the difference (independent samples).
pub fn var_at_most(a: &Moments, b: &Moments) -> bool {
    let se = (a.var_stderr().powi(2) + b.var_stderr().powi(2)).sqrt();
    a.var() - b.var() <= 4.0 * se + 1e-12
}

/// Upper standard normal quantile z with P(Z > z) = p (bisection on erfc).
pub fn normal_upper_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 0.5 * erfc(mid / std::f64::consts::SQRT_2) > p {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

/// Sidak-corrected per-test significance for `m` tests at family level `alpha`.
pub fn sidak(alpha: f64, m: usize) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / m as f64)
}

/// Kolmogorov-Smirnov statistic of samples against Uniform(0, 1).
pub fn ks_uniform(mut u: Vec<f64>) -> f64 {
    u.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = u.len() as f64;
    let mut d = 0.0f64;
    for (i, &x) in u.iter().enumerate() {
        d = d.max((i as f64 + 1.0) / n - x).max(x - i as f64 / n);
    }
    d
}

/// Asymptotic KS critical value at significance `alpha`: sqrt(-ln(alpha/2) / (2n)).
pub fn ks_critical(alpha: f64, n: usize) -> f64 {
    (-(alpha / 2.0).ln() / (2.0 * n as f64)).sqrt()
}

/// Write a diagnostics table under the cargo target tmp dir (integration tests only).
pub fn write_diagnostics(name: &str, text: &str) {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("estimator-diagnostics");
    let _ = std::fs::create_dir_all(&dir);
    let _ = std::fs::write(dir.join(format!("{name}.txt")), text);
}

pub fn no_stats() -> MediumStats {
    MediumStats::default()
}
