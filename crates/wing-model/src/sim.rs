//! Event-driven deployment simulation: integration with the adaptive Dormand-Prince 5(4)
//! stepper, location of lock crossings and fold-stop contacts, impulsive constraint changes,
//! and the dense trajectory that [`Deployment::sample`] reads.

use serde::Serialize;
use tracing::{debug, warn};

use crate::error::WingError;
use crate::geometry::SpanGeometry;
use crate::linalg::{chol_solve_sub, lcp_spd};
use crate::model::{Dynamics, Model, Workspace};
use crate::ode::{Dopri5, StepError, Tolerances};
use crate::params::WingParams;

/// Options of one simulation run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimOptions {
    /// Apply the snap-fit locks: a unit becomes rigid the first time it reaches equilibrium
    /// (theta = 0, or x = 0 for `paper-chain`). Without locks the system runs free and each
    /// unit's first equilibrium time is reported instead (as the paper's section 3.2 does).
    pub lock: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions { lock: true }
    }
}

/// Lock state of one unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum LockState {
    /// Not (yet) locked; with locks off, always.
    Unlocked,
    /// Reached theta = 0 with at least the snap-fit's energy absorption: latched and rigid.
    Locked,
    /// Reached theta = 0 with less kinetic energy than the snap-fit absorbs: the unit stalls
    /// short of the latch (treated as rigid at theta = 0, but not latched).
    LockFailed,
}

impl LockState {
    /// The JSON / CSV spelling (`UNLOCKED`, `LOCKED`, `LOCK_FAILED`).
    pub fn as_str(&self) -> &'static str {
        match self {
            LockState::Unlocked => "UNLOCKED",
            LockState::Locked => "LOCKED",
            LockState::LockFailed => "LOCK_FAILED",
        }
    }
}

/// Phase of the whole wing at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum WingPhase {
    /// Before release (t < 0): held folded by the dragrope.
    Stowed,
    /// Released, not every unit locked yet (with locks off: always after release).
    Deploying,
    /// Every unit LOCKED.
    DeployedLocked,
    /// A unit is LOCK_FAILED, or the run ended (`simulation.max_time_s`) with units that never
    /// reached equilibrium.
    Fault,
}

impl WingPhase {
    /// The CSV spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            WingPhase::Stowed => "STOWED",
            WingPhase::Deploying => "DEPLOYING",
            WingPhase::DeployedLocked => "DEPLOYED_LOCKED",
            WingPhase::Fault => "FAULT",
        }
    }
}

/// Result for one unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnitResult {
    /// 1 = root unit (next to the fixed inner segment), n = tip unit.
    pub index: usize,
    /// Time after release at which the unit first reached equilibrium (theta = 0; x = 0 for
    /// `paper-chain`), s; with locks on, the lock time. `None` if it never did within
    /// `simulation.max_time_s`.
    pub lock_time_s: Option<f64>,
    /// Final lock state (UNLOCKED with locks off).
    pub lock_state: LockState,
    /// Kinetic energy the lock takes out at that instant, J: the energy lost when the unit's
    /// coordinate is stopped impulsively, T(before) - T(after) with the other units' momenta
    /// conserved (for one unit, its whole kinetic energy, as the paper compares). With locks
    /// off, the energy a lock would have had to take.
    pub lock_kinetic_energy_j: Option<f64>,
    /// The snap-fit energy absorption it was compared with, J (`lock.energy_absorption_j`).
    pub snap_fit_energy_j: f64,
}

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum EventKind {
    /// First equilibrium crossing with locks off.
    Equilibrium,
    /// The unit reached theta = 0 and latched.
    Locked,
    /// The unit reached theta = 0 with too little energy to latch.
    LockFailed,
    /// The unit hit the fold stop (theta = 90 deg) moving towards it (plastic impact).
    FoldStopContact,
    /// The unit is held against the fold stop by its neighbours' reaction.
    FoldStopHold,
    /// The fold stop's reaction on the unit fell to zero; it moves off the stop.
    FoldStopRelease,
}

/// One event of a deployment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeploymentEvent {
    /// Time after release, s.
    pub t_s: f64,
    /// Unit index (1 = root).
    pub unit: usize,
    /// What happened.
    pub kind: EventKind,
    /// Kinetic energy taken out by the event, J (0 for hold and release).
    pub energy_j: f64,
}

/// Work done by the integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct IntegrationStats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
}

/// Energy of the system at a time, J.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EnergyBreakdown {
    /// Kinetic energy, J.
    pub kinetic_j: f64,
    /// Potential energy of springs and creases, J.
    pub potential_j: f64,
    /// Kinetic energy taken out by locks and fold-stop impacts up to this time, J.
    pub dissipated_j: f64,
}

impl EnergyBreakdown {
    /// Kinetic + potential + dissipated: constant in an exact solution, J.
    pub fn total_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.dissipated_j
    }
}

