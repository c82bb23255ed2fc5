//! The study's PNG figures, drawn with plotters: error against time and
//! against spp (log-log, one line per configuration), efficiency bars, and
//! false-colour images of per-pixel quantities with a colour bar.
//!
//! Every figure is drawn into an RGB buffer, encoded as PNG in memory and
//! written atomically ([`crate::output::write_atomic`]). Text uses the
//! embedded DejaVu Sans registered by [`crate::phase::plot::register_fonts`].

use crate::error::{Error, Result};
use crate::output::write_atomic;
use plotters::prelude::*;
use std::path::Path;

/// One line of a convergence plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y, y_low, y_high)`: the point and the range over repeats.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// Colours of the lines (the ten of matplotlib's `tab10`, then repeats).
const TAB10: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// Viridis (van der Walt and Smith 2015, matplotlib's default colour map,
/// CC0) sampled at nine evenly spaced points, interpolated linearly.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 82, 139),
    (44, 113, 142),
    (33, 145, 140),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// The viridis colour at `t` in [0, 1] (clamped; NaN gives the low end).
pub fn viridis(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The line colour of series `i`.
pub fn colour(i: usize) -> RGBColor {
    let (r, g, b) = TAB10[i % TAB10.len()];
    RGBColor(r, g, b)
}

fn encode(path: &Path, w: u32, h: u32, buf: &[u8]) -> Result<()> {
    let png = crate::output::encode_rgb8_png(w, h, buf).map_err(|message| Error::File {
        file: path.to_path_buf(),
        message,
    })?;
    write_atomic(path, &png)
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::File {
        file: path.to_path_buf(),
        message: format!("plotting failed: {e}"),
    }
}

/// Decade bounds `[10^floor(log10 lo), 10^ceil(log10 hi)]` of the positive
/// finite values, or `[1, 10]` if there are none.
fn decades(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if hi <= 0.0 {
        return (1.0, 10.0);
    }
    let (a, mut b) = (lo.log10().floor(), hi.log10().ceil());
    if b <= a {
        b = a + 1.0;
    }
    (10f64.powf(a), 10f64.powf(b))
}

/// Tick label of a log axis: `1e-3`, `0.003`, `0.1`, `1`, `10`, `1e4`, `2e5`
/// (one or two significant digits).
fn log_label(v: &f64) -> String {
    if !(v.is_finite() && *v > 0.0) {
        return format!("{v}");
    }
    let e = v.log10().floor();
    let mut m = (v / 10f64.powf(e) * 10.0).round() / 10.0;
    let mut e = e as i32;
    if m >= 10.0 {
        m /= 10.0;
        e += 1;
    }
    let mant = if (m - m.round()).abs() < 1e-9 {
        format!("{}", m.round() as i64)
    } else {
        format!("{m:.1}")
    };
    if (-2..=3).contains(&e) {
        let decimals = (-e).max(0) as usize + usize::from(mant.contains('.'));
        format!("{:.*}", decimals, m * 10f64.powi(e))
    } else {
        format!("{mant}e{e}")
    }
}

/// A log-log line plot (`W x H` = 900 x 600) of `series`, with error bars
/// from each point's range, an optional horizontal `target` line and an
/// optional guide line of slope `guide` through the first series' first point.
#[allow(clippy::too_many_arguments)]
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    target: Option<(f64, &str)>,
    guide: Option<(f64, &str)>,
) -> Result<()> {
    crate::phase::plot::register_fonts();
    let (w, h) = (900u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let e = |x| plot_error(path, x);
        root.fill(&WHITE).map_err(e)?;
        let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        let (x0, x1) = decades(xs);
        let ys = series
            .iter()
            .flat_map(|s| s.points.iter().flat_map(|p| [p.1, p.2, p.3]))
            .chain(target.map(|t| t.0));
        let (y0, y1) = decades(ys);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&log_label)
            .y_label_formatter(&log_label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        if let Some((t, label)) = target {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, t), (x1, t)],
                    8,
                    6,
                    BLACK.mix(0.6).stroke_width(1),
                ))
                .map_err(e)?
                .label(label.to_string())
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6)));
        }
        if let (Some((slope, label)), Some(&(gx, gy, _, _))) =
            (guide, series.first().and_then(|s| s.points.first()))
        {
            let line: Vec<(f64, f64)> = [x0, x1]
                .iter()
                .map(|&x| (x, gy * (x / gx).powf(slope)))
                .filter(|&(_, y)| y > 0.0 && y.is_finite())
                .map(|(x, y)| (x, y.clamp(y0, y1)))
                .collect();
            chart
                .draw_series(DashedLineSeries::new(
                    line,
                    4,
                    4,
                    RGBColor(120, 120, 120).stroke_width(1),
                ))
                .map_err(e)?
                .label(label.to_string())
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(120, 120, 120))
                });
        }
        for (i, s) in series.iter().enumerate() {
            let c = colour(i);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0)
                .map(|p| (p.0, p.1))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(e)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(e)?;
            chart
                .draw_series(
                    s.points
                        .iter()
                        .filter(|p| p.0 > 0.0 && p.2 > 0.0 && p.3 > p.2)
                        .map(|p| PathElement::new(vec![(p.0, p.2), (p.0, p.3)], c.stroke_width(1))),
                )
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    encode(path, w, h, &buf)
}

