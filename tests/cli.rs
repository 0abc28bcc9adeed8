//! Smoke tests of every subcommand with tiny settings, and of bad input at the command line.

mod common;

use common::{auv, fails, ok, s};
use std::path::Path;

const TINY: &str = "[network]\nwidth = 6\nlayers = 1\n[sampling]\ninterior_points = 64\nterminal_points = 32\n[training]\ncheckpoint_every = 3\n";

fn tiny_config(dir: &Path) -> String {
    let p = dir.join("tiny.toml");
    std::fs::write(&p, TINY).unwrap();
    p.display().to_string()
}

#[test]
fn train_resume_evaluate_plan() {
    let d = common::temp_dir("cli_train");
    let cfg = tiny_config(&d);
    let run = d.join("run");
    let out = ok(&auv(&[
        "train",
        "--disturbance",
        "current",
        "--config",
        &cfg,
        "--steps",
        "5",
        "--seed",
        "3",
        "--out",
        &s(&run),
        "--quiet",
    ]));
    assert!(out.contains("trained 5 steps"), "{out}");
    for f in [
        "model.safetensors",
        "checkpoint.safetensors",
        "losses.csv",
        "config.toml",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    assert!(
        std::fs::read_to_string(run.join("config.toml"))
            .unwrap()
            .contains("seed = 3")
    );
    ok(&auv(&[
        "train",
        "--resume",
        &s(&run),
        "--steps",
        "8",
        "--quiet",
    ]));
    assert_eq!(
        std::fs::read_to_string(run.join("losses.csv"))
            .unwrap()
            .lines()
            .count(),
        9
    );
    // Continued with a late learning-rate decay laid over its [training] table.
    let late = d.join("late.toml");
    std::fs::write(
        &late,
        "[training]\nsteps = 12\nfinal_learning_rate = 1e-5\ndecay_start = 8\n",
    )
    .unwrap();
    let out = ok(&auv(&[
        "train",
        "--resume",
        &s(&run),
        "--config",
        &s(&late),
        "--quiet",
    ]));
    assert!(out.contains("trained 12 steps"), "{out}");
    assert!(
        std::fs::read_to_string(run.join("config.toml"))
            .unwrap()
            .contains("decay_start = 8")
    );
    // Changing what the run solves is refused with the file named.
    std::fs::write(&late, "[sampling]\ninterior_points = 9\n").unwrap();
    let err = fails(&auv(&[
        "train",
        "--resume",
        &s(&run),
        "--config",
        &s(&late),
        "--steps",
        "14",
        "--quiet",
    ]));
    assert!(
        err.contains("late.toml") && err.contains("[training]"),
        "{err}"
    );

    let states = d.join("states.csv");
    std::fs::write(&states, "x,y,vx,vy\n1,2,0,0\n-3,4,0.5,-0.5\n30,0,0,0\n").unwrap();
    let json = d.join("eval.json");
    let csv = d.join("eval.csv");
    let model = run.join("model.safetensors");
    let out = ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
        "--csv",
        &s(&csv),
    ]));
    assert!(
        out.contains("outside the training domain") && out.contains("#2"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for part in ["surrogate", "original"] {
        for key in [
            "mean_J_dgm",
            "mean_J_baseline",
            "e",
            "improvement_proportion",
            "J_dgm",
            "J_baseline",
        ] {
            assert!(!v[part][key].is_null(), "{part}.{key} missing");
        }
        assert_eq!(v[part]["J_dgm"].as_array().unwrap().len(), 3);
    }
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 4);

    let plan = d.join("plan.csv");
    let out = ok(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        "-3,2,0.5,0",
        "--csv",
        &s(&plan),
    ]));
    assert!(out.contains("surrogate cost"), "{out}");
    let text = std::fs::read_to_string(&plan).unwrap();
    assert_eq!(text.lines().count(), 1002);
    assert!(text.starts_with("t,x,y,vx,vy,theta,distance,cost_so_far"));
    let out = ok(&auv(&["plan", "--model", &s(&model), "--from", "1,1,0,0"]));
    assert!(out.lines().count() > 1000);
}

