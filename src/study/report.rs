//! `report.md`: the scene, the machine, the configurations, tables of the
//! time to reach the target error and of efficiency relative to the best,
//! and the figures inlined.

use super::breakdown::{BUCKET_NAMES, BUCKETS, DepthBreakdown};
use super::desc::DepthValue;
use super::figures::Figures;
use super::machine;
use super::plan::{Study, estimator_text};
use super::results::{self, Row};
use std::fmt::Write;

/// Everything the report needs.
pub struct ReportInput<'a> {
    /// The study.
    pub study: &'a Study,
    /// All result rows (aggregated).
    pub rows: &'a [Row],
    /// How the reference was made.
    pub reference_description: &'a str,
    /// Reference render time, seconds.
    pub reference_time_s: f64,
    /// Worker threads used.
    pub threads: usize,
    /// The figures written.
    pub figures: &'a Figures,
    /// The variance breakdown by scattering depth, per configuration (empty
    /// without `[breakdown]`).
    pub breakdowns: &'a [(String, DepthBreakdown)],
}

/// A budget value: an integer as such, otherwise 3 significant digits.
pub fn budget_text(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        sig3(v)
    }
}

/// A number with 3 significant digits; `-` for NaN, `inf` for infinities.
pub fn sig3(v: f64) -> String {
    if v.is_nan() {
        return "-".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..4).contains(&e) {
        let decimals = (2 - e).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), sig3)
}

/// A warning if the reference's own noise, `mean(v_r)` (from the rows'
/// `ref_mean_error_se`: `mean(v_r) = se^2 N` over `N` pixels), is a quarter
/// or more of some measured MSE: such MSEs are largely the reference's, and
/// the ratios between configurations shrink toward 1, or invert (hostile
/// round 12: a 16-spp reference was 67-93% of every 64-spp render's MSE and
/// ranked transmittance sampling 1.26x ahead of equiangular sampling, which
/// a 2048-spp reference showed 2.55x more efficient).
fn reference_noise_warning(rows: &[Row]) -> Option<String> {
    let r = rows.first()?;
    let vr = r.ref_mean_error_se.powi(2) * f64::from(r.width) * f64::from(r.height);
    if vr.is_nan() || vr <= 0.0 {
        return None;
    }
    if vr.is_infinite() {
        // Not noise: pixels whose variance overflowed f32 (hostile round 20
        // F02: the warning said 999% and "more samples").
        return Some(
            "the reference's variance layer has pixels that overflowed f32 (infinite; \
             `voltrace.f32_overflow_pixels` in cache/reference.exr): the squared-bias tests \
             (`bias z`, `rel. bias z`) cannot subtract its noise and are not run, so `biased` \
             rests on the mean-error test alone; scale the scene's radiance down (more samples \
             do not help)"
                .to_string(),
        );
    }
    let worst = rows
        .iter()
        .filter(|x| x.mse > 0.0)
        .map(|x| (vr / x.mse, x))
        .max_by(|a, b| a.0.total_cmp(&b.0))?;
    (worst.0 >= 0.25).then(|| {
        format!(
            "the reference's own noise (mean variance {}) is {:.0}% of the MSE of `{}` at budget {}: \
             MSEs this close to it are mostly the reference's, and efficiency ratios are compressed \
             or inverted; render the reference with more samples",
            sig3(vr),
            100.0 * worst.0.min(9.99),
            worst.1.config,
            budget_text(worst.1.budget)
        )
    })
}

