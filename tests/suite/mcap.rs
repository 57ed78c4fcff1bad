//! `run.mcap` (Foxglove viewer log) read back with the `mcap` crate: channels,
//! schema names and encodings, message counts against the run's own trace,
//! monotonic log time, messages that satisfy their schemas, events on a
//! detection, determinism, and the CLI / scenario switches.

use crate::common::{bin, clean_text, root};
use base64::Engine;
use serde_json::Value;
use slipwatch::run::{LoopOptions, RunData, simulate};
use slipwatch::scenario::{LoadedScenario, Scenario, validate};
use slipwatch::world::World;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn load(rel: &str) -> (Scenario, World) {
    let ls = validate::load(&root().join(rel)).expect("scenario loads");
    let (world, _) = validate::validate(&ls).expect("scenario is valid");
    (ls.scenario, world)
}

/// The paper's case: both wheels on ice at 20 s; detected, halted 2 s later.
fn fault_scenario() -> (Scenario, World) {
    load("tests/scenarios/slip_both.toml")
}

fn run_logged(s: &Scenario, w: &World, path: &Path) -> RunData {
    let opts = LoopOptions {
        mcap: Some(path.to_path_buf()),
        ..LoopOptions::default()
    };
    simulate(s, w, &opts).expect("run completes")
}

struct Read {
    /// topic → (schema name, schema encoding, message encoding, schema JSON)
    channels: BTreeMap<String, (String, String, String, Value)>,
    /// (topic, log time, decoded JSON), in file order.
    messages: Vec<(String, u64, Value)>,
}

fn read(path: &Path) -> Read {
    let bytes = std::fs::read(path).expect("run.mcap exists");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary parses")
        .expect("the file has a summary section");
    let mut channels = BTreeMap::new();
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        let json: Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
        channels.insert(
            ch.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                ch.message_encoding.clone(),
                json,
            ),
        );
    }
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("message stream") {
        let m = m.expect("message parses");
        assert_eq!(m.log_time, m.publish_time);
        let v: Value = serde_json::from_slice(&m.data).expect("message is JSON");
        messages.push((m.channel.topic.clone(), m.log_time, v));
    }
    let stats = summary.stats.expect("statistics record");
    assert_eq!(stats.message_count, messages.len() as u64);
    Read { channels, messages }
}

impl Read {
    fn count(&self, topic: &str) -> usize {
        self.messages.iter().filter(|m| m.0 == topic).count()
    }
    fn of(&self, topic: &str) -> Vec<(u64, &Value)> {
        self.messages
            .iter()
            .filter(|m| m.0 == topic)
            .map(|m| (m.1, &m.2))
            .collect()
    }
}

/// Check `v` against the subset of JSON Schema our schemas use: object
/// properties and required keys, arrays, scalar types, base64 bytes, enums.
fn conforms(v: &Value, schema: &Value, at: &str) -> Result<(), String> {
    if let Some(one_of) = schema.get("oneOf").and_then(Value::as_array) {
        return one_of
            .iter()
            .any(|c| c.get("const") == Some(v))
            .then_some(())
            .ok_or(format!("{at}: {v} is none of the enum values"));
    }
    let ty = &schema["type"];
    let ok = |t: &str| match t {
        "object" => v.is_object(),
        "array" => v.is_array(),
        "number" => v.is_number(),
        "integer" => v.is_u64() || v.is_i64(),
        "string" => v.is_string(),
        "boolean" => v.is_boolean(),
        "null" => v.is_null(),
        _ => false,
    };
    let type_ok = match ty {
        Value::String(t) => ok(t),
        Value::Array(ts) => ts.iter().any(|t| t.as_str().is_some_and(ok)),
        _ => return Err(format!("{at}: schema without a type")),
    };
    if !type_ok {
        return Err(format!("{at}: {v} is not of type {ty}"));
    }
    if schema.get("contentEncoding").and_then(Value::as_str) == Some("base64") {
        base64::engine::general_purpose::STANDARD
            .decode(v.as_str().unwrap_or_default())
            .map_err(|e| format!("{at}: not base64: {e}"))?;
    }
    if let Some(min) = schema.get("minimum").and_then(Value::as_i64)
        && v.as_i64().is_some_and(|x| x < min)
    {
        return Err(format!("{at}: {v} < {min}"));
    }
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        let obj = v.as_object().expect("type checked");
        for key in schema["required"].as_array().into_iter().flatten() {
            let key = key.as_str().unwrap();
            if !obj.contains_key(key) {
                return Err(format!("{at}: missing required field {key}"));
            }
        }
        for (k, val) in obj {
            let sub = props
                .get(k)
                .ok_or(format!("{at}: field {k} is not in the schema"))?;
            conforms(val, sub, &format!("{at}.{k}"))?;
        }
    }
    if let Some(items) = schema.get("items") {
        for (i, item) in v.as_array().expect("type checked").iter().enumerate() {
            conforms(item, items, &format!("{at}[{i}]"))?;
        }
    }
    Ok(())
}

