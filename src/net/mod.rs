//! The DGM value network `V(t, x, y, vx, vy)` (paper Figure 1; Sirignano & Spiliopoulos 2018;
//! exactly the authors' layers, `reference/README.md`).
//!
//! With `X = (t, x, y, vx, vy)` a row vector and `tanh` everywhere:
//! - initial layer `S_1 = tanh(X W + b)`;
//! - DGM layer `l`: `Z = tanh(X Uz + S Wz + bz)`, `G = tanh(X Ug + S Wg + bg)`,
//!   `R = tanh(X Ur + S Wr + br)`, `H = tanh(X Uh + (S*R) Wh + bh)`, `S' = (1-G)*H + Z*S`;
//! - output `V = S W_1 + b_1`.
//!
//! Parameters live in one flat vector (what Adam updates); [`Layout`] says where each tensor is.
//! The batched passes (value, input gradient, loss gradients) are in [`engine`].

pub mod engine;
pub mod kernels;
pub mod lanes;
pub mod query;
pub mod real;
mod reexpress;

pub use real::Real;

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Number of network inputs: `(t, x, y, vx, vy)`.
pub const INPUTS: usize = 5;

/// The widest network the tool builds or loads (units per layer).
pub const MAX_WIDTH: usize = 1024;
/// The deepest network the tool builds or loads (DGM layers): with [`MAX_WIDTH`], at most
/// about 68 million parameters (270 MB in f32 per copy).
pub const MAX_LAYERS: usize = 16;

/// Gate order inside a DGM layer.
pub const GATES: [&str; 4] = ["z", "g", "r", "h"];

/// What the network's last layer `N = S_L W_1 + b_1` stands for.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Output {
    /// `V = N` (the authors): the terminal condition is learnt from terminal points (eq. 9).
    #[default]
    Value,
    /// `V(t, s) = (T - t) N(t, s)`: the terminal condition `V(T, s) = 0` of the surrogate
    /// problem holds exactly, so no terminal points are needed. Derivatives:
    /// `dV/dt = -N + (T - t) dN/dt`, `dV/ds = (T - t) dN/ds`.
    TimeToGo {
        /// The horizon `T` in the network's time unit ([`Normalisation`]): `problem.horizon`
        /// divided by the problem's time scale, which is always 10 (the paper's `T` in seconds).
        horizon: f64,
    },
}

impl Output {
    /// The factor `(T - t)` (or 1) that multiplies `N` at time `t`.
    pub fn scale(&self, time: f64) -> f64 {
        match *self {
            Output::Value => 1.0,
            Output::TimeToGo { horizon } => horizon - time,
        }
    }

    /// Turns the raw `N` and `dN/dX` at input `X = (t, ...)` into `V` and `dV/dX` in place.
    pub fn apply<T: Real>(&self, time: T, value: &mut T, gradient: &mut [T]) {
        if let Output::TimeToGo { horizon } = *self {
            let s = T::of(horizon) - time;
            let n = *value;
            *value = s * n;
            for g in gradient.iter_mut() {
                *g = s * *g;
            }
            gradient[0] = gradient[0] - n;
        }
    }
}

/// The network's units: it sees `z = (X - offset) / scale` and gives `V = value N(z)` (with
/// the output form of [`Output`] applied to `N` in those units), so that its inputs and outputs
/// are of order 1 whatever units the problem is written in. From a problem's
/// [`crate::model::scales::Scales`] `(tau, V, L)` and its target `(x_T, y_T)`:
/// `z = (t / tau, (x - x_T) / L, (y - y_T) / L, vx / V, vy / V)`, `value = tau`. The paper's
/// problem (and the authors' networks) has the identity.
///
/// By the chain rule `dV/dX_i = (value / scale_i) dN/dz_i`, so the HJB residual
/// `r = sum_i d_i dV/dX_i - a |dV/dv| + c` is, in the network's gradient `g = dN/dz`,
/// `r = sum_i d'_i g_i - a' |g_v| + c` with `d'_i = value d_i / scale_i` and
/// `a' = value a / scale_v` ([`Normalisation::residual_direction`],
/// [`Normalisation::residual_gain`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// Subtracted from `X = (t, x, y, vx, vy)`.
    pub offset: [f64; INPUTS],
    /// Divides `X - offset`.
    pub scale: [f64; INPUTS],
    /// Multiplies the network's output.
    pub value: f64,
}

impl Default for Normalisation {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Normalisation {
    /// No change (the paper's problem).
    pub const IDENTITY: Normalisation = Normalisation {
        offset: [0.0; INPUTS],
        scale: [1.0; INPUTS],
        value: 1.0,
    };

