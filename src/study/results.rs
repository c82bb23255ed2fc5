//! The result table: one [`Row`] per configuration, budget point and repeat,
//! written as `results.csv` and `results.json` (a JSON array of flat records,
//! `pandas.read_json("results.json")`) after every render, so an interrupted
//! study keeps everything measured; a rerun reads `results.json` back
//! ([`load`]) and skips the rows that are done.
//!
//! Columns come in three groups:
//! - measured per render (`wall_s`, `cpu_s`, counters, `mse`, ...);
//! - `point_*`: per configuration and budget point, over its repeats, filled
//!   once every repeat of the point is done (the same value on each of its rows);
//! - `cfg_*`: per configuration, over its complete points (slopes, time to
//!   the target error, bias verdict), recomputed on every write.

use super::metrics::{self, Reach};
use crate::error::{Error, Result};
use crate::output::write_atomic;
use serde::{Deserialize, Deserializer, Serialize};
use std::path::Path;

fn nan() -> f64 {
    f64::NAN
}

/// JSON writes non-finite numbers as `null`; read them back as NaN.
fn nullable<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One render of one configuration at one budget point and repeat, with the
/// aggregates of its point and configuration. Times are seconds; errors are
/// in radiance units (squared for MSE); see [`super::metrics`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Row {
    /// Configuration name.
    pub config: String,
    /// Configuration label.
    pub label: String,
    /// Integrator (`scene` when the scene's own is kept).
    pub integrator: String,
    /// Free-flight estimator (`scene` when the scene's own is kept).
    pub free_flight: String,
    /// Transmittance estimator (`scene` when the scene's own is kept).
    pub transmittance: String,
    /// Other parameters, `key=value; ...` (march step, medium overrides).
    pub params: String,
    /// `spp` or `time`.
    pub budget_kind: String,
    /// The budget point: spp, or target wall-clock seconds.
    pub budget: f64,
    /// Index of the budget point in the ladder.
    pub point: usize,
    /// Repeat index.
    pub repeat: u32,
    /// Seed of the render.
    pub seed: u64,
    /// Samples per pixel rendered.
    pub spp: u32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Wall-clock render time (scene loading excluded).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub wall_s: f64,
    /// Process CPU time (user + system, all threads) during the render.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub cpu_s: f64,
    /// Scene loading and building time of the configuration (wall clock).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub setup_s: f64,
    /// Camera paths traced.
    pub paths: u64,
    /// Rays cast against the geometry.
    pub rays: u64,
    /// Density lookups, summed over media.
    pub density_lookups: u64,
    /// Tentative collisions, summed over media.
    pub tentative_collisions: u64,
    /// Null collisions, summed over media.
    pub null_collisions: u64,
    /// Real collisions, summed over media.
    pub real_collisions: u64,
    /// Majorant violations, summed over media.
    pub majorant_violations: u64,
    /// Samples dropped as non-finite.
    pub nonfinite: u64,
    /// Mean squared error.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub mse: f64,
    /// Root mean squared error.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub rmse: f64,
    /// Relative MSE.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub rel_mse: f64,
    /// Mean absolute error.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub mae: f64,
    /// Mean signed error.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub mean_error: f64,
    /// Largest absolute error.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub max_abs_error: f64,
    /// Squared-bias estimate from this render's variance layer.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub bias2: f64,
    /// Standard error of `bias2`.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub bias2_se: f64,
    /// Standard error of `mean_error` (from the spread over pixels).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub mean_error_se: f64,
    /// The reference's own part of `mean_error_se`, common to every render
    /// (`Metrics::ref_mean_error_se`; `NaN` in rows written before it).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub ref_mean_error_se: f64,
    /// The reference's own part of `bias2_se` (`Metrics::ref_bias2_se`).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub ref_bias2_se: f64,
    /// Relative squared-bias estimate (`Metrics::rel_bias2`; `NaN` in rows
    /// written before it).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub rel_bias2: f64,
    /// Standard error of `rel_bias2`.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub rel_bias2_se: f64,
    /// The reference's own part of `rel_bias2_se`.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub ref_rel_bias2_se: f64,
    /// The inputs' f32 rounding bound in `bias2` (`Metrics::bias2_rounding`;
    /// `NaN` in rows written before it).
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub bias2_rounding: f64,
    /// The same bound in `rel_bias2`.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub rel_bias2_rounding: f64,
    /// Efficiency `1 / (mse * wall_s)`.
    #[serde(deserialize_with = "nullable", default = "nan")]
    pub efficiency: f64,
    /// Point: mean MSE over repeats.
    pub point_mse: Option<f64>,
    /// Point: `sqrt(point_mse)`.
    pub point_rmse: Option<f64>,
    /// Point: mean relative MSE over repeats.
    pub point_rel_mse: Option<f64>,
    /// Point: mean wall time over repeats.
    pub point_wall_s: Option<f64>,
    /// Point: `1 / (point_mse * point_wall_s)`.
    pub point_efficiency: Option<f64>,
    /// Point: efficiency over the best configuration's at the same point.
    pub point_efficiency_rel: Option<f64>,
    /// Point: mean over pixels of the across-repeat bias estimate `xbar - r`.
    pub point_mean_bias: Option<f64>,
    /// Point: across-repeat squared-bias estimate (needs >= 2 repeats).
    pub point_bias2_repeats: Option<f64>,
    /// Point: across-repeat variance of one render (needs >= 2 repeats).
    pub point_variance_repeats: Option<f64>,
    /// Point: relative squared bias with leave-one-out weights and its
    /// standard error (`metrics::leave_one_out_rel_bias2`; needs >= 2
    /// repeats).
    #[serde(default)]
    pub point_rel_bias2_repeats: Option<f64>,
    /// Standard error of `point_rel_bias2_repeats`.
    #[serde(default)]
    pub point_rel_bias2_repeats_se: Option<f64>,
    /// Point: mean of the repeats' `bias2`.
    pub point_bias2: Option<f64>,
    /// Point: standard error of `point_bias2`.
    pub point_bias2_se: Option<f64>,
    /// Point: `point_bias2 / point_bias2_se`.
    pub point_bias_z: Option<f64>,
    /// Point: the repeats' mean error over its standard error.
    #[serde(default)]
    pub point_mean_error_z: Option<f64>,
    /// Point: the repeats' relative squared bias over its standard error.
    #[serde(default)]
    pub point_rel_bias_z: Option<f64>,
    /// Configuration: slope of log RMSE against log spp (-0.5 if unbiased).
    pub cfg_slope_spp: Option<f64>,
    /// Configuration: slope of log RMSE against log wall time.
    pub cfg_slope_time: Option<f64>,
    /// Configuration: slope of log RMSE against log spp over the last two points.
    pub cfg_slope_tail: Option<f64>,
    /// Configuration: time to reach the target relative MSE (wall seconds).
    pub cfg_time_to_target_s: Option<f64>,
    /// Configuration: `measured`, `interpolated`, `extrapolated` or `not reached`.
    pub cfg_time_to_target_how: String,
    /// Configuration: bias z-score at its largest complete budget point.
    pub cfg_bias_z: Option<f64>,
    /// Configuration: the mean-error z at the largest complete point.
    #[serde(default)]
    pub cfg_mean_error_z: Option<f64>,
    /// Configuration: the relative squared-bias z at the largest complete
    /// point.
    #[serde(default)]
    pub cfg_rel_bias_z: Option<f64>,
    /// Configuration: whether `cfg_bias_z`, `cfg_rel_bias_z` or
    /// `|cfg_mean_error_z|` exceeds its Sidak threshold.
    pub cfg_biased: Option<bool>,
    /// Fingerprint of everything the row's value depends on.
    pub key: String,
}

