//! Adam (Kingma & Ba 2015), in optax's form:
//! `m = b1 m + (1 - b1) g`, `v = b2 v + (1 - b2) g^2`,
//! `p -= lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)`.

use crate::checkpoint::AdamState;
use crate::net::Real;

/// Adam's hyper-parameters and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam<T> {
    /// Learning rate.
    pub learning_rate: f64,
    /// `beta1`.
    pub beta1: f64,
    /// `beta2`.
    pub beta2: f64,
    /// `epsilon`.
    pub epsilon: f64,
    /// Steps taken.
    pub step: u64,
    /// Moments.
    pub state: AdamState<T>,
}

impl<T: Real> Adam<T> {
    /// A fresh optimiser for `n` parameters.
    pub fn new(n: usize, learning_rate: f64, beta1: f64, beta2: f64, epsilon: f64) -> Self {
        Adam {
            learning_rate,
            beta1,
            beta2,
            epsilon,
            step: 0,
            state: AdamState {
                m: vec![T::zero(); n],
                v: vec![T::zero(); n],
            },
        }
    }

    /// One update of `params` with gradient `grad`.
    pub fn update(&mut self, params: &mut [T], grad: &[T]) {
        self.step += 1;
        let t = self.step as i32;
        let (b1, b2) = (T::of(self.beta1), T::of(self.beta2));
        let c1 = T::of(1.0 / (1.0 - self.beta1.powi(t)));
        let c2 = T::of(1.0 / (1.0 - self.beta2.powi(t)));
        let (lr, eps, one) = (T::of(self.learning_rate), T::of(self.epsilon), T::one());
        let AdamState { m, v } = &mut self.state;
        for i in 0..params.len() {
            let g = grad[i];
            m[i] = b1 * m[i] + (one - b1) * g;
            v[i] = b2 * v[i] + (one - b2) * g * g;
            params[i] = params[i] - lr * (m[i] * c1) / ((v[i] * c2).sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_learning_rate() {
        // With bias correction the first step is lr * g / (|g| + eps) = lr * sign(g).
        let mut a = Adam::<f64>::new(2, 0.1, 0.9, 0.999, 1e-8);
        let mut p = vec![1.0, -1.0];
        a.update(&mut p, &[3.0, -0.5]);
        assert!(
            (p[0] - 0.9).abs() < 1e-8 && (p[1] + 0.9).abs() < 1e-7,
            "{p:?}"
        );
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut a = Adam::<f64>::new(1, 0.05, 0.9, 0.999, 1e-8);
        let mut p = vec![5.0];
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 2.0)];
            a.update(&mut p, &g);
        }
        assert!((p[0] - 2.0).abs() < 1e-3, "{p:?}");
    }
}