#[test]
fn bad_input_is_reported_without_panic_and_nothing_is_overwritten() {
    let d = common::temp_dir("cli_bad");
    let cfg = tiny_config(&d);
    let err = fails(&auv(&[
        "train",
        "--disturbance",
        "tornado",
        "--out",
        &s(&d.join("x")),
    ]));
    assert!(err.contains("tornado") && err.contains("swirl"), "{err}");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[training]\nsteps = 3\nlearning_rat = 0.1\n").unwrap();
    let err = fails(&auv(&[
        "train",
        "--config",
        &s(&bad),
        "--out",
        &s(&d.join("x")),
    ]));
    assert!(
        err.contains("bad.toml") && err.contains("line 3") && err.contains("learning_rat"),
        "{err}"
    );
    std::fs::write(&bad, "[network]\nwidth = \"fifty\"\n").unwrap();
    let err = fails(&auv(&[
        "train",
        "--config",
        &s(&bad),
        "--out",
        &s(&d.join("x")),
    ]));
    assert!(err.contains("bad.toml") && err.contains("width"), "{err}");

    let run = d.join("run");
    ok(&auv(&[
        "train",
        "--config",
        &cfg,
        "--steps",
        "2",
        "--out",
        &s(&run),
        "--quiet",
    ]));
    let model = run.join("model.safetensors");
    let states = d.join("s.csv");
    std::fs::write(&states, "x,y,vx\n1,2,3\n").unwrap();
    let json = d.join("keep.json");
    std::fs::write(&json, "precious").unwrap();
    let err = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    assert!(err.contains("s.csv:1") && err.contains("`vy`"), "{err}");
    std::fs::write(&states, "x,y,vx,vy\n1,2,3,nan\n").unwrap();
    let err = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    assert!(err.contains("s.csv:2") && err.contains("finite"), "{err}");
    // Truncated model.
    let bytes = std::fs::read(&model).unwrap();
    let trunc = d.join("trunc.safetensors");
    std::fs::write(&trunc, &bytes[..bytes.len() - 100]).unwrap();
    std::fs::write(&states, "x,y,vx,vy\n1,2,0,0\n").unwrap();
    let err = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&trunc),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    assert!(err.contains("trunc.safetensors"), "{err}");
    let err = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&d.join("missing.safetensors")),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    assert!(err.contains("missing.safetensors"), "{err}");
    assert_eq!(std::fs::read_to_string(&json).unwrap(), "precious");
    // A second train into the same directory is refused; the model is untouched.
    let err = fails(&auv(&[
        "train",
        "--config",
        &cfg,
        "--steps",
        "2",
        "--out",
        &s(&run),
        "--quiet",
    ]));
    assert!(err.contains("already holds a run"), "{err}");
    assert_eq!(std::fs::read(&model).unwrap(), bytes);
    let err = fails(&auv(&["plan", "--model", &s(&model), "--from", "1,2,3"]));
    assert!(err.contains("--from"), "{err}");
}

#[test]
fn authors_network_needs_a_disturbance_and_evaluates() {
    let r = common::reference_dir();
    let d = common::temp_dir("cli_authors");
    let model = r.join("authors_dgm_constant.safetensors");
    let states = r.join("initial_states.csv");
    let json = d.join("a.json");
    let err = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    assert!(err.contains("--disturbance"), "{err}");
    let out = ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--disturbance",
        "constant",
        "--json",
        &s(&json),
    ]));
    assert!(out.contains("mean J DGM 5.1233"), "{out}");
}