/// State of one unit at a time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnitSnapshot {
    /// 1 = root unit.
    pub index: usize,
    /// Rod angle to the span line, rad (pi/2 folded, 0 expanded). For `paper-chain`, the
    /// slider displacement mapped linearly: theta = (pi/2) (-x / stroke).
    pub theta_rad: f64,
    /// d theta / dt, rad/s.
    pub theta_rate_rad_s: f64,
    /// Rib spacing of the unit, x_folded + 2 l cos(theta), m.
    pub rib_spacing_m: f64,
    /// Rate of the rib spacing, m/s.
    pub rib_spacing_rate_m_s: f64,
    /// Lock state as of this time (flips exactly at the lock time).
    pub lock_state: LockState,
    /// `paper-chain` only: the slider's displacement from equilibrium x, m (negative before
    /// equilibrium).
    pub displacement_m: Option<f64>,
}

/// State of the wing at a time after release.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// Time after release, s.
    pub t_s: f64,
    /// Phase of the wing.
    pub phase: WingPhase,
    /// Every unit, root first.
    pub units: Vec<UnitSnapshot>,
    /// Length of the morphing segment (sum of rib spacings), m.
    pub morphing_segment_length_m: f64,
    /// Semi-span (plane of symmetry to tip), m.
    pub semi_span_m: f64,
    /// Semi-span over the folded semi-span.
    pub span_ratio: f64,
    /// 0 fully folded .. 1 fully expanded.
    pub extension_fraction: f64,
}

/// The dense trajectory: one continuous-extension polynomial per integrator step.
#[derive(Debug, Clone)]
struct Trajectory {
    dim: usize,
    t0: Vec<f64>,
    t1: Vec<f64>,
    coeffs: Vec<f64>,
    y_start: Vec<f64>,
    y_end: Vec<f64>,
    t_end: f64,
    /// (time, cumulative energy taken out by events up to and including that time)
    dissipated: Vec<(f64, f64)>,
}

impl Trajectory {
    fn push(&mut self, s: &Dopri5) {
        if s.t > s.t_old {
            self.t0.push(s.t_old);
            self.t1.push(s.t);
            self.coeffs.extend_from_slice(&s.coeffs);
        }
    }

