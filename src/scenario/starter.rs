//! `slipwatch new`: a minimal, commented scenario to start from, the way `cargo new`
//! starts a crate.
//!
//! [`create`] writes a folder holding `scenario.toml`, `zones.toml` (an ice sheet across
//! the planned route) and, without a map of the user's, `map.yaml` + `map.pgm` (a small
//! room with a dividing wall, so the route must turn). Start and goal on a user's map are
//! picked from free cells with room for the footprint, far apart and joined by a planned
//! route; the ice goes where the route turns, since a robot coasting straight over ice
//! moves as its wheels say and no camera can see the slip there. The scenario leaves every
//! tuning key at its default (`check` lists them) and carries an `[expect]` that `test`
//! checks. Everything is written into a temporary folder, checked with [`validate`], and
//! only then renamed into place: a refused or failed `new` leaves nothing behind.

use super::validate::validate;
use super::{LoadedScenario, Scenario, Source};
use crate::plan::{self, Plan, path_length};
use crate::world::World;
use std::path::{Component, Path, PathBuf};
use toml_edit::{Array, DocumentMut, Item, Table, value};

/// What [`create`] wrote.
#[derive(Debug, Clone)]
pub struct Created {
    /// The folder, as given.
    pub dir: PathBuf,
    /// Files inside it, in the order written.
    pub files: Vec<PathBuf>,
    pub start: [f64; 3],
    pub goal: [f64; 2],
    /// Length of the planned route, m.
    pub route_m: f64,
}

/// μ of the ice sheet `new` lays across the route.
pub const ICE_FRICTION: f64 = 0.01;
/// Side of the ice sheet, m.
const ICE_SIDE: f64 = 2.0;
/// Longest straight distance between a picked start and goal, m (a short first run).
const MAX_SPAN: f64 = 20.0;
/// Room for the footprint a picked start or goal needs beyond radius + clearance, m.
const PICK_MARGIN: f64 = 0.2;

