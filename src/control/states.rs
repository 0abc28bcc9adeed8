//! Initial states for evaluation: drawn as the paper's are (in any problem's units, around its
//! target, outside its obstacles), or in a ring at a distance from the target; and the checks
//! every start and query state passes, shared by the command line and the Python bindings.

use crate::config::{Config, MAX_POINTS, Preset};
use crate::control::protocol::Protocol;
use crate::control::states_csv::MAX_STATE_MAGNITUDE;
use crate::error::short;
use crate::model::disturbance::DisturbanceName;
use crate::model::gridded::{GeoMapping, Position};
use crate::model::vehicle::State;
use crate::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How [`sample_states`] draws: the paper's box, a problem's box, or a ring about its target.
#[derive(Debug, Clone, Copy)]
pub enum StateDraw<'a> {
    /// The paper's: `x, y ~ U[-8, 8]` m, `vx, vy ~ U[-2, 2]` m/s.
    Paper,
    /// [`evaluation_states`] of this problem.
    Problem(&'a Config),
    /// [`ring_states`] of this problem at `[lo, hi]` m from its target.
    Ring(&'a Config, [f64; 2]),
}

/// Refuses a number of states outside `1..=MAX_POINTS`, naming `name` (the caller's word for
/// it: `--count`, `count`).
pub fn check_count(count: usize, name: &str) -> Result<()> {
    if (1..=MAX_POINTS).contains(&count) {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("must be between 1 and {MAX_POINTS}, got {count}"),
        ))
    }
}

/// `count` initial states drawn from a ChaCha8 stream of `seed` as `draw` says (what `auv-dgm
/// sample-states` writes and `auv_dgm.sample_states` returns; the caller checks `count` with
/// [`check_count`]). Refuses a ring that is not `0 <= lo < hi`, by name.
pub fn sample_states(draw: StateDraw<'_>, count: usize, seed: u64) -> Result<Vec<State>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    match draw {
        StateDraw::Paper => Ok(paper_initial_states(count, seed)),
        StateDraw::Problem(config) => evaluation_states(config, count, &mut rng),
        StateDraw::Ring(config, [lo, hi]) => {
            if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi) {
                return Err(Error::invalid(
                    "distance",
                    format!(
                        "{}..{}: expected two distances LO,HI (m) with 0 <= LO < HI",
                        short(lo),
                        short(hi)
                    ),
                ));
            }
            ring_states(config, count, [lo, hi], &mut rng)
        }
    }
}

/// The configuration a states draw is laid out in: `file` (a mission, TOML text from
/// `origin`) over the `quick` preset in no field.
pub fn draw_config(text: &str, origin: &std::path::Path) -> Result<Config> {
    Ok(Config::assemble_text(
        &Config::preset(Preset::Quick, DisturbanceName::None),
        Some((text, origin)),
        crate::config::Overrides::default(),
    )?
    .into_inner())
}

/// Initial states drawn as the paper describes (x, y in [-8, 8] m, vx, vy in [-2, 2] m/s) from
/// a ChaCha8 stream of `seed`.
pub fn paper_initial_states(n: usize, seed: u64) -> Vec<State> {
    let paper = Config::preset(Preset::Paper, DisturbanceName::Swirl);
    evaluation_states(&paper, n, &mut ChaCha8Rng::seed_from_u64(seed))
        .expect("the paper's problem has no obstacles")
}

