//! Probe: a network's value `V(t, x, y, 0, 0)` on a line of positions at a few times, and the
//! closed-loop control there (what a trained minimum-time value looks like).
//!
//! `cargo run --release --example value_probe -- MODEL [x0,x1,...]` (the positions on the
//! x axis from the model's target; default 0, 1, 3, 5, 7 m; times 0, 2.5, 5, 7.5, 9.5 s).
use auv_dgm::control::loaded::load_model;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let model = load_model(Path::new(&args[1]), None)?;
    let xs: Vec<f64> = match args.get(2) {
        Some(a) => a.split(',').map(|v| v.parse()).collect::<Result<_, _>>()?,
        None => vec![0.0, 1.0, 3.0, 5.0, 7.0],
    };
    let target = model.protocol.target;
    let states: Vec<[f64; 4]> = xs
        .iter()
        .map(|x| [target[0] + x, target[1], 0.0, 0.0])
        .collect();
    println!("x (m) from the target: {xs:?}");
    for t in [0.0, 2.5, 5.0, 7.5, 9.5] {
        let v = model.policy.values(&states, t);
        let v: Vec<String> = v.iter().map(|v| format!("{v:8.4}")).collect();
        println!("t = {t:4.1} s: V = {}", v.join(" "));
    }
    Ok(())
}
