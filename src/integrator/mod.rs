//! Integrators: the Monte Carlo volume path tracer (`volpath`, and `path`, its
//! surfaces-only form) and the deterministic ray marcher (`raymarch`), plus
//! the settings that choose between them and their estimators.

pub mod flight;
pub mod inscatter;
pub mod nsmis;
pub mod raymarch;
pub mod raymarch_error;
pub mod segment;
pub mod transport;
pub mod volpath;

pub use inscatter::DistanceSampling;
pub use nsmis::NeeMis;

use crate::estimator::{FreeFlightEstimator, MediumStats, TransmittanceEstimator};

/// Which integrator renders the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorKind {
    /// Monte Carlo volume path tracer.
    VolPath,
    /// Monte Carlo surface path tracer: `volpath` with every medium ignored.
    Path,
    /// Deterministic single-scattering ray marcher (ground truth).
    RayMarch,
}

impl IntegratorKind {
    /// Parses `"volpath"`, `"path"` or `"raymarch"`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "volpath" => Some(Self::VolPath),
            "path" => Some(Self::Path),
            "raymarch" => Some(Self::RayMarch),
            _ => None,
        }
    }

    /// The name used in scene files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::VolPath => "volpath",
            Self::Path => "path",
            Self::RayMarch => "raymarch",
        }
    }
}

/// Quadrature rule of the ray marcher.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QuadratureRule {
    /// Left Riemann sum: first order in the step.
    Left,
    /// Midpoint rule: second order.
    Midpoint,
    /// Trapezoid rule: second order.
    Trapezoid,
}

impl QuadratureRule {
    /// Parses `"left"`, `"midpoint"` or `"trapezoid"`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "left" => Some(Self::Left),
            "midpoint" => Some(Self::Midpoint),
            "trapezoid" => Some(Self::Trapezoid),
            _ => None,
        }
    }

    /// Name as written in scene files.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Midpoint => "midpoint",
            Self::Trapezoid => "trapezoid",
        }
    }

    /// The order of convergence in the step (error ~ step^order).
    pub fn order(&self) -> u32 {
        match self {
            Self::Left => 1,
            Self::Midpoint | Self::Trapezoid => 2,
        }
    }
}

/// Default of [`RayMarchSettings::max_steps`].
pub const DEFAULT_MAX_STEPS: u32 = 1_000_000;

/// Settings of the deterministic ray marcher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayMarchSettings {
    /// Step along camera rays (scene units, finite, > 0).
    pub step: f32,
    /// Quadrature rule.
    pub rule: QuadratureRule,
    /// Compute the transmittance toward lights exactly (the medium's
    /// deterministic optical depth) instead of by marching.
    pub exact_light_transmittance: bool,
    /// Sub-pixel grid size per axis.
    pub subpixels: u32,
    /// Levels of edge refinement of a sub-pixel cell (see [`raymarch`],
    /// "Pixels"): a cell whose probes disagree is split 2 x 2, at most this
    /// many times.
    pub edge_levels: u32,
    /// Quadrature points per axis on each area-light triangle.
    pub light_points: u32,
    /// Directions integrating the environment light.
    pub environment_directions: u32,
    /// Cut camera rays where transmittance falls below this (may be 0: the
    /// march is bounded by the scene bounds and `max_steps` anyway).
    pub cutoff_transmittance: f32,
    /// Largest optical depth of one camera-ray step in any channel not yet
    /// cut off: a thicker step is cut into equal sub-steps (finite, > 0;
    /// see [`raymarch`], "Optically thick steps").
    pub max_step_depth: f32,
    /// Most steps one camera ray may take (plus one per medium segment);
    /// scenes whose bounds would need more at `step` are refused at load.
    pub max_steps: u32,
    /// Estimate the quadrature error with a coarse companion render
    /// ([`raymarch_error`]).
    pub error_estimate: bool,
    /// Value each leaf of the edge refinement whose corner probes disagree
    /// at a point hashed from its position instead of its centre (the
    /// error estimate's companion only, [`raymarch_error::coarse_settings`];
    /// [`raymarch`], "Pixels"). `false` for every render a user asks for.
    pub offset_edge_leaves: bool,
    /// Cut each camera-ray medium segment (and marched shadow-ray segment)
    /// at the kinks of the medium's density before cutting it into equal
    /// steps (see [`raymarch`], "Steps"); the error estimate's coarse
    /// companion turns it off.
    pub align_kinks: bool,
    /// The box around all triangles, point lights and bounded media, which
    /// bounds the march in an unbounded medium; filled in at load by
    /// [`raymarch::resolve`] (`None` for an empty scene).
    pub scene_bounds: Option<(crate::math::Vec3, crate::math::Vec3)>,
}

