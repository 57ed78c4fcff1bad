//! The step session behind `simulate` (and the Python step API): stepped by hand it
//! gives the same run, a caller's commands drive the wheels, and a fault declared from
//! outside the detector is acted on and scored like the detector's own.

use slipwatch::run::{LoopOptions, Session, simulate, trace};
use slipwatch::scenario::{LoadedScenario, OnFault, Scenario, validate};
use slipwatch::world::World;

fn default() -> (Scenario, World) {
    let ls = LoadedScenario::embedded_default();
    let (world, _) = validate::validate(&ls).expect("default scenario is valid");
    (ls.scenario, world)
}

#[test]
fn a_session_stepped_without_commands_is_the_simulated_run_bit_for_bit() {
    let (s, world) = default();
    let whole = simulate(&s, &world, &LoopOptions::default()).unwrap();
    let mut session = Session::new(&s, &world, &LoopOptions::default(), None).unwrap();
    let mut steps = 0;
    while !session.is_over() {
        let r = session.step(None).unwrap();
        steps += 1;
        assert_eq!(r.step, steps);
    }
    assert!(
        session.step(None).is_err(),
        "a finished run takes no more steps"
    );
    let stepped = session.finish().unwrap();
    assert_eq!(trace::to_csv(&whole.rows), trace::to_csv(&stepped.rows));
    assert_eq!(
        serde_json::to_string(&whole.summary).unwrap(),
        serde_json::to_string(&stepped.summary).unwrap()
    );
}

#[test]
fn commands_given_to_a_step_drive_the_wheels_in_place_of_the_controller() {
    let (s, world) = default();
    let mut session = Session::new(&s, &world, &LoopOptions::default(), None).unwrap();
    let start = session.step(None).unwrap().truth.pose;
    for _ in 0..40 {
        let r = session.step(Some([0.0, 0.0])).unwrap();
        assert_eq!(r.command, [0.0, 0.0]);
    }
    let held = session.step(Some([0.0, 0.0])).unwrap();
    assert!(
        held.truth.pose.distance(&start) < 0.05,
        "held still, moved {} m",
        held.truth.pose.distance(&start)
    );
    // Spinning in place: equal and opposite wheel speeds turn the robot without driving it.
    let before = held.truth.pose;
    let mut last = held;
    for _ in 0..40 {
        last = session.step(Some([-4.0, 4.0])).unwrap();
    }
    assert!(last.sensed.encoders[0] < -3.0 && last.sensed.encoders[1] > 3.0);
    assert!(last.truth.pose.distance(&before) < 0.05);
    assert!((last.truth.pose.theta - before.theta).abs() > 0.3);
}

#[test]
fn a_fault_declared_from_outside_is_latched_acted_on_and_scored_as_a_detection() {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.faults.clear();
    ls.scenario.floor.zones.clear();
    ls.scenario.floor.zone.clear();
    ls.scenario.detector.on_fault = Some(OnFault::Halt);
    let (world, _) = validate::validate(&ls).expect("a fault-free default is valid");
    let s = ls.scenario;
    let mut session = Session::new(&s, &world, &LoopOptions::default(), None).unwrap();
    for _ in 0..50 {
        assert!(!session.step(None).unwrap().detector.alarm);
    }
    session.declare_fault(None);
    let r = session.step(None).unwrap();
    assert!(r.detector.alarm && r.detector.first_alarm);
    assert!(session.step(None).unwrap().detector.alarm, "latched");
    while !session.is_over() {
        session.step(None).unwrap();
    }
    let data = session.finish().unwrap();
    let det = data
        .summary
        .detection
        .as_ref()
        .expect("declared fault recorded");
    assert_eq!(det.step, 51);
    assert!(
        data.summary.false_alarm,
        "no fault was injected: a false alarm"
    );
    assert!(data.summary.halted);
    assert!(!data.summary.goal_reached);
}
