//! The studies and their reports: [`reproduce`] (the paper's whole study from one command,
//! `report.md` with Tables 1 and 2 beside the paper's own numbers), [`study`] (the same for
//! any one mission), their figures ([`plots`]) and the network's values for them ([`fields`]);
//! routes in longitude/latitude for pilots ([`geojson`]).

pub mod fields;
pub mod geojson;
pub mod plots;
pub mod reproduce;
pub mod study;

pub use reproduce::{ReproduceOptions, reproduce};

use crate::model::disturbance::DisturbanceName;

/// The paper's published Tables 1 and 2 (Parras et al. 2021, Section 4.3–4.4), per disturbance:
/// `[mean J DGM, mean J baseline, e, improvement proportion]`, surrogate then original.
pub const PAPER_TABLES: [(DisturbanceName, [f64; 4], [f64; 4]); 3] = [
    (
        DisturbanceName::Swirl,
        [5.26, 6.97, -1.70, 0.84],
        [5.45, 7.68, -2.25, 0.87],
    ),
    (
        DisturbanceName::Current,
        [4.26, 4.64, -0.38, 0.81],
        [4.75, 5.55, -0.80, 0.87],
    ),
    (
        DisturbanceName::Constant,
        [5.12, 6.95, -1.83, 0.83],
        [5.63, 7.81, -2.17, 0.87],
    ),
];