/// Reads `results.json` in `dir`; an empty table if there is none.
pub fn load(dir: &Path) -> Result<Vec<Row>> {
    let path = dir.join("results.json");
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&path).map_err(|source| Error::Io {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| Error::File {
        file: path,
        message: format!(
            "cannot read the results of an earlier run ({e}); delete it to start over"
        ),
    })
}

/// The CSV text of `rows` (header from the field names).
pub fn to_csv(rows: &[Row]) -> std::result::Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| e.to_string())?;
    }
    if rows.is_empty() {
        return Ok(Vec::new());
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// Writes `results.csv` and `results.json` in `dir`, atomically.
pub fn save(dir: &Path, rows: &[Row]) -> Result<()> {
    let json = serde_json::to_vec_pretty(rows).map_err(|e| Error::File {
        file: dir.join("results.json"),
        message: e.to_string(),
    })?;
    write_atomic(&dir.join("results.json"), &json)?;
    let csv = to_csv(rows).map_err(|message| Error::File {
        file: dir.join("results.csv"),
        message,
    })?;
    write_atomic(&dir.join("results.csv"), &csv)
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// A configuration's complete budget point, as aggregated over its repeats.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Point index.
    pub point: usize,
    /// Budget value.
    pub budget: f64,
    /// Mean spp over repeats.
    pub spp: f64,
    /// Mean wall time.
    pub wall_s: f64,
    /// Mean CPU time.
    pub cpu_s: f64,
    /// Mean MSE.
    pub mse: f64,
    /// Mean relative MSE.
    pub rel_mse: f64,
    /// Mean MAE.
    pub mae: f64,
    /// Smallest and largest RMSE over repeats.
    pub rmse_range: (f64, f64),
    /// Pooled squared-bias estimate and its standard error.
    pub bias2: (f64, f64),
    /// Pooled relative squared-bias estimate and its standard error.
    pub rel_bias2: (f64, f64),
    /// Mean error over the repeats and its standard error.
    pub mean_error: (f64, f64),
    /// Mean density lookups per path.
    pub lookups_per_path: f64,
    /// Across-repeat variance, if computed.
    pub variance_repeats: Option<f64>,
    /// Whether the reference has noise of its own (a variance layer).
    pub reference_noise: bool,
    /// Mean over repeats of the inputs' f32 rounding bound in `bias2` and
    /// in `rel_bias2` (`Metrics::bias2_rounding`; `NaN` for older rows).
    pub rounding: (f64, f64),
}

impl Point {
    /// `sqrt(mse)`.
    pub fn rmse(&self) -> f64 {
        self.mse.sqrt()
    }
    /// `1 / (mse * wall_s)`.
    pub fn efficiency(&self) -> f64 {
        1.0 / (self.mse * self.wall_s)
    }
    /// Bias z-score. A deterministic configuration (identical over repeats)
    /// measured against a noise-free reference has its whole error as bias:
    /// infinite z if the error is not zero. Against a Monte Carlo reference
    /// its `bias2` (with `v_x = 0`) is tested like any other: the
    /// reference's noise is not its bias (hostile round 12: a fine-step
    /// marcher read z = inf, "biased", against a 256-spp reference whose
    /// noise was its whole error).
    ///
    /// "Whole error": up to the inputs' f32 rounding, which is the only
    /// uncertainty left there (hostile round 20 F01: a zero-variance render
    /// one ulp from an analytic reference read z = inf, "biased", with two
    /// repeats, and z 0.26 with one).
    pub fn bias_z(&self) -> f64 {
        self.squared_bias_z(self.bias2, self.mse, self.rounding.0)
    }
    /// Relative squared-bias z-score, as [`Self::bias_z`].
    pub fn rel_bias_z(&self) -> f64 {
        self.squared_bias_z(self.rel_bias2, self.rel_mse, self.rounding.1)
    }
    fn squared_bias_z(&self, (b2, se): (f64, f64), whole: f64, rounding: f64) -> f64 {
        if self.variance_repeats == Some(0.0) && (!self.reference_noise || b2.is_nan()) {
            if rounding > 0.0 && rounding.is_finite() && whole.is_finite() {
                return whole / rounding;
            }
            return if self.mse > 0.0 { f64::INFINITY } else { 0.0 };
        }
        metrics::z_of(b2, se)
    }
    /// Mean-error z-score (signed).
    pub fn mean_error_z(&self) -> f64 {
        metrics::z_of(self.mean_error.0, self.mean_error.1)
    }
}

/// The complete points of configuration `config` (all `repeats` present),
/// by point index.
pub fn points(rows: &[Row], config: &str, repeats: u32) -> Vec<Point> {
    let mut idx: Vec<usize> = rows
        .iter()
        .filter(|r| r.config == config)
        .map(|r| r.point)
        .collect();
    idx.sort_unstable();
    idx.dedup();
    idx.into_iter()
        .filter_map(|p| {
            let rs: Vec<&Row> = rows
                .iter()
                .filter(|r| r.config == config && r.point == p)
                .collect();
            if rs.len() < repeats as usize {
                return None;
            }
            let f = |g: &dyn Fn(&Row) -> f64| mean(&rs.iter().map(|r| g(r)).collect::<Vec<_>>());
            let rmse: Vec<f64> = rs.iter().map(|r| r.rmse).collect();
            // The repeats share the reference: its noise does not average
            // down (`metrics::pooled_se`); a deterministic configuration's
            // repeats are one render.
            let identical = rs[0].point_variance_repeats == Some(0.0);
            let pooled = |se: &dyn Fn(&Row) -> f64, common: f64| {
                metrics::pooled_se(
                    &rs.iter().map(|r| se(r)).collect::<Vec<_>>(),
                    common,
                    identical,
                )
            };
            let se = pooled(&|r| r.bias2_se, rs[0].ref_bias2_se);
            Some(Point {
                point: p,
                budget: rs[0].budget,
                spp: f(&|r| r.spp as f64),
                wall_s: f(&|r| r.wall_s),
                cpu_s: f(&|r| r.cpu_s),
                mse: f(&|r| r.mse),
                rel_mse: f(&|r| r.rel_mse),
                mae: f(&|r| r.mae),
                rmse_range: (
                    rmse.iter().copied().fold(f64::INFINITY, f64::min),
                    rmse.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ),
                bias2: (f(&|r| r.bias2), se),
                // With repeats, the estimate whose weights are independent
                // of the images they weigh; with one, the render's own.
                rel_bias2: match (
                    rs[0].point_rel_bias2_repeats,
                    rs[0].point_rel_bias2_repeats_se,
                ) {
                    (Some(b), Some(se)) => (b, se),
                    _ => (
                        f(&|r| r.rel_bias2),
                        pooled(&|r| r.rel_bias2_se, rs[0].ref_rel_bias2_se),
                    ),
                },
                mean_error: (
                    f(&|r| r.mean_error),
                    pooled(&|r| r.mean_error_se, rs[0].ref_mean_error_se),
                ),
                reference_noise: rs[0].ref_mean_error_se > 0.0 || rs[0].ref_bias2_se > 0.0,
                lookups_per_path: f(&|r| r.density_lookups as f64 / r.paths.max(1) as f64),
                variance_repeats: rs[0].point_variance_repeats,
                rounding: (f(&|r| r.bias2_rounding), f(&|r| r.rel_bias2_rounding)),
            })
        })
        .collect()
}

/// Per-configuration summary derived from its complete points.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigSummary {
    /// Configuration name.
    pub config: String,
    /// Slope of log RMSE against log spp.
    pub slope_spp: Option<f64>,
    /// Slope of log RMSE against log wall time.
    pub slope_time: Option<f64>,
    /// Slope over the last two points.
    pub slope_tail: Option<f64>,
    /// Time to the target relative MSE and how it was found (never
    /// extrapolated beyond the measured budgets for a biased configuration).
    pub time_to_target: Option<(f64, Reach)>,
    /// Bias z-score at the largest complete point (`None` if it has no
    /// variance estimate, e.g. a deterministic integrator).
    pub bias_z: Option<f64>,
    /// Mean-error z-score at the largest complete point (signed).
    pub mean_error_z: Option<f64>,
    /// Relative squared-bias z-score at the largest complete point.
    pub rel_bias_z: Option<f64>,
    /// Whether the bias or the relative bias z-score exceeds `threshold`, or
    /// the mean-error z-score's magnitude the two-sided threshold of the
    /// same significance.
    pub biased: Option<bool>,
}

