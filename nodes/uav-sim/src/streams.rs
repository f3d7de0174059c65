//! The periodic telemetry the vehicle sends, its default rates and the ArduPilot stream groups
//! that REQUEST_DATA_STREAM addresses.

use std::collections::BTreeMap;

/// A periodic message the vehicle can send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Periodic {
    /// MAVLink message id.
    pub id: u32,
    /// MAVLink message name.
    pub name: &'static str,
    /// Default rate, Hz (0: off unless requested).
    pub default_hz: u32,
    /// ArduPilot stream group (MAV_DATA_STREAM id) it belongs to, if any.
    pub group: Option<u8>,
}

/// MAV_DATA_STREAM ids (common.xml).
pub mod group {
    /// MAV_DATA_STREAM_ALL.
    pub const ALL: u8 = 0;
    /// MAV_DATA_STREAM_RAW_SENSORS.
    pub const RAW_SENSORS: u8 = 1;
    /// MAV_DATA_STREAM_EXTENDED_STATUS.
    pub const EXTENDED_STATUS: u8 = 2;
    /// MAV_DATA_STREAM_POSITION.
    pub const POSITION: u8 = 6;
    /// MAV_DATA_STREAM_EXTRA1.
    pub const EXTRA1: u8 = 10;
    /// MAV_DATA_STREAM_EXTRA2.
    pub const EXTRA2: u8 = 11;
    /// MAV_DATA_STREAM_EXTRA3.
    pub const EXTRA3: u8 = 12;
}

/// Every periodic message, with the default rates chosen for ArduPlane-like telemetry on a
/// UDP/TCP link (about 8 kB/s). The groups follow ArduPilot's GCS_MAVLink stream lists
/// (ArduPlane/GCS_MAVLink_Plane.cpp): RAW_SENS, EXT_STAT, POSITION, EXTRA1, EXTRA2, EXTRA3.
/// HIGHRES_IMU is in none of ArduPilot's lists; it joins RAW_SENSORS here. The IMU rates are
/// 50 Hz so that a 0.5 s load-factor plateau has 25 samples.
pub const CATALOGUE: &[Periodic] = &[
    Periodic {
        id: 0,
        name: "HEARTBEAT",
        default_hz: 1,
        group: None,
    },
    Periodic {
        id: 1,
        name: "SYS_STATUS",
        default_hz: 2,
        group: Some(group::EXTENDED_STATUS),
    },
    Periodic {
        id: 2,
        name: "SYSTEM_TIME",
        default_hz: 1,
        group: Some(group::EXTRA3),
    },
    Periodic {
        id: 24,
        name: "GPS_RAW_INT",
        default_hz: 5,
        group: Some(group::EXTENDED_STATUS),
    },
    Periodic {
        id: 26,
        name: "SCALED_IMU",
        default_hz: 50,
        group: Some(group::RAW_SENSORS),
    },
    Periodic {
        id: 27,
        name: "RAW_IMU",
        default_hz: 0,
        group: Some(group::RAW_SENSORS),
    },
    Periodic {
        id: 29,
        name: "SCALED_PRESSURE",
        default_hz: 10,
        group: Some(group::RAW_SENSORS),
    },
    Periodic {
        id: 30,
        name: "ATTITUDE",
        default_hz: 25,
        group: Some(group::EXTRA1),
    },
    Periodic {
        id: 31,
        name: "ATTITUDE_QUATERNION",
        default_hz: 25,
        group: Some(group::EXTRA1),
    },
    Periodic {
        id: 32,
        name: "LOCAL_POSITION_NED",
        default_hz: 10,
        group: Some(group::POSITION),
    },
    Periodic {
        id: 33,
        name: "GLOBAL_POSITION_INT",
        default_hz: 10,
        group: Some(group::POSITION),
    },
    Periodic {
        id: 74,
        name: "VFR_HUD",
        default_hz: 10,
        group: Some(group::EXTRA2),
    },
    Periodic {
        id: 105,
        name: "HIGHRES_IMU",
        default_hz: 50,
        group: Some(group::RAW_SENSORS),
    },
    Periodic {
        id: 147,
        name: "BATTERY_STATUS",
        default_hz: 1,
        group: Some(group::EXTRA3),
    },
    Periodic {
        id: 242,
        name: "HOME_POSITION",
        default_hz: 0,
        group: None,
    },
];

/// The catalogue entry of message `id`.
pub fn lookup(id: u32) -> Option<&'static Periodic> {
    CATALOGUE.iter().find(|p| p.id == id)
}

/// The catalogue entry of message `name` (case-insensitive).
pub fn lookup_name(name: &str) -> Option<&'static Periodic> {
    CATALOGUE.iter().find(|p| p.name.eq_ignore_ascii_case(name))
}

