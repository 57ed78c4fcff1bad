//! `slipwatch._native`: the in-process Python bindings of slipwatch (PyO3, stable ABI).
//!
//! The Python package `slipwatch` (`python/slipwatch/`) wraps these functions: it turns
//! the JSON and CSV texts they return into dicts and pandas DataFrames, so the objects a
//! Python user gets are parsed from the very bytes the CLI writes (`summary.json`,
//! `trace.csv`, `runs.csv`). Errors raise `ScenarioError` (loading, validation and
//! overrides: the CLI's `file:line: key: message` lines) or `RunError` (a run that failed).
//!
//! - [`check`], [`run`], [`sweep`]: the CLI's `check`, `run` and `sweep`.
//! - [`Session`]: one run stepped from Python (`slipwatch.Sim`, the Gymnasium environment).
//! - [`evaluate_run`]: one sweep run with a Python detector object in place of the
//!   built-in one; its messages are the external-detector protocol's.

use numpy::PyArrayMethods;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use slipwatch::detect::external::{FrameMsg, Hello, StepMsg};
use slipwatch::detect::{FaultDetector, Output, StepInput, UserDiagnosis};
use slipwatch::run::{LoopOptions, Session as RunSession, StepRecord, trace};
use slipwatch::scenario::{
    ConfigError, ExternalFrames, FramesKind, LoadedScenario, Scenario, validate,
};
use slipwatch::sweep::{Shard, SweepOptions, grid, monte_carlo};
use slipwatch::world::World;
use std::path::PathBuf;

create_exception!(
    _native,
    SlipwatchError,
    PyException,
    "Base of slipwatch's errors."
);
create_exception!(
    _native,
    ScenarioError,
    SlipwatchError,
    "A scenario that does not load or validate (the CLI's file:line: key: message)."
);
create_exception!(
    _native,
    RunError,
    SlipwatchError,
    "A run or sweep that could not complete."
);

fn config_errors(errors: &[ConfigError]) -> PyErr {
    let text = errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n");
    ScenarioError::new_err(text)
}

/// A loaded and validated scenario with its world and warnings.
struct Loaded {
    ls: LoadedScenario,
    world: World,
    warnings: Vec<String>,
}

/// Load `path` (`None`: the embedded default), set the dotted `overrides` (a JSON object,
/// as `[sweep.grid]` sets its keys) and `seed`, and validate.
fn load(path: Option<PathBuf>, seed: Option<u64>, overrides: Option<&str>) -> PyResult<Loaded> {
    let ls = match &path {
        Some(p) => validate::load(p).map_err(|e| config_errors(&e))?,
        None => LoadedScenario::embedded_default(),
    };
    let values = parse_overrides(&ls, overrides)?;
    let (mut ls, world, warnings) = if values.is_empty() {
        let (world, report) = validate::validate(&ls).map_err(|e| config_errors(&e))?;
        (ls, world, report.warnings)
    } else {
        let (ls, world) = grid::with_values(&ls, &values).map_err(|e| config_errors(&e))?;
        (ls, world, Vec::new())
    };
    if let Some(seed) = seed {
        ls.scenario.seed = seed;
    }
    Ok(Loaded {
        ls,
        world,
        warnings: warnings.iter().map(ToString::to_string).collect(),
    })
}

fn parse_overrides(
    ls: &LoadedScenario,
    json: Option<&str>,
) -> PyResult<Vec<(String, toml::Value)>> {
    let Some(json) = json else {
        return Ok(Vec::new());
    };
    let map: serde_json::Map<String, serde_json::Value> = serde_json::from_str(json)
        .map_err(|e| ScenarioError::new_err(format!("overrides: {e}")))?;
    map.into_iter()
        .map(|(k, v)| {
            toml::Value::try_from(&v)
                .map(|t| (k.clone(), t))
                .map_err(|e| config_errors(&[ls.error(&format!("overrides.{k}"), e.to_string())]))
        })
        .collect()
}