/// Summarizes `points`: slopes, time to `target` relative MSE, bias verdict
/// at the z `threshold`.
pub fn summarize(config: &str, points: &[Point], target: f64, threshold: f64) -> ConfigSummary {
    let spp: Vec<(f64, f64)> = points.iter().map(|p| (p.spp, p.rmse())).collect();
    let time: Vec<(f64, f64)> = points.iter().map(|p| (p.wall_s, p.rmse())).collect();
    let rel: Vec<(f64, f64)> = points.iter().map(|p| (p.wall_s, p.rel_mse)).collect();
    let last = points.last();
    let bias_z = last.map(|p| p.bias_z()).filter(|z| !z.is_nan());
    let mean_error_z = last.map(|p| p.mean_error_z()).filter(|z| !z.is_nan());
    let rel_bias_z = last.map(|p| p.rel_bias_z()).filter(|z| !z.is_nan());
    let two_sided = mean_error_threshold(threshold);
    let biased = match (bias_z, rel_bias_z, mean_error_z) {
        (None, None, None) => None,
        (b, rb, m) => Some(
            b.is_some_and(|z| z > threshold)
                || rb.is_some_and(|z| z > threshold)
                || m.is_some_and(|z| z.abs() > two_sided),
        ),
    };
    // A biased estimator's error has a floor: no extrapolation past the
    // measured budgets.
    let max_time = rel.iter().map(|p| p.0).fold(0.0f64, f64::max);
    let time_to_target = metrics::time_to_target(&rel, target)
        .filter(|&(t, how)| !(biased == Some(true) && how == Reach::Extrapolated && t > max_time));
    ConfigSummary {
        config: config.to_string(),
        slope_spp: metrics::log_log_slope(&spp),
        slope_time: metrics::log_log_slope(&time),
        slope_tail: (spp.len() >= 2)
            .then(|| metrics::log_log_slope(&spp[spp.len() - 2..]))
            .flatten(),
        time_to_target,
        bias_z,
        mean_error_z,
        rel_bias_z,
        biased,
    }
}

