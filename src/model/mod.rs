//! The model of the world: the vehicle's dynamics (paper eq. 1), the disturbance fields
//! (eqs. 2–4), the obstacles, the problem's own units, and the optimal control problems posed
//! on them (eqs. 10 and 12).

pub mod disturbance;
pub mod gridded;
pub mod obstacle;
pub mod problem;
pub mod scales;
pub mod target_region;
pub mod vehicle;