/// A bar chart (at least 900 x 500, 120 pixels per bar) of `bars` (label,
/// value), log-scaled y axis, each bar annotated with its value.
pub fn bar_plot(path: &Path, title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<()> {
    crate::phase::plot::register_fonts();
    let (w, h) = ((120 * bars.len() as u32 + 120).max(900), 500u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let e = |x| plot_error(path, x);
        root.fill(&WHITE).map_err(e)?;
        let (y0, y1) = decades(bars.iter().map(|b| b.1));
        let (y0, y1) = (y0 / 10.0, y1 * 1.6);
        let n = bars.len().max(1);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(0f64..n as f64, (y0..y1).log_scale())
            .map_err(e)?;
        let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        let fmt = move |x: &f64| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 1e-6 {
                labels.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .x_label_formatter(&fmt)
            .y_desc(y_label)
            .y_label_formatter(&log_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for (i, (_, v)) in bars.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                continue;
            }
            let c = colour(i);
            let x = i as f64;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.15, y0), (x + 0.85, *v)],
                    c.filled(),
                )))
                .map_err(e)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{v:.3}"),
                    (x + 0.4, *v * 1.25),
                    ("sans-serif", 14).into_font().color(&BLACK),
                )))
                .map_err(e)?;
        }
        root.present().map_err(e)?;
    }
    encode(path, w, h, &buf)
}

