//! A scalar voxel grid over the unit cube with trilinear interpolation.
//!
//! Sample `(i, j, k)` sits at the cell centre `((i + 0.5)/nx, (j + 0.5)/ny,
//! (k + 0.5)/nz)` of the unit cube; between centres the density is trilinear,
//! and in the half cells along the faces it is clamped to the outermost sample
//! ("clamp" addressing, as Mitsuba 3 grid volumes do by default). Data are
//! stored with x varying fastest: `data[(k * ny + j) * nx + i]`.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::dda::Dda;
use super::density::DensityField;
use crate::math::Vec3;

/// A density grid (one channel, `f32`, values >= 0).
#[derive(Clone)]
pub struct VoxelGrid {
    res: [u32; 3],
    data: Vec<f32>,
    max_value: f32,
}

/// The resolution, the maximum and a digest of the values (not the values:
/// see [`crate::digest`]).
impl std::fmt::Debug for VoxelGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VoxelGrid")
            .field("res", &self.res)
            .field("data", &crate::digest::F32Summary(&self.data))
            .field("max_value", &self.max_value)
            .finish()
    }
}

impl VoxelGrid {
    /// A grid of resolution `res` from `data` (x fastest). Returns an error string
    /// if the sizes disagree or a value is negative or not finite.
    pub fn new(res: [u32; 3], data: Vec<f32>) -> Result<Self, String> {
        if res.contains(&0) {
            return Err(format!("resolution {res:?} has a zero axis"));
        }
        let n = res.iter().map(|&r| r as usize).product::<usize>();
        if data.len() != n {
            return Err(format!(
                "{} values for resolution {res:?} (expected {n})",
                data.len()
            ));
        }
        if let Some((i, v)) = data
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
        {
            return Err(format!(
                "value {v} at index {i} is not a finite number >= 0"
            ));
        }
        let max_value = data.iter().copied().fold(0.0f32, f32::max);
        Ok(Self {
            res,
            data,
            max_value,
        })
    }

    /// Resolution (x, y, z).
    pub fn resolution(&self) -> [u32; 3] {
        self.res
    }

    /// The samples, x fastest.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Largest sample.
    pub fn max_value(&self) -> f32 {
        self.max_value
    }

    #[inline]
    fn at(&self, i: usize, j: usize, k: usize) -> f32 {
        let (nx, ny) = (self.res[0] as usize, self.res[1] as usize);
        self.data[(k * ny + j) * nx + i]
    }

    /// Range of sample indices (inclusive) whose value can influence the
    /// interpolant on `[lo, hi]` (unit-cube coordinates) along axis `a`.
    fn footprint(&self, a: usize, lo: f32, hi: f32) -> (usize, usize) {
        let n = self.res[a] as f32;
        let last = self.res[a] as i64 - 1;
        let i0 = ((lo * n - 0.5).floor() as i64).clamp(0, last) as usize;
        let i1 = ((hi * n - 0.5).floor() as i64 + 1).clamp(0, last) as usize;
        (i0, i1)
    }
}

