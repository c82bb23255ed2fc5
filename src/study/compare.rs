//! `voltrace compare TEST.exr REFERENCE.exr`: the study's error metrics
//! between two images, and optionally the error image.

use super::metrics::{self, Metrics};
use super::plot;
use crate::error::{Error, Result};
use crate::film::Image;
use crate::output::{self, RenderMetadata};
use crate::stats;
use std::path::Path;

/// Relative-MSE offset used by `compare` (as the study default).
pub const COMPARE_EPSILON: f64 = 1e-2;

/// The printed report of [`Metrics`] between `test` and `reference`;
/// `test_exact`: the test image is deterministic (ray-marched).
///
/// A Monte Carlo test image without a variance layer (a plain RGB file, as
/// other renderers write) has noise the bias^2 estimate cannot subtract: its
/// z is not given (hostile round 12: an unbiased 64-spp image, its layer
/// removed, read z = 9.45), nor a sample count it does not have.
pub fn format_metrics(
    m: &Metrics,
    test: &Image,
    reference: &Image,
    eps: f64,
    test_exact: bool,
) -> String {
    let spp = test.samples.iter().map(|&s| s as f64).sum::<f64>() / test.len().max(1) as f64;
    let spp_text = if test.samples.iter().all(|&s| s == 0) {
        "sample count unknown: the test image has no sample layer".to_string()
    } else {
        format!("{spp:.1} finite samples per pixel in the test image")
    };
    let untestable = !test_exact && !has_variance(test) && m.mse > 0.0;
    let (bias_z_text, rel_bias_z_text) = if untestable {
        ("not tested".to_string(), "not tested".to_string())
    } else {
        (z_text(m.bias_z()), z_text(m.rel_bias_z()))
    };
    format!(
        "pixels          {} x {} ({spp_text})\n\
         MSE             {:.6e}\n\
         RMSE            {:.6e}\n\
         relative MSE    {:.6e}   (mean of e^2 / (r^2 + {eps}))\n\
         MAE             {:.6e}\n\
         mean error      {:+.6e}   (test - reference; z {} from the spread over pixels)\n\
         max |error|     {:.6e}\n\
         bias^2 estimate {:.6e} +- {:.2e}   (z {}; {}){}\n\
         rel. bias^2     {:.6e} +- {:.2e}   (z {}; the relative MSE's floor: mean of (e^2 - v_x - v_r) \
         w(r) - v_r^2 w''(r), w(r) = 1 / (r^2 + {eps}))",
        test.width,
        test.height,
        m.mse,
        m.rmse,
        m.rel_mse,
        m.mae,
        m.mean_error,
        z_text(m.mean_error_z()),
        m.max_abs_error,
        m.bias2,
        m.bias2_se,
        bias_z_text,
        match (has_variance(test), has_variance(reference)) {
            (true, true) => "uses both variance layers",
            (true, false) => "uses the test image's variance layer: the reference has none",
            _ if untestable && test.samples.iter().all(|&n| n == 1) => {
                "the test image has one sample per pixel, whose variance is unknown: its noise \
                 cannot be told from bias (render at least 2 samples per pixel for this test)"
            }
            _ if untestable => {
                "the test image has no variance layer: its noise cannot be told from bias \
                 (a Monte Carlo image needs its variance layer for this test)"
            }
            (false, true) => "uses the reference's variance layer: the test image has none",
            (false, false) => "neither image has a variance layer",
        },
        correlated_hint(m),
        m.rel_bias2,
        m.rel_bias2_se,
        rel_bias_z_text,
    )
}

/// Whether `img` has a variance layer (not all zeros: a ray-marched image's
/// is zeroed on reading).
fn has_variance(img: &Image) -> bool {
    img.variance.iter().flatten().any(|&v| v > 0.0)
}

/// Mean samples per pixel of `img`.
fn mean_spp(img: &Image) -> f64 {
    img.samples.iter().map(|&n| n as f64).sum::<f64>() / img.len().max(1) as f64
}