/// `slipwatch check`: load and validate; the warnings.
#[pyfunction]
#[pyo3(signature = (path=None, overrides=None))]
fn check(path: Option<PathBuf>, overrides: Option<&str>) -> PyResult<Vec<String>> {
    Ok(load(path, None, overrides)?.warnings)
}

/// `slipwatch run` without writing files: (summary JSON, trace CSV, detector line).
#[pyfunction]
#[pyo3(signature = (path=None, seed=None, overrides=None))]
fn run(
    py: Python<'_>,
    path: Option<PathBuf>,
    seed: Option<u64>,
    overrides: Option<&str>,
) -> PyResult<(String, String, String)> {
    let l = load(path, seed, overrides)?;
    let mut s = l.ls.scenario;
    s.output.frames = FramesKind::None;
    let data = py
        .detach(|| slipwatch::run::simulate(&s, &l.world, &LoopOptions::default()))
        .map_err(RunError::new_err)?;
    Ok((
        summary_json(&data.summary)?,
        trace::to_csv(&data.rows),
        data.detector,
    ))
}

fn summary_json(s: &slipwatch::run::Summary) -> PyResult<String> {
    serde_json::to_string(s).map_err(|e| RunError::new_err(e.to_string()))
}

/// `slipwatch sweep -o out`: the sweep summary as JSON (`runs.csv` is in `out`).
#[pyfunction]
#[pyo3(signature = (path, runs, out, jobs=None, shard=None, overrides=None))]
fn sweep(
    py: Python<'_>,
    path: Option<PathBuf>,
    runs: usize,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<&str>,
    overrides: Option<&str>,
) -> PyResult<String> {
    let l = load(path, None, overrides)?;
    let shard: Option<Shard> = shard
        .map(str::parse)
        .transpose()
        .map_err(ScenarioError::new_err)?;
    let o = SweepOptions {
        runs,
        jobs,
        shard,
        out: Some(out),
        progress: false,
        resume: false,
    };
    let summary = py
        .detach(|| monte_carlo::sweep(&l.ls, &l.world, &o))
        .map_err(RunError::new_err)?;
    serde_json::to_string(&summary).map_err(|e| RunError::new_err(e.to_string()))
}

/// The header of `runs.csv` for scenario `path` (with `overrides`) and the number of
/// points of its `[sweep.grid]` (1 without a grid), each point validated.
#[pyfunction]
#[pyo3(signature = (path=None, overrides=None))]
fn sweep_layout(path: Option<PathBuf>, overrides: Option<&str>) -> PyResult<(String, usize)> {
    let l = load(path, None, overrides)?;
    let keys = grid::keys(&l.ls);
    let points = grid::points(&l.ls, &l.world).map_err(|e| config_errors(&e))?;
    let header = slipwatch::sweep::stats::csv_line(&slipwatch::sweep::stats::csv_header(&keys));
    Ok((String::from_utf8_lossy(&header).into_owned(), points.len()))
}

