//! Part and checkpoint files at scale: bytes per pixel of the film, size,
//! write and read time of a 1920x1080 checkpoint, and the time to merge 64
//! parts (64 crops of a 1920x1080 render; 64 sample ranges of a 320x240
//! one). Prints a table; statistics are synthetic (a few samples per pixel)
//! since only the sizes matter for these costs.
//!
//! `cargo bench --bench parts` (writes about 1.6 GB under target/bench-parts).

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::Vec3;
use voltrace::film::{PixelStats, Rect};
use voltrace::integrator::Counters;
use voltrace::render::identity::Identity;
use voltrace::render::part::{self, Info, Kind};
use voltrace::render::{Job, RenderState, merge};

fn identity() -> Identity {
    Identity {
        build: "bench".into(),
        scene_hash: "0".into(),
        settings_hash: "0".into(),
        settings: vec![],
        seed: 0,
    }
}

fn info(kind: Kind) -> Info {
    Info {
        kind,
        identity: identity(),
        scene_file: "<bench>".into(),
        medium_names: vec![],
        header: vec![],
        preview_exposure: 0.0,
        setup_time_s: 0.0,
    }
}

/// A finished state of `job` with pseudo-random samples.
fn state(job: Job) -> RenderState {
    let mut s = RenderState::new(job, 0);
    let n = s.job.range_len();
    let mut r = 0x2545_f491_4f6c_dd1du64 ^ (s.job.crop.x0 as u64 * 31 + s.job.samples.start as u64);
    let (w, h) = (s.film.width(), s.film.height());
    for y in 0..h {
        for x in 0..w {
            let p: &mut PixelStats = s.film.pixel_mut(x, y);
            for _ in 0..n {
                r = r
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (r >> 40) as f32 / (1u64 << 24) as f32;
                p.add(Vec3::new(u, u * u, 1.0 - u));
            }
        }
    }
    s.tile_done.iter_mut().for_each(|d| *d = n);
    s.counters = Counters::new(0);
    s
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Runs `f`; returns its result and its wall time, and adds its process CPU
/// time (all threads, user + system) to `CPU`.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let c0 = voltrace::study::machine::process_cpu_time_s().unwrap_or(0.0);
    let t = Instant::now();
    let r = f();
    let wall = t.elapsed().as_secs_f64();
    let c1 = voltrace::study::machine::process_cpu_time_s().unwrap_or(0.0);
    CPU.with(|c| c.borrow_mut().push(c1 - c0));
    (r, wall)
}

thread_local! {
    static CPU: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Median CPU seconds of the timed calls since the last call.
fn cpu_median() -> f64 {
    CPU.with(|c| median(std::mem::take(&mut *c.borrow_mut())))
}

fn size(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

fn main() {
    // Criterion passes --bench; nothing to parse.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-parts");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    println!("| what | value |");
    println!("|---|---|");
    println!(
        "| film: bytes per pixel (`size_of::<PixelStats>()`) | {} |",
        std::mem::size_of::<PixelStats>()
    );

    // A 1920x1080 checkpoint.
    let job = Job::with_size(1920, 1080, 64, Some(0..4), None).unwrap();
    let s = state(job);
    let ck = dir.join("ck.npz");
    let mut writes = Vec::new();
    for _ in 0..3 {
        let (r, t) = timed(|| part::write(&ck, &s, &info(Kind::Checkpoint)));
        r.unwrap();
        writes.push(t);
    }
    let write_cpu = cpu_median();
    let mut reads = Vec::new();
    for _ in 0..3 {
        let (r, t) = timed(|| part::read(&ck));
        assert_eq!(r.unwrap().state.film, s.film);
        reads.push(t);
    }
    let read_cpu = cpu_median();
    let bytes = size(&ck);
    println!(
        "| 1920x1080 checkpoint: size | {:.1} MB ({:.1} bytes/pixel) |",
        bytes as f64 / 1e6,
        bytes as f64 / (1920.0 * 1080.0)
    );
    println!(
        "| 1920x1080 checkpoint: write (median of 3) | {:.2} s wall, {:.2} s CPU |",
        median(writes),
        write_cpu
    );
    println!(
        "| 1920x1080 checkpoint: read and check (median of 3) | {:.2} s wall, {:.2} s CPU |",
        median(reads),
        read_cpu
    );
    drop(s);

    // 64 crops of 1920x1080 (an 8x8 grid), merged.
    let mut paths = Vec::new();
    for ty in 0..8u32 {
        for tx in 0..8u32 {
            let crop = Rect {
                x0: tx * 240,
                y0: ty * 135,
                x1: (tx + 1) * 240,
                y1: (ty + 1) * 135,
            };
            let job = Job::with_size(1920, 1080, 2, None, Some(crop)).unwrap();
            let p = dir.join(format!("crop{tx}-{ty}.npz"));
            part::write(&p, &state(job), &info(Kind::Part)).unwrap();
            paths.push(p);
        }
    }
    let total: u64 = paths.iter().map(|p| size(p)).sum();
    let mut times = Vec::new();
    for _ in 0..3 {
        let (m, t) = timed(|| merge::merge(&paths));
        assert!(m.unwrap().state.is_complete());
        times.push(t);
    }
    println!(
        "| merge 64 crops of 1920x1080 ({:.0} MB of parts; median of 3) | {:.2} s wall, {:.2} s CPU |",
        total as f64 / 1e6,
        median(times),
        cpu_median()
    );
    paths.iter().for_each(|p| {
        let _ = std::fs::remove_file(p);
    });

    // 64 sample ranges of 320x240, one sample each.
    let mut paths = Vec::new();
    for i in 0..64u32 {
        let job = Job::with_size(320, 240, 64, Some(i..i + 1), None).unwrap();
        let p = dir.join(format!("range{i}.npz"));
        part::write(&p, &state(job), &info(Kind::Part)).unwrap();
        paths.push(p);
    }
    let total: u64 = paths.iter().map(|p| size(p)).sum();
    let mut times = Vec::new();
    for _ in 0..3 {
        let (m, t) = timed(|| merge::merge(&paths));
        assert!(m.unwrap().state.is_complete());
        times.push(t);
    }
    println!(
        "| merge 64 sample ranges of 320x240 ({:.0} MB of parts; median of 3) | {:.2} s wall, {:.2} s CPU |",
        total as f64 / 1e6,
        median(times),
        cpu_median()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
