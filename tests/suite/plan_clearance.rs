//! Routes keep their clearance: on the Nav2 TurtleBot3 sandbox a replanned route ran
//! 0.226 m from a wall cell with a 0.27 m footprint (the chassis then came within 1 cm).

use crate::common::nav2_maps;
use slipwatch::plan::Collider;
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::World;

fn tb3() -> Option<(LoadedScenario, World)> {
    let dir = nav2_maps()?;
    let text = "name = \"tb3\"\n[map]\nyaml = \"tb3_sandbox.yaml\"\nunknown = \"occupied\"\n[task]\nstart = [-2.0, 0.5, 0.0]\ngoal = [2.0, -0.5]\n";
    let ls = LoadedScenario::from_text(dir.join("t.toml"), Source::Dir(dir), text.into()).ok()?;
    let w = World::build(&ls).ok()?;
    Some((ls, w))
}

#[test]
fn a_segment_past_a_wall_corner_is_not_free_for_the_footprint() {
    let Some((ls, w)) = tb3() else {
        slipwatch::shared_data::report_skip("tb3 clearance");
        return;
    };
    let fp = ls.scenario.robot.radius + ls.scenario.planner.clearance;
    let a = [2.1605683335199757, 0.4719557822267784];
    let b = [2.091933186106195, -0.3125475425204715];
    let plain = Collider::new(&w, fp);
    let prep = slipwatch::plan::prep_for(&ls.scenario, &w).unwrap();
    let mid = [2.126, 0.08];
    println!(
        "clearance at mid {:.3}; plain point_free {} segment_free {}; prep point_free {} segment_free {}",
        w.clearance(mid[0], mid[1], 1.0),
        plain.point_free(mid),
        plain.segment_free(a, b),
        prep.collider().point_free(mid),
        prep.collider().segment_free(a, b)
    );
    assert!(!plain.point_free(mid));
    assert!(!prep.collider().point_free(mid));
    assert!(!prep.collider().segment_free(a, b));
}

#[test]
fn the_depot_route_segment_past_a_wall_is_not_free_either() {
    let Some(dir) = nav2_maps() else {
        slipwatch::shared_data::report_skip("depot clearance");
        return;
    };
    let text = "name = \"d\"\n[map]\nyaml = \"depot.yaml\"\nunknown = \"occupied\"\n[task]\nstart = [1.5, 1.5, 0.0]\ngoal = [28.0, 13.5]\n";
    let ls = LoadedScenario::from_text(dir.join("t.toml"), Source::Dir(dir), text.into()).unwrap();
    let w = World::build(&ls).unwrap();
    let fp = ls.scenario.robot.radius + ls.scenario.planner.clearance;
    let (a, b) = (
        [16.344649460313686, 8.023274188030681],
        [16.69963150187777, 8.202142855401448],
    );
    let plain = Collider::new(&w, fp);
    let prep = slipwatch::plan::prep_for(&ls.scenario, &w).unwrap();
    println!(
        "depot: clearance {:.3}; plain segment_free {} prep segment_free {} a free {} b free {}",
        w.clearance(16.50, 8.10, 1.0),
        plain.segment_free(a, b),
        prep.collider().segment_free(a, b),
        prep.collider().point_free(a),
        prep.collider().point_free(b)
    );
    assert!(!prep.collider().segment_free(a, b));
}
