//! # auv-dgm
//!
//! Optimal motion planning of a planar AUV in ocean disturbances by solving the
//! Hamilton–Jacobi–Bellman equation with the Deep Galerkin Method (Parras, Apellániz, Zazo,
//! *Sensors* 21(15):5011, 2021).
//!
//! The modules follow the data: vehicle model and disturbance fields → optimal control problems
//! → value network → training → policies → closed-loop simulation → evaluation and reports.
#![warn(missing_docs)]
// Numeric kernels index several arrays in lock-step; index loops say that most plainly.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod disturbance;
pub mod error;
pub mod evaluate;
pub mod fsutil;
pub mod net;
pub mod optimal;
pub mod plots;
pub mod policy;
pub mod problem;
pub mod report;
pub mod sampling;
pub mod simulate;
pub mod train;
pub mod vehicle;

pub use error::{Error, Result};