/// Everything that says how to render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel (Monte Carlo integrators).
    pub spp: u32,
    /// Seed of the per-sample random streams.
    pub seed: u64,
    /// Maximum number of real scattering events; `None` for unlimited.
    pub max_depth: Option<u32>,
    /// Scattering events before Russian roulette starts.
    pub rr_depth: u32,
    /// The integrator.
    pub integrator: IntegratorKind,
    /// Free-flight estimator for heterogeneous media (homogeneous media always
    /// use the closed form).
    pub free_flight: FreeFlightEstimator,
    /// Transmittance estimator for shadow rays.
    pub transmittance: TransmittanceEstimator,
    /// Where next-event estimates of medium vertices are taken
    /// (equiangular sampling and its MIS; [`inscatter`]).
    pub distance_sampling: DistanceSampling,
    /// How next-event estimation is weighted against emission found by
    /// the path ([`nsmis`]).
    pub nee_mis: NeeMis,
    /// Jitter samples inside the pixel (box filter) or use the pixel centre.
    pub jitter: bool,
    /// Exposure of the PNG preview, in stops.
    pub preview_exposure: f32,
    /// Ray-marcher settings.
    pub raymarch: RayMarchSettings,
    /// `render.time_limit`, seconds (the `--time-limit` flag overrides it).
    /// Does not change the image, only how many samples it gets.
    pub time_limit_s: Option<f64>,
}

impl RenderSettings {
    /// The single-scattering restriction: `max_depth == Some(1)`.
    pub fn is_single_scattering(&self) -> bool {
        self.max_depth == Some(1)
    }
}

/// Counters kept per thread and merged at the end of a render.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Counters {
    /// Camera paths traced.
    pub paths: u64,
    /// Rays cast against the geometry (closest-hit and shadow queries).
    pub rays: u64,
    /// Paths abandoned after too many null-interface crossings in a row
    /// (degenerate geometry); reported in the summary when non-zero.
    pub stuck_paths: u64,
    /// Paths cut at the hard depth cap `volpath::MAX_PATH_DEPTH` (a biased
    /// safety net behind Russian roulette); reported in the summary when
    /// non-zero.
    pub depth_capped_paths: u64,
    /// Steps taken along camera rays by the ray marcher (its tails beyond
    /// the scene bounds included).
    pub march_steps: u64,
    /// Medium-interface crossings at which the ray was in a medium other
    /// than the one the interface declares on that side (contradictory
    /// `interior` / `exterior` declarations); reported when non-zero.
    pub medium_mismatches: u64,
    /// Per-medium estimator counters, indexed like `Scene::media` (stored
    /// apart, with names, in part files: `render::part::CounterMeta`).
    #[serde(skip)]
    pub media: Vec<MediumStats>,
}

impl Counters {
    /// Zeroed counters for a scene with `n_media` media.
    pub fn new(n_media: usize) -> Self {
        Self {
            paths: 0,
            rays: 0,
            stuck_paths: 0,
            depth_capped_paths: 0,
            march_steps: 0,
            medium_mismatches: 0,
            media: vec![MediumStats::default(); n_media],
        }
    }

    /// Adds `other` into `self`.
    pub fn merge(&mut self, other: &Counters) {
        self.paths += other.paths;
        self.rays += other.rays;
        self.stuck_paths += other.stuck_paths;
        self.depth_capped_paths += other.depth_capped_paths;
        self.march_steps += other.march_steps;
        self.medium_mismatches += other.medium_mismatches;
        for (a, b) in self.media.iter_mut().zip(&other.media) {
            a.merge(b);
        }
    }
}
