//! Participating media: what a medium is (coefficients, phase function,
//! emission) and where it is (world placement, density fields, majorants).
//!
//! - [`Homogeneous`]: constant `sigma_a`, `sigma_s`.
//! - [`Heterogeneous`]: a [`Density`] field (voxel grid from a Mitsuba 3 `.vol`
//!   file, linear ramp, Gaussian blobs, value noise, constant) on a unit cube
//!   placed by a box or an affine transform, times per-density coefficients,
//!   with a [`MajorantGrid`] built at load time.
//!
//! Media are defined in world space; which medium a ray is in (mesh
//! interfaces, a camera inside fog) is the integrator's business. Sampling and
//! transmittance live in [`crate::estimator`]. Units: every sigma is in
//! 1/scene-units, `t` is a world distance along a unit-direction ray.

pub mod dda;
pub mod density;
pub mod erf;
pub mod grid;
pub mod heterogeneous;
pub mod homogeneous;
pub mod majorant;
pub mod rayleigh;
pub mod vol;

pub use density::{Blob, Blobs, ConstantDensity, Density, DensityField, Noise, Ramp};
pub use grid::VoxelGrid;
pub use heterogeneous::{Heterogeneous, LocalRay, Placement};
pub use homogeneous::Homogeneous;
pub use majorant::{MajorantGrid, MajorantKind};
pub use rayleigh::{CHANNEL_WAVELENGTHS_NM, rayleigh_sigma_s};
pub use vol::{VolGrid, parse_vol, read_vol, write_vol};

use crate::math::{Ray, Rgb, Vec3};
use crate::phase::PhaseFunction;

/// Coefficients shared by both medium kinds. For a heterogeneous medium the
/// sigmas are per unit density (multiplied by the density and its scale).
#[derive(Clone, Debug)]
pub struct MediumParams {
    /// Absorption, 1/scene-units (per unit density), >= 0.
    pub sigma_a: Rgb,
    /// Scattering, 1/scene-units (per unit density), >= 0.
    pub sigma_s: Rgb,
    /// Phase function.
    pub phase: PhaseFunction,
    /// Emitted radiance `L_e`, emitted where absorption happens (source `sigma_a L_e`).
    pub emission: Rgb,
}

impl MediumParams {
    /// Non-emitting parameters with an isotropic phase function.
    pub fn new(sigma_a: Rgb, sigma_s: Rgb) -> Self {
        Self {
            sigma_a,
            sigma_s,
            phase: PhaseFunction::isotropic(),
            emission: Rgb::ZERO,
        }
    }
}

/// The closed set of media.
#[derive(Clone, Debug)]
#[allow(
    clippy::large_enum_variant,
    reason = "a scene has a handful of media, built once; no boxing on the hot path"
)]
pub enum Medium {
    /// Constant coefficients.
    Homogeneous(Homogeneous),
    /// A placed density field.
    Heterogeneous(Heterogeneous),
}

/// `sigma * len` with `0 * inf = 0` (hard case 6: a zero-density infinite segment).
#[inline]
pub(crate) fn tau_of(sigma: f32, len: f32) -> f32 {
    if sigma == 0.0 { 0.0 } else { sigma * len }
}

impl Medium {
    /// The phase function.
    pub fn phase(&self) -> &PhaseFunction {
        match self {
            Medium::Homogeneous(h) => &h.phase,
            Medium::Heterogeneous(h) => h.phase(),
        }
    }

    /// Whether the medium is homogeneous (closed-form estimators apply).
    pub fn is_homogeneous(&self) -> bool {
        matches!(self, Medium::Homogeneous(_))
    }

    /// Whether `sigma_t` differs per RGB channel.
    pub fn is_chromatic(&self) -> bool {
        match self {
            Medium::Homogeneous(h) => {
                let s = h.sigma_t();
                !(s.x == s.y && s.y == s.z)
            }
            Medium::Heterogeneous(h) => h.is_chromatic(),
        }
    }

    /// World-space axis-aligned box outside which the medium's coefficients are
    /// 0 (`None` for homogeneous media, which are unbounded; the integrator
    /// bounds them by meshes).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        match self {
            Medium::Homogeneous(_) => None,
            Medium::Heterogeneous(h) => Some(h.placement().world_bounds()),
        }
    }

    /// Whether the emitted radiance is non-zero.
    pub fn has_emission(&self) -> bool {
        self.emission() != Rgb::ZERO
    }

    /// Emitted radiance `L_e`; the source term is `sigma_a L_e`.
    pub fn emission(&self) -> Rgb {
        match self {
            Medium::Homogeneous(h) => h.emission,
            Medium::Heterogeneous(h) => h.params().emission,
        }
    }

    /// `(sigma_a, sigma_s)` at the world point `p`, 1/scene-units; zero outside
    /// a heterogeneous medium's cube.
    pub fn sigma_a_s(&self, p: Vec3) -> (Rgb, Rgb) {
        match self {
            Medium::Homogeneous(h) => (h.sigma_a, h.sigma_s),
            Medium::Heterogeneous(h) => {
                let rho = h.density_at(p);
                (h.k_a() * rho, h.k_s() * rho)
            }
        }
    }

    /// Optical depth per channel of the segment `[t0, t1]` of a unit-direction
    /// world ray, deterministic and exact where possible: closed form for
    /// homogeneous media and the constant, ramp and blob (erf) densities; for
    /// trilinear grids a walk over the interpolation cells with Simpson's rule
    /// per cell (exact: the density is cubic along a ray there); for noise
    /// adaptive Simpson quadrature (relative tolerance 1e-7). `t1` may be
    /// infinite (0 for zero coefficients, else infinite for homogeneous media).
    pub fn optical_depth(&self, ray: &Ray, t0: f32, t1: f32) -> Rgb {
        match self {
            Medium::Homogeneous(h) => {
                let len = (t1 - t0).max(0.0);
                let s = h.sigma_t();
                Rgb::new(tau_of(s.x, len), tau_of(s.y, len), tau_of(s.z, len))
            }
            Medium::Heterogeneous(h) => h.optical_depth_counted(ray, t0, t1).0,
        }
    }

    /// Where the coefficients along the world ray `[t0, t1]` have a kink or
    /// a jump, strictly inside, in increasing order, pushed onto `out`
    /// ([`Heterogeneous::kinks`]; none for homogeneous media). The ray
    /// marcher cuts its steps there.
    pub fn kinks(&self, ray: &Ray, t0: f32, t1: f32, out: &mut Vec<f64>) {
        if let Medium::Heterogeneous(h) = self {
            h.kinks(ray, t0, t1, out);
        }
    }

    /// The most kinks [`Medium::kinks`] can find along one line.
    pub fn max_kinks(&self) -> u64 {
        match self {
            Medium::Homogeneous(_) => 0,
            Medium::Heterogeneous(h) => h.max_kinks(),
        }
    }

    /// Short description for reports, e.g. "homogeneous" or "heterogeneous grid (grid majorant 16^3)".
    pub fn describe(&self) -> String {
        match self {
            Medium::Homogeneous(_) => "homogeneous".into(),
            Medium::Heterogeneous(h) => format!(
                "heterogeneous {} ({} majorant {}^3)",
                h.density().kind_name(),
                h.majorant_kind().name(),
                h.majorant().resolution()
            ),
        }
    }
}
