//! How many samples per pixel each pass takes.
//!
//! Pass sizes never change the image (pixel statistics are order-invariant),
//! only how often the loop can stop, report and checkpoint. A pass costs a
//! small fixed overhead (dispatching the tiles, merging counters, progress)
//! and, at its end, the time threads wait for the last tile; the waiting
//! sums to the same total as in one single pass (each pass's tail is that
//! pass's share of a tile), so only the fixed part grows with the number of
//! passes.
//!
//! The adaptive schedule ([`PassSize::Auto`]) starts with one sample per
//! pixel (a quick first image and rate), then at most doubles the pass size
//! each pass, aiming at passes of
//! `clamp(elapsed / 10, 2 s, 60 s)` but at least 100 times the measured
//! serial overhead of a pass (so that the overhead stays below 1%), and never
//! past the time limit or the next periodic checkpoint.

/// Pass size policy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PassSize {
    /// Adaptive (the module docs).
    #[default]
    Auto,
    /// A fixed number of samples per pixel per pass (the last pass may be
    /// smaller).
    Fixed(u32),
    /// One pass of the whole range (`--samples-per-pass all`). A render that
    /// writes an image without a checkpoint or time limit then runs tile by
    /// tile without a film ([`super::stream`]); the CLI's default when none
    /// of those is asked for.
    Whole,
}

/// Shortest pass aimed at, seconds.
pub const MIN_PASS_S: f64 = 2.0;
/// Longest pass aimed at, seconds.
pub const MAX_PASS_S: f64 = 60.0;
/// Passes aim at this many times their own serial overhead.
const OVERHEAD_FACTOR: f64 = 100.0;

/// The state of the pass-size policy over one run.
#[derive(Clone, Debug)]
pub struct Schedule {
    size: PassSize,
    last_n: u32,
    /// Samples per pixel per second over the last pass.
    rate: Option<f64>,
    /// Serial overhead of the last pass, seconds.
    overhead_s: f64,
}

impl Schedule {
    /// A schedule for `size`.
    pub fn new(size: PassSize) -> Self {
        Self {
            size,
            last_n: 0,
            rate: None,
            overhead_s: 0.0,
        }
    }

    /// Samples per pixel of the next pass: at least 1 and at most
    /// `remaining`. `elapsed_s` is the run's time so far; `time_left_s` and
    /// `checkpoint_left_s` the time to the time limit and to the next
    /// periodic checkpoint, if any.
    pub fn next(
        &self,
        remaining: u32,
        elapsed_s: f64,
        time_left_s: Option<f64>,
        checkpoint_left_s: Option<f64>,
    ) -> u32 {
        let n = match (self.size, self.rate) {
            (PassSize::Fixed(n), _) => n,
            (PassSize::Whole, _) => remaining,
            (PassSize::Auto, None) => 1,
            (PassSize::Auto, Some(rate)) => {
                let mut t = (elapsed_s / 10.0)
                    .clamp(MIN_PASS_S, MAX_PASS_S)
                    .max(OVERHEAD_FACTOR * self.overhead_s);
                for limit in [time_left_s, checkpoint_left_s].into_iter().flatten() {
                    t = t.min(limit);
                }
                let fit = (rate * t).floor();
                let cap = 2.0 * self.last_n.max(1) as f64;
                fit.clamp(1.0, cap) as u32
            }
        };
        n.clamp(1, remaining.max(1))
    }

    /// Records a finished pass of `n` samples per pixel (over the tiles that
    /// ran: `spp_equivalent`, which may be less after a resume) that took
    /// `seconds`, `overhead_s` of which outside the parallel tile work.
    pub fn record(&mut self, n: u32, spp_equivalent: f64, seconds: f64, overhead_s: f64) {
        self.last_n = n;
        self.overhead_s = overhead_s;
        if seconds > 0.0 && spp_equivalent > 0.0 {
            self.rate = Some(spp_equivalent / seconds);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_starts_at_one_and_at_most_doubles() {
        let mut s = Schedule::new(PassSize::Auto);
        assert_eq!(s.next(100, 0.0, None, None), 1);
        // 1000 spp/s: 0.5 s would fit 500, but growth is capped at 2x.
        s.record(1, 1.0, 0.001, 0.0);
        assert_eq!(s.next(100, 0.001, None, None), 2);
        s.record(2, 2.0, 0.002, 0.0);
        assert_eq!(s.next(100, 0.003, None, None), 4);
        // Remaining caps it.
        assert_eq!(s.next(3, 0.003, None, None), 3);
    }

    #[test]
    fn auto_aims_at_two_seconds_and_respects_limits() {
        let mut s = Schedule::new(PassSize::Auto);
        s.record(64, 8.0, 1.0, 0.0); // 8 spp/s
        assert_eq!(s.next(10_000, 1.0, None, None), 16);
        // Later passes grow with elapsed/10: 100 s -> 10 s passes.
        assert_eq!(s.next(10_000, 100.0, None, None), 80);
        // ... at most doubling, at most 60 s.
        assert_eq!(s.next(10_000, 5000.0, None, None), 128);
        // A time limit 1 s away: 8 samples.
        assert_eq!(s.next(10_000, 1.0, Some(1.0), None), 8);
        // Past the limit: still one sample.
        assert_eq!(s.next(10_000, 1.0, Some(-3.0), None), 1);
        assert_eq!(s.next(10_000, 1.0, None, Some(0.5)), 4);
        // A large serial overhead stretches the passes.
        s.record(64, 8.0, 1.0, 0.05);
        assert_eq!(s.next(10_000, 1.0, None, None), 40);
    }

    #[test]
    fn whole_takes_the_rest() {
        let s = Schedule::new(PassSize::Whole);
        assert_eq!(s.next(100, 0.0, Some(0.0), None), 100);
        assert_eq!(s.next(1, 0.0, None, None), 1);
    }

    #[test]
    fn fixed_sizes_are_kept() {
        let s = Schedule::new(PassSize::Fixed(7));
        assert_eq!(s.next(100, 0.0, Some(0.0), None), 7);
        assert_eq!(s.next(5, 0.0, None, None), 5);
    }
}
