//! A 3D digital differential analyser (Amanatides and Woo 1987, "A Fast Voxel
//! Traversal Algorithm for Ray Tracing") over a uniform grid of cells.
//!
//! The walk is in *cell space*: cell `j` of an axis spans `[j, j + 1]`, and the
//! ray is `q(t) = q0 + t dq` where `t` is the caller's parameter (world distance,
//! even when `dq` is not unit length, so a scaling transform needs no rescale of
//! `t`; REFERENCE section 7 hard case 11). Direction components that are zero,
//! including negative zero, never step on that axis (hard case 12).
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use crate::math::Vec3;
use glam::DVec3;

/// One cell crossing: the ray is inside cell `cell` for `t` in `[t0, t1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DdaSegment {
    /// Entry parameter.
    pub t0: f32,
    /// Exit parameter.
    pub t1: f32,
    /// Cell coordinates (may be negative for offset grids).
    pub cell: [i32; 3],
}

/// Iterator over the cells a segment crosses, in order.
#[derive(Clone, Debug)]
pub struct Dda {
    t: f32,
    t_end: f32,
    cell: [i32; 3],
    step: [i32; 3],
    next_t: [f32; 3],
    delta_t: [f32; 3],
    lo: [i32; 3],
    hi: [i32; 3],
    done: bool,
}

impl Dda {
    /// Walk cells `lo..=hi` (per axis) along `q0 + t dq` for `t` in `[t0, t1]`.
    ///
    /// The caller clips `[t0, t1]` to the grid's extent first; the start cell is
    /// clamped into range so rounding at the entry face cannot lose the segment.
    /// An empty or NaN range yields nothing.
    pub fn new(q0: Vec3, dq: Vec3, t0: f32, t1: f32, lo: [i32; 3], hi: [i32; 3]) -> Self {
        let mut dda = Self {
            t: t0,
            t_end: t1,
            cell: [0; 3],
            step: [0; 3],
            next_t: [f32::INFINITY; 3],
            delta_t: [f32::INFINITY; 3],
            lo,
            hi,
            done: !(t0 < t1) || !t1.is_finite(),
        };
        if dda.done {
            return dda;
        }
        let p = q0 + dq * t0;
        for a in 0..3 {
            let c = (p[a].floor() as i32).clamp(lo[a], hi[a]);
            dda.cell[a] = c;
            let d = dq[a];
            if d > 0.0 {
                dda.step[a] = 1;
                dda.next_t[a] = t0 + ((c + 1) as f32 - p[a]) / d;
                dda.delta_t[a] = 1.0 / d;
            } else if d < 0.0 {
                dda.step[a] = -1;
                dda.next_t[a] = t0 + (c as f32 - p[a]) / d;
                dda.delta_t[a] = -1.0 / d;
            }
            // d == 0 (either sign): never crosses a plane of this axis.
        }
        dda
    }
}

impl Iterator for Dda {
    type Item = DdaSegment;

    #[inline]
    fn next(&mut self) -> Option<DdaSegment> {
        if self.done {
            return None;
        }
        let a = if self.next_t[0] < self.next_t[1] {
            if self.next_t[0] < self.next_t[2] {
                0
            } else {
                2
            }
        } else if self.next_t[1] < self.next_t[2] {
            1
        } else {
            2
        };
        let next_cell = self.cell[a] + self.step[a];
        let leaves = next_cell < self.lo[a] || next_cell > self.hi[a];
        // The last in-range cell extends to t_end: rounding of the plane
        // crossings must not drop a sliver at the exit.
        let last = self.next_t[a] >= self.t_end || leaves;
        let t_exit = if last {
            self.t_end
        } else {
            self.next_t[a].max(self.t)
        };
        let seg = DdaSegment {
            t0: self.t,
            t1: t_exit,
            cell: self.cell,
        };
        if last {
            self.done = true;
        } else {
            self.t = t_exit;
            self.cell[a] = next_cell;
            self.next_t[a] += self.delta_t[a];
        }
        Some(seg)
    }
}

/// Clip `[t0, t1]` of the ray `o + t d` to the unit cube `[0, 1]^3` (slab test).
///
/// Zero direction components of either sign are handled without `0 * inf`; the
/// result is `None` when the clipped range is empty, and for NaN or infinite
/// `o` or `d`, or a NaN `t0` or `t1`. `t1` may be infinite. The slabs are
/// intersected in `f64` ([`clip_unit_cube_f64`]) and the ends rounded to the
/// nearest `f32` (so they stay within `[t0, t1]`).
#[inline]
pub fn clip_unit_cube(o: Vec3, d: Vec3, t0: f32, t1: f32) -> Option<(f32, f32)> {
    let (a, b) = clip_unit_cube_f64(o.as_dvec3(), d.as_dvec3(), t0 as f64, t1 as f64)?;
    let (a, b) = (a as f32, b as f32);
    if a < b { Some((a, b)) } else { None }
}