/// `n` states drawn as the paper's evaluation states are, in the units of `config`'s problem
/// ([`crate::model::scales::Scales`]) around its target: `x - x_T, y - y_T ~ U[-8 L, 8 L]`, `vx, vy ~ U[-2 V, 2 V]`
/// (in this order from `rng`), each drawn again while it lies inside an obstacle (at most 1000
/// times, then an error: the obstacles cover that area). For the paper's problem these are
/// exactly `x, y ~ U[-8, 8]`, `vx, vy ~ U[-2, 2]`. A kinematic vehicle's states have
/// `vx = vy = 0` (the velocities are drawn all the same, so the positions do not depend on
/// the vehicle).
pub fn evaluation_states(
    config: &Config,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> crate::Result<Vec<[f64; 4]>> {
    let sc = config.scales();
    let t = config.problem.target;
    let obstacles = &config.obstacles();
    let kinematic = config.vehicle.kinematic_speed().is_some();
    (0..n)
        .map(|_| {
            for _ in 0..1000 {
                let s = [
                    t[0] + sc.length * rng.gen_range(-8.0..8.0),
                    t[1] + sc.length * rng.gen_range(-8.0..8.0),
                    sc.speed * rng.gen_range(-2.0..2.0),
                    sc.speed * rng.gen_range(-2.0..2.0),
                ];
                if crate::model::obstacle::containing(obstacles, [s[0], s[1]]).is_none() {
                    return Ok(if kinematic { [s[0], s[1], 0.0, 0.0] } else { s });
                }
            }
            Err(crate::Error::invalid(
                "problem.obstacles",
                "cover the area the states are drawn from (within 8 L of the target)",
            ))
        })
        .collect()
}

/// `n` start states at a distance `distance = [lo, hi]` (m) from the target: `r` uniform over
/// the ring's area (`r^2 ~ U[lo^2, hi^2]`), the bearing uniform, inside the sampling box and
/// outside every obstacle (land included), drawn again otherwise (up to 10,000 tries each);
/// velocities `vx, vy ~ U[-V/2, V/2]` in the problem's speed scale (below the vehicle's top
/// speed in still water, `2 V` being the box's; 0 for a kinematic vehicle, drawn all the same).
pub fn ring_states(
    config: &Config,
    n: usize,
    distance: [f64; 2],
    rng: &mut ChaCha8Rng,
) -> crate::Result<Vec<[f64; 4]>> {
    let sc = config.scales();
    let t = config.problem.target;
    let obstacles = config.obstacles();
    let kinematic = config.vehicle.kinematic_speed().is_some();
    let [[x0, x1], [y0, y1]] = config.sampling.position_box();
    let (lo2, hi2) = (distance[0].powi(2), distance[1].powi(2));
    (0..n)
        .map(|_| {
            for _ in 0..10_000 {
                let r = rng.gen_range(lo2..hi2).sqrt();
                let a = rng.gen_range(0.0..std::f64::consts::TAU);
                let p = [t[0] + r * a.cos(), t[1] + r * a.sin()];
                let v = [
                    0.5 * sc.speed * rng.gen_range(-1.0..1.0),
                    0.5 * sc.speed * rng.gen_range(-1.0..1.0),
                ];
                let inside = (x0..=x1).contains(&p[0]) && (y0..=y1).contains(&p[1]);
                if inside && crate::model::obstacle::containing(&obstacles, p).is_none() {
                    return Ok(if kinematic {
                        [p[0], p[1], 0.0, 0.0]
                    } else {
                        [p[0], p[1], v[0], v[1]]
                    });
                }
            }
            Err(crate::Error::invalid(
                "--distance",
                format!(
                    "no free position at {} to {} m from the target inside the sampling box in 10,000 tries: widen the ring or the box",
                    distance[0], distance[1]
                ),
            ))
        })
        .collect()
}

/// Refuses states that are empty, more than [`MAX_POINTS`], or not finite within
/// ±[`MAX_STATE_MAGNITUDE`], naming `name[row, column]` (`name (column)` for one state): the
/// check of `plan --from`, every evaluation's states and the Python bindings' queries.
pub fn check_finite(states: &[State], name: &str) -> Result<()> {
    if states.is_empty() {
        return Err(Error::invalid(name, "no states (expected at least one)"));
    }
    check_query(states, name)
}

/// [`check_finite`] for a query of the network, where no states ask for no answers.
pub fn check_query(states: &[State], name: &str) -> Result<()> {
    if states.len() > MAX_POINTS {
        return Err(Error::invalid(
            name,
            format!(
                "{} states, more than the {MAX_POINTS} allowed",
                states.len()
            ),
        ));
    }
    for (i, s) in states.iter().enumerate() {
        if let Some(k) = s
            .iter()
            .position(|v| !(v.is_finite() && v.abs() <= MAX_STATE_MAGNITUDE))
        {
            let column = ["x", "y", "vx", "vy"][k];
            return Err(Error::invalid(
                if states.len() == 1 {
                    format!("{name} ({column})")
                } else {
                    format!("{name}[{i}, {k}] ({column})")
                },
                format!(
                    "`{}` is not a finite number within ±{MAX_STATE_MAGNITUDE:e} (m, m/s)",
                    short(s[k])
                ),
            ));
        }
    }
    Ok(())
}

/// Refuses query times that are not finite, naming `name`.
pub fn check_times(times: &[f64], name: &str) -> Result<()> {
    match times.iter().position(|t| !t.is_finite()) {
        Some(i) => Err(Error::invalid(
            if times.len() == 1 {
                name.to_string()
            } else {
                format!("{name}[{i}]")
            },
            format!("`{}` is not a finite time (s)", times[i]),
        )),
        None => Ok(()),
    }
}

/// Refuses a single start `s0` (named `name`, as the user wrote it) that is not finite, lies
/// inside an obstacle of `protocol`, or has a velocity where the vehicle is kinematic: the
/// checks of `plan --from`, `Model.rollout` and `baseline_rollout`.
pub fn check_start(s0: &State, protocol: &Protocol, name: &str) -> Result<()> {
    check_finite(std::slice::from_ref(s0), name)?;
    if let Some(i) = crate::model::obstacle::containing(&protocol.obstacles, [s0[0], s0[1]]) {
        return Err(Error::invalid(
            name,
            format!(
                "the position lies inside obstacle {i} of the model's problem (problem.obstacles[{i}])"
            ),
        ));
    }
    if protocol.dynamics.is_kinematic() && (s0[2] != 0.0 || s0[3] != 0.0) {
        return Err(Error::invalid(
            name,
            "the model's vehicle is kinematic, its state is the position: give x,y",
        ));
    }
    Ok(())
}

/// A start state from text `x,y,vx,vy` or `x,y` (at rest, or a kinematic vehicle's position),
/// or `lon=..,lat=..` (degrees; then `vx=..,vy=..` may follow) turned into metres by `map` (the
/// forecast's), as `plan --from` takes it, checked by [`check_finite`].
pub fn parse_start(text: &str, map: Option<&GeoMapping>) -> Result<State> {
    if text.contains('=') {
        return parse_lonlat_start(text, map);
    }
    let bad = || {
        Error::invalid(
            "--from",
            format!(
                "`{text}`: expected four numbers x,y,vx,vy (or two, x,y: at rest, or a kinematic vehicle's position)"
            ),
        )
    };
    let vals: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad())?;
    let s = match vals[..] {
        [x, y] => [x, y, 0.0, 0.0],
        [x, y, vx, vy] => [x, y, vx, vy],
        _ => return Err(bad()),
    };
    check_finite(&[s], "--from")?;
    Ok(s)
}

