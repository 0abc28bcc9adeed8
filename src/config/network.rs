//! `[network]`: the value network's size and what its output stands for, and the
//! [`Architecture`] it builds for a problem.

use super::Config;
use crate::net::{Architecture, Output};
use serde::{Deserialize, Serialize};

/// What the network's output `N` stands for (`[network.output] kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputForm {
    /// `V = N` (the authors): the terminal condition is learnt from terminal points (eq. 9).
    #[default]
    Value,
    /// `V(t, s) = (T - t) N(t, s)`: the terminal condition `V(T, s) = 0` holds exactly
    /// ([`Output::TimeToGo`], `T` the problem's horizon).
    TimeToGo,
}

/// `[network.output]`: the output form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputTable {
    /// `"value"` (the default) or `"time_to_go"`.
    pub kind: OutputForm,
}

/// Width and depth of the DGM network and its output form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkConfig {
    /// Units per layer (the authors: 50).
    pub width: usize,
    /// Number of DGM layers (the authors: 3).
    pub layers: usize,
    /// The output form (the authors: `value`).
    pub output: OutputTable,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        let a = Architecture::default();
        NetworkConfig {
            width: a.width,
            layers: a.layers,
            output: OutputTable::default(),
        }
    }
}

impl Config {
    /// The network this configuration trains: `[network]`'s sizes, and for the time-to-go
    /// output the horizon in the network's time unit ([`crate::net::Normalisation::time`]).
    pub fn architecture(&self) -> Architecture {
        Architecture {
            width: self.network.width,
            layers: self.network.layers,
            output: match self.network.output.kind {
                OutputForm::Value => Output::Value,
                OutputForm::TimeToGo => Output::TimeToGo {
                    horizon: self.normalisation().time(self.problem.horizon),
                },
            },
        }
    }
}
