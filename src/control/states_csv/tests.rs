use super::*;
use crate::control::Protocol;
use crate::model::vehicle::Dynamics;

/// The message with which the CSV `text`, read as `s.csv`, is refused.
fn refusal(text: &str) -> String {
    parse_initial_states(text, Path::new("s.csv"))
        .unwrap_err()
        .to_string()
}

#[test]
fn csv_errors_name_line_and_column() {
    let p = Path::new("s.csv");
    let e = refusal("x,y,vx\n1,2,3\n");
    assert!(e.contains("s.csv:1") && e.contains("`vy`"), "{e}");
    let e = refusal("x,y,vx,vy\n1,2,3,4\n1,abc,3,4\n");
    assert!(
        e.contains("s.csv:3") && e.contains("`y`") && e.contains("abc"),
        "{e}"
    );
    let e = refusal("x,y,vx,vy\n1,2,NaN,4\n");
    assert!(e.contains("s.csv:2") && e.contains("`vx`"), "{e}");
    let e = refusal("x,y,vx,vy\n1,2,3\n");
    assert!(e.contains("s.csv:2") && e.contains("`vy`"), "{e}");
    let s = parse_initial_states("vy,vx,y,x,extra\n4,3,2,1,9\n", p).unwrap();
    assert_eq!(s, vec![[1.0, 2.0, 3.0, 4.0]]);
    assert_eq!(
        outside_domain(
            &[[1.0, 2.0, 3.0, 4.0], [25.0, 0.0, 0.0, 0.0]],
            [[-20.0, 20.0]; 2],
            [-4.0, 4.0]
        ),
        vec![1]
    );
}

/// Rows with a field too many, a header that names a column twice and coordinates far
/// beyond any sea are refused by line and column; a byte-order mark is not part of the
/// header.
#[test]
fn csv_shapes_and_magnitudes_are_checked() {
    let o = Path::new("s.csv");
    let bad = |text: &str| parse_initial_states(text, o).unwrap_err().to_string();
    let e = bad("x,y,vx,vy\n1,2,3,4,5\n");
    assert!(e.contains("s.csv:2") && e.contains("5 fields"), "{e}");
    let e = bad("x,y,vx,vy,x\n1,2,3,4,5\n");
    assert!(
        e.contains("s.csv:1") && e.contains("`x` appears twice"),
        "{e}"
    );
    let e = bad("x,y,vx,vy\n1e160,2,3,4\n");
    assert!(
        e.contains("s.csv:2") && e.contains("`x`") && e.contains("1e8"),
        "{e}"
    );
    let ok = parse_initial_states("\u{feff}x,y,vx,vy\n1,2,3,4\n", o).unwrap();
    assert_eq!(ok, vec![[1.0, 2.0, 3.0, 4.0]]);
    let extra = parse_initial_states("id,x,y,vx,vy\n7,1,2,3,4\n", o).unwrap();
    assert_eq!(extra, vec![[1.0, 2.0, 3.0, 4.0]]);
}

/// A kinematic vehicle's states: the columns `x,y` (velocities 0), written by
/// [`positions_csv`] and read back; velocities in a file are refused for a kinematic model,
/// naming the line; one velocity column without the other is still an error.
#[test]
fn position_only_states_for_the_kinematic_vehicle() {
    let o = Path::new("k.csv");
    let s = parse_initial_states("y,x\n2,1\n-4.5,3\n", o).unwrap();
    assert_eq!(s, vec![[1.0, 2.0, 0.0, 0.0], [3.0, -4.5, 0.0, 0.0]]);
    assert_eq!(parse_initial_states(&positions_csv(&s), o).unwrap(), s);
    let e = parse_initial_states("x,y,vy\n1,2,3\n", o)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`vx`") && e.contains("x,y for a kinematic"),
        "{e}"
    );
    let kin = Protocol {
        dynamics: Dynamics::kinematic(2.0, crate::model::disturbance::Disturbance::None),
        ..Protocol::paper(Dynamics::new(crate::model::disturbance::Disturbance::None))
    };
    let (states, lines) =
        parse_initial_states_with_lines("x,y,vx,vy\n1,2,0,0\n\n3,4,0.5,0\n", o).unwrap();
    let e = kin
        .check_initial_states(&states, &lines, o)
        .unwrap_err()
        .to_string();
    assert!(e.contains("k.csv:4") && e.contains("kinematic"), "{e}");
    kin.check_initial_states(&s, &[2, 3], o).unwrap();
}
