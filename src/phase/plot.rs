//! Polar plot of a phase function against a histogram of its own samples (the
//! `voltrace phase` tool).
//!
//! The image has two panels. Left: the classic linear polar diagram of
//! `p(theta) / max p` in a plane containing the incoming direction, which
//! travels left to right (forward scattering points right), mirrored about the
//! axis since every model is rotationally symmetric. Right: `log10 p(theta)`
//! per steradian against theta in degrees, which shows both a g = 0.9 lobe's
//! 1e4 dynamic range and Rayleigh's gentle shape. In both panels the curve is
//! the evaluated function and the dots are the histogram estimate of the
//! density of `samples` sampled directions: `count / (N * solid angle of the
//! theta bin)`, so sampler and evaluator can be compared by eye.
//!
//! Text uses DejaVu Sans (assets/fonts, Bitstream Vera license), embedded and
//! registered once by [`register_fonts`].

use super::PhaseFunction;
use crate::math::Vec3;
use crate::sampling::Sampler;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::f64::consts::PI;
use std::path::Path;

/// DejaVu Sans, embedded.
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans as plotters' `"sans-serif"` font (normal
/// style), once per process. Every plotting function calls it; calling it again
/// is free.
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is embedded and valid; an error here would only mean an
        // unreadable font, which then shows as missing text, not a panic.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS);
    });
}

/// Number of theta bins of the sample histogram (2 degrees each).
const THETA_BINS: usize = 90;

/// Histogram density estimate per theta bin: `(theta centre, density)`.
fn sample_density(phase: &PhaseFunction, samples: usize, seed: u64) -> Vec<(f64, f64)> {
    let mut counts = vec![0u64; THETA_BINS];
    let mut rng = Sampler::from_seed(seed);
    for _ in 0..samples {
        let s = phase.sample(Vec3::Z, rng.next_2d());
        let theta = (s.d_out.z.clamp(-1.0, 1.0) as f64).acos();
        let b = ((theta / PI * THETA_BINS as f64) as usize).min(THETA_BINS - 1);
        counts[b] += 1;
    }
    let n = samples.max(1) as f64;
    (0..THETA_BINS)
        .map(|b| {
            let (t0, t1) = (
                PI * b as f64 / THETA_BINS as f64,
                PI * (b + 1) as f64 / THETA_BINS as f64,
            );
            let solid_angle = 2.0 * PI * (t0.cos() - t1.cos());
            (0.5 * (t0 + t1), counts[b] as f64 / (n * solid_angle))
        })
        .collect()
}