/// The two-sided threshold of the mean-error test at the per-test
/// significance of the one-sided squared-bias `threshold`.
pub fn mean_error_threshold(threshold: f64) -> f64 {
    let a = 1.0 - crate::stats::normal_cdf(threshold);
    crate::stats::normal_quantile(1.0 - 0.5 * a)
}

/// One-sided z threshold of the squared-bias tests: family-wise significance
/// `alpha` over three tests (squared bias, relative squared bias and mean
/// error) per configuration of `configs` (Sidak).
pub fn bias_threshold(alpha: f64, configs: usize) -> f64 {
    crate::stats::normal_quantile(1.0 - crate::stats::sidak(alpha, 3 * configs))
}

/// Recomputes every `point_*` (except the across-repeat image statistics,
/// which [`set_repeat_stats`] fills) and `cfg_*` column of `rows`, for
/// configurations `configs` (in order) with `repeats` repeats.
pub fn aggregate(rows: &mut [Row], configs: &[String], repeats: u32, target: f64, threshold: f64) {
    let mut all: Vec<(String, Vec<Point>)> = Vec::new();
    for c in configs {
        all.push((c.clone(), points(rows, c, repeats)));
    }
    for r in rows.iter_mut() {
        r.point_mse = None;
        r.point_rmse = None;
        r.point_rel_mse = None;
        r.point_wall_s = None;
        r.point_efficiency = None;
        r.point_efficiency_rel = None;
        r.point_bias2 = None;
        r.point_bias2_se = None;
        r.point_bias_z = None;
        r.point_mean_error_z = None;
        r.point_rel_bias_z = None;
    }
    for (c, pts) in &all {
        let s = summarize(c, pts, target, threshold);
        for r in rows.iter_mut().filter(|r| &r.config == c) {
            r.cfg_slope_spp = s.slope_spp;
            r.cfg_slope_time = s.slope_time;
            r.cfg_slope_tail = s.slope_tail;
            r.cfg_time_to_target_s = s.time_to_target.map(|t| t.0);
            r.cfg_time_to_target_how = match s.time_to_target {
                Some((_, how)) => how.name().into(),
                None if pts.is_empty() => String::new(),
                None => "not reached".into(),
            };
            r.cfg_bias_z = s.bias_z;
            r.cfg_mean_error_z = s.mean_error_z;
            r.cfg_rel_bias_z = s.rel_bias_z;
            r.cfg_biased = s.biased;
            if let Some(p) = pts.iter().find(|p| p.point == r.point) {
                let best = all
                    .iter()
                    .filter_map(|(_, q)| q.iter().find(|q| q.point == p.point))
                    .map(|q| q.efficiency())
                    // The best finite one, as the report takes it: an exact
                    // configuration's infinite efficiency made every other
                    // one's 0 here and 1.00 there (hostile round 20 F06).
                    .filter(|e| e.is_finite())
                    .fold(0.0f64, f64::max);
                r.point_mse = Some(p.mse);
                r.point_rmse = Some(p.rmse());
                r.point_rel_mse = Some(p.rel_mse);
                r.point_wall_s = Some(p.wall_s);
                r.point_efficiency = Some(p.efficiency());
                r.point_efficiency_rel = (best > 0.0).then(|| p.efficiency() / best);
                r.point_bias2 = Some(p.bias2.0);
                r.point_bias2_se = Some(p.bias2.1);
                r.point_bias_z = Some(p.bias_z()).filter(|z| !z.is_nan());
                r.point_mean_error_z = Some(p.mean_error_z()).filter(|z| !z.is_nan());
                r.point_rel_bias_z = Some(p.rel_bias_z()).filter(|z| !z.is_nan());
            }
        }
    }
}

