//! Element-wise activations, matching PyTorch's definitions.

#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

pub fn relu_inplace(x: &mut [f32]) {
    for v in x {
        *v = v.max(0.0);
    }
}

pub fn leaky_relu_inplace(x: &mut [f32], slope: f32) {
    for v in x {
        if *v < 0.0 {
            *v *= slope;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activations_match_their_definitions() {
        assert_eq!(sigmoid(0.0), 0.5);
        assert!((sigmoid(2.0) - 0.880_797_1).abs() < 1e-6);
        let mut v = [-2.0, 0.0, 3.0];
        leaky_relu_inplace(&mut v, 0.1);
        assert_eq!(v, [-0.2, 0.0, 3.0]);
        relu_inplace(&mut v);
        assert_eq!(v, [0.0, 0.0, 3.0]);
    }
}