/// Sweep row `index` of `path` with the Python `detector` object: its `runs.csv` row.
/// With a `[sweep.grid]` the sweep has `per` runs a point, so row `index` is run
/// `index % per` of point `index / per`, as `slipwatch sweep --runs per` lays them out.
#[pyfunction]
#[pyo3(signature = (path, index, detector, overrides=None, per=None))]
fn evaluate_run(
    py: Python<'_>,
    path: Option<PathBuf>,
    index: u64,
    detector: Py<PyAny>,
    overrides: Option<&str>,
    per: Option<u64>,
) -> PyResult<String> {
    let l = load(path, None, overrides)?;
    let points = grid::points(&l.ls, &l.world).map_err(|e| config_errors(&e))?;
    let (at, r) = match per {
        Some(0) => return Err(RunError::new_err("runs per grid point must be at least 1")),
        Some(per) => ((index / per) as usize, index % per),
        None if points.len() == 1 => (0, index),
        None => {
            return Err(RunError::new_err(
                "the scenario has a [sweep.grid]: give the runs per grid point",
            ));
        }
    };
    let Some(point) = points.get(at) else {
        return Err(RunError::new_err(format!(
            "run {index} is beyond the sweep's {} rows",
            points.len() as u64 * per.unwrap_or(1)
        )));
    };
    let base = &point.scenario.scenario;
    let run = monte_carlo::run_scenario(base, r);
    let camera = slipwatch::camera::Camera::model_for(&run, &point.world)
        .map_err(|e| config_errors(&[e]))?;
    let mut hello = serde_json::to_value(Hello::new(&run, &camera))
        .map_err(|e| RunError::new_err(e.to_string()))?;
    hello["type"] = "hello".into();
    let det = PyDetector::new(py, detector, hello)?;
    let failure = det.failure.clone();
    let mut rec = monte_carlo::one_run_with(base, &point.world, r, Box::new(det));
    // A Python exception inside the detector: raise it as itself, not as a row.
    if let Some(e) = failure.lock().ok().and_then(|mut f| f.take()) {
        return Err(e);
    }
    // The row as the sweep numbers and labels it (run `r` of its point).
    rec.index = index;
    rec.grid = point.labels();
    Ok(String::from_utf8_lossy(&slipwatch::sweep::stats::csv_line(&rec.csv_fields())).into_owned())
}

/// What a Python detector's step request carries of the camera frame: its `frames`
/// attribute, as `detector.frames` chooses for an external detector, plus `array`.
#[derive(Clone, Copy, PartialEq)]
enum DetFrames {
    /// `none` (or no attribute): no frame.
    None,
    /// `array`: a numpy `uint8` array H×W×3 (a copy: the detector may keep it).
    Array,
    /// `png` | `raw`: the external protocol's `{encoding, width, height, data}`.
    Encoded(ExternalFrames),
}

impl DetFrames {
    fn of(py: Python<'_>, obj: &Py<PyAny>, name: &str) -> PyResult<Self> {
        let o = obj.bind(py);
        if !o.hasattr("frames")? {
            return Ok(DetFrames::None);
        }
        let v = o.getattr("frames")?;
        if v.is_none() {
            return Ok(DetFrames::None);
        }
        let text: Option<String> = v.extract().ok();
        match text.as_deref() {
            Some("none") => Ok(DetFrames::None),
            Some("array") => Ok(DetFrames::Array),
            Some("png") => Ok(DetFrames::Encoded(ExternalFrames::Png)),
            Some("raw") => Ok(DetFrames::Encoded(ExternalFrames::Raw)),
            _ => Err(pyo3::exceptions::PyValueError::new_err(format!(
                "python detector {name}: frames must be \"none\", \"array\", \"png\" or \"raw\", not {}",
                v.repr().map(|r| r.to_string()).unwrap_or_default()
            ))),
        }
    }

    fn name(self) -> &'static str {
        match self {
            DetFrames::None => "none",
            DetFrames::Array => "array",
            DetFrames::Encoded(ExternalFrames::Png) => "png",
            DetFrames::Encoded(_) => "raw",
        }
    }
}

/// A Python object as a [`FaultDetector`]: `reset(hello)`, `step(request)` answering
/// `{"score", "alarm", "diagnosis"?}`, and `rearm(msg)` (or `reset` again) after a replan.
/// The messages are the external-detector protocol's, as Python dicts.
struct PyDetector {
    obj: Py<PyAny>,
    hello: serde_json::Value,
    loads: Py<PyAny>,
    dumps: Py<PyAny>,
    name: String,
    frames: DetFrames,
    /// The Python exception that ended the run, raised to the caller afterwards.
    failure: std::sync::Arc<std::sync::Mutex<Option<PyErr>>>,
}

