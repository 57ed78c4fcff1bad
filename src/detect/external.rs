//! `kind = "external"`: a user's detector as a child process, in any language, speaking
//! JSON Lines over its stdin and stdout (protocol [`PROTOCOL`], documented in
//! `docs/PLUGINS.md`).
//!
//! The harness writes one [`ToDetector`] object a line — `hello` once, one `step` per
//! control step, `rearm` after a replan, `bye` at the end — and reads one [`FromDetector`]
//! line for `hello` (`ready`) and for each `step` (`result`). stdout carries the protocol
//! only; the child's stderr is kept (its last [`STDERR_LINES`] lines) for error messages.
//!
//! A bad detector fails the run, never the harness: a program that will not start, exits,
//! prints something that is not a message, or takes longer than `step_timeout` to answer
//! gives an error naming the detector, the step and the tail of its stderr. The child is
//! killed and reaped on every path ([`Drop`]). Replies are awaited with a deadline
//! (poll(2) on Unix), stderr is drained by a thread, and large messages (frames) are
//! written by a thread, so a child that stops reading or answering cannot block the loop
//! past the timeout.

use super::plugin::{FaultDetector, Output, StepInput, UserDiagnosis};
use crate::camera::CameraModel;
use crate::scenario::{ExternalFrames, RobotParams, Scenario};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
#[cfg(not(unix))]
use std::sync::mpsc::RecvTimeoutError;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Protocol version, sent in `hello`.
pub const PROTOCOL: u32 = 1;
/// Default `step_timeout`, s.
pub const DEFAULT_STEP_TIMEOUT: f64 = 10.0;
/// The `hello` reply may take at least this long (interpreters start slowly), s.
pub const STARTUP_TIMEOUT: f64 = 10.0;
/// Lines of the child's stderr kept for error messages.
pub const STDERR_LINES: usize = 20;
/// Longest line accepted from the child, bytes.
pub const MAX_LINE: u64 = 1 << 20;
/// How long a finished child may take to exit after `bye` before it is killed.
const EXIT_GRACE: Duration = Duration::from_millis(2000);

/// A pose as [x, y, θ].
pub type PoseArr = [f64; 3];

/// The camera model, as `hello` describes it.
#[derive(Debug, Clone, Serialize)]
pub struct CameraInfo {
    pub width: u32,
    pub height: u32,
    /// World rectangle shown, [min_x, min_y, max_x, max_y] m; pixel (0, 0) is its top-left.
    pub bounds: [f64; 4],
    pub meters_per_pixel: f64,
    /// Frames per control step are one: a frame is taken every `dt`, some may drop.
    pub robot_radius: f64,
    pub front_offset: f64,
    pub rear_offset: f64,
    pub marker_radius: f64,
}

impl CameraInfo {
    pub fn new(m: &CameraModel) -> Self {
        Self {
            width: m.width,
            height: m.height,
            bounds: m.bounds,
            meters_per_pixel: m.mpp,
            robot_radius: m.robot_radius,
            front_offset: m.front_offset,
            rear_offset: m.rear_offset,
            marker_radius: m.marker_radius,
        }
    }
}

/// The first message: what the detector needs to know before the first step.
#[derive(Debug, Clone, Serialize)]
pub struct Hello<'a> {
    pub protocol: u32,
    pub scenario: &'a str,
    pub seed: u64,
    /// Control period, s.
    pub dt: f64,
    /// Alarms are to be suppressed for this many steps from the start.
    pub warmup_steps: usize,
    /// `detector.threshold`, when given.
    pub threshold: Option<f64>,
    /// What `frame` in each step holds.
    pub frames: ExternalFrames,
    /// The robot's parameters, as the scenario's `[robot]` table.
    pub robot: &'a RobotParams,
    pub camera: CameraInfo,
}

/// A pose measurement with its covariance.
#[derive(Debug, Clone, Serialize)]
pub struct MeasurementMsg {
    pub pose: PoseArr,
    /// 3×3 covariance of (x, y, θ), perception's own.
    pub cov: Option<[[f64; 3]; 3]>,
}

