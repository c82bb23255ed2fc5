//! Progress reports on stderr behind the [`Progress`] trait, so that tests
//! and `--quiet` runs stay silent: a bar for people ([`BarProgress`]) and one
//! JSON object per line for programs ([`JsonProgress`]).

use std::io::Write;
use std::sync::Mutex;

use crate::render::{PassReport, Progress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How a render reports progress (`--progress`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ProgressMode {
    /// A progress bar with samples/s and the time left.
    #[default]
    Bar,
    /// One JSON line per pass on stderr.
    Json,
    /// Nothing.
    None,
}

impl ProgressMode {
    /// Parses `bar`, `json` or `none`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "bar" => Some(Self::Bar),
            "json" => Some(Self::Json),
            "none" => Some(Self::None),
            _ => None,
        }
    }
}

/// Samples done, rate and ETA on stderr.
pub struct BarProgress {
    bar: ProgressBar,
}

impl BarProgress {
    /// A bar labelled `label`.
    pub fn new(label: &str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} samples ({per_sec}, {msg})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        Self { bar }
    }
}

fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, s / 60 % 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

impl Progress for BarProgress {
    fn start(&self, total: u64) {
        self.bar.set_length(total);
        self.bar.set_position(0);
        self.bar.set_message("time left: measuring");
    }

    fn start_resumed(&self, total: u64, done: u64) {
        self.bar.set_length(total);
        self.bar.set_position(done);
        self.bar.reset_eta();
        self.bar.set_message("time left: measuring");
    }

    fn advance(&self, n: u64) {
        self.bar.inc(n);
    }

    fn pass(&self, r: &PassReport) {
        if let Some(eta) = r.eta_s {
            self.bar.set_message(format!(
                "{}/{} spp, time left {}",
                r.spp_done,
                r.spp_target,
                duration(eta)
            ));
        }
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// One JSON object per line on stderr (or any writer), for programs:
///
/// - `{"event":"start","samples_total":N,"samples_done":N}` once;
/// - `{"event":"pass","pass":K,"samples":[a,b],"spp_done":N,"spp_target":N,
///   "samples_done":N,"elapsed_s":X,"samples_per_s":X,"rel_stderr":X,
///   "eta_s":X}` after every pass (`samples_done` counts this run's pixel
///   samples; `rel_stderr` is the mean over pixels and channels with a
///   positive mean of `sqrt(variance of the mean) / mean`; `eta_s` may be
///   `null`);
/// - `{"event":"finish"}` at the end.
///
/// Other lines on stderr (the summary, warnings) do not start with `{`.
pub struct JsonProgress {
    out: Mutex<Box<dyn Write + Send>>,
}

impl Default for JsonProgress {
    fn default() -> Self {
        Self::new(Box::new(std::io::stderr()))
    }
}

impl JsonProgress {
    /// Lines go to `out`.
    pub fn new(out: Box<dyn Write + Send>) -> Self {
        Self {
            out: Mutex::new(out),
        }
    }

    fn line(&self, v: serde_json::Value) {
        if let Ok(mut w) = self.out.lock() {
            let _ = writeln!(w, "{v}");
            let _ = w.flush();
        }
    }
}

impl Progress for JsonProgress {
    fn start_resumed(&self, total: u64, done: u64) {
        self.line(serde_json::json!({
            "event": "start", "samples_total": total, "samples_done": done
        }));
    }

    fn start(&self, total: u64) {
        self.start_resumed(total, 0);
    }

    fn pass(&self, r: &PassReport) {
        self.line(serde_json::json!({
            "event": "pass",
            "pass": r.pass,
            "samples": [r.samples.0, r.samples.1],
            "spp_done": r.spp_done,
            "spp_target": r.spp_target,
            "samples_done": r.samples_done,
            "elapsed_s": r.elapsed_s,
            "samples_per_s": r.samples_per_s,
            "rel_stderr": r.rel_stderr,
            "eta_s": r.eta_s,
        }));
    }

    fn wants_error_estimate(&self) -> bool {
        true
    }

    fn finish(&self) {
        self.line(serde_json::json!({ "event": "finish" }));
    }
}