impl PyDetector {
    fn new(py: Python<'_>, obj: Py<PyAny>, mut hello: serde_json::Value) -> PyResult<Self> {
        let json = py.import("json")?;
        let name = obj
            .bind(py)
            .get_type()
            .qualname()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "python detector".into());
        let frames = DetFrames::of(py, &obj, &name)?;
        hello["frames"] = frames.name().into();
        let d = PyDetector {
            obj,
            hello,
            loads: json.getattr("loads")?.unbind(),
            dumps: json.getattr("dumps")?.unbind(),
            name,
            frames,
            failure: Default::default(),
        };
        d.call(d.start_method(py), &d.hello, None)?;
        Ok(d)
    }

    /// `hello` when the object has it (the name the external-detector examples use), else
    /// `reset`.
    fn start_method(&self, py: Python<'_>) -> &'static str {
        if self.has(py, "hello") {
            "hello"
        } else {
            "reset"
        }
    }

    fn has(&self, py: Python<'_>, method: &str) -> bool {
        self.obj.bind(py).hasattr(method).unwrap_or(false)
    }

    /// `obj.method(msg)` with `msg` as a Python dict (and `frame`, as a numpy array, as
    /// its `frame`); the answer as JSON.
    fn call(
        &self,
        method: &str,
        msg: &serde_json::Value,
        frame: Option<&image::RgbImage>,
    ) -> PyResult<serde_json::Value> {
        Python::attach(|py| {
            let text = serde_json::to_string(msg).map_err(|e| RunError::new_err(e.to_string()))?;
            let arg = self.loads.bind(py).call1((text,))?;
            if let Some(img) = frame {
                // One copy: the frame is the step loop's, and a detector may keep its array.
                let shape = [img.height() as usize, img.width() as usize, 3];
                let a = numpy::PyArray1::from_slice(py, img.as_raw()).reshape(shape)?;
                arg.set_item("frame", a)?;
            }
            let out = self.obj.bind(py).call_method1(method, (arg,))?;
            let back: String = self.dumps.bind(py).call1((out,))?.extract()?;
            serde_json::from_str(&back).map_err(|e| RunError::new_err(e.to_string()))
        })
    }

    fn fail(&self, at: &str, e: PyErr) -> String {
        let msg = format!("python detector {}: {at}: {e}", self.name);
        if let Ok(mut f) = self.failure.lock() {
            f.get_or_insert(e);
        }
        msg
    }
}

/// What a Python detector's `step` answers.
#[derive(serde::Deserialize)]
struct StepReply {
    score: f64,
    alarm: bool,
    #[serde(default)]
    diagnosis: Option<UserDiagnosis>,
}

impl FaultDetector for PyDetector {
    fn describe(&self) -> String {
        format!("python: {}", self.name)
    }

    fn wants_frames(&self) -> bool {
        self.frames != DetFrames::None
    }

    fn step(&mut self, x: &StepInput) -> Result<Output, String> {
        let at = format!("step {}", x.step);
        let encoded = match (self.frames, x.frame) {
            (DetFrames::Encoded(kind), Some(img)) => FrameMsg::encode(img, kind),
            _ => None,
        };
        let array = x.frame.filter(|_| self.frames == DetFrames::Array);
        let mut msg = serde_json::to_value(StepMsg::new(x, encoded)).map_err(|e| e.to_string())?;
        msg["type"] = "step".into();
        let out = self
            .call("step", &msg, array)
            .map_err(|e| self.fail(&at, e))?;
        let r: StepReply = serde_json::from_value(out).map_err(|e| {
            self.fail(
                &at,
                RunError::new_err(format!(
                    "step must return {{score, alarm, diagnosis?}}: {e}"
                )),
            )
        })?;
        if let Some(d) = r.diagnosis
            && !(0.0..=1.0).contains(&d.confidence)
        {
            let e = RunError::new_err(format!(
                "diagnosis.confidence must be in [0, 1], got {}",
                d.confidence
            ));
            return Err(self.fail(&at, e));
        }
        Ok(Output {
            score: r.score,
            alarm: r.alarm,
            diagnosis: r.diagnosis,
        })
    }

