//! Command-line flags that cannot act on the render they were given to.
//!
//! A flag overrides the scene file, so a flag is an explicit request: one
//! that the chosen integrator or estimator never reads (`--step` with
//! `volpath`, `--march-step` with ratio tracking, `--free-flight` with the
//! ray marcher) would otherwise be dropped without a word, and the user
//! would take the image for what they asked (hostile round 14c F4). Such a
//! flag is an error, as an unused parameter is in pbrt-v4 and an unqueried
//! property in Mitsuba 3. Where the flag applies to the integrator but the
//! scene has nothing for it to act on (`--transmittance delta` in a scene of
//! homogeneous media only, which always use the closed form), it is a
//! warning: the render is what the scene asks, the flag is simply moot.
//!
//! Keys of the scene file are not checked this way: a file may keep the
//! settings of several integrators, for switching with `--integrator`.

use super::build::Overrides;
use crate::error::KeyError;
use crate::estimator::TransmittanceEstimator;
use crate::integrator::{IntegratorKind, RenderSettings};
use crate::medium::Medium;

/// Errors for flags the render's integrator or estimator never reads;
/// otherwise the warnings (flag `key = value: problem`) for flags the
/// scene gives nothing to act on.
pub fn check(
    ov: &Overrides,
    s: &RenderSettings,
    media: &[Medium],
) -> Result<Vec<KeyError>, KeyError> {
    let integrator = s.integrator.name();
    let chosen = if ov.integrator.is_some() {
        format!("--integrator {integrator}")
    } else {
        format!("render.integrator = \"{integrator}\"")
    };
    let given = |name: &'static str, v: Option<String>| v.map(|v| (name, v));
    let marcher_flags = [
        given("--step", ov.raymarch_step.map(|v| v.to_string())),
        given("--rule", ov.raymarch_rule.clone()),
    ];
    let medium_flags = [
        given("--free-flight", ov.free_flight.clone()),
        given("--transmittance", ov.transmittance.clone()),
        given("--distance-sampling", ov.distance_sampling.clone()),
        given("--nee-mis", ov.nee_mis.clone()),
        given("--march-step", ov.march_step.map(|v| v.to_string())),
    ];
    if s.integrator != IntegratorKind::RayMarch
        && let Some((flag, v)) = marcher_flags.iter().flatten().next()
    {
        return Err(KeyError::new(
            *flag,
            v,
            format!(
                "sets the ray marcher (integrator raymarch), and this render uses {chosen}: \
                 add --integrator raymarch, or leave out {flag}"
            ),
        ));
    }
    let monte_carlo_media = match s.integrator {
        IntegratorKind::VolPath => None,
        IntegratorKind::Path => {
            Some("the path integrator ignores every medium: use --integrator volpath for media")
        }
        IntegratorKind::RayMarch => Some(
            "the ray marcher uses no Monte Carlo estimator (its transmittance toward lights is \
             raymarch.light_transmittance, its step --step)",
        ),
    };
    if let Some(why) = monte_carlo_media
        && let Some((flag, v)) = medium_flags.iter().flatten().next()
    {
        return Err(KeyError::new(
            *flag,
            v,
            format!("does not apply to {chosen}: {why}; leave out {flag}"),
        ));
    }
    if let Some(v) = ov.march_step
        && !matches!(s.transmittance, TransmittanceEstimator::RayMarching { .. })
    {
        let how = if ov.transmittance.is_some() {
            "--transmittance"
        } else {
            "render.transmittance"
        };
        return Err(KeyError::new(
            "--march-step",
            v,
            format!(
                "is the step of the ray-march transmittance estimator, and this render's \
                 transmittance is {} ({how}): add --transmittance ray-march, or leave out \
                 --march-step",
                s.transmittance.name()
            ),
        ));
    }
    if s.integrator == IntegratorKind::RayMarch
        && let Some(depth) = ov.max_depth
        && depth != Some(1)
    {
        let shown = depth.map_or("unlimited".to_string(), |d| d.to_string());
        return Err(KeyError::new(
            "--max-depth",
            shown,
            "the ray marcher computes single scattering only (max depth 1): use --integrator \
             volpath for other depths, or leave out --max-depth",
        ));
    }

    let mut warnings = Vec::new();
    if s.integrator == IntegratorKind::RayMarch
        && let Some(seed) = ov.seed
    {
        warnings.push(KeyError::new(
            "--seed",
            seed,
            "does not apply to the ray marcher, which uses no random numbers",
        ));
    }
    if s.integrator == IntegratorKind::VolPath {
        let heterogeneous = media.iter().any(|m| matches!(m, Medium::Heterogeneous(_)));
        for (flag, v) in medium_flags.iter().flatten() {
            let moot = match *flag {
                "--free-flight" | "--transmittance" | "--march-step" if !heterogeneous => Some(
                    "the scene has no heterogeneous medium, and homogeneous media always use \
                     the closed form",
                ),
                _ if media.is_empty() => Some("the scene has no medium"),
                _ => None,
            };
            if let Some(why) = moot {
                warnings.push(KeyError::new(*flag, v, format!("changes nothing: {why}")));
            }
        }
    }
    Ok(warnings)
}