/// The Markdown text of the report.
pub fn markdown(input: &ReportInput) -> String {
    let study = input.study;
    let d = &study.desc;
    let rows = input.rows;
    let repeats = d.budget.repeats;
    let (kind, ladder) = d.budget.ladder();
    let mut s = String::new();
    let _ = writeln!(s, "# {}\n", study.title());
    if !d.description.trim().is_empty() {
        let _ = writeln!(s, "{}\n", d.description.trim());
    }
    let _ = writeln!(
        s,
        "Made by `voltrace study {}` (voltrace {}). Numbers are in `results.csv` / `results.json`; \
         definitions at the end.\n",
        study.file.display(),
        env!("CARGO_PKG_VERSION")
    );

    // Set-up.
    let _ = writeln!(s, "## Set-up\n\n| | |\n|---|---|");
    let _ = writeln!(s, "| scene | `{}` |", d.scene);
    let first = rows.first();
    if let Some(r) = first {
        let _ = writeln!(s, "| image | {} x {} pixels |", r.width, r.height);
    }
    let depth = match (&d.render.single_scattering, &d.render.max_depth) {
        (Some(true), _) => "single scattering (max depth 1)".to_string(),
        (_, Some(DepthValue::Count(n))) => format!("max depth {n}"),
        (_, Some(DepthValue::Word(w))) => format!("max depth {w}"),
        _ => "the scene's".to_string(),
    };
    let _ = writeln!(s, "| path depth | {depth} |");
    if !d.scene_overrides.is_empty() {
        let o: Vec<String> = d
            .scene_overrides
            .iter()
            .map(|(k, v)| format!("{k} = {}", super::plan::inline(v)))
            .collect();
        let o = o.join(", ");
        let _ = writeln!(s, "| scene overrides | `{o}` |");
    }
    let _ = writeln!(
        s,
        "| reference | {} ({} s) |",
        input.reference_description,
        sig3(input.reference_time_s)
    );
    if let Some(w) = reference_noise_warning(rows) {
        let _ = writeln!(s, "| **warning** | {w} |");
    }
    let ladder_text: Vec<String> = ladder.iter().map(|v| budget_text(*v)).collect();
    let _ = writeln!(
        s,
        "| budget | {} = {}; {repeats} independent repeat(s) per point (seed = {} + point x {repeats} + repeat) |",
        if kind.name() == "spp" {
            "spp"
        } else {
            "wall-clock seconds"
        },
        ladder_text.join(", "),
        d.budget.seed
    );
    let _ = writeln!(
        s,
        "| target | relative MSE {} (eps = {}) |",
        d.metrics.target_rel_mse, d.metrics.relative_epsilon
    );
    let _ = writeln!(
        s,
        "| machine | {}; {} logical cores, {} worker threads; {} |\n",
        machine::cpu_model(),
        machine::cores(),
        input.threads,
        machine::os()
    );
    let _ = writeln!(s, "![reference]({})\n", input.figures.reference);

    // Configurations.
    let _ = writeln!(
        s,
        "## Configurations\n\n| name | label | integrator, estimators, parameters | scene setup (s) |\n|---|---|---|---|"
    );
    for c in &d.configurations {
        let setup = rows
            .iter()
            .find(|r| r.config == c.name)
            .map_or(f64::NAN, |r| r.setup_s);
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} |",
            c.name,
            c.label(),
            estimator_text(&c.estimators()),
            sig3(setup)
        );
    }
    s.push('\n');

    // Time to target.
    let target = d.metrics.target_rel_mse;
    let threshold = results::bias_threshold(d.metrics.bias_alpha, d.configurations.len());
    let mut ttt: Vec<(String, Option<(f64, &'static str)>)> = Vec::new();
    let mut summaries = Vec::new();
    for c in &d.configurations {
        let pts = results::points(rows, &c.name, repeats);
        let sm = results::summarize(&c.name, &pts, target, threshold);
        ttt.push((
            c.label().to_string(),
            sm.time_to_target.map(|(t, h)| (t, h.name())),
        ));
        summaries.push((c, pts, sm));
    }
    let best_t = ttt
        .iter()
        .filter_map(|(_, t)| t.map(|x| x.0))
        .fold(f64::INFINITY, f64::min);
    let mut sorted = ttt.clone();
    sorted.sort_by(|a, b| {
        let ka = a.1.map_or(f64::INFINITY, |x| x.0);
        let kb = b.1.map_or(f64::INFINITY, |x| x.0);
        ka.total_cmp(&kb)
    });
    let _ = writeln!(
        s,
        "## Time to reach relative MSE {target}\n\nWall-clock render time, from the mean relative MSE \
         over repeats at each budget point (log-log interpolation between the two points around \
         the target, or extrapolation of the fitted power law up to 10 times the largest measured \
         time, indicative only; `measured` when the smallest budget is already there; `not \
         reached` otherwise, and for a configuration found biased, when it does not get there \
         within the measured budgets).\n\n| configuration | time (s) | found by | x the fastest |\n|---|---|---|---|"
    );
    for (label, t) in &sorted {
        match t {
            Some((t, how)) => {
                let _ = writeln!(
                    s,
                    "| {label} | {} | {how} | {} |",
                    sig3(*t),
                    sig3(t / best_t)
                );
            }
            None => {
                let _ = writeln!(s, "| {label} | not reached | - | - |");
            }
        }
    }
    s.push('\n');

    // Efficiency at the image budget, and the bias verdicts.
    let ip = d.image_point();
    let budget = ladder.get(ip).copied().unwrap_or(0.0);
    let best_eff = summaries
        .iter()
        .filter_map(|(_, pts, _)| pts.iter().find(|p| p.point == ip).map(|p| p.efficiency()))
        .filter(|e| e.is_finite())
        .fold(0.0f64, f64::max);
    let _ = writeln!(
        s,
        "## Efficiency at {} = {}\n\nMeans over the {repeats} repeat(s). Efficiency is 1 / (MSE x wall time); \
         `rel.` is relative to the best configuration. The slopes are least-squares fits of log RMSE \
         against log spp over all points and over the last two (about -0.5 for an unbiased \
         estimator; a biased one flattens towards 0). `bias z` is the squared-bias estimate over \
         its standard error at the largest budget, `mean z` the mean error over its standard \
         error there (the spread of the per-pixel errors; it sees a bias of one sign in every \
         pixel that the squared bias, at this noise, cannot), `rel. bias z` the relative \
         squared-bias estimate over its standard error (the floor of the relative MSE that more \
         samples do not lower: it sees a bias in the dark pixels that `bias z`, weighted by \
         brightness, misses); `biased` when `bias z` or `rel. bias z` exceeds {:.2} or `|mean \
         z|` exceeds {:.2} (one-sided and two-sided, family-wise significance {} over the three \
         tests of {} configurations, Sidak).\n\n\
         | configuration | spp | wall (s) | CPU (s) | RMSE | rel. MSE | efficiency | rel. | lookups / path | slope | tail slope | bias z | rel. bias z | mean z | biased |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        kind.name(),
        budget_text(budget),
        threshold,
        results::mean_error_threshold(threshold),
        d.metrics.bias_alpha,
        d.configurations.len()
    );
    for (c, pts, sm) in &summaries {
        let Some(p) = pts.iter().find(|p| p.point == ip) else {
            let _ = writeln!(s, "| {} | (not measured) |||||||||||||| ", c.label());
            continue;
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.label(),
            budget_text(p.spp),
            sig3(p.wall_s),
            sig3(p.cpu_s),
            sig3(p.rmse()),
            sig3(p.rel_mse),
            sig3(p.efficiency()),
            if best_eff > 0.0 {
                sig3(p.efficiency() / best_eff)
            } else {
                "-".into()
            },
            sig3(p.lookups_per_path),
            opt(sm.slope_spp),
            opt(sm.slope_tail),
            opt(sm.bias_z),
            opt(sm.rel_bias_z),
            opt(sm.mean_error_z),
            match sm.biased {
                Some(true) => "**yes**",
                Some(false) => "no",
                None => "-",
            }
        );
    }
    s.push('\n');

    // RMSE ladder.
    let _ = write!(s, "## RMSE at each budget point\n\n| configuration |");
    for v in &ladder {
        let _ = write!(s, " {} = {} |", kind.name(), budget_text(*v));
    }
    let _ = write!(s, "\n|---|");
    for _ in &ladder {
        s.push_str("---|");
    }
    s.push('\n');
    for (c, pts, _) in &summaries {
        let _ = write!(s, "| {} |", c.label());
        for (i, _) in ladder.iter().enumerate() {
            let cell = pts
                .iter()
                .find(|p| p.point == i)
                .map_or("-".to_string(), |p| {
                    format!("{} ({} s)", sig3(p.rmse()), sig3(p.wall_s))
                });
            let _ = write!(s, " {cell} |");
        }
        s.push('\n');
    }
    s.push('\n');

    // Figures.
    let f = input.figures;
    let _ = writeln!(
        s,
        "## Convergence\n\n![relative MSE against time]({})\n\n![RMSE against spp]({})\n\n![efficiency]({})\n",
        f.error_time, f.error_spp, f.efficiency
    );
    if !f.images.is_empty() {
        let _ = writeln!(
            s,
            "## Per-pixel error and variance at {} = {}\n\nLeft: relative error \
             sqrt(mean over channels of e^2 / (r^2 + eps)) of repeat 0. Right: variance of the \
             pixel mean (mean over channels and repeats of the renders' variance layers). \
             log10 colour scales, shared by all configurations (1st to 99th percentile).\n\n\
             | configuration | relative error | variance |\n|---|---|---|",
            kind.name(),
            budget_text(f.image_budget)
        );
        for (name, rel, var) in &f.images {
            let label = d
                .configurations
                .iter()
                .find(|c| &c.name == name)
                .map_or(name.as_str(), |c| c.label());
            let _ = writeln!(s, "| {label} | ![]({rel}) | ![]({var}) |");
        }
        s.push('\n');
    }
    breakdown_section(&mut s, input);
    let _ = writeln!(
        s,
        "## Definitions\n\n\
         - Errors `e = x - r` per pixel and channel against the reference `r`; MSE, RMSE, MAE and \
         relative MSE `mean(e^2 / (r^2 + eps))` average over pixels and channels.\n\
         - Wall time is the renderer's clock around the render (scene loading excluded and \
         listed apart); CPU time is the process's user + system time over the render (all threads).\n\
         - The squared-bias estimate is `mean(e^2 - v_x - v_r)` with `v` the variance-of-the-mean \
         layers: zero in expectation for an unbiased estimator at any spp; its standard error \
         comes from the spread over pixels. Across repeats, `results.csv` also gives the \
         per-pixel bias `xbar - r` averaged over the image (`point_mean_bias`), the squared bias \
         `mean((xbar - r)^2 - s^2 / R - v_r)` and the across-repeat variance `mean(s^2)`. \
         Pooled over repeats, the standard errors count the reference's own noise once (every \
         repeat is measured against the same reference); a ray-marched configuration's \
         variance layer (its sub-pixel spread) is not noise and is left out.\n\
         - The relative squared-bias estimate is `mean((e^2 - v_x - v_r) w(r) - v_r^2 w''(r))` \
         with the relative MSE's weight `w(r) = 1 / (r^2 + eps)`: the relative MSE's floor, \
         zero in expectation for an unbiased estimator (its last term removes, to second order, \
         what the reference's own error adds through the weight).\n\
         - The reference's own error enters every configuration's MSE: a configuration cannot \
         be measured below it, and where it is a large part of the MSE the ratios between \
         configurations shrink toward 1 (render the reference with more samples)."
    );
    s
}

/// The variance breakdown by scattering depth ([`super::breakdown`]).
fn breakdown_section(s: &mut String, input: &ReportInput) {
    let Some((_, first)) = input.breakdowns.first() else {
        return;
    };
    let d = &input.study.desc;
    let label = |name: &str| {
        d.configurations
            .iter()
            .find(|c| c.name == name)
            .map_or(name.to_string(), |c| c.label().to_string())
    };
    let header = |s: &mut String| {
        s.push_str("| configuration |");
        for b in BUCKET_NAMES {
            let _ = write!(s, " {b} |");
        }
        s.push_str("\n|---|");
        for _ in 0..BUCKETS {
            s.push_str("---:|");
        }
        s.push('\n');
    };
    let _ = writeln!(
        s,
        "## Variance by scattering depth\n\n\
         Each sample's estimate `L` split by the number of real scattering events of the path that \
         made each contribution (0: emission seen directly; `d`: next-event estimate at the d-th \
         vertex or emission found after d events), from a separate pass of {} spp per \
         configuration with the study's seed (`breakdown.csv`). **Share of the variance**: \
         `sum Cov(L_d, L) / sum Var(L)` over pixels and channels; the shares add up to 1, and a \
         negative share means that depth's contributions anticorrelate with the others'.\n",
        first.spp
    );
    header(s);
    for (name, b) in input.breakdowns {
        let _ = write!(s, "| {} |", label(name));
        for v in b.variance_share() {
            let _ = write!(s, " {:.3} |", v);
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "\nShare of the mean radiance by depth, and the variance of one sample summed over pixels \
         and channels (all depths):\n"
    );
    s.push_str("| configuration |");
    for b in BUCKET_NAMES {
        let _ = write!(s, " {b} |");
    }
    s.push_str(" Var(L) |\n|---|");
    for _ in 0..=BUCKETS {
        s.push_str("---:|");
    }
    s.push('\n');
    for (name, b) in input.breakdowns {
        let _ = write!(s, "| {} |", label(name));
        for v in b.mean_share() {
            let _ = write!(s, " {:.3} |", v);
        }
        let _ = writeln!(s, " {} |", sig3(b.total_variance));
    }
    s.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_significant_digits() {
        assert_eq!(sig3(1234.5), "1234");
        assert_eq!(sig3(12.345), "12.3");
        assert_eq!(sig3(0.012345), "0.0123");
        assert_eq!(sig3(1.2345e-5), "1.23e-5");
        assert_eq!(sig3(f64::NAN), "-");
        assert_eq!(sig3(f64::INFINITY), "inf");
        assert_eq!(sig3(0.0), "0");
    }

    /// Hostile round 12 (F2): a reference whose own noise is most of the
    /// measured MSE is warned about; a quiet one is not.
    #[test]
    fn a_reference_noisier_than_the_renders_is_warned_about() {
        use crate::study::results::tests::row;
        let mut rows = vec![row("a", 0, 0, 16, 0.06), row("b", 0, 0, 16, 0.044)];
        let pixels = f64::from(rows[0].width * rows[0].height);
        for r in &mut rows {
            // mean(v_r) = 0.0405
            r.ref_mean_error_se = (0.0405 / pixels).sqrt();
        }
        let w = reference_noise_warning(&rows).expect("a warning");
        assert!(w.contains("92%") && w.contains("`b`"), "{w}");
        for r in &mut rows {
            r.ref_mean_error_se = (0.0405e-3 / pixels).sqrt();
        }
        assert_eq!(reference_noise_warning(&rows), None);
        // An overflowed reference variance is named as such (round 20 F02).
        rows[0].ref_mean_error_se = f64::INFINITY;
        let w = reference_noise_warning(&rows).expect("a warning");
        assert!(w.contains("overflowed f32") && !w.contains("999"), "{w}");
    }
}