    fn rearm(&mut self, warmup_steps: usize) -> Result<(), String> {
        let (has_rearm, start) =
            Python::attach(|py| (self.has(py, "rearm"), self.start_method(py)));
        let r = if has_rearm {
            let msg = serde_json::json!({"type": "rearm", "warmup_steps": warmup_steps});
            self.call("rearm", &msg, None)
        } else {
            let mut hello = self.hello.clone();
            hello["warmup_steps"] = warmup_steps.into();
            self.call(start, &hello, None)
        };
        r.map(drop).map_err(|e| self.fail("rearm", e))
    }

    fn finish(&mut self, steps: usize) -> Result<(), String> {
        if !Python::attach(|py| self.has(py, "bye")) {
            return Ok(());
        }
        let msg = serde_json::json!({"type": "bye", "steps": steps});
        self.call("bye", &msg, None)
            .map(drop)
            .map_err(|e| self.fail("bye", e))
    }
}

/// What a [`Session`] owns: the scenario and world its run borrows.
struct Owned {
    s: Scenario,
    world: World,
}

/// `None` once the run is finished (its session consumed by `finish`).
type Stepping<'a> = Option<RunSession<'a>>;

self_cell::self_cell!(
    struct Cell {
        owner: Owned,
        #[not_covariant]
        dependent: Stepping,
    }
);

/// One run, stepped from Python (`slipwatch.Sim`).
#[pyclass(unsendable, module = "slipwatch._native")]
struct Session {
    cell: Cell,
    frames: bool,
    dt: f64,
    max_wheel_speed: f64,
    goal: [f64; 2],
    goal_tolerance: f64,
    start: [f64; 3],
    duration: f64,
    /// Camera frame (width, height), px.
    camera: (u32, u32),
    /// The map's extent [min_x, min_y, max_x, max_y], m.
    bounds: [f64; 4],
}

#[pymethods]
impl Session {
    /// Start `path` (`None`: the embedded default) with `seed` and `overrides`. With
    /// `index`, the run is sweep run `index`: its seed, fault and slip zones drawn as the
    /// sweep draws them. `frames`: return each step's camera frame.
    #[new]
    #[pyo3(signature = (path=None, seed=None, overrides=None, frames=false, index=None))]
    fn new(
        path: Option<PathBuf>,
        seed: Option<u64>,
        overrides: Option<&str>,
        frames: bool,
        index: Option<u64>,
    ) -> PyResult<Self> {
        let l = load(path, seed, overrides)?;
        let (s, world) = match index {
            None => (l.ls.scenario, l.world),
            Some(i) => {
                let s = monte_carlo::run_scenario(&l.ls.scenario, i);
                match monte_carlo::run_world(&s, &l.world).map_err(RunError::new_err)? {
                    Some((w, _)) => (s, w),
                    None => (s, l.world),
                }
            }
        };
        let mut s = s;
        s.output.frames = FramesKind::None;
        let (dt, duration) = (s.dt, s.duration);
        let max_wheel_speed = s.robot.max_wheel_speed;
        let (goal, start, goal_tolerance) = (s.task.goal, s.task.start, s.task.goal_tolerance);
        let m =
            slipwatch::camera::Camera::model_for(&s, &world).map_err(|e| config_errors(&[e]))?;
        let camera = (m.width, m.height);
        let bounds = world.grid.bounds();
        // Without `frames`, frames are rendered only where perception reads them.
        let opts = LoopOptions {
            keep_frames: frames,
            ..LoopOptions::default()
        };
        let cell = Cell::try_new(Owned { s, world }, |o| {
            RunSession::new(&o.s, &o.world, &opts, None).map(Some)
        })
        .map_err(RunError::new_err)?;
        Ok(Session {
            cell,
            frames,
            dt,
            max_wheel_speed,
            goal,
            goal_tolerance,
            start,
            duration,
            camera,
            bounds,
        })
    }

