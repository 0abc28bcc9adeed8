//! Control in closed loop: feedback policies, the simulator that runs them, the paper's
//! evaluation protocol and scores, the initial states they are run from, and the true optimum
//! every policy is measured against.

pub mod evaluate;
pub mod grid_search;
pub mod guard;
pub mod loaded;
pub mod optimal;
pub mod plan;
pub mod policy;
pub mod protocol;
pub mod score;
pub mod simulate;
pub mod states;
pub mod states_csv;
pub mod switching;
pub mod tracking;
pub mod truth;

pub use evaluate::evaluate;
pub use protocol::Protocol;
