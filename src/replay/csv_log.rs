//! `sensors.csv`: a robot's log, one row a control step (docs/FORMATS.md).
//!
//! Columns, by name in the header (order free, unknown columns ignored):
//! `t` (s, strictly increasing), `enc_left`, `enc_right` (encoder wheel speeds, rad/s),
//! `cmd_left`, `cmd_right` (commanded wheel speeds, rad/s), optional `effort_left`,
//! `effort_right` (motor effort / max torque; 0 when absent), the camera pose taken at
//! `t` — `cam_x`, `cam_y` (m), `cam_theta` (rad) and its covariance `cam_cov_xx`,
//! `cam_cov_xy`, `cam_cov_xtheta`, `cam_cov_yy`, `cam_cov_ytheta`, `cam_cov_thetatheta`
//! — all empty on a step without a camera pose, and an optional fault label `fault`
//! (0/1 or false/true). `slipwatch run --log sensors` writes this file for a run.

use crate::camera::Measurement;
use crate::model::Pose;
use crate::run::plant::Recorded;
use crate::sim::Sensed;
use std::path::Path;

/// The columns every log needs.
const REQUIRED: [&str; 5] = ["t", "enc_left", "enc_right", "cmd_left", "cmd_right"];
/// The camera pose columns, all or none.
const CAMERA: [&str; 9] = [
    "cam_x",
    "cam_y",
    "cam_theta",
    "cam_cov_xx",
    "cam_cov_xy",
    "cam_cov_xtheta",
    "cam_cov_yy",
    "cam_cov_ytheta",
    "cam_cov_thetatheta",
];

/// One row as written.
#[derive(serde::Serialize)]
struct Row {
    t: f64,
    enc_left: f64,
    enc_right: f64,
    cmd_left: f64,
    cmd_right: f64,
    effort_left: f64,
    effort_right: f64,
    cam_x: Option<f64>,
    cam_y: Option<f64>,
    cam_theta: Option<f64>,
    cam_cov_xx: Option<f64>,
    cam_cov_xy: Option<f64>,
    cam_cov_xtheta: Option<f64>,
    cam_cov_yy: Option<f64>,
    cam_cov_ytheta: Option<f64>,
    cam_cov_thetatheta: Option<f64>,
    fault: u8,
}