/// Stores the across-repeat statistics of a point on each of its rows.
pub fn set_repeat_stats(rows: &mut [Row], config: &str, point: usize, s: &metrics::RepeatStats) {
    let some = |x: f64| x.is_finite().then_some(x);
    for r in rows
        .iter_mut()
        .filter(|r| r.config == config && r.point == point)
    {
        r.point_mean_bias = some(s.mean_bias);
        r.point_bias2_repeats = some(s.bias2);
        r.point_variance_repeats = some(s.variance);
        r.point_rel_bias2_repeats = some(s.rel_bias2.0);
        r.point_rel_bias2_repeats_se = some(s.rel_bias2.1);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A row with the given identity and error, everything else zero.
    pub(crate) fn row(config: &str, point: usize, repeat: u32, spp: u32, mse: f64) -> Row {
        Row {
            config: config.into(),
            label: config.into(),
            integrator: "volpath".into(),
            free_flight: "scene".into(),
            transmittance: "ratio".into(),
            params: String::new(),
            budget_kind: "spp".into(),
            budget: spp as f64,
            point,
            repeat,
            seed: 7,
            spp,
            width: 2,
            height: 2,
            wall_s: spp as f64 * 0.01,
            cpu_s: spp as f64 * 0.02,
            setup_s: 0.1,
            paths: 4 * spp as u64,
            rays: 0,
            density_lookups: 40 * spp as u64,
            tentative_collisions: 0,
            null_collisions: 0,
            real_collisions: 0,
            majorant_violations: 0,
            nonfinite: 0,
            mse,
            rmse: mse.sqrt(),
            rel_mse: mse * 2.0,
            mae: 0.0,
            mean_error: 0.0,
            max_abs_error: 0.0,
            bias2: 0.0,
            bias2_se: 1e-3,
            mean_error_se: 1e-3,
            ref_mean_error_se: 0.0,
            ref_bias2_se: 0.0,
            rel_bias2: 0.0,
            rel_bias2_se: 1e-3,
            ref_rel_bias2_se: 0.0,
            bias2_rounding: 0.0,
            rel_bias2_rounding: 0.0,
            efficiency: 1.0 / (mse * spp as f64 * 0.01),
            point_mse: None,
            point_rmse: None,
            point_rel_mse: None,
            point_wall_s: None,
            point_efficiency: None,
            point_efficiency_rel: None,
            point_mean_bias: None,
            point_bias2_repeats: None,
            point_variance_repeats: None,
            point_rel_bias2_repeats: None,
            point_rel_bias2_repeats_se: None,
            point_bias2: None,
            point_bias2_se: None,
            point_bias_z: None,
            point_mean_error_z: None,
            point_rel_bias_z: None,
            cfg_slope_spp: None,
            cfg_slope_time: None,
            cfg_slope_tail: None,
            cfg_time_to_target_s: None,
            cfg_time_to_target_how: String::new(),
            cfg_bias_z: None,
            cfg_mean_error_z: None,
            cfg_rel_bias_z: None,
            cfg_biased: None,
            key: "k".into(),
        }
    }

    /// Hostile round 12 (F10): a deterministic configuration (identical
    /// repeats) against a Monte Carlo reference is tested like any other,
    /// its error being the reference's noise (it read z = inf, "biased");
    /// against a noise-free reference any error is bias.
    #[test]
    fn a_deterministic_configuration_is_judged_against_the_reference_noise() {
        let p = Point {
            point: 0,
            budget: 1.0,
            spp: 1.0,
            wall_s: 1.0,
            cpu_s: 1.0,
            mse: 2.3e-6,
            rel_mse: 1e-4,
            mae: 1e-3,
            rmse_range: (1.5e-3, 1.5e-3),
            bias2: (2.5e-7, 3.0e-7),
            rel_bias2: (1e-5, 2e-5),
            mean_error: (1e-5, 1e-4),
            lookups_per_path: 0.0,
            variance_repeats: Some(0.0),
            reference_noise: true,
            rounding: (f64::NAN, f64::NAN),
        };
        assert!((p.bias_z() - 2.5 / 3.0).abs() < 1e-9, "{}", p.bias_z());
        assert!((p.rel_bias_z() - 0.5).abs() < 1e-9, "{}", p.rel_bias_z());
        let exact_reference = Point {
            reference_noise: false,
            ..p.clone()
        };
        assert_eq!(exact_reference.bias_z(), f64::INFINITY);
        assert_eq!(exact_reference.rel_bias_z(), f64::INFINITY);
        // With the inputs' rounding known (hostile round 20 F01), the whole
        // error over it: a difference at the rounding is no bias, one far
        // above it certainly is.
        let rounded = |mse: f64| Point {
            mse,
            rel_mse: mse,
            rounding: (3.4e-15, 3.4e-15),
            ..exact_reference.clone()
        };
        assert!(rounded(8.9e-16).bias_z() < 1.0);
        assert!(rounded(8.9e-16).rel_bias_z() < 1.0);
        assert!(rounded(1e-8).bias_z() > 1e6);
    }

    #[test]
    fn aggregates_of_a_power_law() {
        // Config a: MSE = 1/spp (unbiased); config b: MSE = 0.01 + 1/spp, and
        // twice as slow... no: same time, higher error.
        let mut rows = Vec::new();
        for (p, spp) in [4u32, 16, 64].iter().enumerate() {
            for r in 0..2 {
                rows.push(row("a", p, r, *spp, 1.0 / *spp as f64));
                let mut b = row("b", p, r, *spp, 0.01 + 1.0 / *spp as f64);
                b.bias2 = 0.01;
                rows.push(b);
            }
        }
        rows.pop(); // b's last point is incomplete
        let configs = ["a".to_string(), "b".to_string()];
        aggregate(&mut rows, &configs, 2, 0.05, 3.0);
        let a = &rows[0];
        assert!((a.cfg_slope_spp.unwrap() + 0.5).abs() < 1e-9);
        assert!((a.cfg_slope_tail.unwrap() + 0.5).abs() < 1e-9);
        // rel_mse = 2 / spp reaches 0.05 at spp 40, wall 0.4 s.
        let t = a.cfg_time_to_target_s.unwrap();
        assert!((t - 0.4).abs() < 1e-9, "{t}");
        assert_eq!(a.cfg_time_to_target_how, "interpolated");
        assert_eq!(a.cfg_biased, Some(false));
        let b = rows.iter().find(|r| r.config == "b").unwrap();
        assert_eq!(b.cfg_biased, Some(true));
        assert!(b.point_efficiency_rel.unwrap() < 1.0);
        assert_eq!(a.point_efficiency_rel, Some(1.0));
        let incomplete = rows
            .iter()
            .find(|r| r.config == "b" && r.point == 2)
            .unwrap();
        assert_eq!(incomplete.point_mse, None);
    }

    /// A configuration whose squared-bias z stays low but whose mean error
    /// is 6 standard errors off is flagged biased (hostile round 8: "biased:
    /// no" for fixed-step marching 7 sigma off, ranked the fastest).
    #[test]
    fn a_mean_error_beyond_its_threshold_flags_the_configuration() {
        let mut rows = Vec::new();
        for (p, spp) in [4u32, 16].iter().enumerate() {
            for r in 0..2 {
                rows.push(row("a", p, r, *spp, 1.0 / *spp as f64));
                let mut b = row("b", p, r, *spp, 1.0 / *spp as f64);
                b.mean_error = 6.0 * 1e-3 / 2f64.sqrt();
                rows.push(b);
            }
        }
        let configs = ["a".to_string(), "b".to_string()];
        aggregate(&mut rows, &configs, 2, 0.05, bias_threshold(1e-3, 2));
        let b = rows.iter().find(|r| r.config == "b").unwrap();
        assert!(b.cfg_bias_z.unwrap() < 1.0);
        assert!((b.cfg_mean_error_z.unwrap() - 6.0).abs() < 1e-9);
        assert_eq!(b.cfg_biased, Some(true));
        assert_eq!(rows[0].cfg_biased, Some(false));
    }

    /// Hostile round 12 (F12): a configuration biased only in relative
    /// error (its squared-bias and mean-error z low) is flagged by the
    /// relative squared bias and gets no extrapolated time to the target
    /// (its relative MSE has a floor); the repeats' leave-one-out estimate
    /// is used where there is one. Without it, the same rows read "not
    /// biased" and extrapolated.
    #[test]
    fn a_relative_bias_floor_flags_the_configuration_and_stops_extrapolation() {
        let rows_with = |floor: Option<f64>| {
            let mut rows = Vec::new();
            for (p, spp) in [4u32, 16].iter().enumerate() {
                for r in 0..2 {
                    // rel_mse = 2 / spp + 0.01: the target 0.05 is past the
                    // measured budgets (0.51, 0.135).
                    let mut a = row("a", p, r, *spp, 1.0 / *spp as f64 + 0.005);
                    if let Some(f) = floor {
                        a.point_rel_bias2_repeats = Some(f);
                        a.point_rel_bias2_repeats_se = Some(1e-3);
                    }
                    rows.push(a);
                }
            }
            aggregate(
                &mut rows,
                &["a".to_string()],
                2,
                0.05,
                bias_threshold(1e-3, 1),
            );
            rows.remove(0)
        };
        let a = rows_with(Some(0.01));
        assert!((a.cfg_rel_bias_z.unwrap() - 10.0).abs() < 1e-9);
        assert!(a.cfg_bias_z.unwrap() < 1.0);
        assert_eq!(a.cfg_biased, Some(true));
        assert_eq!(a.cfg_time_to_target_s, None);
        assert_eq!(a.cfg_time_to_target_how, "not reached");
        let unflagged = rows_with(None);
        assert_eq!(unflagged.cfg_biased, Some(false));
        assert_eq!(unflagged.cfg_time_to_target_how, "extrapolated");
    }

    #[test]
    fn json_round_trip_keeps_nan_as_nan() {
        let mut r = row("a", 0, 0, 4, 0.5);
        r.bias2_se = f64::NAN;
        r.point_mse = Some(0.25);
        let text = serde_json::to_string(&vec![r.clone()]).unwrap();
        let back: Vec<Row> = serde_json::from_str(&text).unwrap();
        assert!(back[0].bias2_se.is_nan());
        r.bias2_se = 0.0;
        let mut b = back[0].clone();
        b.bias2_se = 0.0;
        assert_eq!(b, r);
    }

    #[test]
    fn csv_has_a_header_and_one_line_per_row() {
        let rows = vec![row("a", 0, 0, 4, 0.5), row("a,b", 0, 1, 4, 0.5)];
        let text = String::from_utf8(to_csv(&rows).unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with("config,label,integrator"));
        assert!(lines[2].starts_with("\"a,b\""));
        assert!(to_csv(&[]).unwrap().is_empty());
    }
}
