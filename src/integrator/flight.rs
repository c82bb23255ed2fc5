//! One segment of a path in a medium: the closest surface hit and the free
//! flight, found together so that a homogeneous medium's collision distance
//! can limit the ray query.
//!
//! The closed-form free flight of a homogeneous medium
//! ([`closed_form::free_flight_u`]) draws its tentative distance
//! `t = -ln(1 - u) / sigma_t,hero` from one uniform number whatever the end
//! of the segment; the end only decides between a collision at `t` (if `t`
//! lies before the surface) and an escape to the surface. So `t` can be
//! drawn first and the closest-hit query limited to `t_max = t` (just past
//! it): boxes and triangles beyond the collision are culled, and a
//! surface before it is still found. The outcome is the same as querying the
//! whole ray first, bit for bit: same uniform number, same distance, same
//! weights, same hit. Mitsuba 3 does the same for homogeneous media (its
//! volumetric path tracer samples the distance, then intersects up to it).
//! Heterogeneous media query the whole ray first (their trackers need the
//! segment's end).

use crate::estimator::{
    self, FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, closed_form,
};
use crate::geometry::SurfaceHit;
use crate::math::Ray;
use crate::medium::Medium;
use crate::sampling::Sampler;
use crate::scene::Scene;

/// The closest surface hit along `ray` (`0 < t`) and the free flight through
/// `medium` up to it, as [`estimator::sample_free_flight`] on
/// `[0, t_hit]` after a full closest-hit query would give, but with the query
/// limited to the collision distance in homogeneous media. When the flight
/// collides, the returned hit is `None` (nothing lies before the collision;
/// a surface beyond it is not searched for).
#[allow(clippy::too_many_arguments)]
pub fn hit_and_free_flight(
    scene: &Scene,
    est: FreeFlightEstimator,
    medium: &Medium,
    ray: &Ray,
    channels: PathChannels,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (Option<SurfaceHit>, FreeFlight) {
    let Medium::Homogeneous(h) = medium else {
        let hit = scene.geometry.intersect(ray, 0.0, f32::INFINITY);
        let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
        let flight =
            estimator::sample_free_flight(est, medium, ray, 0.0, t_hit, channels, sampler, stats);
        return (hit, flight);
    };
    stats.free_flights += 1;
    let u = sampler.next_f32();
    let unbounded = closed_form::free_flight_u(h, 0.0, f32::INFINITY, channels.hero, u);
    let t_limit = match unbounded {
        // One f32 past the collision, so that a surface at exactly `t` is
        // reported (a flight to `t_max` = `t` escapes: `t < t_max` fails).
        FreeFlight::Collision { t, .. } if t.is_finite() => {
            f32::from_bits(t.max(0.0).to_bits() + 1)
        }
        _ => f32::INFINITY,
    };
    let hit = scene.geometry.intersect(ray, 0.0, t_limit);
    match (&hit, unbounded) {
        // No surface up to the collision: the flight does not depend on
        // where the segment would have ended beyond it.
        (None, FreeFlight::Collision { .. }) => (hit, unbounded),
        _ => {
            let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
            (
                hit,
                closed_form::free_flight_u(h, 0.0, t_hit, channels.hero, u),
            )
        }
    }
}