#[test]
fn reproduce_with_authors_and_with_tiny_training() {
    let r = common::reference_dir();
    let d = common::temp_dir("cli_repro");
    let out = ok(&auv(&[
        "reproduce",
        "--authors",
        &s(&r),
        "--out",
        &s(&d.join("authors")),
        "--quiet",
        // The optimum of 300 states would take most of CI's budget; the tiny run below has it.
        "--no-optimal",
    ]));
    assert!(out.contains("report.md"));
    let report = std::fs::read_to_string(d.join("authors/report.md")).unwrap();
    assert!(
        report.contains("| Average J DGM | 5.26 (5.26) | 4.26 (4.26) | 5.12 (5.12) |"),
        "{report}"
    );
    for f in [
        "value_swirl",
        "control_current",
        "trajectories_constant",
        "differences_swirl",
    ] {
        for ext in ["png", "svg"] {
            let p = d.join(format!("authors/figures/{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).unwrap().len() > 10_000,
                "{}",
                p.display()
            );
        }
    }
    let svg = std::fs::read_to_string(d.join("authors/figures/value_swirl.svg")).unwrap();
    assert!(svg.contains("@font-face") && svg.contains("font/ttf;base64"));
    let cfg = tiny_config(&d);
    std::fs::write(&cfg, format!("{TINY}steps = 4\n")).unwrap();
    let small = d.join("s.csv");
    std::fs::write(&small, "x,y,vx,vy\n1,2,0,0\n-3,4,0.5,-0.5\n").unwrap();
    ok(&auv(&[
        "reproduce",
        "--config",
        &cfg,
        "--initial-states",
        &s(&small),
        "--out",
        &s(&d.join("tiny")),
        "--quiet",
    ]));
    let report = std::fs::read_to_string(d.join("tiny/report.md")).unwrap();
    assert!(
        report.contains("Table 1") && report.contains("width = 6") && report.contains("Timings"),
        "{report}"
    );
    assert!(d.join("tiny/figures/losses.png").exists());
    assert!(d.join("tiny/results.json").exists());
    // The trained models are collected under models/, loadable, with their recipe.
    for name in ["swirl", "current", "constant"] {
        let m = d.join(format!("tiny/models/quick_{name}.safetensors"));
        let loaded = auv_dgm::checkpoint::load(&m).unwrap();
        assert_eq!(
            loaded.info.config.unwrap().network.width,
            6,
            "{}",
            m.display()
        );
    }
    // Beside networks trained here: the authors' networks and the shipped `best` ones (both
    // compiled in, on the same problem), the baseline and the optimum, and the reach time of
    // the surrogate optimum.
    assert!(report.contains("Beside the other networks"), "{report}");
    for row in [
        "| swirl | surrogate | ours (quick) |",
        "| swirl | surrogate | authors' DGM |",
        "| constant | reach time | shipped best |",
        "| current | reach time | baseline |",
        "| current | surrogate | optimum |",
    ] {
        assert!(report.contains(row), "{row}: {report}");
    }
    assert!(
        report.contains("reach time of the surrogate-optimal controls"),
        "{report}"
    );
}

#[test]
fn bench_prints_a_median() {
    let out = ok(&auv(&["bench", "--points", "200", "--steps", "2"]));
    let line = out.lines().find(|l| l.starts_with("bench:")).unwrap();
    assert!(
        line.ends_with("s/step") && line.contains("median") && line.contains("GFLOP/s"),
        "{line}"
    );
    let out = ok(&auv(&["--threads", "1", "bench", "--inference"]));
    let line = out.lines().find(|l| l.starts_with("bench:")).unwrap();
    assert!(line.contains("one state: median"), "{line}");
    let batch = out
        .lines()
        .find(|l| l.starts_with("batch of 10000 states"))
        .unwrap_or_else(|| panic!("no batch line in {out}"));
    assert!(
        batch.contains("f32 lane engine") && batch.contains("lanes / rows"),
        "{batch}"
    );
}

/// A reader that leaves early (`auv-dgm ... | head -1`) ends the process by SIGPIPE, as for any
/// Unix tool, not by a panic on the broken pipe.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_process_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_auv-dgm"))
        .args(["--threads", "1", "bench", "--points", "50", "--steps", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(
        out.status.signal(),
        Some(libc::SIGPIPE),
        "{:?}: {stderr}",
        out.status
    );
}

#[test]
fn sample_states_writes_a_reproducible_csv() {
    let d = common::temp_dir("cli_states");
    let (a, b) = (d.join("a.csv"), d.join("b.csv"));
    ok(&auv(&[
        "sample-states",
        "--count",
        "7",
        "--seed",
        "4",
        "--out",
        &s(&a),
    ]));
    ok(&auv(&[
        "sample-states",
        "--count",
        "7",
        "--seed",
        "4",
        "--out",
        &s(&b),
    ]));
    let text = std::fs::read_to_string(&a).unwrap();
    assert_eq!(text, std::fs::read_to_string(&b).unwrap());
    let states = auv_dgm::control::states_csv::read_initial_states(&a).unwrap();
    assert_eq!(states.len(), 7);
    assert!(
        states.iter().all(|s| s[0].abs() <= 8.0
            && s[1].abs() <= 8.0
            && s[2].abs() <= 2.0
            && s[3].abs() <= 2.0)
    );
}

#[test]
fn optimal_and_evaluate_with_optimum() {
    let r = common::reference_dir();
    let d = common::temp_dir("cli_optimal");
    let states = d.join("s.csv");
    std::fs::write(&states, "x,y,vx,vy\n3,-2,0.5,0.5\n-1,4,0,-1\n").unwrap();
    let json = d.join("opt.json");
    let model = r.join("authors_dgm_swirl.safetensors");
    let out = ok(&auv(&[
        "optimal",
        "--disturbance",
        "swirl",
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
        "--model",
        &s(&model),
        "--quiet",
    ]));
    assert!(out.contains("mean optimal surrogate cost"), "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for part in ["surrogate", "original"] {
        assert_eq!(v[part]["J_optimal"].as_array().unwrap().len(), 2);
        assert_eq!(v[part]["controls"].as_array().unwrap().len(), 2);
    }
    assert_eq!(
        v["surrogate"]["controls"][0].as_array().unwrap().len(),
        1000
    );
    let ej = d.join("eval.json");
    let out = ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--disturbance",
        "swirl",
        "--initial-states",
        &s(&states),
        "--json",
        &s(&ej),
        "--csv",
        &s(&d.join("eval.csv")),
        "--optimal",
    ]));
    assert!(out.contains("closes"), "{out}");
    // A tiny network is above the optimum somewhere: the worst states are named.
    assert!(
        out.contains("largest shortfalls against the optimum"),
        "{out}"
    );
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&ej).unwrap()).unwrap();
    for part in ["surrogate", "original"] {
        for key in [
            "mean_J_optimal",
            "J_optimal",
            "gap_dgm",
            "relative_gap_dgm",
            "gap_baseline",
            "relative_gap_baseline",
        ] {
            assert!(!e[part][key].is_null(), "{part}.{key}");
        }
        assert_eq!(
            e[part]["lower_bound_violations"].as_array().unwrap().len(),
            0
        );
    }
    // The per-state CSV carries the optimum beside the two policies.
    let csv = std::fs::read_to_string(d.join("eval.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().ends_with(
        "T_reach_baseline,collided_dgm,collided_baseline,J_surrogate_optimal,T_reach_optimal,\
         optimum_gradient_norm,optimum_starts,optimum_starts_agreeing,optimum_spread,\
         optimum_closest_one_step_sooner"
    ));
    for (i, line) in lines.enumerate() {
        // The last column (the one-step-sooner distance) is empty where there is no check.
        let cols: Vec<f64> = line
            .split(',')
            .map(|c| {
                if c.is_empty() {
                    f64::NAN
                } else {
                    c.parse().unwrap()
                }
            })
            .collect();
        assert_eq!(cols.len(), 18, "{line}");
        // The certificate: a finite gradient norm, at least one start, agreeing starts
        // among them, a non-negative spread.
        assert!(cols[13].is_finite() && cols[13] >= 0.0, "{line}");
        assert!(
            cols[14] >= 1.0 && cols[15] >= 1.0 && cols[15] <= cols[14],
            "{line}"
        );
        assert!(cols[16] >= 0.0, "{line}");
        // No obstacles: no collisions.
        assert_eq!((cols[9], cols[10]), (0.0, 0.0), "{line}");
        let opt = e["original"]["J_optimal"][i].as_f64().unwrap();
        assert!((cols[12] - opt).abs() < 0.006, "{line} vs {opt}");
        let opt = e["surrogate"]["J_optimal"][i].as_f64().unwrap();
        assert!((cols[11] - opt).abs() < 1e-6, "{line} vs {opt}");
    }
}

