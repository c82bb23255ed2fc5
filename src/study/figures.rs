//! The figures of a study's report: convergence plots, efficiency bars, the
//! reference preview and the false-colour error and variance images at the
//! image budget (re-rendered, deterministically, when their cached renders
//! are gone).

use super::measure::{Bar, cache_path, pixels_samples, render_measured, write_cache};
use super::metrics;
use super::plan::{Study, io};
use super::plot::{self, Series};
use super::reference::Reference;
use super::results::{self, Row};
use crate::error::{Error, Result};
use crate::film::Image;
use crate::output;
use crate::scene::Scene;
use std::path::Path;

/// File names of the figures, relative to the output folder.
#[derive(Clone, Debug, Default)]
pub struct Figures {
    /// Error against time.
    pub error_time: String,
    /// Error against spp.
    pub error_spp: String,
    /// Efficiency bars.
    pub efficiency: String,
    /// The reference preview.
    pub reference: String,
    /// Per configuration: (name, relative-error image, variance image).
    pub images: Vec<(String, String, String)>,
    /// Budget value of the false-colour images.
    pub image_budget: f64,
}

pub(super) fn figures(
    study: &Study,
    out: &Path,
    rows: &[Row],
    reference: &Reference,
    bar: &Bar,
) -> Result<Figures> {
    let d = &study.desc;
    let repeats = d.budget.repeats;
    let (kind, ladder) = d.budget.ladder();
    let mut rel_series = Vec::new();
    let mut spp_series = Vec::new();
    let mut bars = Vec::new();
    let image_point = d.image_point();
    let mut best = 0.0f64;
    let mut effs = Vec::new();
    for c in &d.configurations {
        let pts = results::points(rows, &c.name, repeats);
        let range = |p: &results::Point, f: &dyn Fn(&Row) -> f64| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.config == c.name && r.point == p.point)
                .map(f)
                .collect();
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        rel_series.push(Series {
            label: c.label().to_string(),
            points: pts
                .iter()
                .map(|p| {
                    let (lo, hi) = range(p, &|r| r.rel_mse);
                    (p.wall_s, p.rel_mse, lo, hi)
                })
                .collect(),
        });
        spp_series.push(Series {
            label: c.label().to_string(),
            points: pts
                .iter()
                .map(|p| (p.spp, p.rmse(), p.rmse_range.0, p.rmse_range.1))
                .collect(),
        });
        let e = pts
            .iter()
            .find(|p| p.point == image_point)
            .map_or(f64::NAN, |p| p.efficiency());
        if e.is_finite() {
            best = best.max(e);
        }
        // Names, not labels: they are short enough to sit under a bar.
        effs.push((c.name.clone(), e));
    }
    for (l, e) in effs {
        bars.push((l, if best > 0.0 { e / best } else { f64::NAN }));
    }
    let target = d.metrics.target_rel_mse;
    plot::line_plot(
        &out.join("error_time.png"),
        "Relative MSE against render time",
        "wall-clock render time (s)",
        "relative MSE",
        &rel_series,
        Some((target, "target")),
        Some((-1.0, "slope -1")),
    )?;
    plot::line_plot(
        &out.join("error_spp.png"),
        "RMSE against samples per pixel",
        "samples per pixel",
        "RMSE",
        &spp_series,
        None,
        Some((-0.5, "slope -1/2")),
    )?;
    let budget = ladder.get(image_point).copied().unwrap_or(0.0);
    plot::bar_plot(
        &out.join("efficiency.png"),
        &format!(
            "Efficiency 1/(MSE x time) relative to the best, at {} = {budget}",
            kind.name()
        ),
        "relative efficiency",
        &bars,
    )?;
    let exposure = 0.0;
    output::write_png_preview(&out.join("reference.png"), &reference.image, exposure)?;

    // False-colour images at the chosen budget, on shared scales.
    let eps = d.metrics.relative_epsilon;
    let mut rel_maps = Vec::new();
    let mut var_maps = Vec::new();
    let mut names = Vec::new();
    let mut scene_cache: Option<(String, Scene)> = None;
    for (ci, c) in d.configurations.iter().enumerate() {
        let complete = (0..repeats).all(|r| {
            rows.iter()
                .any(|x| x.config == c.name && x.point == image_point && x.repeat == r)
        });
        if !complete {
            continue;
        }
        let mut imgs = Vec::new();
        for r in 0..repeats {
            let path = cache_path(out, &c.name, image_point, r);
            match output::read_exr(&path) {
                Ok((im, _))
                    if (im.width, im.height) == (reference.image.width, reference.image.height) =>
                {
                    imgs.push(im)
                }
                _ => {
                    if scene_cache.as_ref().map(|s| &s.0) != Some(&c.name) {
                        scene_cache = Some((
                            c.name.clone(),
                            study.scene(&c.estimators(), &format!("configurations[{ci}]"))?,
                        ));
                    }
                    let scene = &mut scene_cache
                        .as_mut()
                        .map(|s| &mut s.1)
                        .ok_or_else(|| Error::Usage("internal: no scene".into()))?;
                    let row = rows
                        .iter()
                        .find(|x| x.config == c.name && x.point == image_point && x.repeat == r)
                        .ok_or_else(|| Error::Usage("internal: no row".into()))?;
                    scene.settings.spp = row.spp;
                    scene.settings.seed = row.seed;
                    bar.add(pixels_samples(scene));
                    bar.message(format!("{} re-render for images", c.name));
                    let m = render_measured(scene, bar);
                    write_cache(&path, &m.image, row.seed, row.spp)?;
                    imgs.push(m.image);
                }
            }
        }
        let rel =
            metrics::relative_error_map(&imgs[0], &reference.image, eps).map_err(|message| {
                Error::File {
                    file: study.file.clone(),
                    message,
                }
            })?;
        let refs: Vec<&Image> = imgs.iter().collect();
        rel_maps.push(rel);
        var_maps.push(metrics::variance_map(&refs));
        names.push(c.name.clone());
    }
    let rel_range = plot::log_range(rel_maps.iter().map(|m| m.as_slice()));
    let var_range = plot::log_range(var_maps.iter().map(|m| m.as_slice()));
    let (w, h) = (reference.image.width, reference.image.height);
    let scale = d.images.scale.unwrap_or_else(|| plot::auto_scale(w, h));
    let img_dir = out.join("images");
    std::fs::create_dir_all(&img_dir).map_err(io(&img_dir))?;
    let mut images = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let label = d
            .configurations
            .iter()
            .find(|c| &c.name == name)
            .map_or(name.as_str(), |c| c.label());
        let rel = format!("images/relerr_{name}.png");
        let var = format!("images/variance_{name}.png");
        plot::false_colour(
            &out.join(&rel),
            &rel_maps[i],
            w,
            h,
            scale,
            rel_range,
            &format!("{label}: relative error"),
        )?;
        plot::false_colour(
            &out.join(&var),
            &var_maps[i],
            w,
            h,
            scale,
            var_range,
            &format!("{label}: variance of the pixel mean"),
        )?;
        images.push((name.clone(), rel, var));
    }
    Ok(Figures {
        error_time: "error_time.png".into(),
        error_spp: "error_spp.png".into(),
        efficiency: "efficiency.png".into(),
        reference: "reference.png".into(),
        images,
        image_budget: budget,
    })
}