impl VoxelGrid {
    /// The interpolation cells (between the planes through sample centres,
    /// plus the clamped half cells at the faces: cells `-1 ..= n - 1` of
    /// each axis) that the local ray `o + t d` crosses for `t` in `[ta, tb]`
    /// (inside the cube), in order: inside one the density along the ray is
    /// a cubic polynomial in `t`, across their planes its derivative jumps.
    fn interpolation_cells(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> Dda {
        let n = Vec3::new(self.res[0] as f32, self.res[1] as f32, self.res[2] as f32);
        // Interpolation-cell space: planes at sample centres, cells -1 ..= n - 1.
        let q0 = o * n - Vec3::splat(0.5);
        let dq = d * n;
        let hi = [
            self.res[0] as i32 - 1,
            self.res[1] as i32 - 1,
            self.res[2] as i32 - 1,
        ];
        Dda::new(q0, dq, ta, tb, [-1; 3], hi)
    }

    /// Where the local ray `o + t d` crosses a plane through sample centres
    /// for `t` strictly inside `[ta, tb]`, in increasing order, pushed onto
    /// `out`: the kinks of the trilinear density along the ray (the walk of
    /// [`DensityField::optical_depth`], whose cells these planes bound). At
    /// most [`VoxelGrid::max_kinks`] of them.
    pub fn kinks(&self, o: Vec3, d: Vec3, ta: f32, tb: f32, out: &mut Vec<f64>) {
        if !(ta < tb) {
            return;
        }
        for seg in self.interpolation_cells(o, d, ta, tb) {
            if seg.t1 > ta && seg.t1 < tb {
                out.push(seg.t1 as f64);
            }
        }
    }

    /// The most kinks one line can cross: one per plane through sample
    /// centres, `nx + ny + nz`.
    pub fn max_kinks(&self) -> u64 {
        self.res.iter().map(|&r| r as u64).sum()
    }
}

#[inline]
fn axis(x: f32, n: u32) -> (usize, usize, f32) {
    let last = (n - 1) as f32;
    let c = (x * n as f32 - 0.5).clamp(0.0, last);
    let f = c.floor();
    let i0 = f as usize;
    let i1 = (i0 + 1).min(n as usize - 1);
    (i0, i1, c - f)
}

impl DensityField for VoxelGrid {
    #[inline]
    fn density(&self, p: Vec3) -> f32 {
        let (x0, x1, fx) = axis(p.x, self.res[0]);
        let (y0, y1, fy) = axis(p.y, self.res[1]);
        let (z0, z1, fz) = axis(p.z, self.res[2]);
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let c00 = lerp(self.at(x0, y0, z0), self.at(x1, y0, z0), fx);
        let c10 = lerp(self.at(x0, y1, z0), self.at(x1, y1, z0), fx);
        let c01 = lerp(self.at(x0, y0, z1), self.at(x1, y0, z1), fx);
        let c11 = lerp(self.at(x0, y1, z1), self.at(x1, y1, z1), fx);
        let c0 = lerp(c00, c10, fy);
        let c1 = lerp(c01, c11, fy);
        lerp(c0, c1, fz).max(0.0)
    }

    /// Exact (to rounding): a walk over the interpolation cells (between sample
    /// centres, plus the clamped half cells at the faces), where the density
    /// along a line is a cubic polynomial in `t`, integrated with Simpson's rule
    /// (REFERENCE section 5). Three lookups per interpolation cell crossed.
    fn optical_depth(&self, o: Vec3, d: Vec3, ta: f32, tb: f32) -> (f64, u64) {
        if !(ta < tb) {
            return (0.0, 0);
        }
        let mut tau = 0.0f64;
        let mut lookups = 0u64;
        for seg in self.interpolation_cells(o, d, ta, tb) {
            let h = (seg.t1 - seg.t0) as f64;
            if h <= 0.0 {
                continue;
            }
            let tm = 0.5 * (seg.t0 + seg.t1);
            let fa = self.density(o + d * seg.t0) as f64;
            let fm = self.density(o + d * tm) as f64;
            let fb = self.density(o + d * seg.t1) as f64;
            tau += h / 6.0 * (fa + 4.0 * fm + fb);
            lookups += 3;
        }
        (tau, lookups)
    }