/// Command lines that used to crash, hang or destroy an input: each fails at once with a
/// message naming the option, and every input is left as it was.
#[test]
fn hostile_command_lines_fail_cleanly_and_keep_their_inputs() {
    let d = common::temp_dir("cli_hostile");
    let e = fails(&auv(&["--threads", "100000", "bench", "--points", "10"]));
    assert!(e.contains("--threads") && e.contains("1024"), "{e}");
    let out = s(&d.join("s.csv"));
    let e = fails(&auv(&[
        "sample-states",
        "--count",
        "1000000000000",
        "--out",
        &out,
    ]));
    assert!(e.contains("--count") && e.contains("10000000"), "{e}");
    let e = fails(&auv(&["bench", "--points", "1000000000000"]));
    assert!(e.contains("--points"), "{e}");
    // A full standard output is an error, not a panic.
    if Path::new("/dev/full").exists() {
        let full = std::fs::File::create("/dev/full").unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_auv-dgm"))
            .args(["sample-states", "--count", "3", "--out", &out])
            .stdout(full)
            .output()
            .unwrap();
        let e = fails(&o);
        assert!(e.contains("standard output"), "{e}");
    }
    // Outputs that name an input.
    let model = d.join("model.safetensors");
    std::fs::copy(
        common::reference_dir().join("authors_dgm_swirl.safetensors"),
        &model,
    )
    .unwrap();
    let states = d.join("states.csv");
    std::fs::write(&states, "x,y,vx,vy\n1,2,0,0\n").unwrap();
    let before = (
        std::fs::read(&model).unwrap(),
        std::fs::read(&states).unwrap(),
    );
    let (m, st) = (s(&model), s(&states));
    let linked = d.join("link.safetensors");
    std::os::unix::fs::symlink(&model, &linked).unwrap();
    let evaluate = |tail: &[&str]| -> Vec<String> {
        let head = [
            "evaluate",
            "--model",
            &m,
            "--disturbance",
            "swirl",
            "--initial-states",
            &st,
        ];
        head.iter().chain(tail).map(|a| a.to_string()).collect()
    };
    let plan = [
        "plan",
        "--model",
        &m,
        "--disturbance",
        "swirl",
        "--from",
        "1,2,0,0",
        "--csv",
    ];
    let optimal = [
        "optimal",
        "--disturbance",
        "swirl",
        "--initial-states",
        &st,
        "--json",
        &st,
    ];
    let link = s(&linked);
    let cases: Vec<(Vec<String>, &str)> = vec![
        (evaluate(&["--json", &m]), "--json"),
        (evaluate(&["--json", &out, "--csv", &st]), "--csv"),
        (evaluate(&["--json", &out, "--csv", &out]), "--csv"),
        (
            plan.iter()
                .chain([&link.as_str()])
                .map(|a| a.to_string())
                .collect(),
            "--csv",
        ),
        (optimal.iter().map(|a| a.to_string()).collect(), "--json"),
    ];
    for (args, flag) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let e = fails(&auv(&args));
        assert!(e.contains(flag) && e.contains("replace"), "{args:?}: {e}");
    }
    assert_eq!(
        (
            std::fs::read(&model).unwrap(),
            std::fs::read(&states).unwrap()
        ),
        before
    );
    // A CSV that is not text is said to be so.
    std::fs::write(&states, b"x,y,vx,vy\n\xff\xfe,1,2,3\n").unwrap();
    let e = fails(&auv(&[
        "optimal",
        "--disturbance",
        "swirl",
        "--initial-states",
        &st,
        "--json",
        &out,
    ]));
    assert!(e.contains("not UTF-8") && !e.contains("path exists"), "{e}");
}

/// The last command-line defects: a start state far beyond any sea, `--resume` with a field
/// it would ignore, and the `best` preset's help (it described an older recipe).
#[test]
fn plan_resume_and_help_say_what_is_true() {
    let e = fails(&auv(&["plan", "--model", "m", "--from", "1e160,0,0,0"]));
    assert!(e.contains("--from") && e.contains("1e8"), "{e}");
    let e = fails(&auv(&[
        "train",
        "--resume",
        "dir",
        "--disturbance",
        "swirl",
    ]));
    assert!(e.contains("--resume") && e.contains("--disturbance"), "{e}");
    // A run's own files are outputs: the --config read may not be one of them.
    let d = common::temp_dir("cli_own_config");
    let own = d.join("config.toml");
    std::fs::write(&own, TINY).unwrap();
    let e = fails(&auv(&[
        "train",
        "--config",
        &s(&own),
        "--out",
        &s(&d),
        "--steps",
        "2",
    ]));
    assert!(e.contains("--config") && e.contains("replace"), "{e}");
    assert_eq!(std::fs::read_to_string(&own).unwrap(), TINY);
    let help = ok(&auv(&["train", "--help"]));
    assert!(
        help.contains("Closest to the optimum")
            && !help.contains("240,000")
            && !help.contains("[`"),
        "{help}"
    );
}

