//! A robot's log as an MCAP file of standard ROS 2 messages (CDR-encoded), topics chosen
//! by the caller ([`Topics`]).
//!
//! * wheels: `sensor_msgs/msg/JointState` — one message a control step; `velocity`
//!   [left, right] are the encoder wheel speeds (rad/s), `effort` (optional) the motor
//!   effort; `header.stamp` is the step's time.
//! * commands: `sensor_msgs/msg/JointState` — `velocity` [left, right] commanded; the
//!   latest message stamped at or before a wheel step drives it.
//! * camera: `geometry_msgs/msg/PoseWithCovarianceStamped` (x, y, yaw and their 3×3 block
//!   of the 6×6 covariance) or `geometry_msgs/msg/PoseStamped` (no covariance: the filter's
//!   `camera_sigma` alone); filed with the wheel step nearest its `header.stamp` (the time
//!   it was taken), within half a step.
//!
//! CDR is decoded here directly (little- or big-endian XCDR1 plain types, a few dozen
//! lines) rather than through a crate: the three messages are fixed and small. Errors name
//! the file, the topic, the message number and the field.

use crate::camera::Measurement;
use crate::model::Pose;
use crate::run::plant::Recorded;
use crate::sim::Sensed;
use std::collections::BTreeMap;
use std::path::Path;

/// Which topic carries what.
#[derive(Debug, Clone)]
pub struct Topics {
    pub wheels: String,
    pub commands: String,
    pub camera: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            wheels: "/joint_states".into(),
            commands: "/wheel_commands".into(),
            camera: "/camera/pose".into(),
        }
    }
}

const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
const POSE_COV: &str = "geometry_msgs/msg/PoseWithCovarianceStamped";
const POSE: &str = "geometry_msgs/msg/PoseStamped";

/// A CDR reader over one message's payload.
struct Cdr<'a> {
    buf: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    fn new(buf: &'a [u8]) -> Result<Cdr<'a>, String> {
        let little = match buf.get(..4) {
            Some([0, 1, _, _]) => true,
            Some([0, 0, _, _]) => false,
            _ => return Err("not a CDR payload (encapsulation header)".into()),
        };
        Ok(Cdr {
            buf: &buf[4..],
            pos: 0,
            little,
        })
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        self.pos = self.pos.div_ceil(N) * N;
        let b = self
            .buf
            .get(self.pos..self.pos + N)
            .ok_or("message ends early")?;
        self.pos += N;
        let mut a: [u8; N] = b.try_into().map_err(|_| "message ends early")?;
        if !self.little {
            a.reverse();
        }
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.take::<4>().map(u32::from_le_bytes)
    }

    fn f64(&mut self) -> Result<f64, String> {
        self.take::<8>().map(f64::from_le_bytes)
    }

    fn string(&mut self) -> Result<(), String> {
        let n = self.u32()? as usize;
        self.pos = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or("message ends early")?;
        Ok(())
    }

    /// `std_msgs/Header`: the stamp in seconds.
    fn header(&mut self) -> Result<f64, String> {
        let sec = self.u32()? as i32;
        let nsec = self.u32()?;
        self.string()?;
        Ok(sec as f64 + nsec as f64 * 1e-9)
    }

    fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.u32()? as usize;
        if n > self.buf.len() {
            return Err("message ends early".into());
        }
        (0..n).map(|_| self.f64()).collect()
    }
}