/// Per-message send intervals on the simulation clock, in integer microseconds.
#[derive(Debug, Clone)]
pub struct Schedule {
    /// message id -> (interval us, or None when off; next due time us).
    entries: BTreeMap<u32, (Option<u64>, u64)>,
    /// Shortest interval the clock can resolve, us (the simulation step).
    tick_us: u64,
    defaults: BTreeMap<u32, Option<u64>>,
}

fn interval_of_hz(hz: f64) -> Option<u64> {
    if hz > 0.0 {
        Some((1e6 / hz).round().max(1.0) as u64)
    } else {
        None
    }
}

impl Schedule {
    /// The default schedule with overrides (message id -> Hz) applied, for a simulation step of
    /// `tick_us` microseconds.
    pub fn new(tick_us: u64, overrides: &BTreeMap<u32, f64>) -> Self {
        let mut defaults = BTreeMap::new();
        for p in CATALOGUE {
            let hz = overrides
                .get(&p.id)
                .copied()
                .unwrap_or(f64::from(p.default_hz));
            defaults.insert(p.id, interval_of_hz(hz));
        }
        let entries = defaults.iter().map(|(&id, &iv)| (id, (iv, 0))).collect();
        Self {
            entries,
            tick_us: tick_us.max(1),
            defaults,
        }
    }

    /// Message ids due at simulation time `now_us`, in id order; advances their next due time.
    pub fn due(&mut self, now_us: u64) -> Vec<u32> {
        let mut out = Vec::new();
        for (&id, (iv, next)) in self.entries.iter_mut() {
            if let Some(iv) = *iv
                && now_us >= *next
            {
                out.push(id);
                // Keep the grid (no drift); if far behind (a rate change), restart from now.
                *next = if now_us - *next > iv {
                    now_us + iv
                } else {
                    *next + iv
                };
            }
        }
        out
    }

    /// Sets the interval of `id` (None: off). Returns false if `id` is not a periodic message.
    pub fn set_interval(&mut self, id: u32, interval_us: Option<u64>, now_us: u64) -> bool {
        match self.entries.get_mut(&id) {
            Some(e) => {
                let iv = interval_us.map(|v| v.max(self.tick_us));
                *e = (iv, now_us);
                true
            }
            None => false,
        }
    }

    /// Restores the default interval of `id`.
    pub fn reset(&mut self, id: u32, now_us: u64) -> bool {
        match self.defaults.get(&id).copied() {
            Some(d) => self.set_interval(id, d, now_us),
            None => false,
        }
    }

    /// Current interval of `id`, us: `Some(None)` when off, `None` when `id` is not a periodic
    /// message of the vehicle.
    pub fn interval(&self, id: u32) -> Option<Option<u64>> {
        self.entries.get(&id).map(|e| e.0)
    }

    /// Sets every message of stream group `group` (MAV_DATA_STREAM id; ALL for every group) to
    /// `hz` (0: off), as ArduPilot's REQUEST_DATA_STREAM does. Returns how many it changed.
    pub fn set_group(&mut self, group_id: u8, hz: f64, now_us: u64) -> usize {
        let ids: Vec<u32> = CATALOGUE
            .iter()
            .filter(|p| match p.group {
                Some(g) => group_id == group::ALL || g == group_id,
                None => false,
            })
            .map(|p| p.id)
            .collect();
        for &id in &ids {
            self.set_interval(id, interval_of_hz(hz), now_us);
        }
        ids.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rates_on_a_400_hz_clock() {
        let mut s = Schedule::new(2500, &BTreeMap::new());
        let mut counts = BTreeMap::new();
        for k in 0..400u64 {
            for id in s.due(k * 2500) {
                *counts.entry(id).or_insert(0) += 1;
            }
        }
        assert_eq!(counts[&0], 1);
        assert_eq!(counts[&105], 50);
        assert_eq!(counts[&30], 25);
        assert!(!counts.contains_key(&27), "RAW_IMU is off by default");
    }

    #[test]
    fn groups_and_intervals_change_rates() {
        let mut s = Schedule::new(2500, &BTreeMap::new());
        assert_eq!(s.set_group(group::EXTRA1, 4.0, 0), 2);
        assert_eq!(s.interval(30), Some(Some(250_000)));
        assert!(s.set_interval(105, None, 0));
        assert_eq!(s.interval(105), Some(None));
        assert!(s.reset(105, 0));
        assert_eq!(s.interval(105), Some(Some(20_000)));
        assert!(!s.set_interval(9999, Some(1000), 0));
        // Faster than the clock: clamped to one step.
        assert!(s.set_interval(105, Some(100), 0));
        assert_eq!(s.interval(105), Some(Some(2500)));
        // ALL leaves HEARTBEAT alone.
        s.set_group(group::ALL, 0.0, 0);
        assert_eq!(s.interval(0), Some(Some(1_000_000)));
        assert_eq!(s.interval(33), Some(None));
    }
}
