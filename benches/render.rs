//! Whole renders: paths per second for the default scene (grey homogeneous
//! fog) and for the shipped chromatic scene (heterogeneous, extinction
//! differing per channel) with each free-flight estimator, and for a
//! chromatic homogeneous variant of it (small resolution, few samples, so
//! that one iteration stays short).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use voltrace::app::load_scene;
use voltrace::render::{NoProgress, render};
use voltrace::scene::{Overrides, build};

fn default_scene(c: &mut Criterion) {
    let ov = Overrides {
        spp: Some(4),
        resolution: Some((80, 60)),
        ..Default::default()
    };
    let scene = load_scene(None, &ov).expect("default scene");
    let paths = 80 * 60 * 4;
    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    g.throughput(Throughput::Elements(paths));
    g.bench_function("default_scene_80x60x4spp", |b| {
        b.iter(|| black_box(render(&scene, &NoProgress).image.mean.len()))
    });
    g.finish();
}

fn chromatic_scene(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let file = dir.join("chromatic.toml");
    let text = std::fs::read_to_string(&file).expect("scenes/chromatic.toml");
    // The same room with a homogeneous chromatic medium in the box.
    let homogeneous = text.replace(
        "type = \"heterogeneous\"\ndensity",
        "type = \"homogeneous\"\n_density",
    );
    let homogeneous = homogeneous
        .lines()
        .filter(|l| {
            !(l.starts_with("_density")
                || l.starts_with("  {")
                || l.starts_with("] }")
                || l.starts_with("bounds"))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    g.throughput(Throughput::Elements(64 * 64 * 4));
    for (name, text, ff) in [
        ("chromatic_heterogeneous_spectral", &text, "spectral"),
        ("chromatic_heterogeneous_delta", &text, "delta"),
        ("chromatic_homogeneous", &homogeneous, "delta"),
    ] {
        let ov = Overrides {
            spp: Some(4),
            resolution: Some((64, 64)),
            free_flight: Some(ff.into()),
            ..Default::default()
        };
        let scene = build::from_str(text, &dir, &file, &ov).expect("chromatic scene");
        g.bench_function(format!("{name}_64x64x4spp"), |b| {
            b.iter(|| black_box(render(&scene, &NoProgress).image.mean.len()))
        });
    }
    g.finish();
}

#[path = "support/mod.rs"]
mod support;

criterion_group! {
    name = benches;
    config = support::config();
    targets = default_scene, chromatic_scene
}
criterion_main!(benches);