/// The particle filter's output of the step.
#[derive(Debug, Clone, Serialize)]
pub struct FilterMsg {
    /// Posterior mean.
    pub estimate: PoseArr,
    /// Prediction before the update.
    pub predicted: PoseArr,
    /// The cloud was re-seeded around the measurement this step.
    pub reseeded: bool,
    /// NIS of the measurement the filter used; null when it used none.
    pub nis: Option<f64>,
    pub n_eff: f64,
}

/// One camera frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameMsg {
    /// png | raw (RGB8, row-major from the top-left pixel).
    pub encoding: ExternalFrames,
    pub width: u32,
    pub height: u32,
    /// Base64 (standard alphabet, padded).
    pub data: String,
}

/// One control step.
#[derive(Debug, Clone, Serialize)]
pub struct StepMsg {
    pub step: usize,
    pub t: f64,
    pub encoders: [f64; 2],
    pub commands: [f64; 2],
    pub effort: [f64; 2],
    /// The camera pose of this step; null when the frame dropped or perception failed.
    pub measurement: Option<MeasurementMsg>,
    pub filter: FilterMsg,
    /// The diagnosis bank's nominal wheel-loop residual (χ²(2) under no fault).
    pub loop_nis: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame: Option<FrameMsg>,
}

impl StepMsg {
    /// The `step` message of `x`, with `frame` when the detector asked for frames.
    pub fn new(x: &StepInput, frame: Option<FrameMsg>) -> Self {
        let fs = x.filter;
        StepMsg {
            step: x.step,
            t: x.sensed.t,
            encoders: x.sensed.encoders,
            commands: x.commands,
            effort: x.sensed.effort,
            measurement: x.measurement.map(|z| MeasurementMsg {
                pose: arr(z.pose),
                cov: z.cov,
            }),
            filter: FilterMsg {
                estimate: arr(fs.estimate),
                predicted: arr(fs.predicted),
                reseeded: fs.recovered || fs.relocked,
                nis: finite(x.used_measurement().map(|(_, nis)| nis)),
                n_eff: fs.n_eff,
            },
            loop_nis: finite(x.loop_nis),
            frame,
        }
    }
}

impl<'a> Hello<'a> {
    /// The `hello` message of scenario `s` seen by `camera`.
    pub fn new(s: &'a Scenario, camera: &CameraModel) -> Self {
        let p = &s.detector;
        Hello {
            protocol: PROTOCOL,
            scenario: &s.name,
            seed: s.seed,
            dt: s.dt,
            warmup_steps: p.warmup_steps.unwrap_or(super::DEFAULT_WARMUP_STEPS),
            threshold: p.threshold,
            frames: p.frames,
            robot: &s.robot,
            camera: CameraInfo::new(camera),
        }
    }
}

/// What the harness writes.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ToDetector<'a> {
    Hello(Hello<'a>),
    Step(StepMsg),
    /// After a replan: start afresh, with this warm-up. No reply.
    Rearm {
        warmup_steps: usize,
    },
    /// The run is over. No reply; the detector should exit.
    Bye {
        steps: usize,
    },
}

/// What the detector writes.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum FromDetector {
    /// The answer to `hello`.
    Ready {
        #[serde(default)]
        name: Option<String>,
        #[serde(default)]
        protocol: Option<u32>,
    },
    /// The answer to a `step`.
    Result {
        score: f64,
        alarm: bool,
        #[serde(default)]
        diagnosis: Option<UserDiagnosis>,
    },
    /// The detector gives up; the run fails with this message.
    Error { message: String },
}

/// The detector's process and the threads serving its pipes.
pub struct External {
    /// How messages name it: its command line.
    name: String,
    child: Child,
    to_child: Option<Writer>,
    from_child: Lines,
    stderr: Arc<Mutex<VecDeque<String>>>,
    stderr_done: Receiver<()>,
    timeout: Duration,
    frames: ExternalFrames,
    threshold: Option<f64>,
    given_name: Option<String>,
    /// Time from spawning to the `ready` reply.
    pub startup: Duration,
    finished: bool,
}