/// Write a new scenario folder `dir` (its last component names the scenario). With
/// `map`, the scenario uses that map_server YAML (by a path relative to `dir`);
/// without, a generated room. Refuses a `dir` that exists.
pub fn create(dir: &Path, map: Option<&Path>) -> Result<Created, String> {
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .filter(|n| !n.is_empty() && *n != "." && *n != "..")
        .ok_or_else(|| format!("{}: give a folder name for the new scenario", dir.display()))?
        .to_string();
    if dir.symlink_metadata().is_ok() {
        return Err(format!(
            "{}: already exists; `new` writes a fresh folder and never touches existing files",
            dir.display()
        ));
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return Err(format!("{}: no such folder", parent.display()));
    }
    let tmp = parent.join(format!(".{name}.new-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let result = write_into(&tmp, &name, map, &parent);
    let created = match result {
        Ok(c) => c,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    // Refuse, rather than replace, a folder someone made meanwhile.
    if dir.symlink_metadata().is_ok() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(format!(
            "{}: appeared while writing; left alone",
            dir.display()
        ));
    }
    std::fs::rename(&tmp, dir).map_err(|e| {
        let _ = std::fs::remove_dir_all(&tmp);
        format!("{}: {e}", dir.display())
    })?;
    Ok(Created {
        dir: dir.to_path_buf(),
        ..created
    })
}

/// Write every file into `tmp` (a sibling of the final folder, so relative paths hold).
fn write_into(
    tmp: &Path,
    name: &str,
    map: Option<&Path>,
    parent: &Path,
) -> Result<Created, String> {
    let mut files = Vec::new();
    let (map_ref, fixed) = match map {
        Some(m) => (user_map_ref(m, &parent.join(name))?, None),
        None => {
            for (file, bytes) in room_map()? {
                crate::io::write_atomic(&tmp.join(&file), &bytes)
                    .map_err(|e| format!("{}: {e}", tmp.join(&file).display()))?;
                files.push(PathBuf::from(file));
            }
            (
                PathBuf::from("map.yaml"),
                Some(([1.5, 1.5, 0.0], [ROOM_W - 1.5, 1.5])),
            )
        }
    };
    // A first pass without zones gives the world to pick the task from.
    let probe = scenario_text(name, &map_ref, [0.0; 3], [0.0; 2], 60.0, false)?;
    let ls = load_text(tmp, probe)?;
    let world = World::build(&ls).map_err(|e| e.to_string())?;
    let (start, goal, route) = match fixed {
        Some((s, g)) => {
            let plan = plan_between(&ls.scenario, &world, s, g)
                .ok_or("the generated room has no route (a bug: please report it)")?;
            (s, g, plan)
        }
        None => pick_task(&ls.scenario, &world)?,
    };
    let start = [start[0], start[1], heading(&route.path)];
    let traj = plan::trajectory::Trajectory::new(&route.path, &{
        let mut s = ls.scenario.clone();
        s.task.start = start;
        s.task.goal = goal;
        s
    });
    // Room for the drive, the in-place turns and a slow exit from the ice.
    let duration = ((traj.duration() * 1.5 + 15.0) / 5.0).ceil() * 5.0;
    let ice = ice_sheet(&route.path, &world);
    let zones = zones_text(ice)?;
    crate::io::write_atomic(&tmp.join("zones.toml"), zones.as_bytes())
        .map_err(|e| format!("zones.toml: {e}"))?;
    files.push(PathBuf::from("zones.toml"));
    let text = scenario_text(name, &map_ref, start, goal, duration, true)?;
    // What `check` would say, before anything is renamed into place.
    validate(&load_text(tmp, text.clone())?).map_err(|e| joined(&e))?;
    crate::io::write_atomic(&tmp.join("scenario.toml"), text.as_bytes())
        .map_err(|e| format!("scenario.toml: {e}"))?;
    files.push(PathBuf::from("scenario.toml"));
    Ok(Created {
        dir: tmp.to_path_buf(),
        files,
        start,
        goal,
        route_m: route.length,
    })
}

fn joined(errors: &[super::ConfigError]) -> String {
    errors
        .iter()
        .map(|e| e.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

fn load_text(dir: &Path, text: String) -> Result<LoadedScenario, String> {
    LoadedScenario::from_text(
        dir.join("scenario.toml"),
        Source::Dir(dir.to_path_buf()),
        text,
    )
    .map_err(|e| e.to_string())
}

/// The user's map as the scenario in `dir` names it: relative to `dir` when both are
/// relative (so the folder can move with its map), else absolute.
fn user_map_ref(map: &Path, dir: &Path) -> Result<PathBuf, String> {
    if !map.is_file() {
        return Err(format!("{}: no such map YAML", map.display()));
    }
    Ok(relative(map, dir)
        .unwrap_or_else(|| std::fs::canonicalize(map).unwrap_or_else(|_| map.to_path_buf())))
}

/// `target` as seen from folder `from`, when both are relative paths without `..`.
fn relative(target: &Path, from: &Path) -> Option<PathBuf> {
    let plain = |p: &Path| -> Option<Vec<String>> {
        p.components()
            .filter(|c| !matches!(c, Component::CurDir))
            .map(|c| match c {
                Component::Normal(s) => s.to_str().map(String::from),
                _ => None,
            })
            .collect()
    };
    let (t, f) = (plain(target)?, plain(from)?);
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    Some(out)
}

/// Heading of the route's first leg, rad (0 for a route of one point).
fn heading(path: &[[f64; 2]]) -> f64 {
    match path {
        [a, b, ..] => libm::atan2(b[1] - a[1], b[0] - a[0]),
        _ => 0.0,
    }
}

fn plan_between(s: &Scenario, world: &World, start: [f64; 3], goal: [f64; 2]) -> Option<Plan> {
    let mut s = s.clone();
    s.task.start = start;
    s.task.goal = goal;
    plan::plan(&s, world).ok()
}

/// Start and goal on a user's map: lattice points with room for the footprint, the start
/// nearest the map's lower-left corner, the goal the farthest point within [`MAX_SPAN`]
/// that a route reaches. A few starts are tried, since the first may sit in a closed room.
fn pick_task(s: &Scenario, world: &World) -> Result<([f64; 3], [f64; 2], Plan), String> {
    let g = &world.grid;
    let need = s.robot.radius + s.planner.clearance + PICK_MARGIN;
    let step = (g.width_m().max(g.height_m()) / 60.0).max(0.25);
    let (x0, y0) = (g.origin[0], g.origin[1]);
    let mut spots = Vec::new();
    let mut y = y0 + step / 2.0;
    while y < y0 + g.height_m() {
        let mut x = x0 + step / 2.0;
        while x < x0 + g.width_m() {
            if world.clearance(x, y, need) >= need {
                spots.push([x, y]);
            }
            x += step;
        }
        y += step;
    }
    if spots.len() < 2 {
        return Err(format!(
            "the map has no two free places with {need:.2} m of room for the robot \
             (robot.radius + planner.clearance + {PICK_MARGIN} m)"
        ));
    }
    let corner = |p: &[f64; 2]| (p[0] - x0) + (p[1] - y0);
    let mut starts = spots.clone();
    starts.sort_by(|a, b| corner(a).total_cmp(&corner(b)));
    for start in starts.iter().step_by((starts.len() / 8).max(1)).take(8) {
        let dist = |p: &[f64; 2]| (p[0] - start[0]).hypot(p[1] - start[1]);
        let mut goals: Vec<&[f64; 2]> = spots
            .iter()
            .filter(|p| dist(p) <= MAX_SPAN && dist(p) >= 2.0 * ICE_SIDE)
            .collect();
        goals.sort_by(|a, b| dist(b).total_cmp(&dist(a)));
        for goal in goals.into_iter().step_by(7).take(6) {
            let s3 = [start[0], start[1], 0.0];
            if let Some(p) = plan_between(s, world, s3, *goal) {
                return Ok((s3, *goal, p));
            }
        }
    }
    Err(
        "found no start and goal joined by a route on this map; write task.start and \
         task.goal by hand"
            .into(),
    )
}

/// An axis-aligned square of ice centred where the route turns most in its middle half
/// (the midpoint of a straight route), clipped to the map.
fn ice_sheet(path: &[[f64; 2]], world: &World) -> ([f64; 2], [f64; 2]) {
    let total = path_length(path);
    let mut at = point_at(path, total / 2.0);
    let mut best = 0.0;
    let mut along = 0.0;
    for w in path.windows(3) {
        along += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if along < 0.25 * total || along > 0.75 * total {
            continue;
        }
        let a = libm::atan2(w[1][1] - w[0][1], w[1][0] - w[0][0]);
        let b = libm::atan2(w[2][1] - w[1][1], w[2][0] - w[1][0]);
        let turn = libm::remainder(b - a, std::f64::consts::TAU).abs();
        if turn > best {
            best = turn;
            at = w[1];
        }
    }
    let g = &world.grid;
    let h = ICE_SIDE / 2.0;
    let clip = |v: f64, lo: f64, len: f64| v.clamp(lo, lo + len);
    let min = [
        clip(at[0] - h, g.origin[0], g.width_m()),
        clip(at[1] - h, g.origin[1], g.height_m()),
    ];
    let max = [
        clip(at[0] + h, g.origin[0], g.width_m()),
        clip(at[1] + h, g.origin[1], g.height_m()),
    ];
    (round_pt(min), round_pt(max))
}

fn point_at(path: &[[f64; 2]], s: f64) -> [f64; 2] {
    let mut left = s;
    for w in path.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if left <= l && l > 0.0 {
            let f = left / l;
            return [
                w[0][0] + f * (w[1][0] - w[0][0]),
                w[0][1] + f * (w[1][1] - w[0][1]),
            ];
        }
        left -= l;
    }
    path.last().copied().unwrap_or([0.0, 0.0])
}

/// Centimetres: what a person would write.
fn round_pt(p: [f64; 2]) -> [f64; 2] {
    [
        (p[0] * 100.0).round() / 100.0,
        (p[1] * 100.0).round() / 100.0,
    ]
}

fn pair(p: [f64; 2]) -> Array {
    p.iter().copied().collect()
}

fn comment(item: &mut Table, key: &str, text: &str) {
    if let Some(mut k) = item.key_mut(key) {
        k.leaf_decor_mut().set_prefix(text);
    }
}

fn section(doc: &mut DocumentMut, name: &str, text: &str) -> Result<(), String> {
    doc.get_mut(name)
        .and_then(Item::as_table_mut)
        .ok_or_else(|| format!("no [{name}] table (a bug)"))?
        .decor_mut()
        .set_prefix(text);
    Ok(())
}

/// The scenario, written through `toml_edit` so it carries its comments.
fn scenario_text(
    name: &str,
    map: &Path,
    start: [f64; 3],
    goal: [f64; 2],
    duration: f64,
    with_zones: bool,
) -> Result<String, String> {
    let mut doc = DocumentMut::new();
    doc["name"] = value(name);
    doc["seed"] = value(1);
    doc["duration"] = value(duration);
    let top = doc.as_table_mut();
    comment(
        top,
        "name",
        "# A slipwatch scenario, written by `slipwatch new`. Every key left out has a default;\n\
         # `slipwatch check` on this file prints them, with the detector and fault policy.\n\
         # Paths are relative to this file; lengths in m, angles in rad, times in s.\n\
         \n# Outputs go to out/<name>/ (or `run -o DIR`).\n",
    );
    comment(
        top,
        "seed",
        "# Root of every random draw: the same seed gives the same run.\n",
    );
    comment(
        top,
        "duration",
        "# Simulated time limit: the route's time with room to spare.\n",
    );

    doc["map"] = Item::Table(Table::new());
    doc["map"]["yaml"] = value(map.to_string_lossy().as_ref());
    section(
        &mut doc,
        "map",
        "\n# A ROS map_server map (YAML + image); `slipwatch check` on the YAML shows it.\n",
    )?;

    doc["task"] = Item::Table(Table::new());
    doc["task"]["start"] = value(
        start
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect::<Array>(),
    );
    doc["task"]["goal"] = value(pair(round_pt(goal)));
    doc["task"]["cruise_speed"] = value(0.5);
    section(
        &mut doc,
        "task",
        "\n# Where the robot starts (x, y, heading) and where it drives to, at cruise_speed m/s.\n",
    )?;

    if with_zones {
        let mut zones = Array::new();
        zones.push("zones.toml");
        doc["floor"] = Item::Table(Table::new());
        doc["floor"]["zones"] = value(zones);
        section(
            &mut doc,
            "floor",
            "\n# Slippery floor: zone files (rect, circle, polygon or mask zones). The ice in\n\
             # zones.toml lies across the route; the robot does not know it is there.\n",
        )?;
    }

    doc["expect"] = Item::Table(Table::new());
    doc["expect"]["detected"] = value(true);
    doc["expect"]["false_alarm"] = value(false);
    section(
        &mut doc,
        "expect",
        "\n# The detector is CUSUM on the camera's innovations (the default). The paper's\n\
         # detector is one table away:   [detector]  kind = \"threshold\"  threshold = 2.0\n\
         # What the robot does on an alarm:  [detector] on_fault = \"halt\" (default) | \"replan\" | \"continue\"\n\
         \n# Checked by `slipwatch test`: the ice is found, and nothing is flagged before it.\n",
    )?;
    Ok(doc.to_string())
}

fn zones_text((min, max): ([f64; 2], [f64; 2])) -> Result<String, String> {
    let mut doc = DocumentMut::new();
    let mut zone = Table::new();
    zone["name"] = value("ice");
    zone["shape"] = value("rect");
    zone["min"] = value(pair(min));
    zone["max"] = value(pair(max));
    zone["friction"] = value(ICE_FRICTION);
    zone.decor_mut().set_prefix(
        "# Slip zones, written by `slipwatch new`: an ice sheet where the route turns.\n\
         # Shapes: rect (min, max), circle (center, radius), polygon (points), mask (yaml).\n\
         # Optional per zone: active = [t0, t1] (s), incline = { direction, angle }.\n",
    );
    let mut arr = toml_edit::ArrayOfTables::new();
    arr.push(zone);
    doc["zone"] = Item::ArrayOfTables(arr);
    Ok(doc.to_string())
}

/// Width and height of the generated room, m.
const ROOM_W: f64 = 14.0;
const ROOM_H: f64 = 9.0;
const ROOM_RES: f64 = 0.05;

/// The generated room: walls round a 14 × 9 m floor and a wall across its middle from
/// the bottom, leaving a 3 m gap at the top, as `map.pgm` (P5) and `map.yaml`.
fn room_map() -> Result<Vec<(String, Vec<u8>)>, String> {
    let (w, h) = (
        (ROOM_W / ROOM_RES).round() as u32,
        (ROOM_H / ROOM_RES).round() as u32,
    );
    let wall = (0.1 / ROOM_RES).round() as u32;
    let img = image::GrayImage::from_fn(w, h, |x, y| {
        let row_up = h - 1 - y; // image rows run top-down, the map's y bottom-up
        let border = x < wall || y < wall || x >= w - wall || y >= h - wall;
        let divider = (x as f64 * ROOM_RES - ROOM_W / 2.0).abs() < 0.1
            && (row_up as f64 * ROOM_RES) < ROOM_H - 3.0;
        image::Luma([if border || divider { 0 } else { 254 }])
    });
    let mut pgm = Vec::new();
    image::codecs::pnm::PnmEncoder::new(&mut pgm)
        .with_subtype(image::codecs::pnm::PnmSubtype::Graymap(
            image::codecs::pnm::SampleEncoding::Binary,
        ))
        .encode(img.as_raw().as_slice(), w, h, image::ExtendedColorType::L8)
        .map_err(|e| format!("map.pgm: {e}"))?;
    #[derive(serde::Serialize)]
    struct MapYaml {
        image: &'static str,
        mode: &'static str,
        resolution: f64,
        origin: [f64; 3],
        negate: u8,
        occupied_thresh: f64,
        free_thresh: f64,
    }
    let yaml = serde_saphyr::to_string(&MapYaml {
        image: "map.pgm",
        mode: "trinary",
        resolution: ROOM_RES,
        origin: [0.0, 0.0, 0.0],
        negate: 0,
        occupied_thresh: 0.65,
        free_thresh: 0.25,
    })
    .map_err(|e| format!("map.yaml: {e}"))?;
    Ok(vec![
        ("map.pgm".into(), pgm),
        ("map.yaml".into(), yaml.into_bytes()),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_out_of_the_new_folder() {
        assert_eq!(
            relative(Path::new("maps/a.yaml"), Path::new("x")),
            Some(PathBuf::from("../maps/a.yaml"))
        );
        assert_eq!(
            relative(Path::new("./p/maps/a.yaml"), Path::new("p/x")),
            Some(PathBuf::from("../maps/a.yaml"))
        );
        assert_eq!(relative(Path::new("/abs/a.yaml"), Path::new("x")), None);
    }

    #[test]
    fn an_existing_folder_is_refused_and_left_alone() {
        let d = tempfile::tempdir().unwrap();
        let target = d.path().join("mine");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("keep.txt"), "x").unwrap();
        let e = create(&target, None).unwrap_err();
        assert!(e.contains("already exists"), "{e}");
        assert_eq!(
            std::fs::read_to_string(target.join("keep.txt")).unwrap(),
            "x"
        );
        // Nothing else appeared beside it.
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
    }
}
