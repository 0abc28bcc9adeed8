//! The same value function in other units: a network trained in one [`Normalisation`]
//! rewritten, exactly, for another. Every input enters the DGM network only through the
//! affine maps `X W + b` and `X U* + b*` (module docs), so an affine change of the inputs
//! folds into those weights and biases, and a change of the value's unit into the output
//! layer. This turns a network conditioned on the target, with the target fixed, into a
//! network of that one target (`train --init` from a conditioned model).

use super::{DgmNet, INPUTS, Normalisation, Output};
use crate::{Error, Result};

impl DgmNet<f64> {
    /// The network `N'` that gives, in the units `to`, the value this one gives in the units
    /// `from`: `to.value N'(z_to(X)) = from.value N(z_from(X))` for every `X = (t, state)`
    /// with `to`'s inputs at the same `X`.
    ///
    /// With `z_from,i = D_i z_to,i + e_i`, `D_i = to.scale_i / from.scale_i` and
    /// `e_i = (to.offset_i - from.offset_i) / from.scale_i` (both maps are
    /// `z = (X - offset) / scale`), each input weight matrix becomes `W'_ij = D_i W_ij` and its
    /// bias `b'_j = b_j + sum_i e_i W_ij`; the output layer is multiplied by
    /// `from.value / to.value`. For a conditioned network's target slots, which a kinematic
    /// state holds at 0 (`X_i = 0`), this puts the target's input `-from.offset_i /
    /// from.scale_i` into the biases whatever `to.scale_i` is.
    ///
    /// The time-to-go output multiplies `N` by `T - t` in the network's time unit, so the two
    /// units must agree on time: refused otherwise.
    pub fn reexpressed(&self, from: &Normalisation, to: &Normalisation) -> Result<Self> {
        if matches!(self.arch.output, Output::TimeToGo { .. })
            && (from.offset[0] != to.offset[0] || from.scale[0] != to.scale[0])
        {
            return Err(Error::invalid(
                "--init",
                format!(
                    "the model's time unit (t - {}) / {} differs from this run's (t - {}) / {}: a time-to-go network cannot be carried over; train without --init",
                    from.offset[0], from.scale[0], to.offset[0], to.scale[0]
                ),
            ));
        }
        let d: [f64; INPUTS] = std::array::from_fn(|i| to.scale[i] / from.scale[i]);
        let e: [f64; INPUTS] =
            std::array::from_fn(|i| (to.offset[i] - from.offset[i]) / from.scale[i]);
        let w = self.arch.width;
        let mut net = self.clone();
        let lay = &self.layout;
        let inputs = std::iter::once((lay.w0, lay.b0)).chain(
            lay.layers
                .iter()
                .flat_map(|l| l.u.iter().copied().zip(l.b.iter().copied())),
        );
        for (u, b) in inputs {
            for j in 0..w {
                let shift: f64 = (0..INPUTS).map(|i| e[i] * self.params[u + i * w + j]).sum();
                net.params[b + j] += shift;
                for (i, di) in d.iter().enumerate() {
                    net.params[u + i * w + j] *= di;
                }
            }
        }
        let k = from.value / to.value;
        for p in &mut net.params[lay.wf..lay.wf + w] {
            *p *= k;
        }
        net.params[lay.bf] *= k;
        Ok(net)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scales::Scales;
    use crate::model::target_region::TargetRegion;
    use rand::{Rng, SeedableRng};

    /// A conditioned network with its target fixed gives, rewritten in a single-target
    /// network's units (another length and value unit as well), the same value and the same
    /// gradient in `(t, x, y)` at random kinematic states, for every test architecture.
    #[test]
    fn a_conditioned_network_rewritten_for_one_target_keeps_its_values() {
        let region = TargetRegion {
            x: [-4.0e3, 6.0e3],
            y: [-2.0e3, 3.0e3],
            land_clearance: 0.0,
        };
        let target = [1.5e3, -0.7e3];
        let scales = Scales {
            time: 10.0,
            length: 2.0e3,
            speed: 2.0,
        };
        let from = Normalisation::conditioned(&scales, &region, target);
        let mut to = Normalisation::of(&scales, target);
        to.scale[1] = 3.0e3;
        to.scale[2] = 1.5e3;
        to.value = 7.0;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for arch in crate::net::test_architectures(2.5) {
            let net = DgmNet::<f64>::glorot(arch, &mut rng);
            let moved = net.reexpressed(&from, &to).unwrap();
            for _ in 0..20 {
                let s = [
                    rng.gen_range(-5.0e3..7.0e3),
                    rng.gen_range(-3.0e3..4.0e3),
                    0.0,
                    0.0,
                ];
                let t = rng.gen_range(0.0..25.0);
                let at = |n: &Normalisation, net: &DgmNet<f64>| {
                    let z = n.input(&s, t);
                    let (v, g) = net.value_and_gradient(&[z[1], z[2], z[3], z[4]], z[0]);
                    n.output(v, &g)
                };
                let (v0, g0) = at(&from, &net);
                let (v1, g1) = at(&to, &moved);
                assert!((v0 - v1).abs() <= 1e-12 * (1.0 + v0.abs()), "{v0} vs {v1}");
                for i in 0..3 {
                    assert!(
                        (g0[i] - g1[i]).abs() <= 1e-12 * (1.0 + g0[i].abs()),
                        "dV/dX_{i}: {} vs {}",
                        g0[i],
                        g1[i]
                    );
                }
            }
        }
    }

    /// A time-to-go network is refused when the time units differ, and kept as it is when the
    /// units are the same.
    #[test]
    fn time_units_must_agree_for_the_time_to_go_output() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let arch = crate::net::test_architectures(2.5)[2];
        let net = DgmNet::<f64>::glorot(arch, &mut rng);
        let mut other = Normalisation::IDENTITY;
        other.scale[0] = 2.0;
        let e = net
            .reexpressed(&Normalisation::IDENTITY, &other)
            .unwrap_err();
        assert!(e.to_string().contains("time unit"), "{e}");
        let same = net
            .reexpressed(&Normalisation::IDENTITY, &Normalisation::IDENTITY)
            .unwrap();
        assert_eq!(same.params, net.params);
    }
}