/// Where `command[0]` is, resolved against `dir` when it is a relative path with a folder.
fn program(cmd0: &str, dir: Option<&Path>) -> std::path::PathBuf {
    let p = Path::new(cmd0);
    match dir {
        Some(d) if p.is_relative() && p.components().count() > 1 => d.join(p),
        _ => p.to_path_buf(),
    }
}

/// A command line as one string (for messages).
pub fn command_line(cmd: &[String]) -> String {
    cmd.iter()
        .map(|a| {
            if a.is_empty() || a.contains(char::is_whitespace) {
                format!("{a:?}")
            } else {
                a.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Check `detector.command` (for validation): non-empty, and a program that exists.
pub fn check_command(cmd: &[String], dir: Option<&Path>) -> Result<(), String> {
    let Some(cmd0) = cmd.first() else {
        return Err("kind = \"external\" needs the program to run, e.g. \
                    command = [\"python3\", \"my_detector.py\"]"
            .into());
    };
    if cmd0.trim().is_empty() {
        return Err("the program (its first element) is empty".into());
    }
    let p = program(cmd0, dir);
    if p.components().count() > 1 {
        if !p.is_file() {
            return Err(format!("program {} does not exist", p.display()));
        }
        return Ok(());
    }
    let found = std::env::var_os("PATH")
        .is_some_and(|path| std::env::split_paths(&path).any(|d| d.join(&p).is_file()));
    if found {
        Ok(())
    } else {
        Err(format!("program `{cmd0}` is not on the PATH"))
    }
}

impl External {
    /// Start the detector of scenario `s` and exchange `hello` / `ready`.
    pub fn start(s: &Scenario, camera: &CameraModel) -> Result<Self, String> {
        let p = &s.detector;
        let name = command_line(&p.command);
        let cmd0 = p
            .command
            .first()
            .ok_or_else(|| "external detector: detector.command is empty".to_string())?;
        let dir = p.dir.as_deref();
        let mut command = Command::new(program(cmd0, dir));
        command
            .args(&p.command[1..])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if let Some(d) = dir {
            command.current_dir(d);
        }
        let t0 = Instant::now();
        let mut child = command
            .spawn()
            .map_err(|e| format!("external detector `{name}`: cannot start it: {e}"))?;
        let (stdin, stdout, stderr) = (
            child.stdin.take().expect("piped"),
            child.stdout.take().expect("piped"),
            child.stderr.take().expect("piped"),
        );
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let (done_tx, stderr_done) = mpsc::channel();
        spawn_stderr(stderr, tail.clone(), done_tx);
        let step_timeout = p.step_timeout.unwrap_or(DEFAULT_STEP_TIMEOUT);
        let mut ext = External {
            name,
            child,
            to_child: Some(if p.frames == ExternalFrames::None {
                Writer::Direct(stdin)
            } else {
                Writer::Thread(spawn_writer(stdin))
            }),
            from_child: Lines::new(stdout),
            stderr: tail,
            stderr_done,
            timeout: Duration::from_secs_f64(step_timeout),
            frames: p.frames,
            threshold: p.threshold,
            given_name: None,
            startup: Duration::ZERO,
            finished: false,
        };
        let hello = ToDetector::Hello(Hello::new(s, camera));
        let startup = Duration::from_secs_f64(step_timeout.max(STARTUP_TIMEOUT));
        match ext.exchange(&hello, "hello", startup)? {
            FromDetector::Ready { name, protocol } => {
                if let Some(v) = protocol.filter(|&v| v != PROTOCOL) {
                    return Err(ext.fail(
                        "hello",
                        &format!("it speaks protocol {v}; this harness speaks {PROTOCOL}"),
                    ));
                }
                ext.given_name = name;
            }
            other => {
                return Err(ext.fail(
                    "hello",
                    &format!("expected a `ready` reply, got {}", other.type_name()),
                ));
            }
        }
        ext.startup = t0.elapsed();
        Ok(ext)
    }

    /// Send one message and, with `wait`, read the one line that answers it.
    fn exchange(
        &mut self,
        msg: &ToDetector,
        at: &str,
        wait: Duration,
    ) -> Result<FromDetector, String> {
        self.send(msg, at)?;
        let line = match self.from_child.next(Instant::now() + wait) {
            Got::Line(line) => line,
            Got::Failed(e) => return Err(self.fail(at, &e)),
            Got::Timeout => {
                return Err(self.fail(
                    at,
                    &format!("no reply within {:.3} s (step_timeout)", wait.as_secs_f64()),
                ));
            }
            Got::Eof => {
                let status = self.exit_status();
                return Err(self.fail(at, &format!("it exited ({status}) without replying")));
            }
        };
        match serde_json::from_str::<FromDetector>(&line) {
            Ok(FromDetector::Error { message }) => {
                Err(self.fail(at, &format!("it reported an error: {message}")))
            }
            Ok(m) => Ok(m),
            Err(e) => {
                let shown: String = line.chars().take(200).collect();
                Err(self.fail(
                    at,
                    &format!("its reply is not a protocol message ({e}): {shown:?}"),
                ))
            }
        }
    }

    fn send(&mut self, msg: &ToDetector, at: &str) -> Result<(), String> {
        let mut line = serde_json::to_vec(msg).map_err(|e| format!("encoding {at}: {e}"))?;
        line.push(b'\n');
        let sent = match self.to_child.as_mut() {
            Some(Writer::Direct(w)) => w.write_all(&line).and_then(|()| w.flush()).is_ok(),
            Some(Writer::Thread(tx)) => tx.send(line).is_ok(),
            None => false,
        };
        if sent {
            Ok(())
        } else {
            let status = self.exit_status();
            Err(self.fail(at, &format!("it stopped reading its input ({status})")))
        }
    }

    /// The child's exit status once it has exited (waiting up to a second), else "still
    /// running".
    fn exit_status(&mut self) -> String {
        let until = Instant::now() + Duration::from_secs(1);
        loop {
            match self.child.try_wait() {
                Ok(Some(st)) => return st.to_string(),
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                Ok(None) => return "still running".into(),
                Err(e) => return format!("status unknown: {e}"),
            }
        }
    }

    /// The error for `what` at `at`: kill the child, and quote the tail of its stderr.
    fn fail(&mut self, at: &str, what: &str) -> String {
        self.kill();
        // Its stderr closes when it exits: give the reader a moment to take the last lines.
        let _ = self.stderr_done.recv_timeout(Duration::from_millis(500));
        let tail = self.stderr.lock().map(|t| t.clone()).unwrap_or_default();
        let mut msg = format!("external detector `{}`: {at}: {what}", self.name);
        if tail.is_empty() {
            msg += "; it wrote nothing to stderr";
        } else {
            msg += "; the last lines of its stderr:\n";
            for l in &tail {
                msg += &format!("  | {l}\n");
            }
            msg.pop();
        }
        msg
    }

    fn kill(&mut self) {
        self.to_child = None;
        if !self.finished {
            let _ = self.child.kill();
            let _ = self.child.wait();
            self.finished = true;
        }
    }

    fn frame(&self, img: Option<&image::RgbImage>) -> Option<FrameMsg> {
        FrameMsg::encode(img?, self.frames)
    }
}

impl FrameMsg {
    /// `img` as a step message carries it with `frames = kind` (`None` for `none`): also
    /// the in-process Python detectors' `png` and `raw` frames.
    pub fn encode(img: &image::RgbImage, kind: ExternalFrames) -> Option<FrameMsg> {
        use base64::Engine;
        let bytes = match kind {
            ExternalFrames::None => return None,
            ExternalFrames::Raw => img.as_raw().clone(),
            ExternalFrames::Png => {
                let mut out = Vec::new();
                img.write_with_encoder(image::codecs::png::PngEncoder::new(&mut out))
                    .ok()?;
                out
            }
        };
        Some(FrameMsg {
            encoding: kind,
            width: img.width(),
            height: img.height(),
            data: base64::engine::general_purpose::STANDARD.encode(bytes),
        })
    }
}

impl FromDetector {
    fn type_name(&self) -> &'static str {
        match self {
            FromDetector::Ready { .. } => "`ready`",
            FromDetector::Result { .. } => "`result`",
            FromDetector::Error { .. } => "`error`",
        }
    }
}

/// JSON numbers cannot be NaN or infinite: those go as null.
fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

fn arr(p: crate::model::Pose) -> PoseArr {
    [p.x, p.y, p.theta]
}

impl FaultDetector for External {
    fn describe(&self) -> String {
        let named = self
            .given_name
            .as_ref()
            .map_or(String::new(), |n| format!(" ({n})"));
        format!(
            "external: `{}`{named}, protocol {PROTOCOL}, frames {}, step_timeout {} s",
            self.name,
            match self.frames {
                ExternalFrames::None => "none",
                ExternalFrames::Png => "png",
                ExternalFrames::Raw => "raw",
            },
            self.timeout.as_secs_f64()
        )
    }

    fn threshold(&self) -> f64 {
        self.threshold.unwrap_or(f64::NAN)
    }

    fn wants_frames(&self) -> bool {
        self.frames != ExternalFrames::None
    }

    fn step(&mut self, x: &StepInput) -> Result<Output, String> {
        let msg = ToDetector::Step(StepMsg::new(x, self.frame(x.frame)));
        let at = format!("step {}", x.step);
        match self.exchange(&msg, &at, self.timeout)? {
            FromDetector::Result {
                score,
                alarm,
                diagnosis,
            } => {
                if let Some(d) = diagnosis
                    && !(0.0..=1.0).contains(&d.confidence)
                {
                    return Err(self.fail(
                        &at,
                        &format!(
                            "diagnosis.confidence must be in [0, 1], got {}",
                            d.confidence
                        ),
                    ));
                }
                Ok(Output {
                    score,
                    alarm,
                    diagnosis,
                })
            }
            other => Err(self.fail(
                &at,
                &format!("expected a `result` reply, got {}", other.type_name()),
            )),
        }
    }

    fn rearm(&mut self, warmup_steps: usize) -> Result<(), String> {
        // Sent after the step that led to it was answered: the next step is the first of
        // the re-armed detector.
        self.send(&ToDetector::Rearm { warmup_steps }, "rearm")
    }

    fn finish(&mut self, steps: usize) -> Result<(), String> {
        if self.finished {
            return Ok(());
        }
        let _ = self.send(&ToDetector::Bye { steps }, "bye");
        // Closing stdin is the second sign that it is over.
        self.to_child = None;
        let until = Instant::now() + EXIT_GRACE;
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) => {
                    self.finished = true;
                    return Ok(());
                }
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(2)),
                _ => {
                    self.kill();
                    return Ok(());
                }
            }
        }
    }
}