fn b64(v: &Value) -> Vec<u8> {
    base64::engine::general_purpose::STANDARD
        .decode(v.as_str().expect("a base64 string"))
        .expect("valid base64")
}

/// `v` is the number `x`. serde_json's default float parser may miss the
/// correctly rounded value by an ulp (the writer is exact; Foxglove's and
/// Python's parsers are too), hence the relative 1e-15.
#[track_caller]
fn assert_num(v: &Value, x: f64) {
    let a = v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"));
    assert!((a - x).abs() <= 1e-15 * x.abs(), "{a} vs {x}");
}

fn ns(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

#[test]
fn fault_run_log_has_foxglove_channels_counts_and_events() {
    let (s, w) = fault_scenario();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let d = run_logged(&s, &w, &path);
    let sm = &d.summary;
    let det = sm.detection.as_ref().expect("the slip is detected");
    assert!(sm.halted);
    // Only the finished file is left: the temporary name was renamed.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, ["run.mcap"]);

    let r = read(&path);
    // The channels docs/GUIDE.md lists, with Foxglove's schema names.
    let expected = [
        ("/camera/image", "foxglove.CompressedImage"),
        ("/robot/true_pose", "foxglove.PoseInFrame"),
        ("/robot/estimate", "foxglove.PoseInFrame"),
        ("/robot/measured", "foxglove.PoseInFrame"),
        ("/filter/particles", "foxglove.PointCloud"),
        ("/map", "foxglove.Grid"),
        ("/plan/path", "foxglove.SceneUpdate"),
        ("/floor/zones", "foxglove.SceneUpdate"),
        ("/events", "foxglove.Log"),
        ("/camera/annotations", "foxglove.ImageAnnotations"),
        ("/tf", "foxglove.FrameTransform"),
        ("/detector", "slipwatch.Detector"),
        ("/slip_map", "foxglove.Grid"),
    ];
    assert_eq!(r.channels.len(), expected.len());
    for (topic, schema) in expected {
        let (name, schema_enc, msg_enc, json) = r
            .channels
            .get(topic)
            .unwrap_or_else(|| panic!("channel {topic} missing"));
        assert_eq!(name, schema, "{topic}");
        assert_eq!(schema_enc, "jsonschema", "{topic}");
        assert_eq!(msg_enc, "json", "{topic}");
        assert_eq!(json["title"], *schema, "{topic}: schema title");
    }

    // Every message satisfies its channel's schema.
    for (topic, t, v) in &r.messages {
        let schema = &r.channels[topic].3;
        conforms(v, schema, topic).unwrap_or_else(|e| panic!("at {t} ns: {e}"));
    }

    // Log time is simulated time, non-decreasing through the file.
    assert!(r.messages.windows(2).all(|p| p[0].1 <= p[1].1));
    assert_eq!(r.messages.first().unwrap().1, 0);

    // One pose, transform and detector message per step, at that step's time,
    // holding the run's own numbers.
    let steps = sm.steps;
    for topic in ["/robot/true_pose", "/robot/estimate", "/tf", "/detector"] {
        assert_eq!(r.count(topic), steps, "{topic}");
    }
    // The slip map as it grows: every 100th step (and at each replan).
    assert!(
        r.count("/slip_map") >= steps / 100,
        "{}",
        r.count("/slip_map")
    );
    for ((t, v), row) in r.of("/robot/true_pose").iter().zip(&d.rows) {
        assert_eq!(*t, ns(row.t));
        let p = &v["pose"]["position"];
        assert_num(&p["x"], row.true_pose[0]);
        assert_num(&p["y"], row.true_pose[1]);
        let q = &v["pose"]["orientation"];
        let yaw = 2.0 * q["z"].as_f64().unwrap().atan2(q["w"].as_f64().unwrap());
        let dyaw = (yaw - row.true_pose[2] + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        assert!(dyaw.abs() < 1e-9, "yaw {yaw} vs {}", row.true_pose[2]);
        assert_eq!(v["frame_id"], "map");
    }
    for ((t, v), row) in r.of("/detector").iter().zip(&d.rows) {
        assert_eq!(*t, ns(row.t));
        assert_num(&v["score"], row.score);
        assert_num(&v["n_eff"], row.n_eff);
        match row.nis {
            Some(nis) => assert_num(&v["nis"], nis),
            None => assert!(v["nis"].is_null()),
        }
        assert_num(&v["threshold"], d.threshold);
        assert_eq!(v["alarm"].as_bool().unwrap(), row.fault_detected);
    }
    let measured: Vec<_> = d.rows.iter().filter(|r| r.meas.is_some()).collect();
    assert!(!measured.is_empty());
    assert_eq!(r.count("/robot/measured"), measured.len());
    for ((t, v), row) in r.of("/robot/measured").iter().zip(&measured) {
        assert_eq!(*t, ns(row.t));
        let m = row.meas.unwrap();
        assert_num(&v["pose"]["position"]["x"], m[0]);
    }

    // output.every = 1: a frame (with overlays) and the particles every step a frame came.
    assert_eq!(s.output.every, 1);
    let frames = steps - sm.dropped_frames;
    assert_eq!(r.count("/camera/image"), frames);
    assert_eq!(r.count("/camera/annotations"), frames);
    assert_eq!(r.count("/filter/particles"), steps);
    assert_eq!(d.mcap.unwrap().camera_frames as usize, frames);

    // A frame is a JPEG (`output.mcap_image` default) of the camera's size.
    let (_, img) = r.of("/camera/image")[0];
    assert_eq!(img["format"], "jpeg");
    let png = image::load_from_memory_with_format(&b64(&img["data"]), image::ImageFormat::Jpeg)
        .expect("a JPEG");
    let model = slipwatch::camera::Camera::try_new(&s, &w).unwrap();
    assert_eq!(
        (png.width(), png.height()),
        (model.model().width, model.model().height)
    );
    // The overlay marks the true pose at its pixel.
    let (_, ann) = r.of("/camera/annotations")[0];
    let c = &ann["circles"][0]["position"];
    let px = model
        .model()
        .world_to_pixel(d.rows[0].true_pose[0], d.rows[0].true_pose[1]);
    assert_num(&c["x"], px[0]);
    assert_num(&c["y"], px[1]);

    // Particles: 16-byte points, as many as the filter has (1000 ≤ the cap).
    let (_, pc) = r.of("/filter/particles")[0];
    assert_eq!(pc["point_stride"], 16);
    assert_eq!(b64(&pc["data"]).len(), 16 * s.filter.particles);

    // The map once, at t = 0, cell for cell.
    let maps = r.of("/map");
    assert_eq!(maps.len(), 1);
    let (t, g) = maps[0];
    assert_eq!(t, 0);
    assert_eq!(g["column_count"], w.grid.width);
    assert_num(&g["cell_size"]["x"], w.grid.resolution);
    let cells = b64(&g["data"]);
    assert_eq!(cells.len(), w.grid.width * w.grid.height);
    assert!(
        cells
            .iter()
            .zip(&w.grid.values)
            .all(|(a, b)| *a as i8 == *b)
    );

    // The plan at t = 0: the planned path, point for point.
    let paths = r.of("/plan/path");
    assert_eq!(paths.len(), 1);
    let pts = paths[0].1["entities"][0]["lines"][0]["points"]
        .as_array()
        .unwrap();
    assert_eq!(pts.len(), d.plan.path.len());
    assert_num(&pts[0]["x"], d.plan.path[0][0]);

    // Events: the detection at its step's time, then the halt.
    let events = r.of("/events");
    let names: Vec<&str> = events
        .iter()
        .map(|(_, v)| v["name"].as_str().unwrap())
        .collect();
    // After the halt the filter may re-lock onto the camera.
    assert_eq!(names[..2], ["detected", "halted"], "{events:?}");
    assert!(names[2..].iter().all(|n| *n == "relocked"), "{events:?}");
    assert_eq!(events[0].0, ns(det.time_s));
    assert_eq!(events[0].1["level"], 4);
    assert!(
        events[0].1["message"]
            .as_str()
            .unwrap()
            .contains(&format!("step {}", det.step))
    );
}

#[test]
fn zones_appear_as_scene_entities() {
    let (s, w) = load("tests/scenarios/zone_circle.toml");
    let mut s = s;
    s.duration = 1.0;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    run_logged(&s, &w, &path);
    let r = read(&path);
    let zones = r.of("/floor/zones");
    assert_eq!(zones.len(), 1);
    let update = zones[0].1;
    assert_eq!(update["deletions"][0]["type"], 1, "replaces earlier zones");
    let entities = update["entities"].as_array().unwrap();
    assert_eq!(entities.len(), w.friction.zones.len());
    let puddle = entities
        .iter()
        .find(|e| e["id"].as_str().unwrap().ends_with("puddle"))
        .expect("the puddle zone");
    let cyl = &puddle["cylinders"][0];
    assert_num(&cyl["pose"]["position"]["x"], 16.0);
    assert_num(&cyl["size"]["x"], 2.6);
}

#[test]
fn same_seed_same_log_bytes_and_every_thins_frames() {
    let (mut s, w) = load("tests/scenarios/clean.toml");
    s.duration = 2.0;
    s.output.every = 3;
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let d = run_logged(&s, &w, &a);
    run_logged(&s, &w, &b);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());

    let r = read(&a);
    let steps = d.summary.steps;
    assert_eq!(steps, 20);
    assert_eq!(r.count("/robot/true_pose"), steps);
    // Steps 3, 6, …, 18: frames and particles every 3rd step only.
    let logged: Vec<u64> = r.of("/filter/particles").iter().map(|m| m.0).collect();
    let want: Vec<u64> = (3..=steps)
        .step_by(3)
        .map(|k| ns(k as f64 * s.dt))
        .collect();
    assert_eq!(logged, want);
    assert_eq!(
        r.count("/camera/image"),
        want.len() - d.summary.dropped_frames.min(want.len())
    );
    // No fault, no alarm: no events.
    assert!(d.summary.detection.is_none());
    assert_eq!(r.count("/events"), 0);
}

#[test]
fn unwritable_log_path_is_a_clear_error() {
    let (mut s, w) = load("tests/scenarios/clean.toml");
    s.duration = 0.5;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("run.mcap");
    let opts = LoopOptions {
        mcap: Some(path.clone()),
        ..LoopOptions::default()
    };
    let err = simulate(&s, &w, &opts).err().expect("the run fails");
    assert!(err.contains(&path.display().to_string()), "{err}");
    assert!(!dir.path().join("missing").exists());
}

fn slipwatch(args: &[&str]) -> std::process::Output {
    bin().args(args).output().expect("the binary runs")
}

/// A copy of `clean.toml`, 1 s long, with its map path made absolute and `extra` appended.
fn short_scenario(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let text = clean_text().replace("duration = 60.0", "duration = 1.0");
    let p = dir.join(name);
    std::fs::write(&p, format!("{text}\n{extra}")).unwrap();
    p
}

#[test]
fn cli_flag_and_scenario_key_both_write_run_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let scen = short_scenario(dir.path(), "short.toml", "");
    let out = dir.path().join("flag");
    let o = slipwatch(&[
        "run",
        scen.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--frames",
        "none",
        "--log",
        "mcap",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("run.mcap"));
    assert_eq!(read(&out.join("run.mcap")).count("/robot/true_pose"), 10);

    // Without the flag, no log…
    let plain = dir.path().join("plain");
    let o = slipwatch(&["run", scen.to_str().unwrap(), "-o", plain.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(!plain.join("run.mcap").exists());

    // …unless the scenario asks for it.
    let keyed = short_scenario(
        dir.path(),
        "keyed.toml",
        "[output]\nmcap = true\nframes = \"none\"\n",
    );
    let out = dir.path().join("key");
    let o = slipwatch(&["run", keyed.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("run.mcap").exists());

    // A bad flag value is a usage error.
    let o = slipwatch(&["run", scen.to_str().unwrap(), "--log", "rosbag"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn layout_asset_is_json_naming_logged_topics() {
    let text = std::fs::read_to_string(root().join("assets/foxglove_layout.json")).unwrap();
    let v: Value = serde_json::from_str(&text).expect("layout is JSON");
    let panels = v["configById"].as_object().expect("configById");
    for kind in ["Image!", "3D!", "Plot!"] {
        assert!(panels.keys().any(|k| k.starts_with(kind)), "a {kind} panel");
    }
    // Every topic the layout names is one the log writes.
    let topics: Vec<&str> = slipwatch::viewer::TOPICS.iter().map(|t| t.0).collect();
    let mut named = Vec::new();
    collect_topics(&v, &mut named);
    assert!(named.iter().any(|t| t == "/detector"));
    for t in &named {
        assert!(
            topics.contains(&t.as_str()),
            "layout names unknown topic {t}"
        );
    }
}

fn collect_topics(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) if s.starts_with('/') => {
            // Plot paths are `/topic.field`.
            out.push(s.split('.').next().unwrap().to_string());
        }
        Value::Object(m) => {
            for (k, x) in m {
                if k.starts_with('/') {
                    out.push(k.clone());
                }
                collect_topics(x, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| collect_topics(x, out)),
        _ => {}
    }
}

#[test]
fn output_mcap_key_is_off_by_default_and_round_trips() {
    let mut ls = LoadedScenario::embedded_default();
    assert!(!ls.scenario.output.mcap, "off by default");
    ls.scenario.output.mcap = true;
    let text = toml::to_string(&ls.scenario).unwrap();
    let back: Scenario = toml::from_str(&text).unwrap();
    assert!(back.output.mcap);
}

/// The default run's log, every frame in it, stays small: JPEG frames in zstd chunks
/// (a PNG log of the same run is over 200 MB). `mcap_image = "png"` still gives PNGs.
#[test]
fn default_run_log_is_small_and_png_stays_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("default");
    let o = slipwatch(&[
        "run",
        "-o",
        out.to_str().unwrap(),
        "--frames",
        "none",
        "--log",
        "mcap",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    assert!(bytes.len() <= 30_000_000, "{} bytes", bytes.len());
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(!summary.chunk_indexes.is_empty());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let r = read(&out.join("run.mcap"));
    let frames = r.of("/camera/image");
    let steps: u64 =
        serde_json::from_slice::<Value>(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
            ["steps"]
            .as_u64()
            .unwrap();
    assert_eq!(frames.len() as u64, steps, "every frame is in the log");
    assert!(frames.iter().all(|(_, f)| f["format"] == "jpeg"));

    let png = short_scenario(
        dir.path(),
        "png.toml",
        "[output]\nmcap = true\nframes = \"none\"\nmcap_image = \"png\"\n",
    );
    let out = dir.path().join("png");
    let o = slipwatch(&["run", png.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = read(&out.join("run.mcap"));
    let (_, img) = log.of("/camera/image")[0];
    assert_eq!(img["format"], "png");
    image::load_from_memory_with_format(&b64(&img["data"]), image::ImageFormat::Png).unwrap();

    let bad = short_scenario(dir.path(), "bad.toml", "[output]\nmcap_jpeg_quality = 0\n");
    let o = slipwatch(&["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("key `output.mcap_jpeg_quality`"));
}

/// `slipwatch_msgs/msg/Detector` as CDR carries it (header first).
#[derive(serde::Deserialize)]
struct Ros2Detector {
    _stamp_sec: i32,
    _stamp_nanosec: u32,
    _frame_id: String,
    step: u64,
    score: f64,
    _threshold: f64,
    _nis: f64,
    _n_eff: f64,
    alarm: bool,
}

#[test]
fn ros2_form_has_the_ros2_profile_cdr_standard_types_and_the_trace_in_it() {
    let (mut s, w) = fault_scenario();
    s.output.mcap_profile = slipwatch::scenario::McapProfile::Ros2;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let data = run_logged(&s, &w, &path);
    let bytes = std::fs::read(&path).unwrap();
    let mut types = BTreeMap::new();
    let mut detector = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(
            (
                schema.encoding.as_str(),
                m.channel.message_encoding.as_str()
            ),
            ("ros2msg", "cdr")
        );
        types.insert(m.channel.topic.clone(), schema.name.clone());
        if m.channel.topic == "/detector" {
            let d: Ros2Detector = cdr::deserialize(&m.data).expect("a Detector decodes");
            detector.push(d);
        }
    }
    assert_eq!(types["/robot/true_pose"], "geometry_msgs/msg/PoseStamped");
    assert_eq!(types["/map"], "nav_msgs/msg/OccupancyGrid");
    assert_eq!(types["/tf"], "tf2_msgs/msg/TFMessage");
    assert_eq!(
        types["/camera/image/compressed"],
        "sensor_msgs/msg/CompressedImage"
    );
    assert_eq!(types["/events"], "rcl_interfaces/msg/Log");
    assert_eq!(detector.len(), data.rows.len());
    for (d, r) in detector.iter().zip(&data.rows) {
        assert_eq!(
            (d.step as usize, d.score, d.alarm),
            (r.step, r.score, r.fault_detected)
        );
    }
    // The header says which profile: rosbag2 reads MCAP only as `ros2`.
    let profile_at = bytes.windows(4).position(|w| w == b"ros2");
    assert!(profile_at.is_some_and(|i| i < 64), "profile in the header");
}