    /// One control step: (obs, info). `command`: wheel speeds [left, right] rad/s, or
    /// `None` for the built-in planner and controller.
    #[pyo3(signature = (command=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        command: Option<[f64; 2]>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let mut r = self
            .cell
            .with_dependent_mut(|_, s| s.as_mut().map(|s| s.step(command)))
            .ok_or_else(finished)?
            .map_err(RunError::new_err)?;
        let frame = r.frame.take();
        let obs = self.obs(py, &r)?;
        if self.frames {
            match frame {
                // The frame's own buffer becomes the array's: no copy.
                Some(img) => {
                    let shape = [img.height() as usize, img.width() as usize, 3];
                    let a = numpy::PyArray1::from_vec(py, img.into_raw()).reshape(shape)?;
                    obs.set_item("frame", a)?;
                }
                None => obs.set_item("frame", py.None())?,
            }
        }
        Ok((obs, info(py, &r)?))
    }

    /// The run has ended (goal reached and at rest, stopped for good, or `duration`).
    fn is_over(&self) -> bool {
        self.cell
            .with_dependent(|_, s| s.as_ref().is_none_or(|s| s.is_over()))
    }

    /// Steps taken so far.
    fn steps(&self) -> usize {
        self.cell
            .with_dependent(|_, s| s.as_ref().map_or(0, |s| s.steps()))
    }

    /// Hand a fault declared in Python to the supervisor (acted on at the next step);
    /// `diagnosis` as JSON (`{"kind", "wheel"?, "confidence"}`) in place of the bank's.
    #[pyo3(signature = (diagnosis=None))]
    fn declare_fault(&mut self, diagnosis: Option<&str>) -> PyResult<()> {
        let d = diagnosis
            .map(serde_json::from_str::<UserDiagnosis>)
            .transpose()
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("diagnosis: {e}")))?;
        if let Some(d) = d
            && !(0.0..=1.0).contains(&d.confidence)
        {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "diagnosis.confidence must be in [0, 1], got {}",
                d.confidence
            )));
        }
        self.cell
            .with_dependent_mut(|_, s| {
                s.as_mut()
                    .map(|s| s.declare_fault(d.map(UserDiagnosis::to_diagnosis)))
            })
            .ok_or_else(finished)
    }

    /// End the run and score it: (summary JSON, trace CSV). The session is spent.
    fn finish(&mut self) -> PyResult<(String, String)> {
        let data = self
            .cell
            .with_dependent_mut(|_, s| s.take().map(RunSession::finish))
            .ok_or_else(finished)?
            .map_err(RunError::new_err)?;
        Ok((summary_json(&data.summary)?, trace::to_csv(&data.rows)))
    }

    /// The run's constants: dt, duration, max_wheel_speed, start [x, y, θ], goal [x, y],
    /// goal_tolerance, camera (width, height), bounds (the map's extent [min_x, min_y,
    /// max_x, max_y]).
    fn task<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("dt", self.dt)?;
        d.set_item("duration", self.duration)?;
        d.set_item("max_wheel_speed", self.max_wheel_speed)?;
        d.set_item("start", self.start)?;
        d.set_item("goal", self.goal)?;
        d.set_item("goal_tolerance", self.goal_tolerance)?;
        d.set_item("camera", self.camera)?;
        d.set_item("bounds", self.bounds)?;
        Ok(d)
    }

    /// The planned route (the first plan) as [[x, y], …].
    fn route(&self) -> PyResult<Vec<[f64; 2]>> {
        self.cell
            .with_dependent(|_, s| s.as_ref().map(|s| s.plan().path.clone()))
            .ok_or_else(finished)
    }
}