/// `= z`, or why there is none: a spread over fewer than
/// [`metrics::MIN_SPREAD_PIXELS`] pixels is not judged.
fn z_text(z: f64) -> String {
    if z.is_nan() {
        format!(
            "not judged: fewer than {} pixels to take a spread over",
            metrics::MIN_SPREAD_PIXELS
        )
    } else {
        format!("= {z:.2}")
    }
}

/// The bias^2 estimate subtracts both images' variances from the MSE, which
/// assumes independent images; images rendered with the same seed, or one
/// containing the other's samples, differ less than that, and the estimate
/// comes out significantly negative. Said so rather than left as a puzzle.
fn correlated_hint(m: &Metrics) -> &'static str {
    if m.bias_z() < -3.0 {
        "\n                (significantly negative: the images are not independent, e.g. the \
         same seed or shared samples, so this estimate does not apply)"
    } else {
        ""
    }
}

/// Family-wise significance of [`pixel_z_scan`]'s Sidak-corrected test.
pub const PIXEL_ALPHA: f64 = 1e-3;

/// A per-pixel test of `test` against `reference`, beside the whole-image
/// bias^2 estimate (which averages over pixels and can miss a difference
/// confined to a few of them: 80 pixels at |z| > 5 read z = 0.55 there,
/// hostile round 6).
#[derive(Clone, Debug, PartialEq)]
pub struct PixelScan {
    /// Pixel channels tested: those with a variance estimate in either image
    /// (a pixel of one sample has none).
    pub tested: usize,
    /// The largest `|z|`, `z = (x - r) / sqrt(v_x + v_r)`, and where: `(x, y,
    /// channel)`.
    pub worst: Option<(f64, (u32, u32, usize))>,
    /// The two-sided Sidak threshold over `tested` at [`PIXEL_ALPHA`].
    pub threshold: f64,
    /// Channels beyond the threshold.
    pub beyond: usize,
}

/// The per-pixel z-scan (see [`PixelScan`]).
pub fn pixel_z_scan(test: &Image, reference: &Image) -> PixelScan {
    let mut zs = Vec::new();
    for i in 0..test.len().min(reference.len()) {
        if test.samples.get(i) == Some(&1) {
            continue;
        }
        for c in 0..3 {
            let var = test.variance[i][c] as f64 + reference.variance[i][c] as f64;
            if var > 0.0 && var.is_finite() {
                let z = (test.mean[i][c] as f64 - reference.mean[i][c] as f64) / var.sqrt();
                zs.push((z, (i as u32 % test.width, i as u32 / test.width, c)));
            }
        }
    }
    let threshold = stats::sidak_z_threshold(PIXEL_ALPHA, zs.len());
    PixelScan {
        tested: zs.len(),
        worst: zs
            .iter()
            .copied()
            .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs())),
        threshold,
        beyond: zs.iter().filter(|z| z.0.abs() > threshold).count(),
    }
}

/// The report line of a [`PixelScan`]; `spp` the test image's mean samples
/// per pixel (below 32 the per-pixel variance estimates are too rough for
/// the normal tail the threshold assumes).
pub fn format_pixel_scan(s: &PixelScan, spp: f64) -> String {
    let Some((z, (x, y, c))) = s.worst else {
        // Round 15 F08: this said "neither image has a variance estimate"
        // for a 1-spp test image against a reference that had one.
        return "per-pixel z     not tested: no pixel channel has a variance estimate (a pixel \
                of one sample in the test image has none)"
            .into();
    };
    let verdict = if spp < 32.0 {
        format!(
            "{} beyond it, not judged: with fewer than 32 samples per pixel the per-pixel \
             variance estimates are too rough for the normal tail the threshold assumes",
            s.beyond
        )
    } else if s.beyond > 0 {
        // A hint, not a verdict: a pixel of a volumetric scene is often
        // heavy-tailed (a rare bright path missed by all its samples), and
        // its own variance estimate then too small; independent 64-spp
        // renders of the fog box had 2 to 6 channels beyond (hostile round 9).
        format!(
            "{} beyond it: look there; a local difference, or heavy-tailed pixels whose \
             variance estimates are too small (common in media at a few hundred spp): confirm \
             with more samples or another seed",
            s.beyond
        )
    } else {
        "none beyond it".into()
    };
    format!(
        "per-pixel z     max |z| {:.2} at ({x}, {y}) {}, over {} pixel channels; Sidak threshold \
         {:.2} (family-wise alpha {PIXEL_ALPHA}): {verdict}",
        z.abs(),
        ["R", "G", "B"][c],
        s.tested,
        s.threshold,
    )
}

