//! One render of a study with its timings, the study-wide progress bar, and
//! the renders kept in `cache/` (the repeats of an unfinished budget point
//! and those at the false-colour budget).
//!
//! Timing: `wall_s` is the renderer's own wall clock (scene loading
//! excluded); `cpu_s` is the process CPU time
//! ([`super::machine::process_cpu_time_s`]) across the render.

use super::machine;
use super::plan::io;
use crate::error::Result;
use crate::film::Image;
use crate::output::{self, RenderMetadata};
use crate::render::{self, Progress};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The study-wide progress bar (samples over the whole study).
pub(super) struct Bar {
    bar: Option<indicatif::ProgressBar>,
}

impl Bar {
    pub(super) fn new(quiet: bool) -> Self {
        if quiet {
            return Self { bar: None };
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(0),
            indicatif::ProgressDrawTarget::stderr(),
        );
        let style = indicatif::ProgressStyle::with_template(
            "study [{elapsed_precise}] {wide_bar} {percent}% (ETA {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
        bar.set_style(style);
        Self { bar: Some(bar) }
    }
    pub(super) fn add(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc_length(n);
        }
    }
    pub(super) fn message(&self, m: String) {
        if let Some(b) = &self.bar {
            b.set_message(m);
        }
    }
    pub(super) fn note(&self, m: &str) {
        if let Some(b) = &self.bar {
            b.println(m);
        }
    }
    pub(super) fn done(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for Bar {
    fn advance(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
        }
    }
}

/// One render with its timings.
pub(super) struct Measured {
    pub(super) image: Image,
    pub(super) row_counts: [u64; 8],
    pub(super) wall_s: f64,
    pub(super) cpu_s: f64,
}

pub(super) fn render_measured(scene: &Scene, bar: &Bar) -> Measured {
    let c0 = machine::process_cpu_time_s();
    let out = render::render(scene, bar);
    let c1 = machine::process_cpu_time_s();
    let m = &out.counters.media;
    let sum = |f: &dyn Fn(usize) -> u64| (0..m.len()).map(f).sum::<u64>();
    Measured {
        row_counts: [
            out.counters.paths,
            out.counters.rays,
            sum(&|i| m[i].density_lookups),
            sum(&|i| m[i].tentative_collisions),
            sum(&|i| m[i].null_collisions),
            sum(&|i| m[i].real_collisions),
            sum(&|i| m[i].majorant_violations),
            out.nonfinite,
        ],
        image: out.image,
        wall_s: out.render_time_s,
        cpu_s: match (c0, c1) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        },
    }
}

pub(super) fn pixels_samples(scene: &Scene) -> u64 {
    scene.settings.width as u64
        * scene.settings.height as u64
        * render::samples_per_pixel(scene) as u64
}

pub(super) fn cache_path(out: &Path, config: &str, point: usize, repeat: u32) -> PathBuf {
    out.join("cache")
        .join(config)
        .join(format!("p{point}_r{repeat}.exr"))
}

pub(super) fn write_cache(path: &Path, image: &Image, seed: u64, spp: u32) -> Result<()> {
    if let Some(p) = path.parent() {
        std::fs::create_dir_all(p).map_err(io(p))?;
    }
    let meta = RenderMetadata {
        seed,
        spp,
        version: env!("CARGO_PKG_VERSION").into(),
        ..RenderMetadata::default()
    };
    output::write_exr(path, image, &meta)
}