/// A mission with the target elsewhere, other units and obstacles, end to end with tiny
/// settings: `sample-states --config` draws outside the obstacles around the target, `study`
/// trains, evaluates (with the optimum), draws every figure and writes the report; `evaluate`
/// of the model counts collisions and refuses a state inside an obstacle by line; `plan`
/// refuses to start inside one.
#[test]
fn study_of_a_mission_with_obstacles() {
    let d = common::temp_dir("cli_study");
    let mission = d.join("mission.toml");
    std::fs::write(
        &mission,
        format!(
            "{TINY}[vehicle]\nthrust = 0.01\nfriction = 0.005\n\
             [disturbance]\nkind = \"constant\"\nstrength = 0.005\ndirection = 0.78\n\
             [problem]\ntarget = [300.0, -200.0]\ntarget_radius = 50.0\nhorizon = 1000.0\ntime_step = 5.0\n\
             [[problem.obstacles]]\nkind = \"circle\"\ncentre = [0.0, -200.0]\nradius = 100.0\n\
             [[problem.obstacles]]\nkind = \"polygon\"\nvertices = [[500.0, 0.0], [560.0, 0.0], [530.0, 400.0]]\n"
        ),
    )
    .unwrap();
    let states = d.join("states.csv");
    ok(&auv(&[
        "sample-states",
        "--config",
        &s(&mission),
        "--count",
        "6",
        "--seed",
        "2",
        "--out",
        &s(&states),
    ]));
    let rows = common::read_csv(&states);
    assert_eq!(rows.len(), 6);
    for r in &rows {
        // Within 8 L = 800 m of the target, speeds within 2 V = 2 m/s, outside the circle.
        assert!(
            (r[0] - 300.0).abs() <= 800.0 && (r[1] + 200.0).abs() <= 800.0,
            "{r:?}"
        );
        assert!(r[2].abs() <= 2.0 && r[3].abs() <= 2.0);
        assert!(r[0].hypot(r[1] + 200.0) > 100.0);
    }
    // A state that the baseline drives into the circle, to have a collision to count.
    let mut text = std::fs::read_to_string(&states).unwrap();
    text.push_str("-300.0,-200.0,0.0,0.0\n");
    std::fs::write(&states, &text).unwrap();
    let out = d.join("study");
    let said = ok(&auv(&[
        "study",
        "--config",
        &s(&mission),
        "--steps",
        "6",
        "--initial-states",
        &s(&states),
        "--out",
        &s(&out),
        "--quiet",
    ]));
    assert!(said.contains("report.md"), "{said}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for want in [
        "(300, -200) m, reached when d < 50 m",
        "1000 s, 5 s (200 Euler steps)",
        "thrust 0.01 m/s²",
        "time 100 s, speed 1 m/s, length 100 m",
        "obstacle 1: polygon",
        "collision",
        "| collisions |",
        "figures/trajectories.png",
        // The settings with where each value came from.
        "horizon = 1000.0\n",
        "# preset quick, carried into the mission's units",
    ] {
        assert!(report.contains(want), "report lacks `{want}`:\n{report}");
    }
    // A finished study is not written over without --force, and the refusal comes first.
    let before = std::fs::read_to_string(out.join("report.md")).unwrap();
    let e = fails(&auv(&[
        "study",
        "--model",
        &s(&out.join("train/model.safetensors")),
        "--initial-states",
        &s(&states),
        "--out",
        &s(&out),
        "--no-optimal",
        "--quiet",
    ]));
    assert!(e.contains("--force") && e.contains("report.md"), "{e}");
    assert_eq!(
        std::fs::read_to_string(out.join("report.md")).unwrap(),
        before
    );
    for f in [
        "trajectories",
        "value",
        "control",
        "differences",
        "losses",
        "velocity_lag",
    ] {
        for ext in ["png", "svg"] {
            assert!(out.join(format!("figures/{f}.{ext}")).exists(), "{f}.{ext}");
        }
    }
    assert!(report.contains("figures/velocity_lag.png"), "{report}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    // The baseline from (-300, -200) heads east for the target through the circle.
    let base = results["collisions"]["baseline_states"].as_array().unwrap();
    assert!(base.iter().any(|v| v.as_u64() == Some(6)), "{results}");
    assert_eq!(
        results["collisions"]["baseline"].as_u64().unwrap() as usize,
        base.len()
    );
    assert!(results["collisions"]["optimal"].is_u64());
    assert!(results["surrogate"]["J_optimal"].is_array());
    let csv = std::fs::read_to_string(out.join("per_state.csv")).unwrap();
    assert!(csv.lines().nth(7).unwrap().contains(",1,"), "{csv}");
    // The model carries its problem: evaluate and plan take it from the file.
    let model = s(&out.join("train/model.safetensors"));
    let inside = d.join("inside.csv");
    std::fs::write(
        &inside,
        "x,y,vx,vy\n1000.0,0.0,0.0,0.0\n\n10.0,-210.0,0.0,0.0\n",
    )
    .unwrap();
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &model,
        "--initial-states",
        &s(&inside),
        "--json",
        &s(&d.join("e.json")),
    ]));
    assert!(
        e.contains("inside.csv:4") && e.contains("in obstacle 0"),
        "{e}"
    );
    let e = fails(&auv(&["plan", "--model", &model, "--from", "0,-200,0,0"]));
    assert!(e.contains("inside obstacle 0"), "{e}");
    let said = ok(&auv(&[
        "plan",
        "--model",
        &model,
        "--from",
        "-300,-200,0,0",
    ]));
    // 200 steps of 5 s: 201 rows and the header.
    assert_eq!(
        said.lines().filter(|l| l.contains(',')).count(),
        202,
        "{said}"
    );
}