impl Drop for External {
    fn drop(&mut self) {
        self.kill();
    }
}

/// How messages reach the child's stdin. Without frames a message is a few hundred bytes
/// and the child has answered every earlier one, so a write lands in the pipe's buffer at
/// once and is made directly (a thread hop per step costs more than the write). Frames
/// can be larger than the buffer, and a child that stopped reading would block the
/// write past the timeout: they go through a thread.
enum Writer {
    Direct(ChildStdin),
    Thread(Sender<Vec<u8>>),
}

/// Writes each line it is given to the child's stdin, until the sender goes or a write fails.
fn spawn_writer(mut stdin: ChildStdin) -> Sender<Vec<u8>> {
    let (tx, rx) = mpsc::channel::<Vec<u8>>();
    std::thread::spawn(move || {
        for line in rx {
            if stdin.write_all(&line).and_then(|()| stdin.flush()).is_err() {
                break;
            }
        }
    });
    tx
}

/// What reading one line of the child's stdout gave.
enum Got {
    Line(String),
    Timeout,
    Eof,
    Failed(String),
}

/// The child's stdout, read a line at a time with a deadline. On Unix the loop itself
/// waits for the pipe (poll(2)): no thread hand-off on the way back, and a descendant that
/// keeps the pipe open cannot block it past the deadline either.
#[cfg(unix)]
struct Lines {
    out: std::process::ChildStdout,
    pending: Vec<u8>,
    eof: bool,
}