/// Writes the error image: a `.png` gets the false-colour per-pixel relative
/// error with a colour bar; an `.exr` gets `|test - reference|` per channel.
pub fn write_error_image(path: &Path, test: &Image, reference: &Image, eps: f64) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let fail = |message: String| Error::File {
        file: path.to_path_buf(),
        message,
    };
    match ext.as_deref() {
        Some("png") => {
            let map = metrics::relative_error_map(test, reference, eps).map_err(fail)?;
            let range = plot::log_range(std::iter::once(map.as_slice()));
            plot::false_colour(
                path,
                &map,
                test.width,
                test.height,
                plot::auto_scale(test.width, test.height),
                range,
                "relative error sqrt(mean e^2 / (r^2 + eps))",
            )
        }
        Some("exr") => {
            metrics::relative_error_map(test, reference, eps).map_err(fail)?;
            let mut diff = Image::new(test.width, test.height);
            for (i, (a, b)) in test.mean.iter().zip(&reference.mean).enumerate() {
                diff.mean[i] = [0, 1, 2].map(|c| (a[c] - b[c]).abs());
            }
            let meta = RenderMetadata {
                version: env!("CARGO_PKG_VERSION").into(),
                extra: vec![("content".into(), "absolute error |test - reference|".into())],
                ..RenderMetadata::default()
            };
            output::write_exr(path, &diff, &meta)
        }
        _ => Err(fail(
            "the error image must be a .png or an .exr file".into(),
        )),
    }
}

/// An image for the metrics. A ray-marched one is deterministic: its
/// variance layer is the spread of its sub-pixel values, not noise, and the
/// bias^2 estimate must not subtract it; it is zeroed, with a note (hostile
/// round 6: z = -3.7, "not independent", for two independent images that
/// differ; +3.5 without the layer).
fn read_for_metrics(
    path: &Path,
    what: &str,
    notes: &mut Vec<String>,
) -> Result<(Image, bool, Option<RandomStream>, Option<View>)> {
    let (mut img, attrs) = output::read_exr(path)?;
    check_measurable(&img, &attrs).map_err(|message| Error::File {
        file: path.to_path_buf(),
        message,
    })?;
    let exact = output::is_ray_marched(&attrs);
    if exact {
        img.variance.fill([0.0; 3]);
        notes.push(format!(
            "note: the {what} image is ray-marched (deterministic): its variance layer, the \
             spread of its sub-pixel values, is not noise and is left out"
        ));
    }
    let stream = (!exact).then(|| random_stream(&attrs)).flatten();
    let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    let view = get(output::attributes::IMAGE_SIZE).map(|image_size| View {
        crop: get(output::attributes::CROP).unwrap_or_default(),
        whole: image_size == format!("{},{}", img.width, img.height),
        image_size,
    });
    Ok((img, exact, stream, view))
}

/// Which window of which image a voltrace EXR shows (`voltrace.crop`,
/// `voltrace.image_size`).
#[derive(Clone, Debug)]
struct View {
    crop: String,
    image_size: String,
    /// The window is the whole image.
    whole: bool,
}

impl View {
    /// The same window of the same image (the crop's text matters only for
    /// a partial window).
    fn same(&self, other: &View) -> bool {
        self.image_size == other.image_size
            && self.whole == other.whole
            && (self.whole || self.crop == other.crop)
    }