/// `bench --obstacles` prints both medians and their ratio.
#[test]
fn bench_obstacles_prints_both_medians() {
    let out = ok(&auv(&[
        "bench",
        "--points",
        "64",
        "--steps",
        "3",
        "--obstacles",
        "1",
    ]));
    assert!(
        out.contains("no obstacles median")
            && out.contains("10 obstacles median")
            && out.contains("ratio"),
        "{out}"
    );
}

/// A mission in the NorKyst forecast end to end at tiny settings: start states in a ring
/// (in the water), training, evaluation with collisions (running aground), a plan, the model
/// refusing other data under its forecast's name and taking a moved copy (`--current-file`),
/// and the bench of the field's cost.
#[test]
fn a_gridded_mission_from_the_command_line() {
    let dir = common::temp_dir("cli_gridded");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let forecast = dir.join("forecast.nc");
    std::fs::copy(repo.join("data/norkyst800_subset_16Nov2015.nc"), &forecast).unwrap();
    let mission = std::fs::read_to_string(repo.join("missions/norkyst.toml"))
        .unwrap()
        .replace("../data/norkyst800_subset_16Nov2015.nc", "forecast.nc");
    let config = dir.join("mission.toml");
    let tiny = "[network]\nwidth = 6\nlayers = 1\n[training]\ncheckpoint_every = 3\n";
    let mission = mission.replace(
        "[sampling]\n",
        "[sampling]\ninterior_points = 64\nterminal_points = 32\n",
    );
    std::fs::write(&config, mission + tiny).unwrap();
    let states = dir.join("s.csv");
    ok(&auv(&[
        "sample-states",
        "--config",
        &s(&config),
        "--distance",
        "15000,35000",
        "--count",
        "6",
        "--seed",
        "7",
        "--out",
        &s(&states),
    ]));
    let rows = common::read_csv(&states);
    assert_eq!(rows.len(), 6);
    for r in &rows {
        let d = (r[0] + 2_824_000.0).hypot(r[1] + 1_298_000.0);
        assert!((15_000.0..=35_000.0).contains(&d), "{d}");
        assert!(r[2].abs() <= 1.0 && r[3].abs() <= 1.0, "{r:?}");
    }
    let e = fails(&auv(&[
        "sample-states",
        "--config",
        &s(&config),
        "--distance",
        "35000",
        "--out",
        &s(&dir.join("x.csv")),
    ]));
    assert!(e.contains("--distance") && e.contains("`35000`"), "{e}");
    let run = dir.join("run");
    ok(&auv(&[
        "train",
        "--config",
        &s(&config),
        "--steps",
        "3",
        "--out",
        &s(&run),
        "--quiet",
    ]));
    let model = run.join("model.safetensors");
    let json = dir.join("e.json");
    ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    let ev: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(ev["collisions"]["baseline"].as_u64().is_some(), "{ev}");
    let from = format!("{},{},0,0", rows[0][0], rows[0][1]);
    let plan = ok(&auv(&["plan", "--model", &s(&model), "--from", &from]));
    assert_eq!(
        plan.lines().filter(|l| !l.is_empty()).count(),
        1 + 2881 + 1,
        "{}",
        &plan[..200]
    );
    // The forecast moves: refused, then accepted as a moved copy.
    let moved = dir.join("moved.nc");
    std::fs::rename(&forecast, &moved).unwrap();
    let e = fails(&auv(&["plan", "--model", &s(&model), "--from", &from]));
    assert!(e.contains("--current-file"), "{e}");
    ok(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        &from,
        "--current-file",
        &s(&moved),
    ]));
    std::fs::copy(repo.join("data/Arctic20_1to5Feb_2016.nc"), &forecast).unwrap();
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    assert!(e.contains("holds other data"), "{e}");
    std::fs::rename(&moved, &forecast).unwrap();
    // The optimum in the model's own field (no --disturbance), respecting land.
    let one = dir.join("one.csv");
    std::fs::write(
        &one,
        format!("x,y,vx,vy\n{},{},0,0\n", rows[0][0], rows[0][1]),
    )
    .unwrap();
    let oj = dir.join("o.json");
    ok(&auv(&[
        "optimal",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&one),
        "--json",
        &s(&oj),
        "--quiet",
    ]));
    let o: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&oj).unwrap()).unwrap();
    assert!(o["surrogate"]["J_optimal"][0].as_f64().is_some(), "{o}");
    // The dynamic vehicle's certificate names the kinematic route's bound, whose arrival
    // the grid search alone gives.
    let bound = &o["certificates"][0]["route_bound"];
    assert_eq!(bound["acceleration"].as_f64(), Some(100.0), "{o}");
    let arrival = bound["arrival"].as_f64().expect("a route");
    let (m, o1) = (s(&model), s(&one));
    let out = ok(&auv(&[
        "optimal",
        "--model",
        &m,
        "--initial-states",
        &o1,
        "--json",
        &s(&oj),
        "--grid-search",
    ]));
    assert!(out.contains("still-water speed, 2 m/s"), "{out}");
    let g = common::json(&oj);
    assert_eq!(g["grid_search"][0].as_f64(), Some(arrival), "{g}");
    let e = fails(&auv(&[
        "optimal",
        "--initial-states",
        &s(&one),
        "--json",
        &s(&oj),
    ]));
    assert!(e.contains("--disturbance"), "{e}");
    let out = ok(&auv(&[
        "bench",
        "--gridded",
        &s(&config),
        "--points",
        "64",
        "--steps",
        "2",
    ]));
    assert!(
        out.contains("constant field median") && out.contains("ratio"),
        "{out}"
    );
}