struct Joints {
    t: f64,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

fn joint_state(data: &[u8]) -> Result<Joints, String> {
    let mut c = Cdr::new(data)?;
    let t = c.header()?;
    let names = c.u32()?;
    for _ in 0..names {
        c.string()?;
    }
    let _position = c.f64s()?;
    Ok(Joints {
        t,
        velocity: c.f64s()?,
        effort: c.f64s()?,
    })
}

fn pose(data: &[u8], with_cov: bool) -> Result<(f64, Measurement), String> {
    let mut c = Cdr::new(data)?;
    let t = c.header()?;
    let mut v = [0.0; 7];
    for x in &mut v {
        *x = c.f64()?;
    }
    let [x, y, _z, qx, qy, qz, qw] = v;
    let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
    let mut cov = [[0.0; 3]; 3];
    if with_cov {
        let mut full = [0.0; 36];
        for x in &mut full {
            *x = c.f64()?;
        }
        // Rows/columns x, y, rotation about z of (x, y, z, rot x, rot y, rot z).
        let idx = [0, 1, 5];
        for (i, &a) in idx.iter().enumerate() {
            for (j, &b) in idx.iter().enumerate() {
                cov[i][j] = full[a * 6 + b];
            }
        }
    }
    Ok((
        t,
        Measurement {
            pose: Pose::new(x, y, yaw),
            cov,
        },
    ))
}

/// Read a log; `dt` files camera poses with the nearest wheel step.
pub fn read(path: &Path, topics: &Topics, dt: f64) -> Result<Vec<Recorded>, String> {
    let file = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{file}: {e}"))?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| format!("{file}: {e}"))?;
    let mut wheels: Vec<Joints> = Vec::new();
    let mut commands: Vec<(f64, [f64; 2])> = Vec::new();
    let mut poses: Vec<(f64, Measurement)> = Vec::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for m in stream {
        let m = m.map_err(|e| format!("{file}: {e}"))?;
        let topic = &m.channel.topic;
        let n = seen.entry(topic.clone()).or_default();
        *n += 1;
        let at = |e: String| format!("{file}: message {n} on `{topic}`: {e}");
        let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let want = |name: &str| -> Result<(), String> {
            if schema == name {
                Ok(())
            } else {
                Err(at(format!("schema `{schema}`, expected `{name}`")))
            }
        };
        if *topic == topics.wheels {
            want(JOINT_STATE)?;
            let j = joint_state(&m.data).map_err(at)?;
            let need = |f: &str, v: &[f64], optional: bool| -> Result<(), String> {
                if (optional && v.is_empty()) || v.len() >= 2 {
                    if v.iter().all(|x| x.is_finite()) {
                        return Ok(());
                    }
                    return Err(at(format!("field `{f}`: not finite: {v:?}")));
                }
                Err(at(format!(
                    "field `{f}`: {} entries, needs [left, right]",
                    v.len()
                )))
            };
            need("velocity", &j.velocity, false)?;
            need("effort", &j.effort, true)?;
            if let Some(prev) = wheels.last()
                && j.t <= prev.t
            {
                return Err(at(format!(
                    "field `header.stamp`: time goes backwards ({} after {})",
                    j.t, prev.t
                )));
            }
            wheels.push(j);
        } else if *topic == topics.commands {
            want(JOINT_STATE)?;
            let j = joint_state(&m.data).map_err(at)?;
            match j.velocity[..] {
                [l, r, ..] if l.is_finite() && r.is_finite() => commands.push((j.t, [l, r])),
                _ => {
                    return Err(at(format!(
                        "field `velocity`: needs finite [left, right], got {:?}",
                        j.velocity
                    )));
                }
            }
        } else if *topic == topics.camera {
            let with_cov = match schema {
                POSE_COV => true,
                POSE => false,
                other => {
                    return Err(at(format!(
                        "schema `{other}`, expected `{POSE_COV}` or `{POSE}`"
                    )));
                }
            };
            let (t, z) = pose(&m.data, with_cov).map_err(at)?;
            let finite = [z.pose.x, z.pose.y, z.pose.theta]
                .iter()
                .chain(z.cov.iter().flatten())
                .all(|v| v.is_finite());
            if !finite {
                return Err(at("field `pose`: not finite".into()));
            }
            poses.push((t, z));
        }
    }
    for (what, topic) in [
        ("wheel", &topics.wheels),
        ("command", &topics.commands),
        ("camera", &topics.camera),
    ] {
        if !seen.contains_key(topic.as_str()) {
            let found: Vec<&str> = seen.keys().map(String::as_str).collect();
            return Err(format!(
                "{file}: {what} topic `{topic}` not found (topics in the log: {})",
                found.join(", ")
            ));
        }
    }
    commands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<Recorded> = Vec::with_capacity(wheels.len());
    let mut ci = 0;
    let mut command = [0.0; 2];
    for j in &wheels {
        while ci < commands.len() && commands[ci].0 <= j.t + 1e-9 {
            command = commands[ci].1;
            ci += 1;
        }
        out.push(Recorded {
            sensed: Sensed {
                t: j.t,
                encoders: [j.velocity[0], j.velocity[1]],
                effort: match j.effort[..] {
                    [l, r, ..] => [l, r],
                    _ => [0.0; 2],
                },
            },
            command,
            camera: None,
            fault: false,
        });
    }
    for (t, z) in poses {
        let k = out.partition_point(|r| r.sensed.t < t - dt / 2.0);
        if let Some(r) = out.get_mut(k)
            && (r.sensed.t - t).abs() <= dt / 2.0
        {
            r.camera = Some(z);
        }
    }
    if out.is_empty() {
        return Err(format!("{file}: no messages on `{}`", topics.wheels));
    }
    Ok(out)
}

/// CDR writer (little-endian), for [`to_mcap`].
struct CdrOut(Vec<u8>);

impl CdrOut {
    fn new() -> CdrOut {
        CdrOut(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn header(&mut self, t: f64) {
        let sec = t.floor();
        self.u32(sec as i32 as u32);
        self.u32(((t - sec) * 1e9).round().min(999_999_999.0) as u32);
        self.string("map");
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }
}

fn joint_msg(t: f64, velocity: [f64; 2], effort: Option<[f64; 2]>) -> Vec<u8> {
    let mut c = CdrOut::new();
    c.header(t);
    c.u32(2);
    c.string("left_wheel");
    c.string("right_wheel");
    c.f64s(&[]);
    c.f64s(&velocity);
    c.f64s(effort.as_ref().map_or(&[][..], |e| &e[..]));
    c.0
}

fn pose_msg(t: f64, z: &Measurement) -> Vec<u8> {
    let mut c = CdrOut::new();
    c.header(t);
    let (s, co) = (z.pose.theta / 2.0).sin_cos();
    for v in [z.pose.x, z.pose.y, 0.0, 0.0, 0.0, s, co] {
        c.f64(v);
    }
    let idx = [0, 1, 5];
    let mut full = [0.0; 36];
    for (i, &a) in idx.iter().enumerate() {
        for (j, &b) in idx.iter().enumerate() {
            full[a * 6 + b] = z.cov[i][j];
        }
    }
    for v in full {
        c.f64(v);
    }
    c.0
}

/// `steps` as an MCAP of ROS 2 messages on `topics` (camera poses as
/// `PoseWithCovarianceStamped`): how a robot would have logged them.
pub fn to_mcap(steps: &[Recorded], topics: &Topics) -> Result<Vec<u8>, String> {
    let e = |e: mcap::McapError| e.to_string();
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .create(std::io::Cursor::new(Vec::new()))
        .map_err(e)?;
    let joint = w
        .add_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEF.as_bytes())
        .map_err(e)?;
    let posecov = w
        .add_schema(POSE_COV, "ros2msg", POSE_COV_DEF.as_bytes())
        .map_err(e)?;
    let none = BTreeMap::new();
    let wheels = w
        .add_channel(joint, &topics.wheels, "cdr", &none)
        .map_err(e)?;
    let commands = w
        .add_channel(joint, &topics.commands, "cdr", &none)
        .map_err(e)?;
    let camera = w
        .add_channel(posecov, &topics.camera, "cdr", &none)
        .map_err(e)?;
    let mut seq = 0u32;
    let mut put = |w: &mut mcap::Writer<_>, ch: u16, t: f64, data: &[u8]| {
        seq += 1;
        let ns = (t * 1e9).round() as u64;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: ns,
                publish_time: ns,
            },
            data,
        )
    };
    for r in steps {
        let t = r.sensed.t;
        put(
            &mut w,
            wheels,
            t,
            &joint_msg(t, r.sensed.encoders, Some(r.sensed.effort)),
        )
        .map_err(e)?;
        put(&mut w, commands, t, &joint_msg(t, r.command, None)).map_err(e)?;
        if let Some(z) = &r.camera {
            put(&mut w, camera, t, &pose_msg(t, z)).map_err(e)?;
        }
    }
    w.finish().map_err(e)?;
    Ok(w.into_inner().into_inner())
}

const JOINT_STATE_DEF: &str = concat!(
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
    "================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"
);

const POSE_COV_DEF: &str = concat!(
    "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
    "================================================================================
MSG: geometry_msgs/PoseWithCovariance
geometry_msgs/Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"
);
