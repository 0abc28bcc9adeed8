//! Probe: a reach value's time to go `tau(s)` at initial states (what its level set says the
//! minimum time is), one per line; with `--line x,y,vx,vy` the value `W(T - h, s)` for `h`
//! from 0 to 6 s instead.
//!
//! `cargo run --release --example reach_probe -- MODEL STATES.csv`
use auv_dgm::control::loaded::load_model;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let model = load_model(Path::new(&args[1]), None)?;
    let level = model.policy.level_set().ok_or("not a reach value")?;
    if args[2] == "--line" {
        let v: Vec<f64> = args[3]
            .split(',')
            .map(|v| v.parse())
            .collect::<Result<_, _>>()?;
        let s = [v[0], v[1], v[2], v[3]];
        for k in 0..=24 {
            let h = k as f64 * 0.25;
            let w = model.policy.values(&[s], level.horizon - h)[0];
            println!("h {h:5.2} W {w:8.4}");
        }
        return Ok(());
    }
    let states = auv_dgm::control::states_csv::read_initial_states(Path::new(&args[2]))?;
    for t in model
        .policy
        .reach_times(&states)
        .ok_or("not a reach value")?
    {
        println!("{t:.4}");
    }
    Ok(())
}