/// The display range of a false-colour image: the 1st and 99th percentiles
/// of `log10` of the positive finite values (or `[-3, 0]` if there are none).
pub fn log_range<'a>(maps: impl Iterator<Item = &'a [f64]>) -> (f64, f64) {
    let mut v: Vec<f64> = maps
        .flat_map(|m| m.iter())
        .filter(|x| x.is_finite() && **x > 0.0)
        .map(|x| x.log10())
        .collect();
    if v.is_empty() {
        return (-3.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let (lo, hi) = (q(0.01), q(0.99));
    if hi - lo < 1e-3 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

/// Writes a false-colour image of `values` (`width x height`, row-major,
/// positive) on a `log10` viridis scale over `range` (log10 units; values
/// outside are clamped, zeros and non-finite show black), upscaled by `scale`,
/// with a titled colour bar on the right.
pub fn false_colour(
    path: &Path,
    values: &[f64],
    width: u32,
    height: u32,
    scale: u32,
    range: (f64, f64),
    title: &str,
) -> Result<()> {
    crate::phase::plot::register_fonts();
    let (iw, ih) = (width * scale, height * scale);
    let bar_w = 120u32;
    let title_h = 36u32;
    let (w, h) = ((iw + bar_w + 16).max(360), (ih + title_h + 12).max(200));
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let (lo, hi) = range;
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let e = |x| plot_error(path, x);
        root.fill(&WHITE).map_err(e)?;
        root.draw(&Text::new(
            title.to_string(),
            (8, 8),
            ("sans-serif", 17).into_font().color(&BLACK),
        ))
        .map_err(e)?;
        for y in 0..ih {
            for x in 0..iw {
                let v = values[(y / scale * width + x / scale) as usize];
                let c = if v.is_finite() && v > 0.0 {
                    let t = ((v.log10() - lo) / (hi - lo)).clamp(0.0, 1.0);
                    viridis(t)
                } else {
                    BLACK
                };
                root.draw_pixel((x as i32 + 8, (y + title_h) as i32), &c)
                    .map_err(e)?;
            }
        }
        let bar_area = root.margin(title_h, 12, iw + 24, 0);
        let mut chart = ChartBuilder::on(&bar_area)
            .y_label_area_size(0)
            .right_y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, lo..hi)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .y_label_formatter(&|v| log_label(&10f64.powf(*v)))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(e)?;
        let steps = 128;
        chart
            .draw_series((0..steps).map(|i| {
                let a = lo + (hi - lo) * i as f64 / steps as f64;
                let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
                let c = viridis((i as f64 + 0.5) / steps as f64);
                Rectangle::new([(0.0, a), (0.35, b)], c.filled())
            }))
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    encode(path, w, h, &buf)
}

/// The upscaling that makes a `width x height` image about 256 pixels wide.
pub fn auto_scale(width: u32, height: u32) -> u32 {
    (256 / width.max(height).max(1)).clamp(1, 16)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/study-unit-tests");
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn png_size(path: &Path) -> (u32, u32) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let r = dec.read_info().unwrap();
        (r.info().width, r.info().height)
    }

    #[test]
    fn figures_are_written() {
        let s = vec![
            Series {
                label: "a".into(),
                points: vec![(1.0, 1.0, 0.9, 1.1), (10.0, 0.3, 0.25, 0.35)],
            },
            Series {
                label: "b".into(),
                points: vec![(2.0, 0.5, 0.5, 0.5), (20.0, 0.4, 0.3, 0.5)],
            },
        ];
        let p = tmp("lines.png");
        line_plot(
            &p,
            "t",
            "x",
            "y",
            &s,
            Some((0.2, "target")),
            Some((-0.5, "slope")),
        )
        .unwrap();
        assert_eq!(png_size(&p), (900, 600));
        let b = tmp("bars.png");
        bar_plot(
            &b,
            "t",
            "y",
            &[
                ("a".into(), 1.0),
                ("b".into(), 0.01),
                ("c".into(), f64::NAN),
            ],
        )
        .unwrap();
        assert_eq!(png_size(&b), (900, 500));
        let f = tmp("false.png");
        let v: Vec<f64> = (0..64).map(|i| 10f64.powf(i as f64 / 20.0 - 2.0)).collect();
        let range = log_range(std::iter::once(v.as_slice()));
        assert!(range.0 < range.1);
        false_colour(&f, &v, 8, 8, 32, range, "relative error").unwrap();
        assert_eq!(png_size(&f), (256 + 136, 256 + 48));
    }

    #[test]
    fn ranges_and_labels() {
        assert_eq!(decades([0.02, 3.0].into_iter()), (0.01, 10.0));
        assert_eq!(decades(std::iter::empty()), (1.0, 10.0));
        assert_eq!(log_label(&0.001), "1e-3");
        assert_eq!(log_label(&100.0), "100");
        assert_eq!(log_label(&0.003162), "3.2e-3");
        assert_eq!(log_label(&0.03162), "0.032");
        assert_eq!(log_label(&0.25), "0.25");
        assert_eq!(log_label(&3.2e-5), "3.2e-5");
        assert_eq!(log_label(&20000.0), "2e4");
        assert_eq!(auto_scale(64, 32), 4);
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(33, 145, 140));
        assert_eq!(
            log_range(std::iter::once([0.0, f64::NAN].as_slice())),
            (-3.0, 0.0)
        );
    }
}
