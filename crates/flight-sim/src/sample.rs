//! Flying a whole profile without sockets: for tests, the loads engineer and sample data.

use crate::profile::Profile;
use crate::sim::{Event, Sample, Simulator};

/// A flown profile: the samples at a chosen rate and every event.
#[derive(Debug, Clone)]
pub struct FlightRecord {
    /// Samples, in time order.
    pub samples: Vec<Sample>,
    /// Events, in time order.
    pub events: Vec<Event>,
    /// The simulator's fixed time step, s.
    pub dt_s: f64,
}

/// Flies `profile` from the first step to the end (or `simulation.max_flight_time_s`) with
/// noise seed `seed` and returns the samples every `every_ticks` time steps (1 = every step of
/// `simulation.dt_s`, 400 Hz by default) plus all events. The flight starts at t = 0 (no
/// pre-flight wait).
pub fn fly_profile(profile: &Profile, seed: u64, every_ticks: usize) -> FlightRecord {
    let every = every_ticks.max(1);
    let mut sim = Simulator::new(profile.clone(), seed);
    sim.start_flight();
    let mut samples = Vec::new();
    let mut events = Vec::new();
    let mut k = 0usize;
    while !sim.finished() {
        let s = sim.step();
        if k.is_multiple_of(every) {
            samples.push(s);
        }
        k += 1;
        events.extend(sim.drain_events());
    }
    // One last sample at rest after the end.
    samples.push(sim.step());
    events.extend(sim.drain_events());
    FlightRecord {
        samples,
        events,
        dt_s: sim.dt(),
    }
}

/// Column names of [`csv_row`].
pub const CSV_HEADER: &str = "t_s,flight_time_s,step_index,step_kind,phase,armed,airborne,\
east_m,north_m,up_m,v_east_m_s,v_north_m_s,v_up_m_s,lat_deg,lon_deg,alt_amsl_m,\
roll_rad,pitch_rad,yaw_rad,p_frd_rad_s,q_frd_rad_s,r_frd_rad_s,airspeed_m_s,alpha_rad,beta_rad,\
n_z,n_z_command,accel_x_frd_m_s2,accel_y_frd_m_s2,accel_z_frd_m_s2,cl,cd,lift_n,drag_n,thrust_n,\
throttle,gear_force_n,aero_power_w,wing_released,deploy_fraction,span_m,area_m2,mass_kg";

/// One sample as a CSV row (columns of [`CSV_HEADER`]; SI units, ENU and FRD as named).
pub fn csv_row(s: &Sample, mass_kg: f64) -> String {
    let phase = serde_yaml::to_string(&s.phase).unwrap_or_default();
    format!(
        "{:.4},{:.4},{},{},{},{},{},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.8},{:.8},{:.4},\
{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.5},{:.6},{:.6},{:.6},{:.6},{:.5},{:.5},{:.5},{:.6},{:.6},\
{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.5},{}",
        s.t_s,
        s.flight_time_s,
        s.step_index,
        s.step_kind,
        phase.trim(),
        u8::from(s.armed),
        u8::from(s.airborne),
        s.position_enu_m.x,
        s.position_enu_m.y,
        s.position_enu_m.z,
        s.velocity_enu_m_s.x,
        s.velocity_enu_m_s.y,
        s.velocity_enu_m_s.z,
        s.geodetic.lat.to_degrees(),
        s.geodetic.lon.to_degrees(),
        s.geodetic.alt_amsl,
        s.roll_rad,
        s.pitch_rad,
        s.yaw_rad,
        s.body_rate_frd_rad_s.x,
        s.body_rate_frd_rad_s.y,
        s.body_rate_frd_rad_s.z,
        s.airspeed_m_s,
        s.alpha_rad,
        s.beta_rad,
        s.n_z,
        s.n_z_command,
        s.imu.accel_frd_m_s2.x,
        s.imu.accel_frd_m_s2.y,
        s.imu.accel_frd_m_s2.z,
        s.cl,
        s.cd,
        s.lift_n,
        s.drag_n,
        s.thrust_n,
        s.throttle,
        s.gear_force_n,
        s.aero_power_w,
        u8::from(s.wing.released),
        s.wing.deploy_fraction,
        s.wing.span_m,
        s.wing.area_m2,
        mass_kg,
    )
}
