//! # auv-dgm
//!
//! Optimal motion planning of a planar AUV in ocean disturbances by solving the
//! Hamilton–Jacobi–Bellman equation with the Deep Galerkin Method (Parras, Apellániz, Zazo,
//! *Sensors* 21(15):5011, 2021).
//!
//! The folders follow the data:
//! - [`model`]: the vehicle, the disturbance fields, obstacles, the problem's scales and the
//!   optimal control problems (a target anywhere, any units; the paper's is one instance);
//! - [`net`]: the DGM value network, its two evaluators (the batched training engine and the
//!   single-point control query) and the kernel room they share;
//! - [`config`]: a run's settings, section by section;
//! - [`control`]: policies, closed-loop simulation, the paper's evaluation, the true optimum and
//!   planning;
//! - [`train`]: sampling, Adam, schedules, observers and the model files (training simulates its
//!   own policy for on-policy points, so it builds on `control`);
//! - [`report`]: the `reproduce` study, the `study` of one mission and their figures;
//! - [`commands`]: each subcommand's work, shared by the command line (the binary's `cli`
//!   module, the only user of `clap`) and the Python bindings.
//!
//! Each layer imports only those above it in this list (`model` ← `net` ← `config` ← `control`
//! ← `train` ← `report` ← `commands`), never the reverse (`tests/layers.rs` checks it).
#![warn(missing_docs)]
// Numeric kernels index several arrays in lock-step; index loops say that most plainly.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod checkpoint;
pub mod commands;
pub mod config;
pub mod control;
pub mod error;
pub mod fsutil;
pub mod model;
pub mod net;
pub mod progress;
pub mod reference;
pub mod report;
pub mod shipped;
pub mod train;

pub use error::{Error, Result};
