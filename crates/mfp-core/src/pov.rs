//! Point-of-view frames: each agent sees the scene from its last history position (reference),
//! optionally rotated so +x is its heading (paper). Geometry stays in f64 so that world
//! coordinates far from the origin (UTM, 1e6 m) keep centimetre precision; only the small local
//! offsets are handed to the f32 network.

use nalgebra::{Matrix2, Rotation2, Vector2};

/// Displacements shorter than this (model units) carry no heading.
pub const MIN_HEADING_DISPLACEMENT: f64 = 1e-3;

/// An agent's point of view: local = Rᵀ (world − origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub origin: Vector2<f64>,
    /// World-from-local rotation (identity for the translate-only point of view).
    pub rotation: Rotation2<f64>,
}

impl Frame {
    pub fn translate(origin: Vector2<f64>) -> Self {
        Frame {
            origin,
            rotation: Rotation2::identity(),
        }
    }
    pub fn rotate(origin: Vector2<f64>, heading: f64) -> Self {
        Frame {
            origin,
            rotation: Rotation2::new(heading),
        }
    }
    pub fn to_local(&self, world: Vector2<f64>) -> Vector2<f64> {
        self.rotation
            .inverse_transform_vector(&(world - self.origin))
    }
    pub fn to_world(&self, local: Vector2<f64>) -> Vector2<f64> {
        self.origin + self.rotation * local
    }
    /// A covariance given in the local frame, expressed in the world frame: R Σ Rᵀ.
    pub fn cov_to_world(&self, local: &Matrix2<f64>) -> Matrix2<f64> {
        let r = self.rotation.matrix();
        r * local * r.transpose()
    }
}

/// Heading of a history (oldest first): direction of the last displacement that is long enough,
/// measured from the current position back to the most recent point far enough away. `None` for
/// an agent that has not moved (its heading is undefined).
pub fn estimate_heading(history: &[Vector2<f64>]) -> Option<f64> {
    let now = *history.last()?;
    history
        .iter()
        .rev()
        .skip(1)
        .map(|p| now - p)
        .find(|d| d.norm() > MIN_HEADING_DISPLACEMENT)
        .map(|d| d.y.atan2(d.x))
}

/// Geometry of one attention edge (agent n sees neighbour m), in n's point of view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeGeometry {
    /// `R_nᵀ (ref_m − ref_n)`, formed in f64 then rounded.
    pub offset: [f32; 2],
    /// `R_nᵀ R_m`: takes m's local vectors into n's frame (identity when translating only).
    pub rotation: [f32; 4],
}

impl EdgeGeometry {
    pub fn between(n: &Frame, m: &Frame) -> Self {
        let off: Vector2<f64> = n.to_local(m.origin);
        let r: Matrix2<f64> = (n.rotation.inverse() * m.rotation).into_inner();
        EdgeGeometry {
            offset: [off.x as f32, off.y as f32],
            rotation: [
                r[(0, 0)] as f32,
                r[(0, 1)] as f32,
                r[(1, 0)] as f32,
                r[(1, 1)] as f32,
            ],
        }
    }
    /// A neighbour's local vector `q` (its own frame) seen from n: `R_nm q + offset`.
    #[inline]
    pub fn apply(&self, q: [f32; 2]) -> [f32; 2] {
        let r = &self.rotation;
        [
            r[0] * q[0] + r[1] * q[1] + self.offset[0],
            r[2] * q[0] + r[3] * q[1] + self.offset[1],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_and_world_are_inverse_far_from_the_origin() {
        let f = Frame::rotate(Vector2::new(4.5e6, -3.2e6), 0.7);
        let p = Vector2::new(4.5e6 + 12.25, -3.2e6 - 3.5);
        let back = f.to_world(f.to_local(p));
        assert!((back - p).norm() < 1e-8);
        let l = f.to_local(p);
        assert!((l.norm() - (12.25f64.hypot(3.5))).abs() < 1e-9);
    }

    #[test]
    fn heading_follows_motion_and_is_none_when_still() {
        let h = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(2.0, 2.0),
        ];
        assert!((estimate_heading(&h).unwrap() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        let still = [Vector2::new(3.0, 3.0); 4];
        assert_eq!(estimate_heading(&still), None);
        // A stop at the end: heading from the last real motion.
        let stop = [
            Vector2::new(0.0, 0.0),
            Vector2::new(0.0, -1.0),
            Vector2::new(0.0, -1.0),
        ];
        assert!((estimate_heading(&stop).unwrap() + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn covariance_rotation_keeps_the_determinant() {
        let f = Frame::rotate(Vector2::zeros(), 1.1);
        let s = Matrix2::new(4.0, 0.5, 0.5, 1.0);
        let w = f.cov_to_world(&s);
        assert!((w.determinant() - s.determinant()).abs() < 1e-12);
        assert!((w.trace() - s.trace()).abs() < 1e-12);
    }
}