/// The benchmark's baseline: run `path` to its end stepped from Rust, the same session and
/// steps `Session.step` takes; (steps, seconds spent in the steps). `frames` keeps each
/// step's whole frame, as `Sim(frames=True)` does; `cpu` times the steps by the thread's
/// CPU time instead of the wall clock (the session's loading and planning left out either
/// way).
#[pyfunction]
#[pyo3(signature = (path=None, seed=None, overrides=None, frames=false, cpu=false))]
fn rust_steps(
    py: Python<'_>,
    path: Option<PathBuf>,
    seed: Option<u64>,
    overrides: Option<&str>,
    frames: bool,
    cpu: bool,
) -> PyResult<(usize, f64)> {
    let l = load(path, seed, overrides)?;
    let mut s = l.ls.scenario;
    s.output.frames = FramesKind::None;
    let opts = LoopOptions {
        keep_frames: frames,
        ..LoopOptions::default()
    };
    let clock = if cpu { thread_cpu_time } else { wall_time };
    py.detach(|| {
        let mut session = RunSession::new(&s, &l.world, &opts, None)?;
        let t0 = clock();
        while !session.is_over() {
            std::hint::black_box(session.step(None)?);
        }
        Ok::<_, String>((session.steps(), clock() - t0))
    })
    .map_err(RunError::new_err)
}

/// Seconds on a monotonic wall clock.
fn wall_time() -> f64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64()
}

/// This thread's CPU time, s (what Python's `time.thread_time` reads).
fn thread_cpu_time() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to fill in.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

fn finished() -> PyErr {
    RunError::new_err("the run is finished (result() was called)")
}

impl Session {
    // The dicts' keys are interned: made once, not a new Python string a key a step.
    fn obs<'py>(&self, py: Python<'py>, r: &StepRecord) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item(intern!(py, "step"), r.step)?;
        d.set_item(intern!(py, "t"), r.sensed.t)?;
        d.set_item(intern!(py, "encoders"), r.sensed.encoders)?;
        d.set_item(intern!(py, "commands"), r.command)?;
        d.set_item(intern!(py, "effort"), r.sensed.effort)?;
        match &r.measurement {
            Some(m) => {
                let z = PyDict::new(py);
                z.set_item(intern!(py, "pose"), [m.pose.x, m.pose.y, m.pose.theta])?;
                z.set_item(intern!(py, "cov"), m.cov)?;
                d.set_item(intern!(py, "measurement"), z)?;
            }
            None => d.set_item(intern!(py, "measurement"), py.None())?,
        }
        let f = &r.filter;
        let fd = PyDict::new(py);
        fd.set_item(
            intern!(py, "estimate"),
            [f.estimate.x, f.estimate.y, f.estimate.theta],
        )?;
        fd.set_item(intern!(py, "nis"), f.nis)?;
        fd.set_item(intern!(py, "n_eff"), f.n_eff)?;
        d.set_item(intern!(py, "filter"), fd)?;
        let dd = PyDict::new(py);
        dd.set_item(intern!(py, "score"), r.detector.score)?;
        dd.set_item(intern!(py, "alarm"), r.detector.alarm)?;
        d.set_item(intern!(py, "detector"), dd)?;
        Ok(d)
    }
}

fn info<'py>(py: Python<'py>, r: &StepRecord) -> PyResult<Bound<'py, PyDict>> {
    let t = &r.truth;
    let d = PyDict::new(py);
    d.set_item(intern!(py, "pose"), [t.pose.x, t.pose.y, t.pose.theta])?;
    d.set_item(intern!(py, "velocity"), t.velocity)?;
    d.set_item(intern!(py, "wheel_speeds"), t.wheel_speeds)?;
    d.set_item(intern!(py, "fault_active"), t.fault_active)?;
    d.set_item(intern!(py, "on_slippery_floor"), t.on_slippery_floor)?;
    d.set_item(intern!(py, "contacts"), t.contacts)?;
    d.set_item(intern!(py, "in_contact"), t.in_contact)?;
    d.set_item(intern!(py, "torques"), t.torques)?;
    d.set_item(intern!(py, "effort_delivered"), t.effort_delivered)?;
    Ok(d)
}

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SlipwatchError", m.py().get_type::<SlipwatchError>())?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("RunError", m.py().get_type::<RunError>())?;
    m.add("VERSION", slipwatch::VERSION)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_layout, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_run, m)?)?;
    m.add_function(wrap_pyfunction!(rust_steps, m)?)?;
    m.add_class::<Session>()?;
    Ok(())
}