    /// Component `i` of the state at time t.
    fn component(&self, t: f64, i: usize) -> f64 {
        if t < 0.0 || self.t0.is_empty() {
            return self.y_start[i];
        }
        if t >= self.t_end {
            return self.y_end[i];
        }
        let k = self.t0.partition_point(|&s| s <= t).saturating_sub(1);
        let (a, b) = (self.t0[k], self.t1[k]);
        let s = if b > a {
            ((t - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let n = self.dim;
        let c = &self.coeffs[k * 5 * n..(k + 1) * 5 * n];
        let s1 = 1.0 - s;
        c[i] + s * (c[n + i] + s1 * (c[2 * n + i] + s * (c[3 * n + i] + s1 * c[4 * n + i])))
    }

    fn dissipated_at(&self, t: f64) -> f64 {
        let k = self.dissipated.partition_point(|&(s, _)| s <= t);
        if k == 0 {
            0.0
        } else {
            self.dissipated[k - 1].1
        }
    }
}

/// The outcome of a deployment run: per-unit results, events, and the dense trajectory.
#[derive(Debug, Clone)]
pub struct Deployment {
    /// The model that was run.
    pub model: Model,
    /// Whether locks were applied.
    pub lock_enabled: bool,
    /// The span geometry.
    pub span: SpanGeometry,
    /// Per unit, index 1 = root.
    pub units: Vec<UnitResult>,
    /// Time after release when the last unit reached equilibrium (with locks: the last lock),
    /// s; `None` if some unit never did.
    pub fully_deployed_time_s: Option<f64>,
    /// Every event in time order.
    pub events: Vec<DeploymentEvent>,
    /// Integrator work.
    pub stats: IntegrationStats,
    dynamics: Dynamics,
    traj: Trajectory,
    output_interval_s: f64,
    tail_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    Free,
    Held,
    Locked,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Ev {
    Cross(usize),
    Contact(usize),
    Release(usize),
}

/// Runs a deployment of `units` units with the given model.
pub fn simulate(
    params: &WingParams,
    model: Model,
    units: usize,
    options: SimOptions,
) -> Result<Deployment, WingError> {
    simulate_with_progress(params, model, units, options, &mut |_| {})
}

/// As [`simulate`], calling `progress(t)` with the simulated time (s) after every step.
pub fn simulate_with_progress(
    params: &WingParams,
    model: Model,
    units: usize,
    options: SimOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<Deployment, WingError> {
    params.validate()?;
    let span = SpanGeometry::new(params, units)?;
    let dynamics = Dynamics::new(params, model, units);
    let mut engine = Engine::new(params, &dynamics, model, options.lock);
    engine.run(progress)?;
    let Engine {
        results,
        events,
        traj,
        stats,
        ..
    } = engine;
    let fully = if results.iter().all(|u| u.lock_time_s.is_some()) {
        results
            .iter()
            .filter_map(|u| u.lock_time_s)
            .reduce(f64::max)
    } else {
        None
    };
    Ok(Deployment {
        model,
        lock_enabled: options.lock,
        span,
        units: results,
        fully_deployed_time_s: fully,
        events,
        stats,
        dynamics,
        traj,
        output_interval_s: params.simulation.output_interval_s,
        tail_s: params.simulation.free_run_tail_s,
    })
}

struct Engine<'a> {
    p: &'a WingParams,
    d: &'a Dynamics,
    model: Model,
    n: usize,
    lock: bool,
    stop: Option<f64>,
    status: Vec<Status>,
    crossed: Vec<bool>,
    ws: Workspace,
    results: Vec<UnitResult>,
    events: Vec<DeploymentEvent>,
    traj: Trajectory,
    stats: IntegrationStats,
    dissipated: f64,
}

/// Right-hand side with the DOFs not in `free` frozen.
fn rhs(
    d: &Dynamics,
    n: usize,
    free: &[usize],
    y: &[f64],
    dy: &mut [f64],
    ws: &mut Workspace,
    acc: &mut [f64],
) {
    let (q, v) = y.split_at(n);
    if !d.accelerations(q, v, free, acc, ws) {
        dy.iter_mut().for_each(|x| *x = f64::NAN);
        return;
    }
    dy.iter_mut().for_each(|x| *x = 0.0);
    for &i in free {
        dy[i] = v[i];
        dy[n + i] = acc[i];
    }
}

impl<'a> Engine<'a> {
    fn new(p: &'a WingParams, d: &'a Dynamics, model: Model, lock: bool) -> Self {
        let n = d.n();
        let q0 = d.initial_coordinate(p);
        let mut y0 = vec![0.0; 2 * n];
        y0[..n].iter_mut().for_each(|q| *q = q0);
        let results = (0..n)
            .map(|i| UnitResult {
                index: i + 1,
                lock_time_s: None,
                lock_state: LockState::Unlocked,
                lock_kinetic_energy_j: None,
                snap_fit_energy_j: p.lock.energy_absorption_j,
            })
            .collect();
        Engine {
            p,
            d,
            model,
            n,
            lock,
            stop: d.fold_stop(p),
            status: vec![Status::Free; n],
            crossed: vec![false; n],
            ws: Workspace::new(n),
            results,
            events: Vec::new(),
            traj: Trajectory {
                dim: 2 * n,
                t0: Vec::new(),
                t1: Vec::new(),
                coeffs: Vec::new(),
                y_start: y0.clone(),
                y_end: y0,
                t_end: 0.0,
                dissipated: Vec::new(),
            },
            stats: IntegrationStats::default(),
            dissipated: 0.0,
        }
    }

    fn free(&self) -> Vec<usize> {
        (0..self.n)
            .filter(|&i| self.status[i] == Status::Free)
            .collect()
    }

    fn not_locked(&self) -> Vec<usize> {
        (0..self.n)
            .filter(|&i| self.status[i] != Status::Locked)
            .collect()
    }

    fn integration_error(&self, t: f64, e: StepError) -> WingError {
        WingError::Integration {
            t_s: t,
            model: self.model.to_string(),
            message: e.to_string(),
        }
    }

    fn finished(&self, t: f64) -> bool {
        if self.lock {
            self.status.iter().all(|s| *s == Status::Locked)
        } else {
            let last = self
                .results
                .iter()
                .filter_map(|r| r.lock_time_s)
                .reduce(f64::max);
            self.crossed.iter().all(|c| *c)
                && last.is_some_and(|l| t >= l + self.p.simulation.free_run_tail_s)
        }
    }

    fn run(&mut self, progress: &mut dyn FnMut(f64)) -> Result<(), WingError> {
        let n = self.n;
        let sim = &self.p.simulation;
        let tol = Tolerances {
            rtol: sim.rtol,
            atol: sim.atol,
            max_step: sim.max_step_s,
        };
        let max_time = sim.max_time_s;
        let mut y = self.traj.y_start.clone();
        let mut t = 0.0;
        self.resolve_rest_contacts(t, &mut y, &[]);
        let mut acc = vec![0.0; n];
        let mut ws = Workspace::new(n);
        let d = self.d;
        let mut free = self.free();
        let mut f =
            |_t: f64, yy: &[f64], dy: &mut [f64]| rhs(d, n, &free, yy, dy, &mut ws, &mut acc);
        let mut stepper =
            Dopri5::new(&mut f, t, &y, tol).map_err(|e| self.integration_error(t, e))?;
        let mut same_time_events = 0usize;
        let mut last_event_t = f64::NEG_INFINITY;
        while !self.finished(t) && t < max_time {
            let mut t_limit = max_time;
            if !self.lock && self.crossed.iter().all(|c| *c) {
                let last = self
                    .results
                    .iter()
                    .filter_map(|r| r.lock_time_s)
                    .fold(0.0, f64::max);
                t_limit = t_limit.min(last + self.p.simulation.free_run_tail_s);
            }
            if t_limit <= t {
                break;
            }
            {
                let mut f = |_t: f64, yy: &[f64], dy: &mut [f64]| {
                    rhs(d, n, &free, yy, dy, &mut ws, &mut acc)
                };
                stepper
                    .step(&mut f, t_limit)
                    .map_err(|e| self.integration_error(t, e))?;
            }
            let found = self.find_event(&stepper);
            match found {
                None => {
                    self.traj.push(&stepper);
                    t = stepper.t;
                    y.copy_from_slice(&stepper.y);
                }
                Some((t_ev, _)) => {
                    let mut f = |_t: f64, yy: &[f64], dy: &mut [f64]| {
                        rhs(d, n, &free, yy, dy, &mut ws, &mut acc)
                    };
                    let t_star = self.refine_event(&mut stepper, &mut f, t_ev, found.map(|x| x.1));
                    self.traj.push(&stepper);
                    t = t_star;
                    y.copy_from_slice(&stepper.y);
                    let evs = self.simultaneous_events(&y);
                    if (t - last_event_t).abs() <= 1e-12 {
                        same_time_events += 1;
                        if same_time_events > 4 * n + 8 {
                            return Err(WingError::Integration {
                                t_s: t,
                                model: self.model.to_string(),
                                message: "events repeat at the same instant (chattering at the \
                                          fold stop); try simulation.fold_stop: false"
                                    .into(),
                            });
                        }
                    } else {
                        same_time_events = 0;
                    }
                    last_event_t = t;
                    self.apply_events(t, &mut y, &evs);
                    free = self.free();
                    let mut f = |_t: f64, yy: &[f64], dy: &mut [f64]| {
                        rhs(d, n, &free, yy, dy, &mut ws, &mut acc)
                    };
                    let hint = stepper.h_next.max(stepper.h_last);
                    stepper
                        .reset(&mut f, t, &y, Some(hint))
                        .map_err(|e| self.integration_error(t, e))?;
                }
            }
            progress(t);
        }
        if !self.finished(t) {
            let missing: Vec<usize> = (0..n)
                .filter(|&i| self.results[i].lock_time_s.is_none())
                .map(|i| i + 1)
                .collect();
            warn!(model = %self.model, t_s = t, ?missing, "deployment did not complete within simulation.max_time_s");
        }
        coalesce_events(&mut self.events);
        for e in &self.events {
            debug!(model = %self.model, t_s = e.t_s, unit = e.unit, kind = ?e.kind, energy_j = e.energy_j, "deployment event");
        }
        self.traj.y_end = y;
        self.traj.t_end = t;
        self.stats = IntegrationStats {
            steps: stepper.naccept,
            rejected_steps: stepper.nreject,
            rhs_evaluations: stepper.nfev,
        };
        Ok(())
    }

    /// Stop reaction z_p (>= 0 pushes the unit off the stop) for every held unit, at state y.
    fn stop_reactions(&mut self, y: &[f64], out: &mut Vec<(usize, f64)>) {
        out.clear();
        let n = self.n;
        if !self.status.contains(&Status::Held) {
            return;
        }
        let (q, v) = y.split_at(n);
        let free = self.free();
        let mut acc = vec![0.0; n];
        let ok = self.d.accelerations(q, v, &free, &mut acc, &mut self.ws);
        self.d.mass_matrix(q, &mut self.ws.mass);
        for p in 0..n {
            if self.status[p] != Status::Held {
                continue;
            }
            let z = if ok {
                let ma: f64 = free.iter().map(|&k| self.ws.mass[p * n + k] * acc[k]).sum();
                self.ws.forces_of(self.d, q, v, p) - ma
            } else {
                f64::NAN
            };
            out.push((p, z));
        }
    }

    /// The earliest event in the last step, if any: (approximate time, event).
    fn find_event(&mut self, s: &Dopri5) -> Option<(f64, Ev)> {
        let n = self.n;
        let mut cands: Vec<Ev> = Vec::new();
        for i in 0..n {
            if self.status[i] != Status::Free {
                continue;
            }
            let need = if self.lock { true } else { !self.crossed[i] };
            if need && s.y_old[i] > 0.0 && s.y[i] <= 0.0 {
                cands.push(Ev::Cross(i));
            }
            if let Some(stop) = self.stop
                && s.y[i] - stop > 1e-12
            {
                cands.push(Ev::Contact(i));
            }
        }
        if self.status.contains(&Status::Held) {
            let mut r0 = Vec::new();
            let mut r1 = Vec::new();
            self.stop_reactions(&s.y_old, &mut r0);
            self.stop_reactions(&s.y, &mut r1);
            for ((p, z0), (_, z1)) in r0.iter().zip(r1.iter()) {
                if *z0 > 0.0 && *z1 <= 0.0 {
                    cands.push(Ev::Release(*p));
                }
            }
        }
        let mut best: Option<(f64, Ev)> = None;
        let mut buf = vec![0.0; 2 * n];
        for ev in cands {
            let te = self.locate(s, ev, &mut buf);
            if best.is_none_or(|(tb, _)| te < tb) {
                best = Some((te, ev));
            }
        }
        best
    }

    fn event_value(&mut self, ev: Ev, y: &[f64]) -> f64 {
        match ev {
            Ev::Cross(i) => y[i],
            Ev::Contact(i) => y[i] - self.stop.unwrap_or(f64::INFINITY),
            Ev::Release(p) => {
                let mut r = Vec::new();
                self.stop_reactions(y, &mut r);
                r.iter().find(|(k, _)| *k == p).map(|x| x.1).unwrap_or(0.0)
            }
        }
    }

    /// Locates the root of the event function on the dense output of the last step (Illinois
    /// method), to ~1e-14 s.
    fn locate(&mut self, s: &Dopri5, ev: Ev, buf: &mut [f64]) -> f64 {
        let (mut a, mut b) = (s.t_old, s.t);
        let mut fa = self.event_value(ev, &s.y_old);
        let mut fb = self.event_value(ev, &s.y);
        if fa == 0.0 || fa.signum() == fb.signum() {
            return a;
        }
        let mut side = 0i32;
        for _ in 0..200 {
            if (b - a).abs() <= 1e-15 * b.abs().max(1.0) {
                break;
            }
            let mut c = (a * fb - b * fa) / (fb - fa);
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            s.dense(c, buf);
            let fc = self.event_value(ev, buf);
            if fc == 0.0 {
                return c;
            }
            if fc.signum() == fb.signum() {
                b = c;
                fb = fc;
                if side == -1 {
                    fa *= 0.5;
                }
                side = -1;
            } else {
                a = c;
                fa = fc;
                if side == 1 {
                    fb *= 0.5;
                }
                side = 1;
            }
        }
        // the crossing is at the first point where the function has changed sign
        b
    }

    /// Ends the step exactly at the event: re-integrates from the step start to t_ev and
    /// corrects t_ev with Newton's method on the re-integrated state (coordinate events).
    fn refine_event<F: FnMut(f64, &[f64], &mut [f64])>(
        &mut self,
        s: &mut Dopri5,
        f: &mut F,
        t_ev: f64,
        ev: Option<Ev>,
    ) -> f64 {
        let n = self.n;
        let (lo, hi) = (s.t_old, s.t);
        let mut t_ev = t_ev.clamp(lo, hi);
        s.restep_to(f, t_ev);
        if let Some(Ev::Cross(i) | Ev::Contact(i)) = ev {
            let target = match ev {
                Some(Ev::Contact(_)) => self.stop.unwrap_or(0.0),
                _ => 0.0,
            };
            for _ in 0..4 {
                let g = s.y[i] - target;
                let rate = s.y[n + i];
                if rate == 0.0 || !rate.is_finite() {
                    break;
                }
                let t_new = (t_ev - g / rate).clamp(lo, hi);
                if (t_new - t_ev).abs() <= 1e-15 * t_ev.abs().max(1.0) {
                    break;
                }
                t_ev = t_new;
                s.restep_to(f, t_ev);
            }
        }
        t_ev
    }

    /// All events that happen at the current state (the located one and any coincident ones).
    fn simultaneous_events(&mut self, y: &[f64]) -> Vec<Ev> {
        let n = self.n;
        let mut evs = Vec::new();
        let scale_q = y[..n].iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        for i in 0..n {
            if self.status[i] != Status::Free {
                continue;
            }
            let need = if self.lock { true } else { !self.crossed[i] };
            if need && y[i] <= 1e-12 * scale_q {
                evs.push(Ev::Cross(i));
            }
            if let Some(stop) = self.stop
                && y[i] - stop >= -1e-12
                && y[n + i] >= 0.0
            {
                evs.push(Ev::Contact(i));
            }
        }
        if self.status.contains(&Status::Held) {
            let mut r = Vec::new();
            self.stop_reactions(y, &mut r);
            let scale = r.iter().fold(1e-300_f64, |a, (_, z)| a.max(z.abs()));
            for (p, z) in r {
                if z <= 1e-12 * scale || !z.is_finite() {
                    evs.push(Ev::Release(p));
                }
            }
        }
        evs
    }

    fn kinetic(&mut self, y: &[f64]) -> f64 {
        let n = self.n;
        self.d.kinetic(&y[..n], &y[n..], &mut self.ws)
    }

    /// Velocities after stopping DOF `i` impulsively with the other free DOFs' momenta
    /// conserved; returns the kinetic energy lost. Held (fold-stop) units are kept at rest;
    /// this is exact for the models here because a unit at theta = 0 has no inertial coupling
    /// to the others (coupled, nonlinear) and the chain has no fold stop.
    fn stop_dof(&mut self, y: &mut [f64], i: usize) -> f64 {
        let n = self.n;
        let t_before = self.kinetic(y);
        let (q, v) = y.split_at_mut(n);
        self.d.mass_matrix(q, &mut self.ws.mass);
        let others: Vec<usize> = (0..n)
            .filter(|&k| k != i && self.status[k] == Status::Free)
            .collect();
        let mut rhs: Vec<f64> = others
            .iter()
            .map(|&r| (0..n).map(|k| self.ws.mass[r * n + k] * v[k]).sum())
            .collect();
        let mut work = vec![0.0; others.len() * others.len()];
        if !others.is_empty() && chol_solve_sub(&self.ws.mass, n, &others, &mut rhs, &mut work) {
            for (k, &r) in others.iter().enumerate() {
                v[r] = rhs[k];
            }
        }
        v[i] = 0.0;
        let t_after = self.kinetic(y);
        (t_before - t_after).max(0.0)
    }

    fn record_dissipation(&mut self, t: f64, e: f64) {
        if e > 0.0 {
            self.dissipated += e;
            self.traj.dissipated.push((t, self.dissipated));
        }
    }

    fn push_event(&mut self, t: f64, unit: usize, kind: EventKind, energy_j: f64) {
        tracing::trace!(t_s = t, unit = unit + 1, ?kind, energy_j, status = ?self.status, "raw event");
        self.events.push(DeploymentEvent {
            t_s: t,
            unit: unit + 1,
            kind,
            energy_j,
        });
    }

    fn apply_events(&mut self, t: f64, y: &mut [f64], evs: &[Ev]) {
        let n = self.n;
        let mut contacts = Vec::new();
        for &ev in evs {
            match ev {
                Ev::Cross(i) => {
                    if self.lock {
                        y[i] = 0.0;
                        let e = self.stop_dof(y, i);
                        y[n + i] = 0.0;
                        self.status[i] = Status::Locked;
                        self.crossed[i] = true;
                        self.record_dissipation(t, e);
                        let state = if e >= self.p.lock.energy_absorption_j {
                            LockState::Locked
                        } else {
                            LockState::LockFailed
                        };
                        let r = &mut self.results[i];
                        r.lock_time_s = Some(t);
                        r.lock_state = state;
                        r.lock_kinetic_energy_j = Some(e);
                        let kind = if state == LockState::Locked {
                            EventKind::Locked
                        } else {
                            EventKind::LockFailed
                        };
                        self.push_event(t, i, kind, e);
                    } else {
                        let mut probe = y.to_vec();
                        probe[i] = 0.0;
                        let e = self.stop_dof(&mut probe, i);
                        self.crossed[i] = true;
                        let r = &mut self.results[i];
                        r.lock_time_s = Some(t);
                        r.lock_kinetic_energy_j = Some(e);
                        self.push_event(t, i, EventKind::Equilibrium, e);
                    }
                }
                Ev::Contact(i) => contacts.push(i),
                Ev::Release(p) => {
                    self.status[p] = Status::Free;
                    self.push_event(t, p, EventKind::FoldStopRelease, 0.0);
                }
            }
        }
        if !contacts.is_empty() {
            self.impact(t, y, &contacts);
        }
        // released units stay candidates: the (jerk-level) LCP confirms which leave
        self.resolve_rest_contacts(t, y, &[]);
    }

    /// Plastic impact of `hitting` units on the fold stop, with the units already held there as
    /// further unilateral contacts (impulse LCP).
    fn impact(&mut self, t: f64, y: &mut [f64], hitting: &[usize]) {
        let n = self.n;
        let Some(stop) = self.stop else { return };
        for &i in hitting {
            y[i] = stop;
        }
        let t_before = self.kinetic(y);
        let mut contact: Vec<usize> = hitting.to_vec();
        contact.extend((0..n).filter(|&k| self.status[k] == Status::Held && !hitting.contains(&k)));
        let fset = self.not_locked();
        let (qv, vv) = y.split_at_mut(n);
        let vminus: Vec<f64> = contact.iter().map(|&p| vv[p]).collect();
        let cols = self.inverse_columns(qv, &fset, &contact);
        let m = contact.len();
        let a: Vec<f64> = (0..m * m).map(|ab| cols[ab % m][contact[ab / m]]).collect();
        let qlcp: Vec<f64> = vminus.iter().map(|v| -v).collect();
        if let Some(z) = lcp_spd(&a, &qlcp) {
            for (c, col) in cols.iter().enumerate() {
                for &k in &fset {
                    vv[k] -= z[c] * col[k];
                }
            }
            for (c, &p) in contact.iter().enumerate() {
                if z[c] > 0.0 {
                    vv[p] = 0.0;
                }
            }
        } else {
            for &i in hitting {
                vv[i] = 0.0;
            }
        }
        let e = (t_before - self.kinetic(y)).max(0.0);
        self.record_dissipation(t, e);
        for &i in hitting {
            self.push_event(t, i, EventKind::FoldStopContact, e / hitting.len() as f64);
        }
    }

    /// Columns of M_FF^-1 for the units in `cols_for` (each column as a full-length vector,
    /// zero outside F).
    fn inverse_columns(&mut self, q: &[f64], fset: &[usize], cols_for: &[usize]) -> Vec<Vec<f64>> {
        let n = self.n;
        self.d.mass_matrix(q, &mut self.ws.mass);
        let mut work = vec![0.0; fset.len() * fset.len()];
        cols_for
            .iter()
            .map(|&p| {
                let mut b: Vec<f64> = fset
                    .iter()
                    .map(|&k| if k == p { 1.0 } else { 0.0 })
                    .collect();
                let mut col = vec![0.0; n];
                if chol_solve_sub(&self.ws.mass, n, fset, &mut b, &mut work) {
                    for (k, &r) in fset.iter().enumerate() {
                        col[r] = b[k];
                    }
                }
                col
            })
            .collect()
    }

    /// Decides which units resting on the fold stop (coordinate at the stop, zero velocity) are
    /// held by it: the acceleration-level LCP with the stop reactions as unknowns. Units for
    /// which it is degenerate (zero reaction and zero acceleration, as when a stack of held
    /// units loses its load at one instant: their reactions are then identical) are decided by
    /// the same LCP one derivative higher (reaction rates against jerks).
    fn resolve_rest_contacts(&mut self, t: f64, y: &mut [f64], exclude: &[usize]) {
        let n = self.n;
        let Some(stop) = self.stop else { return };
        let vscale = y[n..].iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        let cand: Vec<usize> = (0..n)
            .filter(|&k| {
                self.status[k] != Status::Locked
                    && !exclude.contains(&k)
                    && (y[k] - stop).abs() <= 1e-12
                    && y[n + k].abs() <= 1e-12 * vscale
            })
            .collect();
        if cand.is_empty() {
            return;
        }
        let before: Vec<Status> = self.status.clone();
        for &k in &cand {
            self.status[k] = Status::Free;
            y[k] = stop;
            y[n + k] = 0.0;
        }
        let fset = self.not_locked();
        let mut acc = vec![0.0; n];
        if !self
            .d
            .accelerations(&y[..n], &y[n..], &fset, &mut acc, &mut self.ws)
        {
            return;
        }
        let ascale = fset.iter().fold(1e-300_f64, |m, &k| m.max(acc[k].abs()));
        let (z, w) = self.contact_lcp(&y[..n], &fset, &cand, &acc);
        let tol = 1e-8 * ascale;
        let mut hold: Vec<bool> = z.iter().map(|&zc| zc > tol).collect();
        let degenerate: Vec<usize> = (0..cand.len())
            .filter(|&c| z[c] <= tol && w[c] <= tol)
            .collect();
        if !degenerate.is_empty() {
            for (c, &p) in cand.iter().enumerate() {
                self.status[p] = if hold[c] { Status::Held } else { Status::Free };
            }
            let free = self.free();
            let mut a0 = vec![0.0; n];
            let mut a1 = vec![0.0; n];
            let ok0 = self
                .d
                .accelerations(&y[..n], &y[n..], &free, &mut a0, &mut self.ws);
            // jerk along the trajectory by a forward difference over a tiny time step
            let dt = 1e-8;
            let mut y1 = y.to_vec();
            for &k in &free {
                y1[k] += dt * y[n + k];
                y1[n + k] += dt * a0[k];
            }
            let ok1 = self
                .d
                .accelerations(&y1[..n], &y1[n..], &free, &mut a1, &mut self.ws);
            if ok0 && ok1 {
                let jerk: Vec<f64> = (0..n).map(|k| (a1[k] - a0[k]) / dt).collect();
                let dcand: Vec<usize> = degenerate.iter().map(|&c| cand[c]).collect();
                let (zd, _) = self.contact_lcp(&y[..n], &free, &dcand, &jerk);
                for (k, &c) in degenerate.iter().enumerate() {
                    hold[c] = zd[k] > 0.0;
                }
            }
        }
        for (c, &p) in cand.iter().enumerate() {
            if hold[c] {
                self.status[p] = Status::Held;
                if before[p] != Status::Held {
                    self.push_event(t, p, EventKind::FoldStopHold, 0.0);
                }
            } else {
                self.status[p] = Status::Free;
                if before[p] == Status::Held {
                    self.push_event(t, p, EventKind::FoldStopRelease, 0.0);
                }
            }
        }
    }

    /// The contact LCP for units `cand` resting on the stop, given the unconstrained rates
    /// `rate` (accelerations or jerks) with the DOFs in `fset` free: w = -rate_P + (M_FF^-1)_PP z.
    /// Returns (z, w).
    fn contact_lcp(
        &mut self,
        q: &[f64],
        fset: &[usize],
        cand: &[usize],
        rate: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let m = cand.len();
        let cols = self.inverse_columns(q, fset, cand);
        let a: Vec<f64> = (0..m * m).map(|ab| cols[ab % m][cand[ab / m]]).collect();
        let qlcp: Vec<f64> = cand.iter().map(|&p| -rate[p]).collect();
        let z = lcp_spd(&a, &qlcp).unwrap_or_else(|| {
            qlcp.iter()
                .map(|q| if *q < 0.0 { 1.0 } else { 0.0 })
                .collect()
        });
        let w: Vec<f64> = (0..m)
            .map(|r| qlcp[r] + (0..m).map(|c| a[r * m + c] * z[c]).sum::<f64>())
            .collect();
        (z, w)
    }
}

/// Removes bookkeeping noise from the event log: zero-energy fold-stop "impacts" (a unit
/// resting on the stop being re-held) and release/hold pairs of one unit at one instant.
fn coalesce_events(events: &mut Vec<DeploymentEvent>) {
    events.retain(|e| !(e.kind == EventKind::FoldStopContact && e.energy_j <= 0.0));
    let mut i = 0;
    while i < events.len() {
        let (t, unit, kind) = (events[i].t_s, events[i].unit, events[i].kind);
        let partner = match kind {
            EventKind::FoldStopRelease => Some(EventKind::FoldStopHold),
            EventKind::FoldStopHold => Some(EventKind::FoldStopRelease),
            _ => None,
        };
        let found = partner.and_then(|pk| {
            events[i + 1..]
                .iter()
                .take_while(|e| e.t_s == t)
                .position(|e| e.unit == unit && e.kind == pk)
                .map(|k| i + 1 + k)
        });
        match found {
            Some(j) => {
                events.remove(j);
                events.remove(i);
            }
            None => i += 1,
        }
    }
}

impl Workspace {
    /// Q_p at (q, v) (recomputes all forces; used off the hot path).
    fn forces_of(&mut self, d: &Dynamics, q: &[f64], v: &[f64], p: usize) -> f64 {
        d.forces(q, v, &mut self.forces, &mut self.tmp);
        self.forces[p]
    }
}

impl Deployment {
    /// Number of units.
    pub fn n_units(&self) -> usize {
        self.units.len()
    }

    /// Last simulated time, s. Sampling later returns the state at this time (with locks, the
    /// fully deployed state, which no longer changes).
    pub fn end_time_s(&self) -> f64 {
        self.traj.t_end
    }

    /// Time up to which outputs (CSV, plot) run: the end plus `simulation.free_run_tail_s`
    /// with locks (flat lines after the last lock), the end without.
    pub fn output_end_s(&self) -> f64 {
        if self.lock_enabled {
            self.traj.t_end + self.tail_s
        } else {
            self.traj.t_end
        }
    }

    /// Output sampling times: a uniform grid of `simulation.output_interval_s` from 0 to
    /// [`Deployment::output_end_s`], with every event time added.
    pub fn output_times(&self) -> Vec<f64> {
        let end = self.output_end_s();
        let dt = self.output_interval_s;
        let steps = (end / dt).floor() as usize;
        let mut ts: Vec<f64> = (0..=steps).map(|k| k as f64 * dt).collect();
        if ts.last().is_some_and(|&l| l < end) {
            ts.push(end);
        }
        ts.extend(self.events.iter().map(|e| e.t_s));
        ts.sort_by(f64::total_cmp);
        ts.dedup();
        ts
    }

    /// Raw generalised coordinates (theta in rad, or paper-chain compression xi = -x in m)
    /// and their rates at time t, root first.
    pub fn coordinates(&self, t_since_release_s: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.n_units();
        let q = (0..n)
            .map(|i| self.traj.component(t_since_release_s, i))
            .collect();
        let v = (0..n)
            .map(|i| {
                if t_since_release_s < 0.0 {
                    0.0
                } else {
                    self.traj.component(t_since_release_s, n + i)
                }
            })
            .collect();
        (q, v)
    }

    /// Kinetic, potential and dissipated energy at time t, J.
    pub fn energy_at(&self, t_since_release_s: f64) -> EnergyBreakdown {
        let (q, v) = self.coordinates(t_since_release_s);
        let mut ws = Workspace::new(q.len());
        EnergyBreakdown {
            kinetic_j: self.dynamics.kinetic(&q, &v, &mut ws),
            potential_j: self.dynamics.potential(&q),
            dissipated_j: if t_since_release_s < 0.0 {
                0.0
            } else {
                self.traj.dissipated_at(t_since_release_s)
            },
        }
    }

    /// Lock state of unit `i` (0-based) as of time t.
    fn lock_state_at(&self, i: usize, t: f64) -> LockState {
        let r = &self.units[i];
        match r.lock_time_s {
            Some(tl) if self.lock_enabled && t >= tl => r.lock_state,
            _ => LockState::Unlocked,
        }
    }

    /// Phase of the wing at time t.
    pub fn phase_at(&self, t_since_release_s: f64) -> WingPhase {
        let t = t_since_release_s;
        if t < 0.0 {
            return WingPhase::Stowed;
        }
        if !self.lock_enabled {
            return WingPhase::Deploying;
        }
        let states: Vec<LockState> = (0..self.n_units())
            .map(|i| self.lock_state_at(i, t))
            .collect();
        if states.contains(&LockState::LockFailed) {
            WingPhase::Fault
        } else if states.iter().all(|s| *s == LockState::Locked) {
            WingPhase::DeployedLocked
        } else if t >= self.traj.t_end && self.fully_deployed_time_s.is_none() {
            WingPhase::Fault
        } else {
            WingPhase::Deploying
        }
    }

    /// The state of the wing at `t_since_release_s` (s; negative = before release, stowed).
    /// Cheap (a binary search and a polynomial per unit) and exact at event times: a unit's
    /// lock state flips at its lock time, and its angle is exactly 0 from then on.
    pub fn sample(&self, t_since_release_s: f64) -> Snapshot {
        let mut s = Snapshot {
            t_s: 0.0,
            phase: WingPhase::Stowed,
            units: Vec::with_capacity(self.n_units()),
            morphing_segment_length_m: 0.0,
            semi_span_m: 0.0,
            span_ratio: 0.0,
            extension_fraction: 0.0,
        };
        self.sample_into(t_since_release_s, &mut s);
        s
    }

    /// As [`Deployment::sample`], reusing the snapshot's allocation.
    pub fn sample_into(&self, t_since_release_s: f64, out: &mut Snapshot) {
        let t = t_since_release_s;
        let n = self.n_units();
        let geo = self.span.unit;
        out.units.clear();
        let mut seg = 0.0;
        for i in 0..n {
            let q = self.traj.component(t, i);
            let v = if t < 0.0 {
                0.0
            } else {
                self.traj.component(t, n + i)
            };
            let (theta, rate, disp) = match &self.dynamics {
                Dynamics::PaperChain(c) => {
                    let k = std::f64::consts::FRAC_PI_2 / c.stroke_m;
                    (k * q, k * v, Some(-q))
                }
                _ => (q, v, None),
            };
            let spacing = geo.rib_spacing_m(theta);
            seg += spacing;
            out.units.push(UnitSnapshot {
                index: i + 1,
                theta_rad: theta,
                theta_rate_rad_s: rate,
                rib_spacing_m: spacing,
                rib_spacing_rate_m_s: geo.rib_spacing_rate_m_s(theta, rate),
                lock_state: self.lock_state_at(i, t),
                displacement_m: disp,
            });
        }
        let semi = self.span.semi_span_m(seg);
        out.t_s = t;
        out.phase = self.phase_at(t);
        out.morphing_segment_length_m = seg;
        out.semi_span_m = semi;
        out.span_ratio = self.span.span_ratio(semi);
        out.extension_fraction = self.span.extension_fraction(seg);
    }
}
