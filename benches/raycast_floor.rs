//! The ray-cast floor of the peer benchmark (benches/peer/README.md): ns per
//! incoherent closest-hit ray of a bare obvhs traversal (obvhs's own
//! `CwBvh::ray_traverse` and Moller-Trumbore triangle test, triangles stored
//! in BVH order, no index indirection, no hit record) on each peer scene's
//! geometry, next to voltrace's `Geometry::intersect` on the same rays (its
//! conservative box test, watertight triangle test and surface-hit record).
//!
//! Rays are drawn like a path tracer's secondary rays: half start at uniform
//! points inside the medium cube (the scenes' null-boundary mesh) in uniform
//! directions (phase-function scattering and shadow rays), half at uniform
//! points on the surfaces (area-weighted triangles, offset along the normal
//! to the side the ray leaves from) in cosine-weighted directions (diffuse
//! bounces). Every ray has an infinite extent. Scenes of at most 64
//! triangles also get `brute_force`: obvhs's triangle test on every triangle,
//! no tree (what the traversal's fixed cost is worth on a medium box).
//!
//! Time is the benchmark thread's CPU time (`clock_gettime` with
//! `CLOCK_THREAD_CPUTIME_ID`, through the `cpu-time` crate), not wall time,
//! so that the floor stays meaningful on a machine loaded by other work.
//!
//! Run: `cargo bench --bench raycast_floor` (after
//! `python3 scenes/peer/make_assets.py`; scenes whose assets are missing are
//! skipped). One thread. Besides criterion's estimates it writes
//! `target/peer/raycast_floor.json` (triangles and rays per iteration per
//! scene), which benches/peer/bench.py reads to turn criterion's ns per
//! iteration into ns per ray.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use cpu_time::ThreadTime;
use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3A;
use obvhs::BvhBuildParams;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::{Ray as ObRay, RayHit};
use obvhs::triangle::Triangle;

use voltrace::geometry::{Accel, FLAT_MAX, Layout};
use voltrace::material::Material;
use voltrace::math::{Ray, Vec3};
use voltrace::sampling::Sampler;
use voltrace::sampling::warp::{cosine_hemisphere, uniform_sphere};
use voltrace::scene::Scene;
use voltrace::scene::build::{Overrides, load};

/// Rays per criterion iteration.
const RAYS: usize = 20_000;
/// The peer scenes (scenes/peer/peer-NAME.toml).
const SCENES: [&str; 4] = ["fog", "smoke", "thick", "mesh"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// An orthonormal basis around unit `n` (Duff et al. 2017, "Building an
/// Orthonormal Basis, Revisited").
fn basis(n: Vec3) -> (Vec3, Vec3) {
    let s = 1f32.copysign(n.z);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + s * n.x * n.x * a, s * b, -s * n.x),
        Vec3::new(b, s + n.y * n.y * a, -n.y),
    )
}

