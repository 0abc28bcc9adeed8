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
pub mod cli;
pub mod config;
pub mod control;
pub mod error;
pub mod fsutil;
pub mod model;
pub mod net;
pub mod progress;
pub mod reference;
pub mod report;
pub mod train;

pub use error::{Error, Result};
