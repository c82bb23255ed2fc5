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
//!
//! A ray that left a surface has its medium segment measured from the
//! surface point ([`MediumSegment`]), to an end that depends on the plane the
//! traced ray ends on: the query is limited to the collision distance plus
//! the largest correction ([`MediumSegment::slack`]), and the segment's
//! length is then computed from the hit found. Every surface whose segment
//! ends before the collision is found, so the outcome is the full query's.

use super::segment::MediumSegment;
use crate::estimator::{
    self, FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, closed_form,
};
use crate::geometry::{SurfaceHit, SurfaceStart};
use crate::math::Ray;
use crate::medium::Medium;
use crate::sampling::Sampler;
use crate::scene::Scene;

/// The closest surface hit along `ray` (`0 < t`) and the free flight through
/// `medium` up to it, as [`estimator::sample_free_flight`] on the medium
/// segment to the hit ([`MediumSegment::new`] of `ray`, `surface` and the
/// hit, on whose ray the collision's `t` is) after a full closest-hit query
/// would give, but with the query limited to the collision distance in
/// homogeneous media. When the flight collides, the returned hit is `None`
/// (nothing lies before the collision; a surface beyond it is not searched
/// for).
#[allow(clippy::too_many_arguments)]
pub fn hit_and_free_flight(
    scene: &Scene,
    est: FreeFlightEstimator,
    medium: &Medium,
    ray: &Ray,
    surface: Option<SurfaceStart>,
    channels: PathChannels,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (Option<SurfaceHit>, FreeFlight) {
    let segment = |hit: &Option<SurfaceHit>| {
        MediumSegment::new(
            ray,
            surface,
            hit.as_ref().map_or(f32::INFINITY, |h| h.t),
            || hit.as_ref().map(|h| h.ng),
        )
    };
    let Medium::Homogeneous(h) = medium else {
        let hit = scene.geometry.intersect(ray, 0.0, f32::INFINITY);
        let seg = segment(&hit);
        let flight = estimator::sample_free_flight(
            est, medium, &seg.ray, 0.0, seg.t_end, channels, sampler, stats,
        );
        return (hit, flight);
    };
    stats.free_flights += 1;
    let u = sampler.next_f32();
    let unbounded = closed_form::free_flight_u(h, 0.0, f32::INFINITY, channels.hero, u);
    let t_limit = match unbounded {
        // One f32 past the collision (plus the largest amount by which the
        // segment can outrun the traced ray), so that a surface at exactly
        // `t` is reported (a flight to `t_max` = `t` escapes: `t < t_max`
        // fails), and past the room the collision point's rounding needs,
        // so that a face it could round onto is found too (the returned
        // hit, beyond the collision, lets the caller keep the point before
        // it: `Geometry::kept_before`).
        FreeFlight::Collision { t, .. } if t.is_finite() => {
            let t = t.max(0.0)
                + MediumSegment::slack(ray, surface)
                + MediumSegment::rounding_room(ray, t);
            f32::from_bits(t.to_bits() + 1)
        }
        _ => f32::INFINITY,
    };
    let hit = scene.geometry.intersect(ray, 0.0, t_limit);
    match (&hit, unbounded) {
        // No surface up to the collision: the flight does not depend on
        // where the segment would have ended beyond it.
        (None, FreeFlight::Collision { .. }) => (hit, unbounded),
        _ => {
            let t_end = segment(&hit).t_end;
            (
                hit,
                closed_form::free_flight_u(h, 0.0, t_end, channels.hero, u),
            )
        }
    }
}