/// [`clip_unit_cube`] in `f64`: the entry and exit of `o + t d` through the
/// unit cube's slabs, intersected with `[t0, t1]`.
///
/// Each slab end `(face - o_a) (1 / d_a)` is a subtraction, a reciprocal and
/// a product, so its error is a few units of `2^-53` of `(|o_a| + 1) / |d_a|`
/// (the conditioning of a grazing slab: small `|d_a|` amplifies the error of
/// `o_a`, which is why the medium transform and this clip run in `f64`).
#[inline]
pub fn clip_unit_cube_f64(o: DVec3, d: DVec3, t0: f64, t1: f64) -> Option<(f64, f64)> {
    if !(o.is_finite() && d.is_finite()) {
        return None;
    }
    let mut near = t0;
    let mut far = t1;
    for a in 0..3 {
        if d[a] == 0.0 {
            if !(0.0..=1.0).contains(&o[a]) {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[a];
        narrow_to_slab(&mut near, &mut far, (0.0 - o[a]) * inv, (1.0 - o[a]) * inv);
    }
    // Also `None` for a NaN t0 or t1.
    if near < far { Some((near, far)) } else { None }
}

/// Intersects `[near, far]` with a slab the ray is inside for `t` between
/// `ta` and `tb` (either order). A NaN end leaves the range unchanged.
#[inline]
pub(crate) fn narrow_to_slab(near: &mut f64, far: &mut f64, ta: f64, tb: f64) {
    let (ta, tb) = if ta > tb { (tb, ta) } else { (ta, tb) };
    if ta > *near {
        *near = ta;
    }
    if tb < *far {
        *far = tb;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_covers_segment_contiguously() {
        let q0 = Vec3::new(0.3, 0.7, 2.5);
        let dq = Vec3::new(1.3, 0.4, 0.0);
        let cells: Vec<_> = Dda::new(q0, dq, 0.0, 2.0, [0; 3], [3; 3]).collect();
        assert_eq!(cells.first().unwrap().t0, 0.0);
        assert_eq!(cells.last().unwrap().t1, 2.0);
        for w in cells.windows(2) {
            assert_eq!(w[0].t1, w[1].t0);
        }
        for s in &cells {
            let m = q0 + dq * (0.5 * (s.t0 + s.t1));
            for a in 0..3 {
                assert_eq!(m[a].floor() as i32, s.cell[a], "{s:?}");
            }
        }
    }

    #[test]
    fn negative_zero_direction_does_not_step() {
        let q0 = Vec3::new(1.5, 1.5, 0.0);
        let dq = Vec3::new(-0.0, -0.0, 1.0);
        let cells: Vec<_> = Dda::new(q0, dq, 0.0, 4.0, [0; 3], [3; 3]).collect();
        assert_eq!(cells.len(), 4);
        assert!(cells.iter().all(|c| c.cell[0] == 1 && c.cell[1] == 1));
    }

    #[test]
    fn clip_handles_zero_components_and_infinity() {
        let r = clip_unit_cube(
            Vec3::new(0.5, 0.5, -1.0),
            Vec3::new(-0.0, 0.0, 1.0),
            0.0,
            f32::INFINITY,
        );
        assert_eq!(r, Some((1.0, 2.0)));
        assert!(
            clip_unit_cube(
                Vec3::new(1.5, 0.5, -1.0),
                Vec3::new(0.0, 0.0, 1.0),
                0.0,
                9.0
            )
            .is_none()
        );
        assert!(clip_unit_cube(Vec3::new(0.5, 0.5, 0.5), Vec3::X, 0.0, 0.0).is_none());
    }

    #[test]
    fn clip_rejects_nan_and_infinite_input() {
        let o = Vec3::new(-1.0, 0.5, 0.5);
        for (o, d, t0, t1) in [
            (o, Vec3::new(f32::NAN, 0.0, 0.0), 0.0, 9.0),
            (o, Vec3::new(1.0, f32::NAN, 0.0), 0.0, 9.0),
            (Vec3::new(f32::NAN, 0.5, 0.5), Vec3::X, 0.0, 9.0),
            (Vec3::new(f32::INFINITY, 0.5, 0.5), -Vec3::X, 0.0, 9.0),
            (o, Vec3::new(f32::INFINITY, 0.0, 0.0), 0.0, 9.0),
            (o, Vec3::X, f32::NAN, 9.0),
            (o, Vec3::X, 0.0, f32::NAN),
        ] {
            assert_eq!(clip_unit_cube(o, d, t0, t1), None, "{o} {d} {t0} {t1}");
        }
    }
}