    fn describe(&self) -> String {
        if self.whole {
            format!("the whole {} image", self.image_size.replace(',', "x"))
        } else {
            format!(
                "the window {} of a {} image",
                self.crop,
                self.image_size.replace(',', "x")
            )
        }
    }
}

/// The random numbers a Monte Carlo render drew: its master seed and the
/// sample indices it took (`voltrace.seed`, `voltrace.sample_range`). Sample
/// `i` of a pixel draws the same numbers in every render of that seed, so
/// two renders of one seed over overlapping indices are not independent.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomStream {
    /// The master seed.
    pub seed: u64,
    /// Sample indices `start..end` (`0..u64::MAX` when the header has no range).
    pub samples: std::ops::Range<u64>,
}

impl RandomStream {
    /// Whether both draw some of the same random numbers.
    pub fn overlaps(&self, other: &RandomStream) -> bool {
        self.seed == other.seed
            && self.samples.start < other.samples.end
            && other.samples.start < self.samples.end
    }
}

/// The [`RandomStream`] of a voltrace EXR's header attributes, if it names a
/// seed.
pub fn random_stream(attrs: &[(String, String)]) -> Option<RandomStream> {
    let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
    let seed = get(output::attributes::SEED)?.parse::<u64>().ok()?;
    let samples = get(output::attributes::SAMPLE_RANGE)
        .and_then(|r| r.split_once(".."))
        .and_then(|(a, b)| Some(a.parse::<u64>().ok()?..b.parse::<u64>().ok()?))
        .unwrap_or(0..u64::MAX);
    Some(RandomStream { seed, samples })
}

/// Why `img` (read from an EXR with header attributes `attrs`) cannot be
/// measured, if it cannot: the metrics need finite pixels and finite
/// variances (a NaN or infinite one makes them NaN: name the pixel instead;
/// hostile round 15 F08: `variance.R = inf` read bias^2 = NaN) that are not
/// negative (a variance layer that is not one), and every
/// pixel rendered: an image with a `samples` layer and pixels without a
/// sample (an interrupted render's unfinished tiles) would count those as
/// measured zeros (hostile round 5: z = 48 against the complete render of
/// which every finished tile was a bitwise copy), and so would one whose
/// header says it is unfinished and whose every count is 0 (round 15 F02:
/// a render interrupted before its first tile read MSE 0.63, "sample count
/// unknown", and was taken as a study's reference). A file without counts
/// (another renderer's) has all counts 0 and no `voltrace.status`.
pub fn check_measurable(
    img: &Image,
    attrs: &[(String, String)],
) -> std::result::Result<(), String> {
    let at = |i: usize| (i as u32 % img.width, i as u32 / img.width);
    if let Some(i) = img
        .mean
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        let (x, y) = at(i);
        return Err(format!(
            "pixel ({x}, {y}) is {:?}: the metrics need finite pixels",
            img.mean[i]
        ));
    }
    if let Some(i) = img
        .variance
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        let (x, y) = at(i);
        return Err(format!(
            "the variance of pixel ({x}, {y}) is {:?}: the metrics need finite variances (an \
             infinite one, where a render's values overflowed, is an error bar of no use)",
            img.variance[i]
        ));
    }
    if let Some(i) = img.variance.iter().position(|p| p.iter().any(|&v| v < 0.0)) {
        let (x, y) = at(i);
        return Err(format!(
            "the variance of pixel ({x}, {y}) is {:?}: a variance is never negative (the \
             metrics subtract it as the image's own noise, so a negative one would inflate \
             the error); this file's variance layer is not a variance",
            img.variance[i]
        ));
    }
    let empty = img.samples.iter().filter(|&&n| n == 0).count();
    if empty > 0 && empty < img.samples.len() {
        let (x, y) = at(img.samples.iter().position(|&n| n == 0).unwrap_or(0));
        return Err(format!(
            "{empty} of {} pixels have no samples (first ({x}, {y})): an interrupted or \
             partial render, whose unrendered pixels the metrics would count as zeros; \
             compare complete renders (resume it first)",
            img.samples.len()
        ));
    }
    let status = attrs
        .iter()
        .find(|(k, _)| k == output::attributes::STATUS)
        .map(|(_, v)| v.as_str());
    if empty == img.samples.len()
        && let Some(status) = status.filter(|s| *s != "complete")
    {
        return Err(format!(
            "no pixel has a sample (voltrace.status = {status}: a render stopped before its \
             first tile finished), so the metrics would count every pixel as a measured zero; \
             resume it first"
        ));
    }
    Ok(())
}

