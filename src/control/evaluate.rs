//! Evaluation as in the paper's Section 4: closed-loop runs of a policy and of the baseline
//! from many initial states, scored on the surrogate problem (Table 1) and on the original
//! minimum-time problem (Table 2), and their per-state CSV.

use crate::control::policy::Policy;
use crate::control::protocol::Protocol;
use crate::control::score::{Collisions, Comparison, Evaluation, EvaluationRun};
use crate::model::vehicle::State;

/// Evaluates `policy` against the baseline from every initial state.
pub fn evaluate(initial: &[State], protocol: &Protocol, policy: &dyn Policy) -> EvaluationRun {
    let p = protocol.rollout(initial, policy);
    let b = protocol.rollout(initial, &protocol.baseline());
    let (sp, op) = protocol.scores(&p);
    let (sb, ob) = protocol.scores(&b);
    EvaluationRun {
        evaluation: Evaluation {
            surrogate: Comparison::new(sp, sb),
            original: Comparison::new(op, ob),
            collisions: Collisions::of(&p, &b),
            certificates: None,
        },
        policy: p,
        baseline: b,
    }
}

/// Writes per-state results as CSV (`collided_dgm`, `collided_baseline`: 1 where the
/// trajectory touched an obstacle); with the optimum (`evaluate --optimal`) more columns,
/// `J_surrogate_optimal` and `T_reach_optimal`, and the optimiser's certificate
/// (`optimum_gradient_norm`, `optimum_starts`, `optimum_starts_agreeing`, `optimum_spread`,
/// `optimum_closest_one_step_sooner` in m, empty where there is no such check).
pub fn per_state_csv(initial: &[State], evaluation: &Evaluation) -> String {
    let (sur, ori) = (&evaluation.surrogate, &evaluation.original);
    let optimum = sur.J_optimal.as_ref().zip(ori.J_optimal.as_ref());
    let col = &evaluation.collisions;
    let mut out = String::from(
        "index,x,y,vx,vy,J_surrogate_dgm,J_surrogate_baseline,T_reach_dgm,T_reach_baseline,collided_dgm,collided_baseline",
    );
    if optimum.is_some() {
        out.push_str(",J_surrogate_optimal,T_reach_optimal");
    }
    let certificates = evaluation
        .certificates
        .as_ref()
        .filter(|_| optimum.is_some());
    if certificates.is_some() {
        out.push_str(",optimum_gradient_norm,optimum_starts,optimum_starts_agreeing,optimum_spread,optimum_closest_one_step_sooner");
    }
    out.push('\n');
    for (i, s) in initial.iter().enumerate() {
        out.push_str(&format!(
            "{i},{},{},{},{},{:.6},{:.6},{:.2},{:.2}",
            s[0],
            s[1],
            s[2],
            s[3],
            sur.J_dgm[i],
            sur.J_baseline[i],
            ori.J_dgm[i],
            ori.J_baseline[i]
        ));
        out.push_str(&format!(
            ",{},{}",
            u8::from(col.dgm_states.contains(&i)),
            u8::from(col.baseline_states.contains(&i))
        ));
        if let Some((js, jo)) = optimum {
            out.push_str(&format!(",{:.6},{:.2}", js[i], jo[i]));
        }
        if let Some(c) = certificates.and_then(|c| c.get(i)) {
            out.push_str(&format!(
                ",{:.3e},{},{},{:.6},{}",
                c.gradient_norm,
                c.starts,
                c.agreeing,
                c.spread,
                c.closest_one_step_sooner
                    .map_or(String::new(), |d| format!("{d:.4}"))
            ));
        }
        out.push('\n');
    }
    out
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_state_csv_adds_the_optimum_when_there_is_one() {
        let states = [[1.0, 2.0, 3.0, 4.0]];
        let ev = Evaluation {
            surrogate: Comparison::new(vec![-0.5], vec![0.25]),
            original: Comparison::new(vec![3.0], vec![4.0]),
            collisions: Collisions {
                baseline: 1,
                baseline_states: vec![0],
                ..Collisions::default()
            },
            certificates: None,
        };
        let text = per_state_csv(&states, &ev);
        assert_eq!(
            text,
            "index,x,y,vx,vy,J_surrogate_dgm,J_surrogate_baseline,T_reach_dgm,T_reach_baseline,collided_dgm,collided_baseline\n\
             0,1,2,3,4,-0.500000,0.250000,3.00,4.00,0,1\n"
        );
        let ev = Evaluation {
            collisions: Collisions::default(),
            surrogate: ev.surrogate.with_optimal(vec![-0.75]),
            original: ev.original.with_optimal(vec![2.5]),
            certificates: Some(vec![crate::control::optimal::Certificate {
                gradient_norm: 1e-3,
                starts: 4,
                agreeing: 3,
                spread: 0.25,
                closest_one_step_sooner: Some(0.5004),
                route_bound: None,
            }]),
        };
        let text = per_state_csv(&states, &ev);
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].ends_with(
            ",collided_baseline,J_surrogate_optimal,T_reach_optimal,optimum_gradient_norm,optimum_starts,optimum_starts_agreeing,optimum_spread,optimum_closest_one_step_sooner"
        ));
        assert_eq!(
            lines[1],
            "0,1,2,3,4,-0.500000,0.250000,3.00,4.00,0,0,-0.750000,2.50,1.000e-3,4,3,0.250000,0.5004"
        );
    }
}
