//! Transmittance estimators per field: nanoseconds per estimate (criterion),
//! density lookups per estimate, variance (or MSE for the biased marcher) and
//! compute efficiency `1 / (variance x time)`.
//!
//! Run with `cargo bench --bench estimators`; the table is printed and written
//! to `target/criterion/estimators-table.md`.

use criterion::Criterion;
use std::hint::black_box;
use std::time::Duration;
use voltrace::estimator::{MediumStats, ResidualControl, TransmittanceEstimator, transmittance};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{
    Blob, Blobs, ConstantDensity, Density, Heterogeneous, MajorantKind, Medium, MediumParams,
    Placement, Ramp, VoxelGrid,
};
use voltrace::sampling::Sampler;

struct Field {
    name: &'static str,
    medium: Medium,
    ray: Ray,
}

fn medium(density: Density, kind: MajorantKind) -> Medium {
    Medium::Heterogeneous(Heterogeneous::new(
        density,
        1.0,
        MediumParams::new(Rgb::splat(0.3), Rgb::splat(0.7)),
        Placement::from_bounds(Vec3::ZERO, Vec3::ONE),
        kind,
    ))
}

fn fields() -> Vec<Field> {
    let o = Vec3::new(-0.3, 0.05, 0.1);
    let diag = Ray::new(o, (Vec3::new(1.2, 0.93, 0.85) - o).normalize());
    let mut dense = vec![0.3f32; 512];
    dense[(4 * 8 + 4) * 8 + 4] = 16.0;
    let dense = || Density::Grid(VoxelGrid::new([8, 8, 8], dense.clone()).unwrap());
    let vo = Vec3::new(-0.1, 0.2, 0.3);
    let voxel_ray = Ray::new(
        vo,
        (Vec3::new(4.6 / 8.0, 4.4 / 8.0, 4.5 / 8.0) - vo).normalize(),
    );
    let grid = MajorantKind::default();
    vec![
        Field {
            name: "constant",
            medium: medium(Density::Constant(ConstantDensity(1.5)), grid),
            ray: Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X),
        },
        Field {
            name: "ramp",
            medium: medium(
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
                ),
                grid,
            ),
            ray: diag,
        },
        Field {
            name: "blob",
            medium: medium(
                Density::Blobs(Blobs {
                    blobs: vec![Blob::new(
                        Vec3::new(0.5, 0.45, 0.5),
                        0.15,
                        6.0,
                        Vec3::ZERO,
                        Vec3::ONE,
                    )],
                }),
                grid,
            ),
            ray: diag,
        },
        Field {
            name: "dense-voxel",
            medium: medium(dense(), grid),
            ray: voxel_ray,
        },
        Field {
            name: "dense-voxel/global",
            medium: medium(dense(), MajorantKind::Global),
            ray: voxel_ray,
        },
    ]
}

fn estimators() -> Vec<(&'static str, TransmittanceEstimator)> {
    vec![
        ("delta", TransmittanceEstimator::DeltaTracking),
        ("ratio", TransmittanceEstimator::RatioTracking),
        (
            "residual-mean",
            TransmittanceEstimator::ResidualRatioTracking {
                control: ResidualControl::Mean,
            },
        ),
        (
            "residual-min",
            TransmittanceEstimator::ResidualRatioTracking {
                control: ResidualControl::Min,
            },
        ),
        (
            "ray-march-0.1",
            TransmittanceEstimator::RayMarching { step: 0.1 },
        ),
        (
            "ray-march-0.025",
            TransmittanceEstimator::RayMarching { step: 0.025 },
        ),
        (
            "unbiased-ray-march",
            TransmittanceEstimator::UnbiasedRayMarching,
        ),
    ]
}

/// Median of criterion's estimate for `id`, in ns, from its JSON output.
fn criterion_median(id: &str) -> Option<f64> {
    let path = std::path::Path::new("target/criterion")
        .join(id.replace('/', "_"))
        .join("new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let at = text.find("\"median\"")?;
    let rest = &text[at..];
    let p = rest.find("\"point_estimate\":")? + "\"point_estimate\":".len();
    let end = rest[p..].find([',', '}'])?;
    rest[p..p + end].trim().parse().ok()
}

fn main() {
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_millis(1200))
        .warm_up_time(Duration::from_millis(300))
        .sample_size(20);
    let fields = fields();
    let mut rows = Vec::new();
    for f in &fields {
        let truth = (-f.medium.optical_depth(&f.ray, 0.0, 3.0).x as f64).exp();
        for (name, est) in estimators() {
            if f.name.ends_with("/global") && !matches!(name, "delta" | "ratio" | "residual-mean") {
                continue;
            }
            let id = format!("transmittance/{}/{}", f.name.replace('/', "-"), name);
            let mut s = Sampler::from_seed(1);
            let mut stats = MediumStats::default();
            c.bench_function(&id, |b| {
                b.iter(|| {
                    black_box(transmittance(
                        est,
                        &f.medium,
                        black_box(&f.ray),
                        0.0,
                        3.0,
                        &mut s,
                        &mut stats,
                    ))
                })
            });
            // Variance, bias and lookups from an independent run.
            let n = 20_000;
            let mut s = Sampler::from_seed(2);
            let mut stats = MediumStats::default();
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let t =
                    transmittance(est, &f.medium, &f.ray, 0.0, 3.0, &mut s, &mut stats).x as f64;
                sum += t;
                sum2 += t * t;
            }
            let mean = sum / n as f64;
            let var = (sum2 / n as f64 - mean * mean).max(0.0) * n as f64 / (n as f64 - 1.0);
            let mse = var
                + if est.is_unbiased() {
                    0.0
                } else {
                    (mean - truth).powi(2)
                };
            rows.push((
                f.name,
                name,
                id,
                stats.density_lookups as f64 / n as f64,
                var,
                mse,
                est.is_unbiased(),
            ));
        }
    }
    c.final_summary();
    let mut table = String::from(
        "| field | estimator | ns/estimate | lookups/estimate | variance | MSE | efficiency 1/(MSE x s) |\n|---|---|---|---|---|---|---|\n",
    );
    for (field, name, id, lookups, var, mse, _unbiased) in &rows {
        let ns = criterion_median(id).unwrap_or(f64::NAN);
        let eff = 1.0 / (mse * ns * 1e-9);
        table.push_str(&format!(
            "| {field} | {name} | {ns:.0} | {lookups:.1} | {var:.3e} | {mse:.3e} | {} |\n",
            if *mse == 0.0 {
                "inf (zero variance)".into()
            } else {
                format!("{eff:.3e}")
            }
        ));
    }
    println!("\n{table}");
    let _ = std::fs::create_dir_all("target/criterion");
    let _ = std::fs::write("target/criterion/estimators-table.md", &table);
}
