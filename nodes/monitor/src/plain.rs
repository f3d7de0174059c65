//! The status line of the plain mode (no terminal, or `--plain`): one line per second of
//! `key=value` pairs separated by single spaces, so that `grep`, `awk` or a
//! `dict(kv.split("=", 1) for kv in line.split())` read it. Unknown numbers are `nan`, unknown
//! words `none`; units are in the key names (SI, angles in degrees).
//!
//! Keys, in order: `time` (UTC, ISO 8601), `src`, `connected` (`true`/`false`), `link`
//! (CONNECTED, LOST, NO_DATA, NO_HEARTBEAT, BRIDGE_SILENT), `hb_age_s`, `mode`, `armed`, `roll_deg`,
//! `pitch_deg`, `hdg_deg`, `airspeed_mps`, `groundspeed_mps`, `alt_m` (AMSL), `rel_alt_m`,
//! `climb_mps`, `nz_g`, `nz_status`, `nz_src` (`node`/`local`), `nz_peak_pos_g`,
//! `nz_peak_neg_g`, `wing` (phase), `t_rel_s`, `locked` (`n/N`, or `n/a` without lock states),
//! `loss_pct`, `frames`, `events`.

use crate::model::{Connection, MonitorState};
use crate::names;

fn num(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.decimals$}"),
        _ => "nan".into(),
    }
}

fn word(s: Option<String>) -> String {
    match s {
        // Values never contain spaces (the line is split on them) nor '='.
        Some(w) if !w.is_empty() => w.replace([' ', '\t', '='], "_"),
        _ => "none".into(),
    }
}

/// The status line at `now_ns`.
pub fn status_line(s: &MonitorState, now_ns: i64) -> String {
    let conn = s.connection(now_ns);
    let v = s.vehicle.as_ref().map(|v| &v.value);
    let att = s.attitude.as_ref().map(|a| a.value);
    let ad = s.airdata.as_ref().map(|a| &a.value);
    let load = s.load(now_ns);
    let locked = match s.locked_units() {
        Some((n, total)) => format!("{n}/{total}"),
        None if !s.source.has_lock_states() => "n/a".into(),
        None => "none".into(),
    };
    let link = s.link.as_ref().map(|l| &l.value);
    let fields: Vec<(&str, String)> = vec![
        ("time", names::utc_iso(now_ns)),
        ("src", word(Some(s.source.short()))),
        ("connected", (conn == Connection::Connected).to_string()),
        ("link", conn.name().replace(' ', "_")),
        ("hb_age_s", num(s.heartbeat_age(now_ns), 1)),
        ("mode", word(v.map(|v| v.mode.clone()))),
        ("armed", word(v.map(|v| v.armed.to_string()))),
        ("roll_deg", num(att.map(|a| a.roll.to_degrees()), 1)),
        ("pitch_deg", num(att.map(|a| a.pitch.to_degrees()), 1)),
        ("hdg_deg", num(att.map(|a| a.heading.to_degrees()), 1)),
        ("airspeed_mps", num(ad.map(|a| a.airspeed), 2)),
        ("groundspeed_mps", num(ad.map(|a| a.groundspeed), 2)),
        ("alt_m", num(ad.map(|a| a.altitude), 2)),
        ("rel_alt_m", num(s.rel_alt.as_ref().map(|h| h.value), 2)),
        ("climb_mps", num(ad.map(|a| a.climb_rate), 2)),
        ("nz_g", num(load.map(|l| l.0.value.n_z), 3)),
        (
            "nz_status",
            word(load.map(|l| names::load_status(l.0.value.status))),
        ),
        ("nz_src", word(load.map(|l| l.1.name().to_string()))),
        (
            "nz_peak_pos_g",
            num(s.loads.peak_positive.map(|p| p.n_z), 3),
        ),
        (
            "nz_peak_neg_g",
            num(s.loads.peak_negative.map(|p| p.n_z), 3),
        ),
        ("wing", word(s.wing_phase())),
        ("t_rel_s", num(s.time_since_release(now_ns), 3)),
        ("locked", locked),
        ("loss_pct", num(link.map(|l| 100.0 * l.loss_fraction), 2)),
        ("frames", word(link.map(|l| l.frames_received.to_string()))),
        ("events", s.shown_events(now_ns).len().to_string()),
    ];
    let mut line = String::with_capacity(400);
    for (i, (k, v)) in fields.iter().enumerate() {
        if i > 0 {
            line.push(' ');
        }
        line.push_str(k);
        line.push('=');
        line.push_str(v);
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Model, ModelSettings, Release, Source, Update};
    use morphwing_loads::Limits;
    use morphwing_msgs::msg::{Airdata, VehicleState};
    use std::collections::HashMap;

    const T0: i64 = 1_700_000_000_000_000_000;

    fn parse(line: &str) -> HashMap<String, String> {
        line.split(' ')
            .map(|kv| {
                let (k, v) = kv.split_once('=').expect("key=value");
                (k.to_string(), v.to_string())
            })
            .collect()
    }

    #[test]
    fn empty_and_filled_lines() {
        let mut m = Model::new(
            Source::Mavlink {
                url: "udpin:0.0.0.0:14550".into(),
                wing_from_ros: false,
            },
            T0,
            ModelSettings::default(),
            Limits::paper(),
        );
        let p = parse(&status_line(m.state(), T0));
        assert_eq!(p["connected"], "false");
        assert_eq!(p["link"], "NO_DATA");
        assert_eq!(p["mode"], "none");
        assert_eq!(p["airspeed_mps"], "nan");
        assert_eq!(p["locked"], "n/a");
        assert_eq!(p["src"], "udpin:0.0.0.0:14550");
        assert_eq!(p.len(), 26);

        m.apply(
            Update::Vehicle(VehicleState {
                connected: true,
                mode: "CUSTOM(77) x".into(),
                ..Default::default()
            }),
            T0,
        );
        m.apply(
            Update::Airdata(Airdata {
                airspeed: 18.237,
                altitude: 1234.5,
                ..Default::default()
            }),
            T0,
        );
        m.apply(Update::VehicleClock(5000), T0);
        m.apply(
            Update::Release(Release::Vehicle {
                release_boot_ms: 4000,
            }),
            T0,
        );
        let line = status_line(m.state(), T0 + 500_000_000);
        let p = parse(&line);
        assert_eq!(p["connected"], "true");
        assert_eq!(p["hb_age_s"], "0.5");
        assert_eq!(p["mode"], "CUSTOM(77)_x");
        assert_eq!(p["airspeed_mps"], "18.24");
        assert_eq!(p["alt_m"], "1234.50");
        assert_eq!(p["wing"], "RELEASED");
        assert_eq!(p["t_rel_s"], "1.000");
        assert!(p["time"].ends_with('Z'));
    }
}