/// The values of `KEY=VALUE,...` text for `keys` (each at most once), refused naming `name`
/// and the text when a part is not `KEY=VALUE`, a key is not one of `keys` or a value is not a
/// number.
fn key_values<const N: usize>(text: &str, keys: [&str; N], name: &str) -> Result<[Option<f64>; N]> {
    let bad = |why: String| Error::invalid(name, format!("`{text}`: {why}"));
    let mut v = [None; N];
    for part in text.split(',') {
        let (key, value) = part
            .split_once('=')
            .ok_or_else(|| bad(format!("`{part}` is not KEY=VALUE")))?;
        let k = keys.iter().position(|n| *n == key.trim()).ok_or_else(|| {
            bad(format!(
                "unknown key `{}` (expected {})",
                key.trim(),
                keys.join(", ")
            ))
        })?;
        v[k] = Some(
            value
                .trim()
                .parse::<f64>()
                .map_err(|_| bad(format!("`{}` is not a number", value.trim())))?,
        );
    }
    Ok(v)
}

/// `lon=..,lat=..[,vx=..,vy=..]` through `map`.
fn parse_lonlat_start(text: &str, map: Option<&GeoMapping>) -> Result<State> {
    let bad = |why: String| Error::invalid("--from", format!("`{text}`: {why}"));
    let v = key_values(text, ["lon", "lat", "vx", "vy"], "--from")?;
    let (Some(lon), Some(lat)) = (v[0], v[1]) else {
        return Err(bad("give both lon= and lat= (degrees)".into()));
    };
    if v[2].is_some() != v[3].is_some() {
        return Err(bad("give vx= and vy= together".into()));
    }
    let map = map.ok_or_else(|| {
        bad("a start in longitude/latitude needs a model trained in a forecast with a map projection; give x,y in metres".into())
    })?;
    let [x, y] = map.to_plane(lon, lat).map_err(|e| bad(e.to_string()))?;
    let s = [x, y, v[2].unwrap_or(0.0), v[3].unwrap_or(0.0)];
    check_finite(&[s], "--from")?;
    Ok(s)
}

/// A target from text, as `--target` takes it: `X,Y` (m) or `lon=..,lat=..` (degrees, turned
/// into metres by the model's forecast: [`Position::in_plane`]); the model checks it
/// ([`crate::config::Config::with_target`]).
pub fn parse_target(text: &str) -> Result<Position> {
    if text.contains('=') {
        let bad = || {
            Error::invalid(
                "--target",
                format!("`{text}`: give both lon= and lat= (degrees)"),
            )
        };
        let [lon, lat] = key_values(text, ["lon", "lat"], "--target")?;
        return Ok(Position::LonLat([
            lon.ok_or_else(bad)?,
            lat.ok_or_else(bad)?,
        ]));
    }
    number_pair(text)
        .filter(|r| r.iter().all(|v| v.is_finite()))
        .map(Position::Plane)
        .ok_or_else(|| {
            Error::invalid(
                "--target",
                format!(
                    "`{text}`: expected a target X,Y (two finite numbers, m) or lon=..,lat=.. (degrees)"
                ),
            )
        })
}

/// Two numbers `A,B` from text (`None` for anything else).
fn number_pair(text: &str) -> Option<[f64; 2]> {
    let r: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .ok()?;
    <[f64; 2]>::try_from(r).ok()
}

/// Two distances `LO,HI` (m) from text, as `sample-states --distance` takes them (checked by
/// [`sample_states`]).
pub fn parse_distance(text: &str) -> Result<[f64; 2]> {
    number_pair(text).ok_or_else(|| {
        Error::invalid(
            "--distance",
            format!("`{text}`: expected two distances LO,HI (m) with 0 <= LO < HI"),
        )
    })
}