/// The log of `steps` as CSV text (floats in shortest round-trip form: reading it back
/// gives the same bits).
pub fn to_csv(steps: &[Recorded]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in steps {
        let z = r.camera;
        let c = |i: usize, j: usize| z.map(|m| m.cov[i][j]);
        w.serialize(Row {
            t: r.sensed.t,
            enc_left: r.sensed.encoders[0],
            enc_right: r.sensed.encoders[1],
            cmd_left: r.command[0],
            cmd_right: r.command[1],
            effort_left: r.sensed.effort[0],
            effort_right: r.sensed.effort[1],
            cam_x: z.map(|m| m.pose.x),
            cam_y: z.map(|m| m.pose.y),
            cam_theta: z.map(|m| m.pose.theta),
            cam_cov_xx: c(0, 0),
            cam_cov_xy: c(0, 1),
            cam_cov_xtheta: c(0, 2),
            cam_cov_yy: c(1, 1),
            cam_cov_ytheta: c(1, 2),
            cam_cov_thetatheta: c(2, 2),
            fault: u8::from(r.fault),
        })
        .map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// Read a log; errors name the file, the line and the column.
pub fn read(path: &Path) -> Result<Vec<Recorded>, String> {
    read_labelled(path).map(|(steps, _)| steps)
}

/// Read a log, and whether it has a `fault` label column.
pub fn read_labelled(path: &Path) -> Result<(Vec<Recorded>, bool), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_labelled(path, &bytes)
}

/// Parse a log's bytes (`path` names it in errors).
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Vec<Recorded>, String> {
    parse_labelled(path, bytes).map(|(steps, _)| steps)
}

/// Parse a log's bytes, and say whether it has a `fault` label column.
pub fn parse_labelled(path: &Path, bytes: &[u8]) -> Result<(Vec<Recorded>, bool), String> {
    let file = path.display();
    let mut rd = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let header = rd
        .headers()
        .map_err(|e| format!("{file}: line 1: {e}"))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let missing = |name: &str| format!("{file}: line 1: missing column `{name}`");
    let req: Vec<usize> = REQUIRED
        .iter()
        .map(|n| col(n).ok_or_else(|| missing(n)))
        .collect::<Result<_, _>>()?;
    let effort = [col("effort_left"), col("effort_right")];
    if effort[0].is_some() != effort[1].is_some() {
        return Err(missing(if effort[0].is_none() {
            "effort_left"
        } else {
            "effort_right"
        }));
    }
    let cam: Vec<Option<usize>> = CAMERA.iter().map(|n| col(n)).collect();
    if cam.iter().any(Option::is_some)
        && let Some(i) = cam.iter().position(Option::is_none)
    {
        return Err(missing(CAMERA[i]));
    }
    let fault = col("fault");
    let mut out: Vec<Recorded> = Vec::new();
    for rec in rd.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            format!("{file}: line {line}: {e}")
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let field = |i: usize, name: &str| -> Result<Option<f64>, String> {
            let text = rec.get(i).unwrap_or("");
            if text.is_empty() {
                return Ok(None);
            }
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                Ok(_) => Err(format!(
                    "{file}: line {line}, column `{name}`: {text} is not a finite number"
                )),
                Err(_) => Err(format!(
                    "{file}: line {line}, column `{name}`: {text:?} is not a number"
                )),
            }
        };
        let need = |k: usize| -> Result<f64, String> {
            field(req[k], REQUIRED[k])?
                .ok_or_else(|| format!("{file}: line {line}, column `{}`: empty", REQUIRED[k]))
        };
        let t = need(0)?;
        if let Some(prev) = out.last()
            && t <= prev.sensed.t
        {
            return Err(format!(
                "{file}: line {line}, column `t`: time goes backwards ({t} after {})",
                prev.sensed.t
            ));
        }
        let effort = match effort {
            [Some(l), Some(r)] => [
                field(l, "effort_left")?.unwrap_or(0.0),
                field(r, "effort_right")?.unwrap_or(0.0),
            ],
            _ => [0.0; 2],
        };
        let at = format!("{file}: line {line}");
        let camera = camera_pose(&cam, &|i, n| field(i, n), &at)?;
        let fault = match fault.and_then(|i| rec.get(i)) {
            None | Some("" | "0" | "false") => false,
            Some("1" | "true") => true,
            Some(v) => {
                return Err(format!(
                    "{file}: line {line}, column `fault`: {v:?} is not 0/1 or false/true"
                ));
            }
        };
        out.push(Recorded {
            sensed: Sensed {
                t,
                encoders: [need(1)?, need(2)?],
                effort,
            },
            command: [need(3)?, need(4)?],
            camera,
            fault,
        });
    }
    if out.is_empty() {
        return Err(format!("{file}: no rows after the header"));
    }
    Ok((out, fault.is_some()))
}

type Field<'a> = dyn Fn(usize, &str) -> Result<Option<f64>, String> + 'a;

/// The camera pose and covariance of a row: all nine fields or none.
fn camera_pose(
    cols: &[Option<usize>],
    field: &Field,
    at: &str,
) -> Result<Option<Measurement>, String> {
    if cols.iter().any(Option::is_none) {
        return Ok(None);
    }
    let mut v = [0.0; 9];
    let mut seen = 0;
    for (k, c) in cols.iter().enumerate() {
        if let Some(x) = field(c.unwrap_or(0), CAMERA[k])? {
            v[k] = x;
            seen += 1;
        }
    }
    match seen {
        0 => Ok(None),
        9 => {
            let [x, y, th, xx, xy, xt, yy, yt, tt] = v;
            Ok(Some(Measurement {
                pose: Pose::new(x, y, th),
                cov: [[xx, xy, xt], [xy, yy, yt], [xt, yt, tt]],
            }))
        }
        _ => {
            let k = (0..9)
                .find(|&k| {
                    field(cols[k].unwrap_or(0), CAMERA[k])
                        .ok()
                        .flatten()
                        .is_none()
                })
                .unwrap_or(0);
            Err(format!(
                "{at}, column `{}`: empty while other camera columns of the row are set",
                CAMERA[k]
            ))
        }
    }
}
