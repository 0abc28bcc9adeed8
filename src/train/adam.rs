//! Adam (Kingma & Ba 2015), in optax's form:
//! `m = b1 m + (1 - b1) g`, `v = b2 v + (1 - b2) g^2`,
//! `p -= lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)`.

use crate::net::Real;

pub use crate::checkpoint::AdamState;

impl<T: Real> AdamState<T> {
    /// The state of a fresh run of `n` parameters: zero moments, no average yet.
    pub fn zeros(n: usize) -> Self {
        AdamState {
            m: vec![T::zero(); n],
            v: vec![T::zero(); n],
            average: Vec::new(),
        }
    }
}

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
    /// Decay of the moving average of the iterates kept in `state.average` (none: not kept).
    pub average_decay: Option<f64>,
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
            average_decay: None,
            state: AdamState::zeros(n),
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
        let AdamState { m, v, average } = &mut self.state;
        for i in 0..params.len() {
            let g = grad[i];
            m[i] = b1 * m[i] + (one - b1) * g;
            v[i] = b2 * v[i] + (one - b2) * g * g;
            params[i] = params[i] - lr * (m[i] * c1) / ((v[i] * c2).sqrt() + eps);
        }
        // a = d a + (1 - d) p, started at the first iterate.
        if let Some(d) = self.average_decay {
            if average.is_empty() {
                average.extend_from_slice(params);
            } else {
                let (d, e) = (T::of(d), T::of(1.0 - d));
                for (a, p) in average.iter_mut().zip(params.iter()) {
                    *a = d * *a + e * *p;
                }
            }
        }
    }

    /// The parameters to hand out: the moving average when one is kept, else `params`.
    pub fn output<'a>(&'a self, params: &'a [T]) -> &'a [T] {
        if self.average_decay.is_some() && !self.state.average.is_empty() {
            &self.state.average
        } else {
            params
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
    fn moving_average_of_the_iterates() {
        // lr 0.1 on g = sign: iterates 0.9, 0.8, 0.7; a = 0.9, then 0.5*0.9 + 0.5*0.8 = 0.85,
        // then 0.5*0.85 + 0.5*0.7 = 0.775 (Adam's steps are lr * sign(g) while g is constant).
        let mut a = Adam::<f64>::new(1, 0.1, 0.9, 0.999, 1e-12);
        a.average_decay = Some(0.5);
        let mut p = vec![1.0];
        for _ in 0..3 {
            a.update(&mut p, &[1.0]);
        }
        assert!((p[0] - 0.7).abs() < 1e-9, "{p:?}");
        assert!(
            (a.output(&p)[0] - 0.775).abs() < 1e-9,
            "{:?}",
            a.state.average
        );
        a.average_decay = None;
        assert_eq!(a.output(&p), &p[..]);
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