/// Secondary rays of the kind described in the file comment.
fn secondary_rays(scene: &Scene, seed: u64) -> Vec<Ray> {
    let g = &scene.geometry;
    let tris = g.triangles();
    // The medium cube: the triangles of the null-material meshes.
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for m in 0..g.mesh_count() {
        if scene.surfaces[m as usize].material == Material::Null {
            for p in g.mesh_prims(m) {
                for v in g.triangle(p) {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
    }
    assert!(lo.x < hi.x, "a peer scene has a null-boundary medium cube");
    // Area-weighted triangle selection through the cumulative areas.
    let mut cdf = Vec::with_capacity(tris.len());
    let mut total = 0.0f64;
    for p in 0..tris.len() as u32 {
        total += g.triangle_area(p);
        cdf.push(total);
    }
    let scale = g.bounds().map_or(1.0, |(a, b)| (b - a).length());
    let mut rng = Sampler::from_seed(seed);
    (0..RAYS)
        .map(|i| {
            if i % 2 == 0 {
                let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                Ray::new(lo + (hi - lo) * u, uniform_sphere(rng.next_2d()))
            } else {
                let x = rng.next_f32() as f64 * total;
                let p = cdf.partition_point(|&c| c < x).min(tris.len() - 1);
                let [a, b, c] = tris[p];
                let (mut s, mut t) = (rng.next_f32(), rng.next_f32());
                if s + t > 1.0 {
                    (s, t) = (1.0 - s, 1.0 - t);
                }
                let q = a + (b - a) * s + (c - a) * t;
                let mut n = (b - a).cross(c - a).normalize();
                if rng.next_f32() < 0.5 {
                    n = -n;
                }
                let (bx, by) = basis(n);
                let l = cosine_hemisphere(rng.next_2d());
                let d = (bx * l.x + by * l.y + n * l.z).normalize();
                Ray::new(q + n * (1e-4 * scale), d)
            }
        })
        .collect()
}

/// A criterion measurement of the benchmark thread's CPU time (the
/// `cpu-time` crate: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on Linux).
struct ThreadCpu;

impl Measurement for ThreadCpu {
    type Intermediate = ThreadTime;
    type Value = u64;
    fn start(&self) -> ThreadTime {
        ThreadTime::now()
    }
    fn end(&self, start: ThreadTime) -> u64 {
        start.elapsed().as_nanos() as u64
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

/// Formats nanoseconds of CPU time (and elements per CPU second).
struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (div, unit) = if typical < 1e3 {
            (1.0, "ns cpu")
        } else if typical < 1e6 {
            (1e3, "us cpu")
        } else if typical < 1e9 {
            (1e6, "ms cpu")
        } else {
            (1e9, "s cpu")
        };
        values.iter_mut().for_each(|v| *v /= div);
        unit
    }
    fn scale_throughputs(&self, _typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        let n = match t {
            Throughput::Elements(n) | Throughput::Bytes(n) | Throughput::BytesDecimal(n) => *n,
            _ => 1,
        } as f64;
        values.iter_mut().for_each(|v| *v = n * 1e3 / *v);
        "M/cpu-s"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

fn bench(c: &mut Criterion<ThreadCpu>) {
    let mut meta = Vec::new();
    for name in SCENES {
        let file = root().join(format!("scenes/peer/peer-{name}.toml"));
        let scene = match load(&file, &Overrides::default()) {
            Ok(s) => s,
            Err(e) => {
                eprintln!(
                    "raycast_floor: skipping {name}: {e} (run python3 scenes/peer/make_assets.py)"
                );
                continue;
            }
        };
        let tris: Vec<Triangle> = scene
            .geometry
            .triangles()
            .iter()
            .map(|t| Triangle {
                v0: t[0].into(),
                v1: t[1].into(),
                v2: t[2].into(),
            })
            .collect();
        // The preset voltrace builds with (geometry/accel.rs).
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let bvh_tris: Vec<Triangle> = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        let rays = secondary_rays(&scene, 17);
        let ob_rays: Vec<ObRay> = rays
            .iter()
            .map(|r| ObRay::new_inf(Vec3A::from(r.o), Vec3A::from(r.d)))
            .collect();
        // Both traversals must agree on what is hit (up to rays grazing edges).
        let ob_hits = ob_rays
            .iter()
            .filter(|r| {
                let mut hit = RayHit::none();
                bvh.ray_traverse(**r, &mut hit, |ray, id| bvh_tris[id].intersect(ray))
            })
            .count();
        let vt_hits = rays
            .iter()
            .filter(|r| scene.geometry.intersect(r, 0.0, f32::INFINITY).is_some())
            .count();
        eprintln!(
            "raycast_floor: {name}: {} triangles, {RAYS} rays, hits obvhs {ob_hits} voltrace {vt_hits}",
            tris.len()
        );
        meta.push(format!(
            "\"{name}\": {{\"triangles\": {}, \"rays\": {RAYS}, \"hits_obvhs\": {ob_hits}, \"hits_voltrace\": {vt_hits}}}",
            tris.len()
        ));

        let mut g = c.benchmark_group(format!("raycast_floor_{name}"));
        g.throughput(Throughput::Elements(RAYS as u64));
        g.sample_size(20);
        g.bench_function("obvhs", |b| {
            b.iter(|| {
                let mut sum = 0.0f32;
                for r in &ob_rays {
                    let mut hit = RayHit::none();
                    if bvh.ray_traverse(*r, &mut hit, |ray, id| bvh_tris[id].intersect(ray)) {
                        sum += hit.t;
                    }
                }
                black_box(sum)
            })
        });
        g.bench_function("voltrace", |b| {
            b.iter(|| {
                let mut sum = 0.0f32;
                for r in &rays {
                    if let Some(h) = scene.geometry.intersect(r, 0.0, f32::INFINITY) {
                        sum += h.t;
                    }
                }
                black_box(sum)
            })
        });
        // voltrace's own accelerator in both layouts, without the surface
        // hit record (`Geometry::intersect` above uses the one `Accel::new`
        // picks: the flat one up to `FLAT_MAX` triangles).
        for layout in [Layout::Tree, Layout::Flat] {
            if layout == Layout::Flat && tris.len() > 4 * FLAT_MAX {
                continue;
            }
            let accel = Accel::with_layout(scene.geometry.triangles(), layout);
            g.bench_function(format!("accel_{layout:?}").to_lowercase(), |b| {
                b.iter(|| {
                    let mut sum = 0.0f32;
                    for r in &rays {
                        if let Some(h) = accel.intersect(r, 0.0, f32::INFINITY) {
                            sum += h.t;
                        }
                    }
                    black_box(sum)
                })
            });
        }
        if tris.len() <= 64 {
            // Few triangles (a medium box over a floor): every triangle tested,
            // no tree at all, for comparison with the traversal's fixed cost.
            g.bench_function("brute_force", |b| {
                b.iter(|| {
                    let mut sum = 0.0f32;
                    for r in &ob_rays {
                        let t = tris
                            .iter()
                            .map(|tri| tri.intersect(r))
                            .fold(f32::INFINITY, f32::min);
                        if t.is_finite() {
                            sum += t;
                        }
                    }
                    black_box(sum)
                })
            });
        }
        g.finish();
    }
    write_meta(&meta);
}

fn write_meta(entries: &[String]) {
    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"))
        .join("peer");
    let path: &Path = &dir.join("raycast_floor.json");
    let text = format!("{{\n  {}\n}}\n", entries.join(",\n  "));
    if let Err(e) = std::fs::create_dir_all(&dir).and_then(|_| std::fs::write(path, text)) {
        eprintln!("raycast_floor: cannot write {}: {e}", path.display());
    }
}

#[path = "support/mod.rs"]
mod support;

criterion_group! {
    name = benches;
    config = support::config().with_measurement(ThreadCpu);
    targets = bench
}
criterion_main!(benches);
