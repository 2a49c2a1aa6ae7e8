//! The constant-velocity prior (`prior = "constant_velocity"`): the network's means are
//! deviations from each agent's constant-velocity extrapolation, so a zero output layer predicts
//! exactly that path. All geometry in f64, in the agent's point of view.
//!
//! `base[n, t] = y_mean[t] + (t + 1) · v[n]` is what a zero network mean stands for at future
//! step t (0-based); without a prior it is `y_mean[t]`.

use nalgebra::Vector2;

use crate::pov::Frame;

/// Velocity per step of agent `history` (oldest first) in `frame`'s point of view: the
/// least-squares slope of position against step index over the last `fit_steps` points
/// (2 = the last displacement). Zero for fewer than two points.
///
/// The point of view is affine (`Rᵀ (p − origin)`), so fitting the local points is fitting the
/// world points and rotating the slope; the local points are small, so no precision is lost far
/// from the world origin.
pub fn prior_velocity(frame: &Frame, history: &[Vector2<f64>], fit_steps: usize) -> [f64; 2] {
    let f = fit_steps.min(history.len());
    if f < 2 {
        return [0.0; 2];
    }
    let centre = (f - 1) as f64 / 2.0;
    let (mut num, mut den) = (Vector2::zeros(), 0.0);
    for (i, p) in history.iter().skip(history.len() - f).enumerate() {
        let x = i as f64 - centre;
        num += x * frame.to_local(*p);
        den += x * x;
    }
    [num.x / den, num.y / den]
}

/// `base[n, t]` of an agent with prior velocity `v` at future step `t` (0-based).
pub fn base(y_mean: [f32; 2], v: [f64; 2], t: usize) -> [f64; 2] {
    let s = (t + 1) as f64;
    [y_mean[0] as f64 + s * v[0], y_mean[1] as f64 + s * v[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_points_give_the_last_displacement_in_the_point_of_view() {
        let h = [
            Vector2::new(4.0e6 - 3.0, 1.0),
            Vector2::new(4.0e6 + 0.5, 2.0),
            Vector2::new(4.0e6 + 1.5, 2.0),
        ];
        let v = prior_velocity(&Frame::translate(h[2]), &h, 2);
        assert_eq!(v, [1.0, 0.0]);
        // Rotated by +90°: world +x is local -y.
        let v = prior_velocity(&Frame::rotate(h[2], std::f64::consts::FRAC_PI_2), &h, 2);
        assert!((v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn least_squares_slope_of_a_noisy_line() {
        // x = 2 t + noise (+0.1, -0.1, -0.1, +0.1): even noise has zero slope, the fit is 2.
        let xs = [0.1, 1.9, 3.9, 6.1];
        let h: Vec<_> = xs.iter().map(|&x| Vector2::new(x, 0.0)).collect();
        let v = prior_velocity(&Frame::translate(h[3]), &h, 4);
        assert!((v[0] - 2.0).abs() < 1e-12 && v[1] == 0.0, "{v:?}");
        // 3 points: x = [1.9, 3.9, 6.1] → slope (6.1 − 1.9) / 2.
        let v = prior_velocity(&Frame::translate(h[3]), &h, 3);
        assert!((v[0] - 2.1).abs() < 1e-12, "{v:?}");
    }
}