/// `voltrace compare`: prints the metrics of `test` against `reference` and
/// writes the error image if asked.
pub fn compare(test: &Path, reference: &Path, error_image: Option<&Path>) -> Result<()> {
    let mut notes = Vec::new();
    let (t, t_exact, t_stream, t_view) = read_for_metrics(test, "test", &mut notes)?;
    let (r, _, r_stream, r_view) = read_for_metrics(reference, "reference", &mut notes)?;
    // Crops of different windows show different parts of the scene
    // (hostile round 21 F01: two 16 x 16 windows of one render compared
    // without a word).
    match (&t_view, &r_view) {
        (Some(a), Some(b)) if !a.same(b) => {
            return Err(Error::File {
                file: test.to_path_buf(),
                message: format!(
                    "the test image is {} and the reference ({}) {}: they show different parts \
                     of the scene; compare crops of the same window, or merge the crops first",
                    a.describe(),
                    reference.display(),
                    b.describe()
                ),
            });
        }
        (Some(v), None) | (None, Some(v)) if !v.whole => notes.push(format!(
            "note: the {} image is {}; the other has no voltrace header to say which window it \
             shows",
            if t_view.is_some() {
                "test"
            } else {
                "reference"
            },
            v.describe()
        )),
        _ => {}
    }
    // Hostile round 16 F02: two renders of one seed over overlapping sample
    // indices share random numbers (the same estimator reads MSE 0).
    if let (Some(a), Some(b)) = (&t_stream, &r_stream)
        && a.overlaps(b)
    {
        notes.push(format!(
            "note: both images were rendered with seed {} over overlapping sample indices \
             ({}..{} and {}..{}): they share random numbers, so their difference understates \
             the error, and the bias^2 and z figures, which assume independent images, do not \
             apply; render one of them with another seed",
            a.seed, a.samples.start, a.samples.end, b.samples.start, b.samples.end
        ));
    }
    let m = metrics::metrics(&t, &r, COMPARE_EPSILON, t_exact).map_err(|message| Error::File {
        file: test.to_path_buf(),
        message: format!("{message} ({})", reference.display()),
    })?;
    crate::out!("{}", format_metrics(&m, &t, &r, COMPARE_EPSILON, t_exact))?;
    // The scan is judged by the samples behind the variance layers it uses
    // (a ray-marched test image has 4 "samples" and no layer; round 9).
    let spp = [&t, &r]
        .into_iter()
        .filter(|i| has_variance(i))
        .map(mean_spp)
        .fold(f64::INFINITY, f64::min);
    crate::out!("{}", format_pixel_scan(&pixel_z_scan(&t, &r), spp))?;
    for n in &notes {
        crate::out!("{n}")?;
    }
    for (what, img) in [("test", &t), ("reference", &r)] {
        let dropped: u64 = img.nonfinite.iter().map(|&n| n as u64).sum();
        if dropped > 0 {
            crate::out!(
                "note: the {what} image dropped {dropped} non-finite samples (its `nonfinite` layer)"
            )?;
        }
    }
    if let Some(p) = error_image {
        write_error_image(p, &t, &r, COMPARE_EPSILON)?;
        crate::out!("wrote {}", p.display())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn images_that_cannot_be_measured_are_named() {
        let status = |v: &str| vec![(output::attributes::STATUS.to_string(), v.to_string())];
        let mut im = Image::new(4, 4);
        // No counts and no status: another renderer's file.
        assert_eq!(check_measurable(&im, &[]), Ok(()));
        // Every count 0 in an unfinished render (round 15 F02).
        let e = check_measurable(&im, &status("interrupted")).unwrap_err();
        assert!(
            e.contains("no pixel has a sample") && e.contains("interrupted"),
            "{e}"
        );
        im.samples.fill(8);
        assert_eq!(check_measurable(&im, &status("complete")), Ok(()));
        im.samples[5] = 0;
        let e = check_measurable(&im, &[]).unwrap_err();
        assert!(
            e.contains("1 of 16 pixels have no samples (first (1, 1))"),
            "{e}"
        );
        im.samples[5] = 8;
        // An infinite variance (round 15 F08: bias^2 = NaN).
        im.variance[6] = [0.0, f32::INFINITY, 0.0];
        let e = check_measurable(&im, &[]).unwrap_err();
        assert!(
            e.contains("variance of pixel (2, 1)") && e.contains("inf"),
            "{e}"
        );
        // A negative variance (an input's variance layer that is not one).
        im.variance[6] = [0.0, 0.0, -1e-6];
        let e = check_measurable(&im, &[]).unwrap_err();
        assert!(
            e.contains("variance of pixel (2, 1)") && e.contains("never negative"),
            "{e}"
        );
        im.variance[6] = [-0.0, 0.0, 0.0];
        assert_eq!(check_measurable(&im, &[]), Ok(()));
        im.variance[6] = [0.0; 3];
        im.mean[7] = [f32::NAN, 0.0, 0.0];
        let e = check_measurable(&im, &[]).unwrap_err();
        assert!(e.contains("pixel (3, 1)") && e.contains("NaN"), "{e}");
    }

    use super::*;

    #[test]
    fn a_ray_marched_images_spread_is_not_noise() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/study-unit-tests");
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = Image::new(2, 2);
        img.variance[1] = [0.5, 0.5, 0.5];
        for (integrator, kept) in [("raymarch", false), ("volpath", true)] {
            let meta = RenderMetadata {
                extra: vec![("integrator".into(), integrator.into())],
                ..RenderMetadata::default()
            };
            let p = dir.join(format!("cmp-{integrator}.exr"));
            output::write_exr(&p, &img, &meta).unwrap();
            let mut notes = Vec::new();
            let (read, _, _, _) = read_for_metrics(&p, "reference", &mut notes).unwrap();
            assert_eq!(read.variance[1][0] > 0.0, kept, "{integrator}");
            assert_eq!(notes.is_empty(), kept, "{notes:?}");
        }
    }

    /// The scan finds a difference confined to a few pixels of a large image,
    /// which the whole-image bias^2 estimate averages away, and passes two
    /// images that differ by their noise.
    #[test]
    fn the_pixel_scan_finds_a_local_difference() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let (w, h) = (128, 128);
        let mut test = Image::new(w, h);
        let mut reference = Image::new(w, h);
        let sd = 0.01f32;
        for i in 0..test.len() {
            test.samples[i] = 64;
            reference.samples[i] = 64;
            for c in 0..3 {
                // Box-Muller normals of standard deviation sd around 0.5.
                let mut normal = || {
                    let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
                    ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32
                };
                test.mean[i][c] = 0.5 + sd * normal();
                reference.mean[i][c] = 0.5 + sd * normal();
                test.variance[i][c] = sd * sd;
                reference.variance[i][c] = sd * sd;
            }
        }
        let clean = pixel_z_scan(&test, &reference);
        assert_eq!(clean.tested, (w * h * 3) as usize);
        assert_eq!(clean.beyond, 0, "{clean:?}");
        // Ten pixels 6 combined standard deviations off.
        for k in 0..10 {
            test.mean[k * 97][1] += 6.0 * 2f32.sqrt() * sd;
        }
        let m = metrics::metrics(&test, &reference, COMPARE_EPSILON, false).unwrap();
        assert!(m.bias_z().abs() < 3.0, "the whole-image z {}", m.bias_z());
        let local = pixel_z_scan(&test, &reference);
        assert!(local.beyond >= 5, "{local:?}");
        let text = format_pixel_scan(&local, 64.0);
        assert!(text.contains("beyond it: look there"), "{text}");
    }

    #[test]
    fn compare_reads_writes_and_rejects() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/study-unit-tests");
        std::fs::create_dir_all(&dir).unwrap();
        let mut a = Image::new(4, 4);
        let b = Image::new(4, 4);
        a.mean[3] = [1.0, 0.0, 0.0];
        let meta = RenderMetadata::default();
        let (pa, pb) = (dir.join("cmp-a.exr"), dir.join("cmp-b.exr"));
        output::write_exr(&pa, &a, &meta).unwrap();
        output::write_exr(&pb, &b, &meta).unwrap();
        compare(&pa, &pb, Some(&dir.join("cmp-err.png"))).unwrap();
        compare(&pa, &pb, Some(&dir.join("cmp-err.exr"))).unwrap();
        let (d, _) = output::read_exr(&dir.join("cmp-err.exr")).unwrap();
        assert_eq!(d.mean[3], [1.0, 0.0, 0.0]);
        assert!(compare(&pa, &pb, Some(&dir.join("cmp-err.txt"))).is_err());
        let small = dir.join("cmp-small.exr");
        output::write_exr(&small, &Image::new(2, 2), &meta).unwrap();
        let e = compare(&pa, &small, None).unwrap_err().to_string();
        assert!(e.contains("4x4") && e.contains("2x2"), "{e}");
        let m = metrics::metrics(&a, &b, COMPARE_EPSILON, false).unwrap();
        // As a ray-marched (exact) test image: tested, with no layer.
        let text = format_metrics(&m, &a, &b, COMPARE_EPSILON, true);
        assert!(
            text.contains("MSE") && text.contains("neither image has a variance layer"),
            "{text}"
        );
        // As a Monte Carlo image without its layer, off the reference (round
        // 12): not tested.
        let mut off = a.clone();
        off.mean[0][0] += 0.5;
        let m_off = metrics::metrics(&off, &b, COMPARE_EPSILON, false).unwrap();
        let text = format_metrics(&m_off, &off, &b, COMPARE_EPSILON, false);
        assert!(
            text.contains("z not tested") && text.contains("cannot be told from bias"),
            "{text}"
        );
        // The label names the image whose layer is used (a ray-marched test
        // image has none; round 9's F10).
        let mut with_var = b.clone();
        with_var.variance.fill([1e-3; 3]);
        for (x, r, label) in [
            (&with_var, &b, "the reference has none"),
            (&b, &with_var, "the test image has none"),
            (&with_var, &with_var, "uses both variance layers"),
        ] {
            let text = format_metrics(
                &metrics::metrics(x, r, COMPARE_EPSILON, false).unwrap(),
                x,
                r,
                0.01,
                false,
            );
            assert!(text.contains(label), "{text}");
        }
        // A NaN pixel is named, not turned into NaN metrics.
        let mut bad = a.clone();
        bad.mean[5] = [f32::NAN, 0.0, 0.0];
        let pbad = dir.join("cmp-nan.exr");
        output::write_exr(&pbad, &bad, &meta).unwrap();
        let e = compare(&pbad, &pb, None).unwrap_err().to_string();
        assert!(
            e.contains("cmp-nan.exr") && e.contains("pixel (1, 1)"),
            "{e}"
        );
        // Pixels without samples in an image that has them (an interrupted
        // render) are refused, not compared as zeros.
        let mut partial = a.clone();
        partial.samples = vec![4; 16];
        partial.samples[6] = 0;
        let ppart = dir.join("cmp-partial.exr");
        output::write_exr(&ppart, &partial, &meta).unwrap();
        let e = compare(&ppart, &pb, None).unwrap_err().to_string();
        assert!(
            e.contains("cmp-partial.exr") && e.contains("1 of 16 pixels") && e.contains("(2, 1)"),
            "{e}"
        );
        partial.samples[6] = 4;
        output::write_exr(&ppart, &partial, &meta).unwrap();
        compare(&ppart, &pb, None).unwrap();
    }
}
