//! Cameras: perspective (vertical field of view) and orthographic (view
//! width), placed by look-from, look-at and up.
//!
//! Film coordinates: `(x, y)` in pixels, `(0, 0)` the top-left corner of the
//! image, `x` to the right, `y` down; pixel `(i, j)` covers `[i, i+1) x [j, j+1)`.

use crate::math::{Ray, Vec2, Vec3};

/// The projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Pinhole camera; `tan_half_fov` is tan(vertical fov / 2).
    Perspective {
        /// tan of half the vertical field of view.
        tan_half_fov: f32,
    },
    /// Parallel projection; `half_width` is half the view width in scene units.
    Orthographic {
        /// Half the view width, scene units.
        half_width: f32,
    },
}

/// A camera with an orthonormal frame.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// Eye position.
    pub position: Vec3,
    /// Unit view direction.
    pub forward: Vec3,
    /// Unit right vector on the image plane.
    pub right: Vec3,
    /// Unit up vector on the image plane.
    pub up: Vec3,
    /// Projection.
    pub projection: Projection,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// Smallest angle between the up vector and the line of sight, degrees.
/// Closer to parallel, the image's roll (the direction of `right`) is set by
/// rounding: a change of `delta` radians in either vector turns it by about
/// `delta / sin(angle)`.
pub const MIN_UP_ANGLE_DEG: f32 = 1.0;

/// Why a camera cannot be placed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraError {
    /// `at == from`: no view direction.
    NoViewDirection,
    /// The up vector is zero or not finite.
    NoUp,
    /// The up vector is within [`MIN_UP_ANGLE_DEG`] of the line of sight.
    UpAlongView {
        /// Angle between up and the line of sight, degrees.
        angle_deg: f32,
        /// A world axis across the view, to suggest instead.
        suggestion: [i32; 3],
    },
}

impl std::fmt::Display for CameraError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CameraError::NoViewDirection => {
                write!(f, "the look-at point equals the camera position")
            }
            CameraError::NoUp => write!(f, "the up vector must be a non-zero vector"),
            CameraError::UpAlongView {
                angle_deg,
                suggestion: [x, y, z],
            } => write!(
                f,
                "the up vector is {angle_deg:.3} degrees from the view direction; it must be \
                 at least {MIN_UP_ANGLE_DEG} degree away, or the image's roll is arbitrary \
                 (try up = [{x}, {y}, {z}])"
            ),
        }
    }
}

impl Camera {
    /// A camera at `from` looking at `at`. Fails if `at == from`, if `up` is
    /// zero, or if `up` is within [`MIN_UP_ANGLE_DEG`] of the line of sight.
    pub fn look_at(
        from: Vec3,
        at: Vec3,
        up: Vec3,
        projection: Projection,
        width: u32,
        height: u32,
    ) -> Result<Self, CameraError> {
        // In f64: `at - from` and the squared lengths overflow f32 for
        // coordinates beyond about 1e19 (and underflow below 1e-19).
        let forward = crate::math::unit_vector(at.as_dvec3() - from.as_dvec3())
            .ok_or(CameraError::NoViewDirection)?;
        let up_unit = crate::math::unit_vector(up.as_dvec3()).ok_or(CameraError::NoUp)?;
        // Angle to the line of sight (either way along it), from the sine.
        let sin = forward.cross(up_unit).length().min(1.0);
        let angle_deg = sin.asin().to_degrees();
        if angle_deg.is_nan() || angle_deg < MIN_UP_ANGLE_DEG {
            let a = forward.abs();
            let suggestion = if a.x <= a.y && a.x <= a.z {
                [1, 0, 0]
            } else if a.y <= a.z {
                [0, 1, 0]
            } else {
                [0, 0, 1]
            };
            return Err(CameraError::UpAlongView {
                angle_deg,
                suggestion,
            });
        }
        let right = forward.cross(up_unit).normalize();
        let up = right.cross(forward);
        Ok(Self {
            position: from,
            forward,
            right,
            up,
            projection,
            width,
            height,
        })
    }

    /// The ray through film position `film` (pixels).
    #[inline]
    pub fn ray(&self, film: Vec2) -> Ray {
        let aspect = self.width as f32 / self.height as f32;
        // Normalised device coordinates in [-1, 1], y up.
        let ndc_x = 2.0 * film.x / self.width as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * film.y / self.height as f32;
        match self.projection {
            Projection::Perspective { tan_half_fov } => {
                let d = self.forward
                    + self.right * (ndc_x * tan_half_fov * aspect)
                    + self.up * (ndc_y * tan_half_fov);
                Ray::new(self.position, d.normalize())
            }
            Projection::Orthographic { half_width } => {
                let half_height = half_width / aspect;
                let o = self.position
                    + self.right * (ndc_x * half_width)
                    + self.up * (ndc_y * half_height);
                Ray::new(o, self.forward)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_forward_and_corners_span_the_fov() {
        let fov = 60f32.to_radians();
        let cam = Camera::look_at(
            Vec3::ZERO,
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::Y,
            Projection::Perspective {
                tan_half_fov: (fov / 2.0).tan(),
            },
            200,
            100,
        )
        .unwrap();
        let r = cam.ray(Vec2::new(100.0, 50.0));
        assert!((r.d - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
        let top = cam.ray(Vec2::new(100.0, 0.0));
        assert!((top.d.y.atan2(-top.d.z) - fov / 2.0).abs() < 1e-5);
        assert!(cam.ray(Vec2::new(0.0, 50.0)).d.x < 0.0);
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        let p = Projection::Orthographic { half_width: 1.0 };
        assert!(Camera::look_at(Vec3::ONE, Vec3::ONE, Vec3::Y, p, 4, 4).is_err());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Y, Vec3::Y, p, 4, 4).is_err());
        assert_eq!(
            Camera::look_at(Vec3::ZERO, Vec3::X, Vec3::ZERO, p, 4, 4).unwrap_err(),
            CameraError::NoUp
        );
    }

    #[test]
    fn up_vectors_near_the_line_of_sight_are_refused() {
        let p = Projection::Orthographic { half_width: 1.0 };
        let down = Vec3::new(0.0, -10.0, 0.0);
        // 0.5 degrees off the line of sight (looking down, up = +y tilted).
        let tilt = 0.5f32.to_radians();
        let up = Vec3::new(tilt.sin(), tilt.cos(), 0.0);
        match Camera::look_at(Vec3::ZERO, down, up, p, 4, 4).unwrap_err() {
            CameraError::UpAlongView {
                angle_deg,
                suggestion,
            } => {
                assert!((angle_deg - 0.5).abs() < 0.01, "{angle_deg}");
                assert_ne!(suggestion, [0, 1, 0]);
            }
            e => panic!("{e}"),
        }
        // 2 degrees is accepted, and the frame is orthonormal.
        let tilt = 2f32.to_radians();
        let up = Vec3::new(tilt.sin(), tilt.cos(), 0.0);
        let c = Camera::look_at(Vec3::ZERO, down, up, p, 4, 4).unwrap();
        assert!(c.right.dot(c.forward).abs() < 1e-6 && c.up.dot(c.forward).abs() < 1e-6);
        // Anti-parallel counts as parallel.
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Y, -Vec3::Y, p, 4, 4).is_err());
    }
}
