//! Per-medium counters: density lookups, tentative/null/real collisions and
//! majorant violations, so a render summary can show when a majorant is loose
//! (many null collisions) or wrong (violations).

/// Counters for one medium, one instance per thread per medium, merged at the end.
///
/// - `density_lookups`: evaluations of the density field (any estimator).
/// - `tentative_collisions`: points sampled from the majorant by delta and
///   spectral tracking, each decided null or real
///   (`tentative = null + real`). Ratio-type estimators do not decide; their
///   tentative collisions show in `density_lookups` only.
/// - `null_collisions` / `real_collisions`: the outcomes; the null fraction
///   `null / tentative` near 1 means a loose majorant.
/// - `majorant_violations`: tentative collisions where the density exceeded
///   the majorant (max over channels): the estimate is then no longer
///   guaranteed unbiased (delta tracking) or has weights outside [0, 1] (ratio
///   tracking). Never silently ignored: reported by [`MediumStats::summary`].
/// - `free_flights` / `transmittance_estimates`: calls.
#[derive(Clone, Copy, Default, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MediumStats {
    /// Density field evaluations.
    pub density_lookups: u64,
    /// Points sampled from the majorant by delta/spectral tracking.
    pub tentative_collisions: u64,
    /// Tentative collisions that were null (delta/spectral tracking).
    pub null_collisions: u64,
    /// Tentative collisions that were real (delta/spectral tracking).
    pub real_collisions: u64,
    /// Tentative collisions where the density exceeded the majorant.
    pub majorant_violations: u64,
    /// Free-flight samples taken.
    pub free_flights: u64,
    /// Transmittance estimates taken.
    pub transmittance_estimates: u64,
}

impl MediumStats {
    /// Count one delta-tracking walk (grey, hero or spectral): `lookups`
    /// tentative collisions, each a density lookup, of which `nulls` were
    /// null and `violations` above the majorant (the real one, if any, is
    /// counted by the caller).
    #[inline]
    pub fn add_tracking_walk(&mut self, lookups: u64, nulls: u64, violations: u64) {
        self.density_lookups += lookups;
        self.tentative_collisions += lookups;
        self.null_collisions += nulls;
        self.majorant_violations += violations;
    }

    /// Add `other`'s counts to `self`.
    pub fn merge(&mut self, other: &MediumStats) {
        self.density_lookups += other.density_lookups;
        self.tentative_collisions += other.tentative_collisions;
        self.null_collisions += other.null_collisions;
        self.real_collisions += other.real_collisions;
        self.majorant_violations += other.majorant_violations;
        self.free_flights += other.free_flights;
        self.transmittance_estimates += other.transmittance_estimates;
    }

    /// Fraction of tentative collisions that were null,
    /// `null / tentative` (= `null / (null + real)`); 0 when there were none.
    /// Near 1 means a loose majorant.
    pub fn null_fraction(&self) -> f64 {
        let n = self.null_collisions + self.real_collisions;
        if n == 0 {
            0.0
        } else {
            self.null_collisions as f64 / n as f64
        }
    }

    /// Density lookups per path for `paths` paths (0 when `paths` is 0).
    pub fn lookups_per_path(&self, paths: u64) -> f64 {
        if paths == 0 {
            0.0
        } else {
            self.density_lookups as f64 / paths as f64
        }
    }

    /// One line for the render summary, e.g.
    /// `medium smoke: 12.3 density lookups/path, 71.0% of tentative collisions null, 0 majorant violations`.
    /// A non-zero violation count is flagged with `WARNING`.
    pub fn summary(&self, name: &str, paths: u64) -> String {
        let mut s = format!(
            "medium {name}: {:.1} density lookups/path, {:.1}% of tentative collisions null, {} majorant violations",
            self.lookups_per_path(paths),
            100.0 * self.null_fraction(),
            self.majorant_violations
        );
        if self.majorant_violations > 0 {
            s.push_str(" (WARNING: the majorant is below the density; estimates may be biased)");
        }
        s
    }
}

impl std::ops::AddAssign for MediumStats {
    fn add_assign(&mut self, rhs: Self) {
        self.merge(&rhs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_adds_and_summary_reports() {
        let mut a = MediumStats {
            density_lookups: 10,
            null_collisions: 3,
            real_collisions: 1,
            ..Default::default()
        };
        a += MediumStats {
            density_lookups: 5,
            majorant_violations: 2,
            ..Default::default()
        };
        assert_eq!(a.density_lookups, 15);
        assert!((a.null_fraction() - 0.75).abs() < 1e-12);
        let s = a.summary("fog", 5);
        assert!(
            s.contains("3.0 density lookups/path") && s.contains("75.0%") && s.contains("WARNING"),
            "{s}"
        );
        assert_eq!(MediumStats::default().null_fraction(), 0.0);
    }
}