/// Axis label of a density: plain decimals between 0.01 and 1000, else
/// scientific (`1e-3`).
fn format_density(v: f64) -> String {
    if (0.01..1000.0).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// Writes a PNG (1200 x 600) polar plot of `phase` with the histogram of
/// `samples` of its samples (seeded by `seed`) to `path`, atomically
/// ([`crate::output::write_atomic`]). `title` heads the image. The plot is
/// drawn in memory and the file is made only once it is encoded: an earlier
/// version created its temporary file before sampling, and a SIGTERM during
/// the seconds of sampling left it behind, empty (hostile round 14c F1).
/// The error message does not repeat `path`: the caller names the file.
pub fn plot_polar(
    phase: &PhaseFunction,
    samples: usize,
    seed: u64,
    path: &Path,
    title: &str,
) -> Result<(), String> {
    register_fonts();
    let (w, h) = (1200u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    draw(phase, samples, seed, &mut buf, (w, h), title).map_err(|e| e.to_string())?;
    let png = crate::output::encode_rgb8_png(w, h, &buf)?;
    crate::output::write_atomic(path, &png).map_err(|e| match e {
        crate::error::Error::Io { source, .. } => format!("cannot write: {source}"),
        crate::error::Error::File { message, .. } => message,
        e => e.to_string(),
    })
}

/// Draws both panels into `buf`, 8-bit RGB of `size` pixels.
fn draw(
    phase: &PhaseFunction,
    samples: usize,
    seed: u64,
    buf: &mut [u8],
    size: (u32, u32),
    title: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let curve: Vec<(f64, f64)> = (0..=720)
        .map(|i| {
            let theta = PI * i as f64 / 720.0;
            (theta, phase.eval_mu(theta.cos() as f32) as f64)
        })
        .collect();
    let hist = sample_density(phase, samples, seed);
    let p_max = curve.iter().map(|c| c.1).fold(0.0, f64::max);
    let p_min = curve.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);

    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.fill(&WHITE)?;
    // The largest font up to 26 px at which the title fits the width
    // (hostile round 19: a long mixture's spec was clipped at both ends).
    let fits = |px: u32| {
        root.estimate_text_size(title, &("sans-serif", px).into_text_style(&root))
            .is_ok_and(|(tw, _)| tw + 24 <= size.0)
    };
    let px = (10..=26).rev().find(|&px| fits(px)).unwrap_or(10);
    let root = root.titled(title, ("sans-serif", px))?;
    let (left, right) = root.split_horizontally(560);
    let curve_style = ShapeStyle::from(&BLUE).stroke_width(2);
    let dot_colour = RED.mix(0.8);

    // Left: linear polar diagram.
    let mut polar = ChartBuilder::on(&left)
        .margin(20)
        .caption("p(θ) / max p, linear polar", ("sans-serif", 18))
        .build_cartesian_2d(-1.1f64..1.1f64, -1.1f64..1.1f64)?;
    for r in [0.25, 0.5, 0.75, 1.0] {
        polar.draw_series(LineSeries::new(
            (0..=120).map(|i| {
                let a = 2.0 * PI * i as f64 / 120.0;
                (r * a.cos(), r * a.sin())
            }),
            ShapeStyle::from(&BLACK.mix(0.15)),
        ))?;
    }
    polar.draw_series(LineSeries::new(
        [(-1.1, 0.0), (1.1, 0.0)],
        ShapeStyle::from(&BLACK.mix(0.3)),
    ))?;
    polar.draw_series(std::iter::once(Text::new(
        "incident → forward",
        (0.05, -1.0),
        ("sans-serif", 15),
    )))?;
    polar.draw_series(std::iter::once(Text::new(
        "backward",
        (-1.05, -1.0),
        ("sans-serif", 15),
    )))?;
    for sign in [1.0, -1.0] {
        polar
            .draw_series(LineSeries::new(
                curve.iter().map(|&(t, p)| {
                    let r = p / p_max;
                    (r * t.cos(), sign * r * t.sin())
                }),
                curve_style,
            ))?
            .label(if sign > 0.0 { "p(θ)" } else { "" });
        polar.draw_series(hist.iter().map(|&(t, d)| {
            let r = d / p_max;
            Circle::new((r * t.cos(), sign * r * t.sin()), 2, dot_colour.filled())
        }))?;
    }

    // Right: log10 p against theta in degrees.
    let hist_pos: Vec<(f64, f64)> = hist.iter().copied().filter(|h| h.1 > 0.0).collect();
    let lo = hist_pos.iter().map(|h| h.1).fold(p_min, f64::min);
    let hi = hist_pos.iter().map(|h| h.1).fold(p_max, f64::max);
    let (lo, hi) = (lo / 3.0, hi * 3.0);
    let mut log = ChartBuilder::on(&right)
        .margin(20)
        .caption("p(θ) per steradian, log scale", ("sans-serif", 18))
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..180f64, (lo..hi).log_scale())?;
    log.configure_mesh()
        .x_desc("scattering angle θ (degrees)")
        .y_desc("p (1/sr)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_labels(10)
        .y_labels(12)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format_density(*v))
        .draw()?;
    log.draw_series(LineSeries::new(
        curve.iter().map(|&(t, p)| (t.to_degrees(), p)),
        curve_style,
    ))?
    .label("evaluated p(θ)")
    .legend(|(x, y)| {
        PathElement::new(
            vec![(x, y), (x + 20, y)],
            ShapeStyle::from(&BLUE).stroke_width(2),
        )
    });
    log.draw_series(
        hist_pos
            .iter()
            .map(|&(t, d)| Circle::new((t.to_degrees(), d), 3, dot_colour.filled())),
    )?
    .label(format!("histogram of {samples} samples"))
    .legend(move |(x, y)| Circle::new((x + 10, y), 3, dot_colour.filled()));
    log.configure_series_labels()
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperMiddle)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_estimate_matches_the_density() {
        // Isotropic: every bin's estimate is 1/(4 pi) within 4 standard errors.
        let n = 200_000;
        let p = PhaseFunction::isotropic();
        for (t, d) in sample_density(&p, n, 3) {
            let half = 0.5 * PI / THETA_BINS as f64;
            let prob = 0.5 * ((t - half).cos() - (t + half).cos());
            let se = (prob * (1.0 - prob) / n as f64).sqrt() / (4.0 * PI * prob);
            assert!((d - 0.25 / PI).abs() <= 4.0 * se, "theta {t}: {d}");
        }
    }
}
