//! Control in closed loop: feedback policies, the simulator that runs them, the paper's
//! evaluation protocol and the true optimum every policy is measured against.

pub mod evaluate;
pub mod grid_search;
pub mod guard;
pub mod optimal;
pub mod plan;
pub mod policy;
pub mod simulate;
