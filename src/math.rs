//! Small geometric helpers over glam: the ray, an orthonormal frame, safe
//! square roots and spherical coordinates.
//!
//! Geometry and radiance are `f32`; accumulation over samples is `f64`
//! (see [`crate::film`]).

pub use glam::{DVec3, Vec2, Vec3};

/// Linear RGB radiance, throughput or coefficient triple (Rec. 709 primaries).
pub type Rgb = Vec3;

/// A ray `o + t d`. `d` is not required to be unit length by the type, but every
/// ray the renderer traces has a unit direction, so `t` is a distance in scene
/// units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin, scene units.
    pub o: Vec3,
    /// Direction of propagation (unit length).
    pub d: Vec3,
}

impl Ray {
    /// A ray from `o` along `d`.
    #[inline]
    pub fn new(o: Vec3, d: Vec3) -> Self {
        Self { o, d }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// `sqrt(max(x, 0))`: never NaN for slightly negative round-off.
#[inline]
pub fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

/// The unit vector along `v`, normalised in `f64`: exact to an `f32`
/// rounding for every finite `v` whose squared length over- or underflows
/// `f32` (components beyond about 1.8e19 or below 1e-19, which an `f32`
/// `normalize` turns into zero or NaN). `None` for a zero or non-finite `v`.
pub fn unit_vector(v: DVec3) -> Option<Vec3> {
    let u = v.normalize_or_zero().as_vec3();
    (u != Vec3::ZERO && u.is_finite()).then_some(u)
}

/// An orthonormal frame `(s, t, n)` around a unit vector `n`.
///
/// Built with the branchless construction of Duff et al. 2017, "Building an
/// Orthonormal Basis, Revisited" (JCGT 6(1)), which is robust for every unit `n`,
/// including axis-aligned ones and ones with negative-zero components.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// First tangent.
    pub s: Vec3,
    /// Second tangent.
    pub t: Vec3,
    /// The normal (the frame's z axis).
    pub n: Vec3,
}

impl Frame {
    /// The frame whose z axis is the unit vector `n`.
    #[inline]
    pub fn from_z(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Self { s, t, n }
    }

    /// Local coordinates (in this frame) to world coordinates.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }

    /// World coordinates to local coordinates (in this frame).
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
}

/// The unit vector with polar cosine `cos_theta` (clamped to [-1, 1]) and azimuth
/// `phi` (radians) about +z.
#[inline]
pub fn spherical_direction(cos_theta: f32, phi: f32) -> Vec3 {
    let cos_theta = cos_theta.clamp(-1.0, 1.0);
    let sin_theta = safe_sqrt(1.0 - cos_theta * cos_theta);
    let (sin_phi, cos_phi) = phi.sin_cos();
    Vec3::new(sin_theta * cos_phi, sin_theta * sin_phi, cos_theta)
}

/// Luminance of a linear Rec. 709 RGB triple.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Largest component.
#[inline]
pub fn max_component(c: Rgb) -> f32 {
    c.x.max(c.y).max(c.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_for_axes_and_negative_zero() {
        let dirs = [
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            -Vec3::X,
            -Vec3::Y,
            -Vec3::Z,
            Vec3::new(-0.0, -0.0, -1.0),
            Vec3::new(0.0, -0.0, 1.0),
            Vec3::new(1.0, 2.0, -3.0).normalize(),
        ];
        for n in dirs {
            let f = Frame::from_z(n);
            for v in [f.s, f.t, f.n] {
                assert!((v.length() - 1.0).abs() < 1e-5, "{n:?}");
            }
            assert!(f.s.dot(f.t).abs() < 1e-5);
            assert!(f.s.dot(f.n).abs() < 1e-5);
            assert!(f.t.dot(f.n).abs() < 1e-5);
            let v = Vec3::new(0.3, -0.4, 0.5);
            assert!((f.to_local(f.to_world(v)) - v).length() < 1e-5);
        }
    }
}