/// The kinematic vehicle from the command line: start positions `x,y`, a model whose control
/// is the heading, `evaluate`, `plan --from x,y` and `optimal` on it; velocities refused.
#[test]
fn a_kinematic_mission_from_the_command_line() {
    let dir = common::temp_dir("cli_kinematic");
    let mission = common::tiny_mission("norkyst_kinematic.toml");
    let config = dir.join("mission.toml");
    let tiny = "[network]\nwidth = 6\nlayers = 1\n[training]\ncheckpoint_every = 3\n";
    std::fs::write(&config, mission + tiny).unwrap();
    let states = dir.join("s.csv");
    ok(&auv(&[
        "sample-states",
        "--config",
        &s(&config),
        "--distance",
        "15000,35000",
        "--count",
        "4",
        "--seed",
        "7",
        "--out",
        &s(&states),
    ]));
    let text = std::fs::read_to_string(&states).unwrap();
    assert!(text.starts_with("x,y\n"), "{text}");
    let rows = common::read_csv(&states);
    assert!(rows.iter().all(|r| r.len() == 2), "{rows:?}");
    let run = dir.join("run");
    ok(&auv(&[
        "train",
        "--config",
        &s(&config),
        "--steps",
        "3",
        "--out",
        &s(&run),
        "--quiet",
    ]));
    let model = run.join("model.safetensors");
    // Land left to a guard that is off is refused, naming the field.
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &bad,
        text.replace(
            "[problem]\n",
            "[controller]\nguard_lookahead = 0.0\n\n[problem]\n",
        ) + "[problem.avoidance]\nland = \"guard\"\n",
    )
    .unwrap();
    let e = fails(&auv(&[
        "train",
        "--config",
        &s(&bad),
        "--steps",
        "3",
        "--out",
        &s(&dir.join("bad_run")),
        "--quiet",
    ]));
    assert!(
        e.contains("problem.avoidance.land") && e.contains("guard_lookahead"),
        "{e}"
    );
    // A kinematic vehicle in a forecast: terminal guidance within 3 r, the obstacle guard's
    // look-ahead of 300 s, which the land is left to, the time-to-go output.
    let trained = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(trained.contains("capture_radius = 1500.0"), "{trained}");
    assert!(trained.contains("guard_lookahead = 300.0"), "{trained}");
    assert!(trained.contains("land = \"guard\""), "{trained}");
    assert!(trained.contains("kind = \"time_to_go\""), "{trained}");
    assert!(!trained.contains("objective"), "{trained}");
    let json = dir.join("e.json");
    ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
        "--capture-radius=-1",
    ]));
    assert!(e.contains("--capture-radius"), "{e}");
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
        "--guard-lookahead=inf",
    ]));
    assert!(e.contains("--guard-lookahead"), "{e}");
    let from = format!("{},{}", rows[0][0], rows[0][1]);
    ok(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        &from,
        "--capture-radius",
        "0",
        "--guard-lookahead",
        "0",
    ]));
    let plan = ok(&auv(&["plan", "--model", &s(&model), "--from", &from]));
    // The velocity columns stay 0 along the whole trajectory.
    let lines: Vec<&str> = plan.lines().filter(|l| !l.is_empty()).collect();
    assert_eq!(lines.len(), 1 + 2881 + 1, "{}", &plan[..200]);
    assert!(lines[0].starts_with("t,x,y,vx,vy"), "{}", lines[0]);
    for l in &lines[1..lines.len() - 1] {
        let f: Vec<f64> = l.split(',').take(5).map(|v| v.parse().unwrap()).collect();
        assert_eq!((f[3], f[4]), (0.0, 0.0), "{l}");
    }
    let e = fails(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        &format!("{from},1,0"),
    ]));
    assert!(e.contains("kinematic"), "{e}");
    let moving = dir.join("moving.csv");
    std::fs::write(
        &moving,
        format!("x,y,vx,vy\n{},{},0.5,0\n", rows[0][0], rows[0][1]),
    )
    .unwrap();
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&moving),
        "--json",
        &s(&json),
    ]));
    assert!(e.contains("moving.csv:2") && e.contains("kinematic"), "{e}");
    let one = dir.join("one.csv");
    std::fs::write(&one, format!("x,y\n{},{}\n", rows[1][0], rows[1][1])).unwrap();
    let oj = dir.join("o.json");
    ok(&auv(&[
        "optimal",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&one),
        "--json",
        &s(&oj),
        "--quiet",
    ]));
    let o: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&oj).unwrap()).unwrap();
    assert!(o["original"]["J_optimal"][0].as_f64().is_some(), "{o}");
}

