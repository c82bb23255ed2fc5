//! Chromatic media under path-level spectral MIS (issue 9, item 4): in the
//! chromatic slab of `chromatic_support` (sigma_t 10 / 1 / 0.1, albedo 0.9),
//! homogeneous and as a constant grid, with the "delta" and "spectral"
//! free-flight estimators,
//!
//! - each channel's image mean equals the grey render with that channel's
//!   sigmas within 4 standard errors (see `chromatic_support` for why the
//!   image mean of replicate pixels);
//! - the standard error at 4N paths is about half that at N, by the band
//!   derived in `chromatic_support::StderrRatio`.
//!
//! With per-segment channel weights (the code before this change) the thick
//! channel read 0.39 against 0.420 at 1M paths, its brightest 1% of pixels
//! carried 6-19% of the sum, and its standard error ratio came out at 0.14
//! (homogeneous) and 1.5 (grid): both tests fail there.

mod common;
#[path = "chromatic_support/mod.rs"]
mod support;

use std::sync::OnceLock;
use support::*;
use voltrace::scene::Overrides;

/// Samples per pixel of the N render (64 x 64 pixels: N = 131 072 paths).
const SPP_N: u32 = 32;

fn render(
    sigma: [f32; 3],
    heterogeneous: bool,
    ff: &str,
    spp: u32,
    seed: u64,
) -> Vec<ChannelEstimate> {
    let ov = Overrides {
        spp: Some(spp),
        seed: Some(seed),
        free_flight: Some(ff.into()),
        ..Default::default()
    };
    let (_, out) = common::render_str(&slab(sigma, heterogeneous, ""), &ov);
    (0..3).map(|c| estimate(&out.image, c)).collect()
}

/// The grey truth of channel `c`: the homogeneous slab with `sigma` on every
/// channel (a constant grid renders like it: tests/volume_estimators.rs).
fn grey(sigma: f32, seed: u64) -> ChannelEstimate {
    render([sigma; 3], false, "delta", 8 * SPP_N, seed)[0]
}

fn check(heterogeneous: bool, ff: &str, truths: &[ChannelEstimate]) -> Vec<String> {
    let n = render(SIGMA, heterogeneous, ff, SPP_N, 11);
    let n4 = render(SIGMA, heterogeneous, ff, 4 * SPP_N, 12);
    let mut bad = Vec::new();
    for c in 0..3 {
        let zc = z(&n4[c], &truths[c]);
        let r = stderr_ratio(&n[c], &n4[c]);
        let line = format!(
            "{} {ff} channel {c} (sigma_t {}): mean {:.5} +- {:.5}, grey {:.5} +- {:.5}, z {zc:.2}; \
             se(4N)/se(N) = {:.3} (band x{:.3}); top 1% of pixels {:.1}% of the sum",
            if heterogeneous { "grid" } else { "homogeneous" },
            SIGMA[c],
            n4[c].mean,
            n4[c].stderr,
            truths[c].mean,
            truths[c].stderr,
            r.ratio,
            r.band.exp(),
            100.0 * n4[c].top1_share,
        );
        eprintln!("{line}");
        if zc.abs() > Z_MAX || !r.passed {
            bad.push(line);
        }
    }
    bad
}

/// The three grey truths, rendered once for the whole test binary.
fn truths() -> &'static [ChannelEstimate] {
    static TRUTHS: OnceLock<Vec<ChannelEstimate>> = OnceLock::new();
    TRUTHS.get_or_init(|| (0..3).map(|c| grey(SIGMA[c], 100 + c as u64)).collect())
}

#[test]
fn homogeneous_chromatic_slab_matches_the_grey_renders_per_channel() {
    let t = truths();
    let mut bad = check(false, "delta", t);
    // Homogeneous media use the closed form whatever is named; the spectral
    // run checks that the name changes nothing there.
    bad.extend(check(false, "spectral", t));
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn constant_grid_chromatic_slab_matches_the_grey_renders_per_channel() {
    let t = truths();
    let mut bad = check(true, "delta", t);
    bad.extend(check(true, "spectral", t));
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The mean comparison sees a 10% error in the middle channel's extinction
/// (the thick channel's reading hardly depends on its extinction: at optical
/// thickness 10 the slab reflects like a semi-infinite one).
#[test]
fn the_mean_harness_rejects_a_wrong_extinction() {
    let test = render(SIGMA, false, "delta", 4 * SPP_N, 12);
    let wrong = grey(SIGMA[1] * 1.1, 101);
    let zc = z(&test[1], &wrong);
    eprintln!("middle channel against sigma_t x 1.1: z {zc:.2}");
    assert!(zc.abs() > Z_MAX, "a 10% extinction error passed: z = {zc}");
}