    /// The units of a problem with scales `scales` and target `target`.
    pub fn of(scales: &crate::model::scales::Scales, target: [f64; 2]) -> Self {
        let (t, l, v) = (scales.time, scales.length, scales.speed);
        Normalisation {
            offset: [0.0, target[0], target[1], 0.0, 0.0],
            scale: [t, l, l, v, v],
            value: scales.value(),
        }
    }

    /// The units of a network conditioned on the target
    /// ([`crate::model::target_region::TargetRegion`]) for
    /// a kinematic vehicle steering for `target`: `z = (t / tau, (x - c_x) / L, (y - c_y) / L,
    /// (x_T - c_x) / h_x, (y_T - c_y) / h_y)`, `c` and `h` the region's centre and half-widths,
    /// `value = tau`. The target sits in the inputs of the velocity slots, which a kinematic
    /// state holds at 0: their offset is `c - x_T`, so that `(0 - offset) / scale` is the
    /// target's input, and their residual direction is 0 (the target does not move).
    pub fn conditioned(
        scales: &crate::model::scales::Scales,
        region: &crate::model::target_region::TargetRegion,
        target: [f64; 2],
    ) -> Self {
        let (t, l) = (scales.time, scales.length);
        let ([cx, cy], [hx, hy]) = (region.centre(), region.half_widths());
        Normalisation {
            offset: [0.0, cx, cy, cx - target[0], cy - target[1]],
            scale: [t, l, l, hx, hy],
            value: scales.value(),
        }
    }

    /// `z = (X - offset) / scale` for `X = (time, state)`.
    pub fn input(&self, state: &crate::model::vehicle::State, time: f64) -> [f64; INPUTS] {
        let x = [time, state[0], state[1], state[2], state[3]];
        std::array::from_fn(|i| (x[i] - self.offset[i]) / self.scale[i])
    }

    /// `(V, dV/dX)` from the network's `(N, dN/dz)`.
    pub fn output(&self, n: f64, grad_z: &[f64; INPUTS]) -> (f64, [f64; INPUTS]) {
        (
            self.value * n,
            std::array::from_fn(|i| self.value * grad_z[i] / self.scale[i]),
        )
    }

    /// The residual's direction in the network's units, `d'_i = value d_i / scale_i` (see the
    /// type's docs), from the problem's `d`.
    pub fn residual_direction(&self, d: &[f64; INPUTS]) -> [f64; INPUTS] {
        std::array::from_fn(|i| self.value * d[i] / self.scale[i])
    }

    /// The control's gain in the network's units, `a' = value a / scale_j`, from the problem's
    /// `a` acting on the input pair `j` (3: the velocity, scale `V`; 1: a kinematic vehicle's
    /// position, scale `L`).
    pub fn residual_gain(&self, gain: f64, pair: usize) -> f64 {
        self.value * gain / self.scale[pair]
    }

    /// The horizon in the network's time unit (for [`Output::TimeToGo`]).
    pub fn time(&self, t: f64) -> f64 {
        (t - self.offset[0]) / self.scale[0]
    }
}

/// Width and depth of a DGM network, and what its output stands for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Architecture {
    /// Units per layer (the authors: 50).
    pub width: usize,
    /// Number of DGM layers (the authors: 3).
    pub layers: usize,
    /// The output form (the authors: [`Output::Value`]).
    #[serde(default)]
    pub output: Output,
}

impl Default for Architecture {
    fn default() -> Self {
        Architecture {
            width: 50,
            layers: 3,
            output: Output::Value,
        }
    }
}

/// Offsets of one DGM layer's tensors (gate order z, g, r, h).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerOffsets {
    /// `U*` (5 x width), input weights.
    pub u: [usize; 4],
    /// `W*` (width x width), state weights.
    pub w: [usize; 4],
    /// `b*` (1 x width), biases.
    pub b: [usize; 4],
}

/// Where each tensor sits in the flat parameter vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// Initial layer weight `W` (5 x width).
    pub w0: usize,
    /// Initial layer bias `b` (1 x width).
    pub b0: usize,
    /// The DGM layers.
    pub layers: Vec<LayerOffsets>,
    /// Output weight `W_1` (width x 1).
    pub wf: usize,
    /// Output bias `b_1` (1 x 1).
    pub bf: usize,
    /// Total number of parameters.
    pub len: usize,
}