/// The `min-time` preset trains a reach value (its configuration says so), which `evaluate`
/// and `plan` drive by its level-set controller, in closed loop from every state; on-policy
/// points and a time-varying field are refused with the field named.
#[test]
fn a_min_time_network_from_the_command_line() {
    let d = common::temp_dir("cli_min_time");
    let cfg = tiny_config(&d);
    let run = d.join("run");
    let out = ok(&auv(&[
        "train",
        "--preset",
        "min-time",
        "--disturbance",
        "swirl",
        "--config",
        &cfg,
        "--steps",
        "4",
        "--out",
        &s(&run),
        "--quiet",
    ]));
    assert!(out.contains("trained 4 steps"), "{out}");
    let trained = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(trained.contains("objective = \"reach\""), "{trained}");
    let states = d.join("states.csv");
    std::fs::write(&states, "x,y,vx,vy\n1,2,0,0\n-3,4,0.5,-0.5\n").unwrap();
    let json = d.join("eval.json");
    let model = run.join("model.safetensors");
    ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&json),
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["original"]["J_dgm"].as_array().unwrap().len(), 2);
    let out = ok(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        "-3,2,0.5,0",
    ]));
    assert!(out.lines().count() > 1000, "{out}");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[sampling]\ntrajectory_fraction = 0.5\n").unwrap();
    let err = fails(&auv(&[
        "train",
        "--preset",
        "min-time",
        "--config",
        &s(&bad),
        "--steps",
        "2",
        "--out",
        &s(&d.join("bad")),
        "--quiet",
    ]));
    assert!(
        err.contains("sampling.trajectory_fraction") && err.contains("reach"),
        "{err}"
    );
}

/// `config` prints the effective configuration with where each value the file did not set
/// came from; `[controller]` settings switch off at 0; a kinematic vehicle has no dynamic-only
/// settings; numbers in refusals are short.
#[test]
fn config_shows_the_effective_configuration_and_its_origins() {
    let d = common::temp_dir("cli_config");
    let mission = common::repo_dir().join("missions/norkyst_kinematic.toml");
    let out = ok(&auv(&["config", &s(&mission)]));
    for want in [
        "capture_radius = 1500.0  # forecast rule\n",
        "guard_lookahead = 300.0  # forecast rule\n",
        "kind = \"time_to_go\"  # forecast rule\n",
        "land = \"guard\"  # forecast rule\n",
        "distance_threshold = 500.0  # preset quick, carried into the mission's units\n",
        "steps = 36000  # preset quick\n",
        "target_radius = 500.0\n",
        "speed = 2.0\n",
    ] {
        assert!(out.contains(want), "lacks `{want}`:\n{out}");
    }
    assert!(
        !out.contains("friction") && !out.contains("velocity"),
        "{out}"
    );
    // Switched off in the file: kept off, no forecast rule.
    let text = std::fs::read_to_string(&mission).unwrap().replace(
        "../data/",
        &format!("{}/", common::repo_dir().join("data").display()),
    );
    let off = d.join("off.toml");
    std::fs::write(
        &off,
        text.clone() + "\n[controller]\ncapture_radius = 0.0\n",
    )
    .unwrap();
    let out = ok(&auv(&["config", &s(&off)]));
    assert!(out.contains("capture_radius = 0.0\n"), "{out}");
    // A dynamic-only setting for a kinematic vehicle is refused by name.
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        text.replace("speed = 2.0", "speed = 2.0\nfriction = 0.3"),
    )
    .unwrap();
    let e = fails(&auv(&["config", &s(&bad)]));
    assert!(
        e.contains("vehicle.friction") && e.contains("kinematic"),
        "{e}"
    );
    // Short numbers: 1e300, not 300 digits.
    let huge = d.join("huge.toml");
    std::fs::write(&huge, "[vehicle]\nthrust = -1e300\n").unwrap();
    let e = fails(&auv(&["config", &s(&huge)]));
    assert!(e.contains("-1e300") && !e.contains("000000000"), "{e}");
    let e = fails(&auv(&[
        "plan",
        "--model",
        &s(&common::repo_dir().join("models/best_swirl.safetensors")),
        "--from",
        "1e300,0",
    ]));
    assert!(e.contains("`1e300`") && e.contains("--from"), "{e}");
}