    /// Min and max of the samples in the interpolation footprint of the box: the
    /// trilinear interpolant is a convex combination of them, so the bound holds
    /// everywhere in the box (the footprint reaches one sample beyond the box).
    fn bounds(&self, lo: Vec3, hi: Vec3) -> (f32, f32) {
        let (i0, i1) = self.footprint(0, lo.x, hi.x);
        let (j0, j1) = self.footprint(1, lo.y, hi.y);
        let (k0, k1) = self.footprint(2, lo.z, hi.z);
        let mut mn = f32::INFINITY;
        let mut mx = 0.0f32;
        for k in k0..=k1 {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let v = self.at(i, j, k);
                    mn = mn.min(v);
                    mx = mx.max(v);
                }
            }
        }
        (mn, mx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `Debug` form (which the render identity hashes) sees a one-ulp
    /// change of one voxel, without printing the values.
    #[test]
    fn debug_form_digests_every_value() {
        let data: Vec<f32> = (0..4 * 5 * 6).map(|i| i as f32 * 0.5).collect();
        let a = VoxelGrid::new([4, 5, 6], data.clone()).unwrap();
        let mut changed = data;
        changed[77] = f32::from_bits(changed[77].to_bits() + 1);
        let b = VoxelGrid::new([4, 5, 6], changed).unwrap();
        let (da, db) = (format!("{a:?}"), format!("{b:?}"));
        assert_ne!(da, db);
        assert!(
            da.contains("120 f32, blake3 ") && !da.contains("38.5"),
            "{da}"
        );
    }

    fn test_grid() -> VoxelGrid {
        let res = [3u32, 2, 4];
        let data = (0..24).map(|i| ((i * 7919) % 13) as f32 * 0.25).collect();
        VoxelGrid::new(res, data).unwrap()
    }

    #[test]
    fn interpolates_samples_at_centres() {
        let g = test_grid();
        for k in 0..4 {
            for j in 0..2 {
                for i in 0..3 {
                    let p = Vec3::new(
                        (i as f32 + 0.5) / 3.0,
                        (j as f32 + 0.5) / 2.0,
                        (k as f32 + 0.5) / 4.0,
                    );
                    assert!((g.density(p) - g.at(i, j, k)).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn simpson_walk_matches_fine_midpoint_rule() {
        let g = test_grid();
        let o = Vec3::new(-0.2, 0.1, 0.05);
        let d = Vec3::new(1.0, 0.7, 0.9).normalize();
        let (ta, tb) = crate::medium::dda::clip_unit_cube(o, d, 0.0, 10.0).unwrap();
        let (tau, _) = g.optical_depth(o, d, ta, tb);
        let n = 200_000;
        let h = (tb - ta) as f64 / n as f64;
        let mut fine = 0.0f64;
        for i in 0..n {
            let t = ta as f64 + (i as f64 + 0.5) * h;
            fine += g.density(o + d * t as f32) as f64 * h;
        }
        assert!((tau - fine).abs() < 1e-5 * fine.max(1.0), "{tau} vs {fine}");
    }

    #[test]
    fn bounds_hold_on_random_points() {
        let g = test_grid();
        let mut s = crate::sampling::Sampler::from_seed(3);
        for _ in 0..2000 {
            let a = Vec3::new(s.next_f32(), s.next_f32(), s.next_f32());
            let b = Vec3::new(s.next_f32(), s.next_f32(), s.next_f32());
            let (lo, hi) = (a.min(b), a.max(b));
            let (mn, mx) = g.bounds(lo, hi);
            let p = lo + (hi - lo) * Vec3::new(s.next_f32(), s.next_f32(), s.next_f32());
            let v = g.density(p);
            assert!(
                v <= mx * (1.0 + 1e-6) && v >= mn * (1.0 - 1e-6),
                "{v} not in [{mn}, {mx}]"
            );
        }
    }

    /// The kinks along a line are its crossings of the planes through
    /// sample centres, in order, strictly inside the range.
    #[test]
    fn kinks_are_the_planes_through_sample_centres() {
        let g = VoxelGrid::new([1, 8, 1], vec![0.0, 0.0, 5.0, 0.0, 0.0, 20.0, 0.0, 0.0]).unwrap();
        let o = Vec3::new(0.5, 1.0, 0.5);
        let d = Vec3::new(0.0, -1.0, 0.0);
        let mut k = Vec::new();
        g.kinks(o, d, 0.0, 1.0, &mut k);
        assert_eq!(k.len(), 8, "{k:?}");
        for (j, t) in k.iter().enumerate() {
            // Plane y = (7 - j + 0.5) / 8 at t = 1 - y.
            let want = 1.0 - (7.0 - j as f64 + 0.5) / 8.0;
            assert!((t - want).abs() < 1e-6, "{k:?}");
        }
        assert!(k.len() as u64 <= g.max_kinks());
        k.clear();
        g.kinks(o, d, 0.1, 0.35, &mut k);
        assert_eq!(k.len(), 2, "{k:?}");
    }

    #[test]
    fn rejects_bad_data() {
        assert!(VoxelGrid::new([2, 2, 2], vec![0.0; 7]).is_err());
        assert!(VoxelGrid::new([1, 1, 1], vec![-1.0]).is_err());
        assert!(VoxelGrid::new([1, 1, 1], vec![f32::NAN]).is_err());
        assert!(VoxelGrid::new([0, 1, 1], vec![]).is_err());
    }
}
