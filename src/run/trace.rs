//! `trace.csv`: one row per step, columns as docs/FORMATS.md lists them.

use std::fmt::Write;

pub const HEADER: &str = "step,t,true_x,true_y,true_theta,meas_x,meas_y,meas_theta,est_x,est_y,est_theta,error,n_eff,score,fault_active,fault_detected,enc_left,enc_right,cmd_left,cmd_right,nis,log_likelihood,on_slippery_floor,in_contact,innov_x,innov_y,innov_theta";

/// One step of the run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    pub step: usize,
    pub t: f64,
    pub true_pose: [f64; 3],
    pub meas: Option<[f64; 3]>,
    pub est: [f64; 3],
    pub error: f64,
    pub n_eff: f64,
    pub score: f64,
    pub fault_active: bool,
    pub fault_detected: bool,
    pub enc: [f64; 2],
    pub cmd: [f64; 2],
    pub nis: Option<f64>,
    pub log_likelihood: Option<f64>,
    pub on_slippery_floor: bool,
    pub in_contact: bool,
    /// Innovation z − predicted measurement (θ wrapped), when there was a measurement.
    pub innovation: Option<[f64; 3]>,
}

fn opt(out: &mut String, v: Option<f64>) {
    if let Some(v) = v {
        let _ = write!(out, "{v}");
    }
}

/// Render rows as CSV text (Rust's shortest round-trip float formatting: exact and stable).
pub fn to_csv(rows: &[TraceRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 200 + HEADER.len());
    s.push_str(HEADER);
    s.push('\n');
    for r in rows {
        let _ = write!(
            s,
            "{},{},{},{},{},",
            r.step, r.t, r.true_pose[0], r.true_pose[1], r.true_pose[2]
        );
        for i in 0..3 {
            opt(&mut s, r.meas.map(|m| m[i]));
            s.push(',');
        }
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},",
            r.est[0],
            r.est[1],
            r.est[2],
            r.error,
            r.n_eff,
            r.score,
            r.fault_active as u8,
            r.fault_detected as u8,
            r.enc[0],
            r.enc[1],
            r.cmd[0],
            r.cmd[1]
        );
        opt(&mut s, r.nis);
        s.push(',');
        opt(&mut s, r.log_likelihood);
        let _ = write!(s, ",{},{}", r.on_slippery_floor as u8, r.in_contact as u8);
        for i in 0..3 {
            s.push(',');
            opt(&mut s, r.innovation.map(|v| v[i]));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_have_as_many_fields_as_the_header() {
        let row = TraceRow {
            step: 1,
            t: 0.1,
            true_pose: [1.0, 2.0, 0.5],
            meas: None,
            est: [1.0, 2.0, 0.5],
            error: 0.01,
            n_eff: 900.0,
            score: 1.5,
            fault_active: false,
            fault_detected: false,
            enc: [1.0, 1.0],
            cmd: [1.0, 1.0],
            nis: None,
            log_likelihood: Some(-3.0),
            on_slippery_floor: false,
            in_contact: false,
            innovation: None,
        };
        let csv = to_csv(&[
            row,
            TraceRow {
                meas: Some([1.0, 2.0, 0.4]),
                ..row
            },
        ]);
        let n = HEADER.split(',').count();
        for line in csv.lines() {
            assert_eq!(line.split(',').count(), n, "{line}");
        }
        assert!(csv.lines().nth(1).unwrap().contains(",,,"));
    }
}
