//! How far from the obstacles can a vehicle stay at all? For each initial state, the largest
//! clearance `max_u min_k sd(p_k)` over the first `WINDOW` seconds (default 4) that a control
//! sequence in a restricted family keeps (the heading held over `BLOCKS` equal blocks, default
//! 10), found by a seeded random search (20,000 draws) and a shrinking local search (40 rounds
//! of 4,000 uniform perturbations of every heading, half-width 0.5 rad shrinking by 0.9 a
//! round). `sd` is the signed distance to the nearest obstacle and `p_k` the positions of the
//! evaluation's Euler steps, flown through the obstacles (so that the search sees how deep a
//! colliding sequence goes: a negative clearance); the best sequence is then checked with the
//! evaluation's contact rule (every segment). The result is a lower bound on the true largest
//! clearance (the family is restricted): a state whose bound is a few millimetres can be kept
//! off the obstacles only by grazing them; a negative one, that no sequence found avoids them.
//!
//! `cargo run --release --example max_clearance -- MISSION.toml STATES.csv [INDEX ...]`
//! (indices into the states file, 0-based; default: all)
use auv_dgm::config::{Config, Preset};
use auv_dgm::control::simulate::{simulate_controls, simulate_controls_among};
use auv_dgm::control::{protocol::Protocol, states_csv::read_initial_states};
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::model::obstacle::Obstacle;
use auv_dgm::model::vehicle::State;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::path::Path;

/// The headings of the blocks as the evaluation's per-step controls.
fn controls_of(blocks: &[f64], steps: usize) -> Vec<f64> {
    let per = steps.div_ceil(blocks.len());
    (0..steps).map(|k| blocks[k / per]).collect()
}

/// The smallest signed distance to the obstacles along the trajectory of the block headings,
/// flown through the obstacles from the evaluation grid's first time.
fn clearance(protocol: &Protocol, s: &State, blocks: &[f64], steps: usize) -> f64 {
    let grid = &protocol.grid;
    let states = simulate_controls(
        s,
        &controls_of(blocks, steps),
        &protocol.dynamics,
        grid.t0,
        grid.dt,
    );
    let sd = |p: &State| {
        protocol
            .obstacles
            .iter()
            .map(|o: &Obstacle| o.signed_distance([p[0], p[1]]))
            .fold(f64::INFINITY, f64::min)
    };
    states.iter().map(sd).fold(f64::INFINITY, f64::min)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        anyhow::bail!("usage: max_clearance MISSION.toml STATES.csv [INDEX ...]");
    }
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    let config = Config::overlay_file(&base, Path::new(&args[1]))?.into_inner();
    let protocol = Protocol::of(&config);
    let states = read_initial_states(Path::new(&args[2]))?;
    let indices: Vec<usize> = if args.len() > 3 {
        args[3..]
            .iter()
            .map(|a| a.parse())
            .collect::<Result<_, _>>()?
    } else {
        (0..states.len()).collect()
    };
    let nblocks: usize = std::env::var("BLOCKS").map_or(Ok(10), |b| b.parse())?;
    let window: f64 = std::env::var("WINDOW").map_or(Ok(4.0), |w| w.parse())?;
    let steps = (window / protocol.grid.dt).round() as usize;
    for &i in &indices {
        let s = states
            .get(i)
            .ok_or_else(|| anyhow::anyhow!("index {i}: the file has {} states", states.len()))?;
        let pi = std::f64::consts::PI;
        let score = |b: &Vec<f64>| clearance(&protocol, s, b, steps);
        let mut rng = rand::rngs::StdRng::seed_from_u64(i as u64);
        let draws: Vec<Vec<f64>> = (0..20_000)
            .map(|_| (0..nblocks).map(|_| rng.gen_range(-pi..pi)).collect())
            .collect();
        let pick = |cands: Vec<Vec<f64>>| {
            cands
                .into_par_iter()
                .map(|b| (score(&b), b))
                .reduce_with(|a, b| if b.0 > a.0 { b } else { a })
                .expect("candidates")
        };
        let mut best = pick(draws);
        for round in 0..40 {
            let width = 0.5 * 0.9f64.powi(round);
            let cands: Vec<Vec<f64>> = (0..4_000)
                .map(|_| {
                    best.1
                        .iter()
                        .map(|h| h + rng.gen_range(-width..width))
                        .collect()
                })
                .collect();
            let c = pick(cands);
            if c.0 > best.0 {
                best = c;
            }
        }
        let checked = simulate_controls_among(
            s,
            &controls_of(&best.1, steps),
            &protocol.dynamics,
            &protocol.obstacles,
            protocol.grid.t0,
            protocol.grid.dt,
        );
        let contact = if checked.collision.is_some() {
            " (touches under the contact rule)"
        } else {
            ""
        };
        println!(
            "state {i} ({:.3}, {:.3}, {:.3}, {:.3}): largest clearance over {window} s >= {:.4} m{contact}",
            s[0], s[1], s[2], s[3], best.0
        );
    }
    Ok(())
}
