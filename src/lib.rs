//! # voltrace
//!
//! A Monte Carlo path tracer for triangle meshes and participating media, built
//! to compare volumetric estimators.
//!
//! ## Conventions
//!
//! - **Units.** Distances are in scene units; every `sigma` (absorption,
//!   scattering, extinction) is in inverse scene units. Radiance is linear RGB
//!   with Rec. 709 primaries, in arbitrary but consistent units (W sr^-1 m^-2 if
//!   the scene is in metres).
//! - **Directions.** Every direction handed to a phase function is a direction of
//!   *propagation*: `d_in` is the direction the light (or the path) travels
//!   before scattering, `d_out` the one after. The scattering cosine is
//!   `mu = dot(d_in, d_out)`; `mu = 1` is straight on (forward). Phase
//!   functions never see pbrt-style `wo = -ray.d` vectors, so the sign of `mu`
//!   cannot be silently flipped. (With pbrt's `wo = -ray.d`, `dot(wo, wi) = -mu`.)
//! - **Anisotropy.** `g` is the mean cosine; `g > 0` scatters forward.
//! - **Media.** `sigma_t = sigma_a + sigma_s`, albedo `sigma_s / sigma_t`; a
//!   medium emits radiance `L_e` where it absorbs (source `sigma_a L_e`).
//! - **Precision.** `f32` for geometry, coefficients and radiance; exact
//!   integer (binned) sums for accumulating samples into pixels
//!   ([`film::binned`]), `f64` for the statistics made from them.
//! - **Randomness.** Every (pixel, sample index) draws from its own PCG stream
//!   derived from the seed, so images are bitwise identical for any thread
//!   count, pass size, interruption or split of the work ([`render`]).
//!
//! ## Layout
//!
//! Descriptions (what a file says) live in [`scene::desc`],
//! [`scene::phase_desc`] and [`scene::medium_desc`]; [`scene::build`] checks
//! them and builds the runtime [`scene::Scene`]. The hot loops are in
//! [`integrator`] and [`estimator`]; I/O is at the edges ([`output`], [`app`]).
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Every line goes through `console` (a failed write is an error or
// ignored, never a panic).
#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod app;
pub mod camera;
pub mod console;
pub mod cpu;
pub mod digest;
pub mod error;
pub mod estimator;
pub mod film;
pub mod geometry;
pub mod integrator;
pub mod light;
pub mod material;
pub mod math;
pub mod medium;
pub mod output;
pub mod phase;
pub mod progress;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod stats;
pub mod study;
