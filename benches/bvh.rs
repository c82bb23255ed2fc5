//! BVH benches: build time and closest-hit / occlusion throughput on a noisy
//! UV sphere of 204,000 triangles, with incoherent random rays.
//!
//! Also the two layouts of `Accel` on few-triangle scenes (a medium box over
//! a floor with 0-10 more small boxes: 14-134 triangles), for the choice of
//! `FLAT_MAX`: unbounded closest-hit rays from inside the box, and closest-hit
//! queries bounded at 0.05 (a free flight in a dense homogeneous medium).
//!
//! Run: `cargo bench --bench bvh`. Throughput is reported per ray
//! (elements/s = rays/s).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

use voltrace::geometry::shapes::{box_mesh, quad, uv_sphere};
use voltrace::geometry::{Accel, Layout, Mesh};
use voltrace::math::{Ray, Vec3};
use voltrace::sampling::Sampler;
use voltrace::sampling::warp::uniform_sphere;

const RAYS: usize = 100_000;

fn noisy_sphere() -> Mesh {
    let mut m = uv_sphere(Vec3::ZERO, 1.0, 256, 400);
    let mut rng = Sampler::from_seed(7);
    for p in &mut m.positions {
        *p *= 1.0 + 0.02 * (rng.next_f32() - 0.5);
    }
    m
}

fn triangles(m: &Mesh) -> Vec<[Vec3; 3]> {
    (0..m.triangle_count()).map(|i| m.triangle(i)).collect()
}

/// Rays from a sphere of radius 3 toward random points inside the unit ball
/// (every one hits), and rays from the centre in uniform directions.
fn rays(seed: u64) -> (Vec<Ray>, Vec<Ray>) {
    let mut rng = Sampler::from_seed(seed);
    let outside = (0..RAYS)
        .map(|_| {
            let o = 3.0 * uniform_sphere(rng.next_2d());
            let target = uniform_sphere(rng.next_2d()) * rng.next_f32().cbrt();
            Ray::new(o, (target - o).normalize())
        })
        .collect();
    let inside = (0..RAYS)
        .map(|_| Ray::new(Vec3::ZERO, uniform_sphere(rng.next_2d())))
        .collect();
    (outside, inside)
}

fn bench(c: &mut Criterion) {
    let mesh = noisy_sphere();
    let tris = triangles(&mesh);
    assert!(tris.len() >= 100_000);
    let mut g = c.benchmark_group("bvh_build");
    g.sample_size(10);
    g.throughput(Throughput::Elements(tris.len() as u64));
    g.bench_function(format!("{}_tris", tris.len()), |b| {
        b.iter(|| black_box(Accel::new(black_box(&tris))))
    });
    g.finish();

    let accel = Accel::new(&tris);
    let (outside, inside) = rays(3);
    let mut g = c.benchmark_group("bvh_rays");
    g.sample_size(20);
    g.throughput(Throughput::Elements(RAYS as u64));
    g.bench_function("closest_hit_outside", |b| {
        b.iter_batched(
            || (),
            |_| {
                outside
                    .iter()
                    .filter(|r| accel.intersect(r, 0.0, f32::INFINITY).is_some())
                    .count()
            },
            BatchSize::SmallInput,
        )
    });
    g.bench_function("closest_hit_inside", |b| {
        b.iter(|| {
            inside
                .iter()
                .filter(|r| accel.intersect(r, 0.0, f32::INFINITY).is_some())
                .count()
        })
    });
    g.bench_function("occluded_outside", |b| {
        b.iter(|| {
            outside
                .iter()
                .filter(|r| accel.occluded(r, 0.0, f32::INFINITY))
                .count()
        })
    });
    g.finish();
    few_triangles(c);
}

/// A unit box over a floor and `boxes` more small boxes around it.
fn box_scene(boxes: usize) -> Vec<[Vec3; 3]> {
    let mut meshes = vec![
        box_mesh(Vec3::splat(-0.5), Vec3::splat(0.5)),
        quad(Vec3::new(-3.0, -0.5, -3.0), Vec3::Z * 6.0, Vec3::X * 6.0),
    ];
    let mut rng = Sampler::from_seed(5);
    for _ in 0..boxes {
        let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
        meshes.push(box_mesh(c - 0.1, c + 0.1));
    }
    meshes
        .iter()
        .flat_map(|m| (0..m.triangle_count()).map(|i| m.triangle(i)))
        .collect()
}

fn few_triangles(c: &mut Criterion) {
    let mut rng = Sampler::from_seed(9);
    let rays: Vec<Ray> = (0..20_000)
        .map(|_| {
            let o = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 0.9 - 0.45;
            Ray::new(o, uniform_sphere(rng.next_2d()))
        })
        .collect();
    let mut g = c.benchmark_group("few_triangles");
    g.sample_size(20);
    g.throughput(Throughput::Elements(rays.len() as u64));
    for boxes in [0, 1, 2, 4, 6, 10] {
        let tris = box_scene(boxes);
        for layout in [Layout::Tree, Layout::Flat] {
            let accel = Accel::with_layout(&tris, layout);
            for (kind, t_max) in [("unbounded", f32::INFINITY), ("bounded", 0.05)] {
                let name = format!("{}_tris_{layout:?}_{kind}", tris.len()).to_lowercase();
                g.bench_function(name, |b| {
                    b.iter(|| {
                        rays.iter()
                            .filter(|r| accel.intersect(r, 0.0, t_max).is_some())
                            .count()
                    })
                });
            }
        }
    }
    g.finish();
}

#[path = "support/mod.rs"]
mod support;

criterion_group! {
    name = benches;
    config = support::config();
    targets = bench
}
criterion_main!(benches);