/// A named tensor of the network, as stored in safetensors (the authors' names).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorSpec {
    /// Tensor name (`W`, `b`, `Uz`, `Wz_1`, ..., `W_1`, `b_1`).
    pub name: String,
    /// `[rows, cols]`.
    pub shape: [usize; 2],
    /// Offset in the flat parameter vector.
    pub offset: usize,
}

impl Architecture {
    /// Checks that the sizes are usable.
    pub fn validate(&self) -> crate::Result<()> {
        if self.width == 0 || self.width > MAX_WIDTH {
            return Err(crate::Error::invalid(
                "network.width",
                format!("must be between 1 and {MAX_WIDTH}, got {}", self.width),
            ));
        }
        if self.layers == 0 || self.layers > MAX_LAYERS {
            return Err(crate::Error::invalid(
                "network.layers",
                format!("must be between 1 and {MAX_LAYERS}, got {}", self.layers),
            ));
        }
        if let Output::TimeToGo { horizon } = self.output
            && !(horizon.is_finite() && horizon > 0.0)
        {
            return Err(crate::Error::invalid(
                "network.output.horizon",
                format!("must be finite and > 0, got {horizon}"),
            ));
        }
        Ok(())
    }

    /// The parameter layout.
    pub fn layout(&self) -> Layout {
        let w = self.width;
        let mut off = 0;
        let mut take = |n: usize| {
            let o = off;
            off += n;
            o
        };
        let w0 = take(INPUTS * w);
        let b0 = take(w);
        let mut layers = Vec::with_capacity(self.layers);
        for _ in 0..self.layers {
            let mut l = LayerOffsets {
                u: [0; 4],
                w: [0; 4],
                b: [0; 4],
            };
            for k in 0..4 {
                l.u[k] = take(INPUTS * w);
                l.w[k] = take(w * w);
                l.b[k] = take(w);
            }
            layers.push(l);
        }
        let wf = take(w);
        let bf = take(1);
        Layout {
            w0,
            b0,
            layers,
            wf,
            bf,
            len: off,
        }
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.layout().len
    }

    /// All tensors with the authors' names: layer `l`'s tensors carry the suffix `""` for
    /// `l = 0` and `"_l"` otherwise; the output layer is `W_1`, `b_1`.
    pub fn tensors(&self) -> Vec<TensorSpec> {
        let lay = self.layout();
        let w = self.width;
        let mut v = vec![
            TensorSpec {
                name: "W".into(),
                shape: [INPUTS, w],
                offset: lay.w0,
            },
            TensorSpec {
                name: "b".into(),
                shape: [1, w],
                offset: lay.b0,
            },
        ];
        for (l, lo) in lay.layers.iter().enumerate() {
            let suffix = if l == 0 {
                String::new()
            } else {
                format!("_{l}")
            };
            for (k, g) in GATES.iter().enumerate() {
                v.push(TensorSpec {
                    name: format!("U{g}{suffix}"),
                    shape: [INPUTS, w],
                    offset: lo.u[k],
                });
                v.push(TensorSpec {
                    name: format!("W{g}{suffix}"),
                    shape: [w, w],
                    offset: lo.w[k],
                });
                v.push(TensorSpec {
                    name: format!("b{g}{suffix}"),
                    shape: [1, w],
                    offset: lo.b[k],
                });
            }
        }
        v.push(TensorSpec {
            name: "W_1".into(),
            shape: [w, 1],
            offset: lay.wf,
        });
        v.push(TensorSpec {
            name: "b_1".into(),
            shape: [1, 1],
            offset: lay.bf,
        });
        v
    }
}

/// A DGM network with parameters of precision `T`.
#[derive(Debug, Clone, PartialEq)]
pub struct DgmNet<T> {
    /// Width and depth.
    pub arch: Architecture,
    /// Cached parameter layout of `arch`.
    pub layout: Layout,
    /// All parameters, flat, as [`Layout`] says.
    pub params: Vec<T>,
}

impl<T: Real> DgmNet<T> {
    /// Glorot-uniform initialisation of every weight *and bias* (TensorFlow's default as the
    /// authors used it): each `[rows, cols]` tensor is drawn from `U[-l, l]`,
    /// `l = sqrt(6 / (rows + cols))`.
    pub fn glorot(arch: Architecture, rng: &mut impl Rng) -> Self {
        let layout = arch.layout();
        let mut params = vec![T::zero(); layout.len];
        for t in arch.tensors() {
            let lim = (6.0 / (t.shape[0] + t.shape[1]) as f64).sqrt();
            for p in &mut params[t.offset..t.offset + t.shape[0] * t.shape[1]] {
                *p = T::of(rng.gen_range(-lim..lim));
            }
        }
        DgmNet {
            arch,
            layout,
            params,
        }
    }