#[cfg(unix)]
impl Lines {
    fn new(out: std::process::ChildStdout) -> Self {
        Lines {
            out,
            pending: Vec::new(),
            eof: false,
        }
    }

    fn next(&mut self, deadline: Instant) -> Got {
        use std::os::fd::AsRawFd;
        loop {
            if let Some(i) = self.pending.iter().position(|&b| b == b'\n') {
                let rest = self.pending.split_off(i + 1);
                let line = std::mem::replace(&mut self.pending, rest);
                let line = String::from_utf8_lossy(&line).trim_end().to_string();
                if line.is_empty() {
                    continue;
                }
                return Got::Line(line);
            }
            if self.eof {
                return Got::Eof;
            }
            if self.pending.len() as u64 >= MAX_LINE {
                return Got::Failed(format!("it wrote a line longer than {MAX_LINE} bytes"));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            let ms = i32::try_from(left.as_millis()).unwrap_or(i32::MAX);
            let mut fd = libc::pollfd {
                fd: self.out.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd for the duration of the call.
            let n = unsafe { libc::poll(&mut fd, 1, ms.max(if left.is_zero() { 0 } else { 1 })) };
            if n < 0 {
                let e = std::io::Error::last_os_error();
                if e.kind() == std::io::ErrorKind::Interrupted {
                    continue;
                }
                return Got::Failed(format!("waiting for its output: {e}"));
            }
            if n == 0 {
                if Instant::now() >= deadline {
                    return Got::Timeout;
                }
                continue;
            }
            // Readable (or hung up): a read returns what is there without blocking.
            let mut buf = [0u8; 16 * 1024];
            match self.out.read(&mut buf) {
                Ok(0) => self.eof = true,
                Ok(k) => self.pending.extend_from_slice(&buf[..k]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Got::Failed(format!("reading its output: {e}")),
            }
        }
    }
}

/// Elsewhere a thread reads the lines and the loop waits on a channel.
#[cfg(not(unix))]
struct Lines(Receiver<Result<String, String>>);

#[cfg(not(unix))]
impl Lines {
    fn new(out: std::process::ChildStdout) -> Self {
        Lines(spawn_reader(out))
    }

    fn next(&mut self, deadline: Instant) -> Got {
        match self
            .0
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
        {
            Ok(Ok(line)) => Got::Line(line),
            Ok(Err(e)) => Got::Failed(e),
            Err(RecvTimeoutError::Timeout) => Got::Timeout,
            Err(RecvTimeoutError::Disconnected) => Got::Eof,
        }
    }
}

/// Reads the child's stdout line by line; the channel closes at end of file.
#[cfg(not(unix))]
fn spawn_reader(stdout: std::process::ChildStdout) -> Receiver<Result<String, String>> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut r = BufReader::new(stdout);
        loop {
            let mut buf = Vec::new();
            match (&mut r).take(MAX_LINE).read_until(b'\n', &mut buf) {
                Ok(0) => break,
                Ok(_) if buf.last() != Some(&b'\n') && buf.len() as u64 >= MAX_LINE => {
                    let _ = tx.send(Err(format!("it wrote a line longer than {MAX_LINE} bytes")));
                    break;
                }
                Ok(_) => {
                    let line = String::from_utf8_lossy(&buf).trim_end().to_string();
                    if line.is_empty() {
                        continue;
                    }
                    if tx.send(Ok(line)).is_err() {
                        break;
                    }
                }
                Err(e) => {
                    let _ = tx.send(Err(format!("reading its output: {e}")));
                    break;
                }
            }
        }
    });
    rx
}

/// Keeps the last [`STDERR_LINES`] lines of the child's stderr; signals when it closes.
fn spawn_stderr(
    stderr: std::process::ChildStderr,
    tail: Arc<Mutex<VecDeque<String>>>,
    done: Sender<()>,
) {
    std::thread::spawn(move || {
        let mut r = BufReader::new(stderr);
        loop {
            let mut buf = Vec::new();
            match (&mut r).take(MAX_LINE).read_until(b'\n', &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    let line: String = String::from_utf8_lossy(&buf)
                        .trim_end()
                        .chars()
                        .take(500)
                        .collect();
                    if let Ok(mut t) = tail.lock() {
                        if t.len() == STDERR_LINES {
                            t.pop_front();
                        }
                        t.push_back(line);
                    }
                }
            }
        }
        let _ = done.send(());
    });
}
