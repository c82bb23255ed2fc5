//! Majorant grids: a coarse grid over a heterogeneous medium's unit cube whose
//! cells bound the density, walked with a 3D DDA so that the cost of tracking
//! follows the local density (pbrt-v4 uses 16^3 cells; REFERENCE section 4).
//!
//! Each cell stores, in density units (multiply by the medium's per-density
//! coefficients to get 1/scene-units):
//! - `max`: an upper bound of the density over the cell's interpolation
//!   footprint (grids: the max of every sample that can influence a point of
//!   the cell, one voxel beyond it; procedural fields: analytic bounds, see
//!   [`crate::medium::density::DensityField::bounds`]), times `1 + 1e-6` for rounding;
//! - `min`: a lower bound likewise;
//! - `mean`: the average of the density at a regular set of points in the cell
//!   (a control for residual ratio tracking; any value is unbiased there).
//!
//! A single global majorant ([`MajorantKind::Global`]) is the same structure
//! with one cell.

use super::dda::Dda;
use super::density::Density;
use crate::math::Vec3;

/// How a heterogeneous medium's majorant is built (stored in the medium at load time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MajorantKind {
    /// A grid of `resolution`^3 cells (default 16).
    Grid {
        /// Cells per axis, >= 1.
        resolution: u32,
    },
    /// One majorant for the whole medium (Mitsuba 3's choice), for comparison.
    Global,
}

impl Default for MajorantKind {
    fn default() -> Self {
        MajorantKind::Grid { resolution: 16 }
    }
}

impl MajorantKind {
    /// Cells per axis.
    pub fn resolution(&self) -> u32 {
        match self {
            MajorantKind::Grid { resolution } => (*resolution).max(1),
            MajorantKind::Global => 1,
        }
    }

    /// Name: "grid" or "global".
    pub fn name(&self) -> &'static str {
        match self {
            MajorantKind::Grid { .. } => "grid",
            MajorantKind::Global => "global",
        }
    }
}

/// One cell of a majorant walk: the ray is in cell `index` for `t` in `[t0, t1]`.
#[derive(Clone, Copy, Debug)]
pub struct MajorantSegment {
    /// Entry parameter (world distance).
    pub t0: f32,
    /// Exit parameter.
    pub t1: f32,
    /// Linear cell index into [`MajorantGrid::max`] etc.
    pub index: usize,
}

/// Per-cell density bounds over the unit cube.
#[derive(Clone)]
pub struct MajorantGrid {
    res: u32,
    /// Upper bound of the density per cell.
    pub max: Vec<f32>,
    /// Lower bound of the density per cell.
    pub min: Vec<f32>,
    /// Sampled mean density per cell.
    pub mean: Vec<f32>,
}

/// The resolution and digests of the bounds (see [`crate::digest`]).
impl std::fmt::Debug for MajorantGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::digest::F32Summary;
        f.debug_struct("MajorantGrid")
            .field("res", &self.res)
            .field("max", &F32Summary(&self.max))
            .field("min", &F32Summary(&self.min))
            .field("mean", &F32Summary(&self.mean))
            .finish()
    }
}

impl MajorantGrid {
    /// Build the grid of `kind` over `density`.
    pub fn build(density: &Density, kind: MajorantKind) -> Self {
        let res = kind.resolution();
        let n = (res * res * res) as usize;
        let mut max = Vec::with_capacity(n);
        let mut min = Vec::with_capacity(n);
        let mut mean = Vec::with_capacity(n);
        let per_axis = (64 / res).clamp(3, 8);
        let inv = 1.0 / res as f32;
        for k in 0..res {
            for j in 0..res {
                for i in 0..res {
                    let lo = Vec3::new(i as f32, j as f32, k as f32) * inv;
                    let hi = Vec3::new((i + 1) as f32, (j + 1) as f32, (k + 1) as f32) * inv;
                    let (mn, mx) = density.bounds(lo, hi);
                    let mut sum = 0.0f64;
                    for c in 0..per_axis * per_axis * per_axis {
                        let f = Vec3::new(
                            (c % per_axis) as f32 + 0.5,
                            ((c / per_axis) % per_axis) as f32 + 0.5,
                            (c / (per_axis * per_axis)) as f32 + 0.5,
                        ) / per_axis as f32;
                        sum += density.density(lo + (hi - lo) * f) as f64;
                    }
                    let avg = (sum / (per_axis * per_axis * per_axis) as f64) as f32;
                    max.push(mx * (1.0 + 1e-6));
                    min.push(mn.max(0.0) * (1.0 - 1e-6));
                    mean.push(avg.clamp(mn.max(0.0), mx));
                }
            }
        }
        Self {
            res,
            max,
            min,
            mean,
        }
    }

    /// Cells per axis.
    pub fn resolution(&self) -> u32 {
        self.res
    }

    /// Largest cell bound.
    pub fn global_max(&self) -> f32 {
        self.max.iter().copied().fold(0.0, f32::max)
    }

    /// Linear index of the cell containing the local point `p` (clamped into the grid).
    pub fn index_of(&self, p: Vec3) -> usize {
        let n = self.res as f32;
        let c = |x: f32| ((x * n).floor() as i64).clamp(0, self.res as i64 - 1) as usize;
        let r = self.res as usize;
        (c(p.z) * r + c(p.y)) * r + c(p.x)
    }

    /// Walk the cells crossed by the local ray `o + t d` for `t` in `[ta, tb]`
    /// (already clipped to the unit cube; `t` is the caller's world distance).
    #[inline]
    pub fn walk(
        &self,
        o: Vec3,
        d: Vec3,
        ta: f32,
        tb: f32,
    ) -> impl Iterator<Item = MajorantSegment> + use<> {
        let n = self.res as f32;
        let hi = self.res as i32 - 1;
        let r = self.res as usize;
        Dda::new(o * n, d * n, ta, tb, [0; 3], [hi; 3]).map(move |s| MajorantSegment {
            t0: s.t0,
            t1: s.t1,
            index: (s.cell[2] as usize * r + s.cell[1] as usize) * r + s.cell[0] as usize,
        })
    }

    /// Integral of `per_cell` along the walk: e.g. the majorant or the mean
    /// optical depth of a segment, in density x distance. No density lookups.
    pub fn integrate(&self, per_cell: &[f32], o: Vec3, d: Vec3, ta: f32, tb: f32) -> f64 {
        self.walk(o, d, ta, tb)
            .map(|s| per_cell[s.index] as f64 * (s.t1 - s.t0) as f64)
            .sum()
    }
}