    /// A network from a flat parameter vector; errors if the length does not fit `arch`.
    pub fn from_params(arch: Architecture, params: Vec<T>) -> crate::Result<Self> {
        let layout = arch.layout();
        if params.len() != layout.len {
            return Err(crate::Error::invalid(
                "parameters",
                format!(
                    "{} values given, the architecture {arch:?} needs {}",
                    params.len(),
                    layout.len
                ),
            ));
        }
        Ok(DgmNet {
            arch,
            layout,
            params,
        })
    }

    /// The same network in another precision.
    pub fn cast<U: Real>(&self) -> DgmNet<U> {
        DgmNet {
            arch: self.arch,
            layout: self.layout.clone(),
            params: self.params.iter().map(|p| U::of(p.as_f64())).collect(),
        }
    }

    /// Index of the first non-finite parameter, with its tensor name.
    pub fn first_non_finite(&self) -> Option<(String, usize)> {
        let i = self.params.iter().position(|p| !p.is_finite())?;
        let t = self
            .arch
            .tensors()
            .into_iter()
            .find(|t| i >= t.offset && i < t.offset + t.shape[0] * t.shape[1])
            .expect("every parameter belongs to a tensor");
        Some((t.name.clone(), i - t.offset))
    }

    /// `V(t, s)` at one point (see [`engine`] for batches).
    pub fn value(&self, state: &crate::model::vehicle::State, time: f64) -> f64 {
        let x = [time, state[0], state[1], state[2], state[3]].map(T::of);
        let mut ws = engine::Workspace::new(&self.arch, 1);
        engine::forward(self, &x, 1, &mut ws.fwd);
        self.arch.output.scale(time) * ws.fwd.v[0].as_f64()
    }

    /// `V` and its input gradient `dV/d(t, x, y, vx, vy)` at one point.
    pub fn value_and_gradient(
        &self,
        state: &crate::model::vehicle::State,
        time: f64,
    ) -> (f64, [f64; 5]) {
        let x = [time, state[0], state[1], state[2], state[3]].map(T::of);
        let mut ws = engine::Workspace::new(&self.arch, 1);
        engine::forward(self, &x, 1, &mut ws.fwd);
        engine::input_gradient(self, &engine::Transposed::of(self), 1, &ws.fwd, &mut ws.bwd);
        let g = &ws.bwd.gx;
        let mut v = ws.fwd.v[0].as_f64();
        let mut grad = [g[0], g[1], g[2], g[3], g[4]].map(|v| v.as_f64());
        self.arch.output.apply(time, &mut v, &mut grad);
        (v, grad)
    }
}

/// The architectures the evaluators' tests run on: the authors' (width 50, 3 layers), a
/// narrow one whose width leaves partial tiles and vectors (7 wide, 2 layers), and the authors'
/// with the time-to-go output of horizon `horizon`.
#[cfg(test)]
pub(crate) fn test_architectures(horizon: f64) -> [Architecture; 3] {
    [
        Architecture::default(),
        Architecture {
            width: 7,
            layers: 2,
            output: Output::Value,
        },
        Architecture {
            output: Output::TimeToGo { horizon },
            ..Architecture::default()
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn layout_counts_parameters() {
        // 5*50 + 50 + 3 * 4 * (5*50 + 50*50 + 50) + 50 + 1 = 300 + 33600 + 51 = 33951
        assert_eq!(Architecture::default().parameter_count(), 33_951);
        let names: Vec<String> = Architecture::default()
            .tensors()
            .into_iter()
            .map(|t| t.name)
            .collect();
        assert_eq!(names.len(), 2 + 3 * 12 + 2);
        assert!(names.contains(&"Wh_2".to_string()) && names.contains(&"bz".to_string()));
    }

    #[test]
    fn glorot_limits_and_seed() {
        let arch = Architecture::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let net: DgmNet<f64> = DgmNet::glorot(arch, &mut rng);
        let lay = &net.layout;
        let lim_ww = (6.0f64 / 100.0).sqrt();
        let ww = &net.params[lay.layers[0].w[0]..lay.layers[0].w[0] + 2500];
        assert!(ww.iter().all(|v| v.abs() <= lim_ww));
        assert!(ww.iter().any(|v| v.abs() > 0.9 * lim_ww));
        let bf = net.params[lay.bf];
        assert!(bf.abs() <= 3f64.sqrt());
        let mut rng2 = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        assert_eq!(DgmNet::<f64>::glorot(arch, &mut rng2).params, net.params);
    }
}
