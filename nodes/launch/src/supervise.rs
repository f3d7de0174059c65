//! Starting, watching, restarting and stopping the processes of a [`Plan`].
//!
//! One event loop owns all the state; child processes, their output readers, timers and the
//! launcher's signal handlers send it events. See the crate documentation for the behaviour.

use std::collections::VecDeque;
use std::os::unix::process::ExitStatusExt;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tokio::io::{AsyncRead, BufReader};
use tokio::sync::mpsc;

use crate::config::{OnExit, Readiness, ReadyWhen, RespawnPolicy, StopSignal};
use crate::output::{Output, read_line, strip_ansi};
use crate::plan::{Plan, shell_quote};
use crate::sys;

/// How long the output of a process that exited is still waited for before its exit is reported
/// (its pipes close when it exits, unless a process it started keeps them open).
const DRAIN_AFTER_EXIT: Duration = Duration::from_millis(500);

/// How one node ended, for the summary and the exit code.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Ended well: exited 0, or stopped by the launcher and exited as it should.
    Ok(String),
    /// Did not end well.
    Failed(String),
    /// Never started (the launch stopped first).
    NotStarted(String),
}

impl Outcome {
    fn failed(&self) -> bool {
        matches!(self, Outcome::Failed(_))
    }
}

/// The result of a launch.
#[derive(Debug, Clone)]
pub struct LaunchSummary {
    /// Each node's name and outcome, in start order.
    pub nodes: Vec<(String, Outcome)>,
    /// The process exit code: 0 when every node ended well, 1 otherwise.
    pub exit_code: i32,
}

#[derive(Debug)]
enum Ev {
    Exited {
        idx: usize,
        inst: u32,
        status: Result<std::process::ExitStatus, String>,
    },
    Log {
        idx: usize,
        inst: u32,
        cond: usize,
    },
    Timer(Timer),
    Signal(i32),
}

#[derive(Debug, Clone, Copy)]
enum Timer {
    Delay { idx: usize, inst: u32, cond: usize },
    Timeout { idx: usize, inst: u32, cond: usize },
    Respawn { idx: usize, inst: u32 },
    Escalate { idx: usize, inst: u32, stage: u8 },
}

struct Inst {
    id: u32,
    pid: u32,
    started: Instant,
    /// Signals the launcher sent it.
    signals: Vec<i32>,
}

enum St {
    Pending,
    Running(Inst),
    RespawnWait { last_ok: bool, last: String },
    Done,
}

struct Cond {
    rw: ReadyWhen,
    satisfied: bool,
}

struct NodeRt {
    st: St,
    next_inst: u32,
    restarts: u32,
    conds: Vec<Cond>,
    /// This node's dependencies: (dependency index, condition index in its `conds`).
    edges: Vec<(usize, usize)>,
    outcome: Option<Outcome>,
    /// A failure that overrides how the process itself ended (not ready in time).
    forced_failure: Option<String>,
    ran: Duration,
    /// Whether its last instance ended with status 0 on its own (its readiness then stands).
    last_ok: bool,
}

struct Sup {
    plan: Plan,
    out: Output,
    extra_env: Vec<(String, String)>,
    nodes: Vec<NodeRt>,
    tx: mpsc::UnboundedSender<Ev>,
    stopping: bool,
    failed: bool,
    stop_queue: VecDeque<usize>,
    signals_received: u32,
}

/// Runs `plan` to its end; the launcher's own messages and the children's lines go to `out`.
pub async fn supervise(plan: Plan, out: Output) -> std::io::Result<LaunchSummary> {
    let (tx, mut rx) = mpsc::unbounded_channel();
    install_signals(&tx)?;
    // Set before each node's own environment, which wins.
    let mut extra_env = Vec::new();
    if out.color() {
        extra_env.push(("RCUTILS_COLORIZED_OUTPUT".into(), "1".into()));
    } else {
        extra_env.push(("NO_COLOR".into(), "1".into()));
        extra_env.push(("RCUTILS_COLORIZED_OUTPUT".into(), "0".into()));
    }
    extra_env.push(("PYTHONUNBUFFERED".into(), "1".into()));

    let n = plan.processes.len();
    let mut nodes: Vec<NodeRt> = (0..n)
        .map(|i| NodeRt {
            st: St::Pending,
            next_inst: 0,
            restarts: 0,
            conds: vec![Cond {
                rw: plan.processes[i].ready_when.clone(),
                satisfied: false,
            }],
            edges: Vec::new(),
            outcome: None,
            forced_failure: None,
            ran: Duration::ZERO,
            last_ok: false,
        })
        .collect();
    for i in 0..n {
        for d in &plan.processes[i].depends_on {
            let Some(j) = plan.processes.iter().position(|p| p.name == d.node) else {
                continue;
            };
            let ci = match nodes[j].conds.iter().position(|c| c.rw == d.ready_when) {
                Some(ci) => ci,
                None => {
                    nodes[j].conds.push(Cond {
                        rw: d.ready_when.clone(),
                        satisfied: false,
                    });
                    nodes[j].conds.len() - 1
                }
            };
            nodes[i].edges.push((j, ci));
        }
    }
    let mut sup = Sup {
        plan,
        out,
        extra_env,
        nodes,
        tx,
        stopping: false,
        failed: false,
        stop_queue: VecDeque::new(),
        signals_received: 0,
    };
    sup.out.launch(&format!(
        "{}: {} process{} ({})",
        sup.plan.name,
        n,
        if n == 1 { "" } else { "es" },
        sup.plan.file.display()
    ));
    if n == 0 {
        sup.out.launch("nothing to start: every node is disabled");
    }
    loop {
        sup.start_ready();
        if sup.nodes.iter().all(|x| matches!(x.st, St::Done)) {
            break;
        }
        let Some(ev) = rx.recv().await else { break };
        sup.handle(ev);
    }
    Ok(sup.finish())
}

fn install_signals(tx: &mpsc::UnboundedSender<Ev>) -> std::io::Result<()> {
    use tokio::signal::unix::{SignalKind, signal};
    for (kind, num) in [
        (SignalKind::interrupt(), libc::SIGINT),
        (SignalKind::terminate(), libc::SIGTERM),
        (SignalKind::hangup(), libc::SIGHUP),
    ] {
        let mut s = signal(kind)?;
        let tx = tx.clone();
        tokio::spawn(async move {
            while s.recv().await.is_some() {
                if tx.send(Ev::Signal(num)).is_err() {
                    break;
                }
            }
        });
    }
    Ok(())
}

fn describe_status(status: &std::process::ExitStatus) -> (Option<i32>, Option<i32>, String) {
    if let Some(c) = status.code() {
        (Some(c), None, format!("exited {c}"))
    } else if let Some(s) = status.signal() {
        (None, Some(s), format!("killed by {}", sys::signal_name(s)))
    } else {
        (None, None, "ended".into())
    }
}

fn secs(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        format!("{s:.1} s")
    } else {
        format!("{}m{:04.1}s", (s / 60.0).floor() as u64, s % 60.0)
    }
}

impl Sup {
    fn name(&self, idx: usize) -> &str {
        &self.plan.processes[idx].name
    }

    fn timer(&self, after_s: f64, t: Timer) {
        let tx = self.tx.clone();
        let d = Duration::from_secs_f64(after_s.max(0.0));
        tokio::spawn(async move {
            tokio::time::sleep(d).await;
            let _ = tx.send(Ev::Timer(t));
        });
    }

    fn edge_ok(&self, (j, ci): (usize, usize)) -> bool {
        self.nodes[j].conds[ci].satisfied
    }

    fn start_ready(&mut self) {
        if self.stopping {
            return;
        }
        for idx in 0..self.nodes.len() {
            if matches!(self.nodes[idx].st, St::Pending)
                && self.nodes[idx].edges.iter().all(|&e| self.edge_ok(e))
            {
                self.spawn(idx);
                if self.stopping {
                    return;
                }
            }
        }
    }

    fn spawn(&mut self, idx: usize) {
        let p = &self.plan.processes[idx];
        let mut cmd = tokio::process::Command::new(&p.argv[0]);
        cmd.args(&p.argv[1..])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .kill_on_drop(false);
        for (k, v) in &self.extra_env {
            cmd.env(k, v);
        }
        for (k, v) in &p.environment {
            cmd.env(k, v);
        }
        if let Some(c) = &p.cwd {
            cmd.current_dir(c);
        }
        let launcher = sys::pid();
        // SAFETY: child_setup only makes async-signal-safe calls.
        unsafe {
            cmd.pre_exec(move || sys::child_setup(launcher));
        }
        let mut child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                let msg = format!("cannot start `{}`: {e}", shell_quote(&p.argv[0]));
                self.out.launch_error(&format!("{}: {msg}", p.name));
                self.nodes[idx].outcome = Some(Outcome::Failed(msg));
                self.nodes[idx].st = St::Done;
                self.nodes[idx].last_ok = false;
                let shutdown = p.on_exit == OnExit::Shutdown;
                let name = p.name.clone();
                self.after_done(idx);
                if shutdown {
                    self.begin_stop(&format!("{name} could not start (on_exit: shutdown)"), true);
                }
                return;
            }
        };
        let pid = child.id().unwrap_or(0);
        tracing::debug!(node = %p.name, pid, argv = ?p.argv, env = ?p.environment, "spawned");
        let rt = &mut self.nodes[idx];
        rt.next_inst += 1;
        let inst = rt.next_inst;
        for c in rt.conds.iter_mut() {
            if !matches!(c.rw.condition, Readiness::Exited) {
                c.satisfied = matches!(c.rw.condition, Readiness::Started);
            }
        }
        rt.st = St::Running(Inst {
            id: inst,
            pid,
            started: Instant::now(),
            signals: Vec::new(),
        });
        let restart = if rt.restarts > 0 {
            format!(", restart {} of {}", rt.restarts, p.respawn.max_restarts)
        } else {
            String::new()
        };
        self.out
            .launch(&format!("{}: started, pid {pid}{restart}", p.name));

        // Readiness by log line, delay, timeout.
        let mut watch = Vec::new();
        for (ci, c) in self.nodes[idx].conds.iter().enumerate() {
            match &c.rw.condition {
                Readiness::Log(pat) => watch.push((ci, pat.0.clone(), AtomicBool::new(false))),
                Readiness::Delay(d) => self.timer(
                    *d,
                    Timer::Delay {
                        idx,
                        inst,
                        cond: ci,
                    },
                ),
                Readiness::Started | Readiness::Exited => {}
            }
            if let Some(t) = c.rw.timeout_s
                && !c.satisfied
            {
                self.timer(
                    t,
                    Timer::Timeout {
                        idx,
                        inst,
                        cond: ci,
                    },
                );
            }
        }
        let watch = Arc::new(watch);
        let name: Arc<str> = Arc::from(p.name.as_str());
        let mut readers = Vec::new();
        if let Some(o) = child.stdout.take() {
            readers.push(tokio::spawn(pump(
                o,
                idx,
                inst,
                name.clone(),
                self.out,
                watch.clone(),
                self.tx.clone(),
            )));
        }
        if let Some(e) = child.stderr.take() {
            readers.push(tokio::spawn(pump(
                e,
                idx,
                inst,
                name.clone(),
                self.out,
                watch.clone(),
                self.tx.clone(),
            )));
        }
        let tx = self.tx.clone();
        tokio::spawn(async move {
            let status = child.wait().await.map_err(|e| e.to_string());
            let _ = tokio::time::timeout(DRAIN_AFTER_EXIT, async {
                for r in readers {
                    let _ = r.await;
                }
            })
            .await;
            let _ = tx.send(Ev::Exited { idx, inst, status });
        });
        self.check_satisfied_now(idx);
    }

    /// Conditions already true at start (`started`): announce them.
    fn check_satisfied_now(&mut self, idx: usize) {
        let announce: Vec<usize> = (0..self.nodes[idx].conds.len())
            .filter(|&ci| self.nodes[idx].conds[ci].satisfied)
            .collect();
        for ci in announce {
            self.announce_ready(idx, ci);
        }
    }

    fn has_waiting_dependent(&self, idx: usize, ci: usize) -> bool {
        self.nodes
            .iter()
            .any(|n| matches!(n.st, St::Pending) && n.edges.contains(&(idx, ci)))
    }

    fn announce_ready(&self, idx: usize, ci: usize) {
        if matches!(self.nodes[idx].conds[ci].rw.condition, Readiness::Started) {
            return;
        }
        if self.has_waiting_dependent(idx, ci) {
            self.out.launch(&format!(
                "{}: ready ({})",
                self.name(idx),
                self.nodes[idx].conds[ci].rw
            ));
        }
    }

    fn current_inst(&self, idx: usize) -> Option<u32> {
        match &self.nodes[idx].st {
            St::Running(i) => Some(i.id),
            _ => None,
        }
    }

    fn handle(&mut self, ev: Ev) {
        match ev {
            Ev::Log { idx, inst, cond } | Ev::Timer(Timer::Delay { idx, inst, cond }) => {
                // The running instance, or the last one if it ended well (a one-shot task that
                // finished is as ready as it was going to be).
                let this = self.current_inst(idx) == Some(inst)
                    || (self.nodes[idx].next_inst == inst && self.nodes[idx].last_ok);
                if this && !self.nodes[idx].conds[cond].satisfied {
                    self.nodes[idx].conds[cond].satisfied = true;
                    self.announce_ready(idx, cond);
                }
            }
            Ev::Timer(Timer::Timeout { idx, inst, cond }) => {
                if self.current_inst(idx) == Some(inst)
                    && !self.nodes[idx].conds[cond].satisfied
                    && self.has_waiting_dependent(idx, cond)
                    && !self.stopping
                {
                    let c = &self.nodes[idx].conds[cond].rw;
                    let msg = format!(
                        "not ready {} s after its start (waiting for: {})",
                        c.timeout_s.unwrap_or(0.0),
                        describe_condition(c)
                    );
                    self.out.launch_error(&format!("{}: {msg}", self.name(idx)));
                    self.nodes[idx].forced_failure = Some(msg);
                    self.begin_stop(&format!("{} was not ready in time", self.name(idx)), true);
                }
            }
            Ev::Timer(Timer::Respawn { idx, inst }) => {
                if matches!(self.nodes[idx].st, St::RespawnWait { .. })
                    && self.nodes[idx].next_inst == inst
                    && !self.stopping
                {
                    self.nodes[idx].restarts += 1;
                    self.spawn(idx);
                }
            }
            Ev::Timer(Timer::Escalate { idx, inst, stage }) => self.escalate(idx, inst, stage),
            Ev::Exited { idx, inst, status } => self.exited(idx, inst, status),
            Ev::Signal(sig) => self.signal(sig),
        }
    }

    fn send(&mut self, idx: usize, sig: i32) {
        if let St::Running(i) = &mut self.nodes[idx].st {
            i.signals.push(sig);
            let delivered = sys::signal_group(i.pid, sig);
            tracing::debug!(
                node = %self.plan.processes[idx].name,
                pgid = i.pid,
                signal = %sys::signal_name(sig),
                delivered,
                "signal sent to the process group"
            );
        }
    }

    fn signal(&mut self, sig: i32) {
        self.signals_received += 1;
        let name = sys::signal_name(sig);
        match self.signals_received {
            1 => self.begin_stop(&format!("{name} received"), false),
            2 => {
                self.out.launch(&format!(
                    "{name} again: SIGTERM to every node still running (once more: SIGKILL)"
                ));
                self.stop_queue.clear();
                for idx in 0..self.nodes.len() {
                    let inst = match &self.nodes[idx].st {
                        St::Running(i) if !i.signals.contains(&libc::SIGTERM) => i.id,
                        _ => continue,
                    };
                    self.send(idx, libc::SIGTERM);
                    let g = self.plan.processes[idx].stop.term_grace_s;
                    self.timer(
                        g,
                        Timer::Escalate {
                            idx,
                            inst,
                            stage: 2,
                        },
                    );
                }
            }
            _ => {
                self.out.launch(&format!(
                    "{name} again: SIGKILL to every node still running"
                ));
                self.stop_queue.clear();
                for idx in 0..self.nodes.len() {
                    if matches!(self.nodes[idx].st, St::Running(_)) {
                        self.send(idx, libc::SIGKILL);
                    }
                }
            }
        }
    }

    fn begin_stop(&mut self, reason: &str, failed: bool) {
        self.failed |= failed;
        if self.stopping {
            return;
        }
        self.stopping = true;
        self.out.launch(&format!("stopping: {reason}"));
        for idx in 0..self.nodes.len() {
            match std::mem::replace(&mut self.nodes[idx].st, St::Done) {
                St::Pending => {
                    self.nodes[idx].outcome = Some(Outcome::NotStarted(
                        "the launch stopped before it started".into(),
                    ));
                }
                St::RespawnWait { last_ok, last } => {
                    self.nodes[idx].outcome = Some(if last_ok {
                        Outcome::Ok(format!("{last}, not restarted (the launch stopped)"))
                    } else {
                        Outcome::Failed(format!("{last}, not restarted (the launch stopped)"))
                    });
                }
                other => self.nodes[idx].st = other,
            }
        }
        // Reverse start order.
        self.stop_queue = (0..self.nodes.len())
            .rev()
            .filter(|&i| matches!(self.nodes[i].st, St::Running(_)))
            .collect();
        self.stop_next();
    }

    fn stop_next(&mut self) {
        // One at a time, waiting for each to exit, as long as no second signal escalated.
        if self
            .nodes
            .iter()
            .any(|n| matches!(&n.st, St::Running(i) if !i.signals.is_empty()))
        {
            return;
        }
        while let Some(idx) = self.stop_queue.pop_front() {
            let inst = match &self.nodes[idx].st {
                St::Running(i) => i.id,
                _ => continue,
            };
            let stop = self.plan.processes[idx].stop;
            self.out.launch(&format!(
                "stopping {}: {} (then {} s to exit)",
                self.name(idx),
                stop.signal.name(),
                stop.grace_s
            ));
            self.send(idx, stop.signal.number());
            self.timer(
                stop.grace_s,
                Timer::Escalate {
                    idx,
                    inst,
                    stage: 1,
                },
            );
            return;
        }
    }

    fn escalate(&mut self, idx: usize, inst: u32, stage: u8) {
        let (signals, id) = match &self.nodes[idx].st {
            St::Running(i) => (i.signals.clone(), i.id),
            _ => return,
        };
        if id != inst {
            return;
        }
        let stop = self.plan.processes[idx].stop;
        let name = self.name(idx).to_string();
        if stage == 1 && stop.signal == StopSignal::SIGINT {
            if signals.contains(&libc::SIGTERM) {
                return; // a second interrupt sent it already, with its own SIGKILL timer
            }
            self.out.launch_error(&format!(
                "{name}: still running {} s after SIGINT: SIGTERM (then {} s to exit)",
                stop.grace_s, stop.term_grace_s
            ));
            self.send(idx, libc::SIGTERM);
            self.timer(
                stop.term_grace_s,
                Timer::Escalate {
                    idx,
                    inst,
                    stage: 2,
                },
            );
        } else if !signals.contains(&libc::SIGKILL) {
            self.out
                .launch_error(&format!("{name}: still running after SIGTERM: SIGKILL"));
            self.send(idx, libc::SIGKILL);
        }
    }

    fn exited(&mut self, idx: usize, inst: u32, status: Result<std::process::ExitStatus, String>) {
        let (started, signals, pid) = match &self.nodes[idx].st {
            St::Running(i) if i.id == inst => (i.started, i.signals.clone(), i.pid),
            _ => return,
        };
        let ran = started.elapsed();
        self.nodes[idx].ran += ran;
        tracing::debug!(node = %self.plan.processes[idx].name, inst, ?status, "exited");
        // Processes it left in its group go with it.
        if sys::signal_group(pid, 0) {
            sys::signal_group(pid, libc::SIGKILL);
            self.out.launch(&format!(
                "{}: killed the processes it left running in its process group",
                self.name(idx)
            ));
        }
        let (code, sig, desc) = match &status {
            Ok(s) => describe_status(s),
            Err(e) => (None, None, format!("could not be waited for: {e}")),
        };
        let p = self.plan.processes[idx].clone();
        let ended_ok = code == Some(0) && signals.is_empty();
        self.nodes[idx].last_ok = ended_ok;
        for c in self.nodes[idx].conds.iter_mut() {
            if matches!(c.rw.condition, Readiness::Exited) {
                c.satisfied = ended_ok;
            } else if !ended_ok {
                c.satisfied = false;
            }
        }
        if !signals.is_empty() {
            // Stopped by the launcher.
            let first = sys::signal_name(signals[0]);
            let by_our_signal = sig.is_some_and(|s| s != libc::SIGKILL && signals.contains(&s));
            let ok = matches!(code, Some(0 | 130 | 143)) || by_our_signal;
            let text = format!("stopped with {first}, {desc} (ran {})", secs(ran));
            if ok {
                self.out.launch(&format!("{}: {text}", p.name));
                self.nodes[idx].outcome = Some(Outcome::Ok(text));
            } else {
                self.out.launch_error(&format!("{}: {text}", p.name));
                self.nodes[idx].outcome = Some(Outcome::Failed(text));
            }
            self.nodes[idx].st = St::Done;
            self.after_done(idx);
            self.stop_next();
            return;
        }
        let success = code == Some(0);
        let wants = match p.respawn.policy {
            RespawnPolicy::Never => false,
            RespawnPolicy::OnFailure => !success,
            RespawnPolicy::Always => true,
        };
        if wants && !self.stopping {
            let rt = &self.nodes[idx];
            if rt.restarts < p.respawn.max_restarts {
                let msg = format!(
                    "{}: {desc} after {}; restarting in {} s (restart {} of {})",
                    p.name,
                    secs(ran),
                    p.respawn.delay_s,
                    rt.restarts + 1,
                    p.respawn.max_restarts
                );
                if success {
                    self.out.launch(&msg);
                } else {
                    self.out.launch_error(&msg);
                }
                self.nodes[idx].st = St::RespawnWait {
                    last_ok: success,
                    last: desc,
                };
                self.timer(
                    p.respawn.delay_s,
                    Timer::Respawn {
                        idx,
                        inst: self.nodes[idx].next_inst,
                    },
                );
                return;
            }
            let text = format!(
                "{desc}, gave up after {} restart{}",
                rt.restarts,
                if rt.restarts == 1 { "" } else { "s" }
            );
            self.out.launch_error(&format!("{}: {text}", p.name));
            self.nodes[idx].outcome = Some(Outcome::Failed(text));
            self.nodes[idx].st = St::Done;
            self.after_done(idx);
            self.begin_stop(&format!("{} kept failing", p.name), true);
            return;
        }
        let restarts = self.nodes[idx].restarts;
        let text = if restarts > 0 {
            format!("{desc} (ran {}; restarted {restarts} times)", secs(ran))
        } else {
            format!("{desc} (ran {})", secs(ran))
        };
        if success {
            self.out.launch(&format!("{}: {text}", p.name));
            self.nodes[idx].outcome = Some(Outcome::Ok(text));
        } else {
            self.out.launch_error(&format!("{}: {text}", p.name));
            self.nodes[idx].outcome = Some(Outcome::Failed(text));
        }
        self.nodes[idx].st = St::Done;
        self.after_done(idx);
        if p.on_exit == OnExit::Shutdown {
            self.begin_stop(&format!("{} ended (on_exit: shutdown)", p.name), !success);
        }
        if self.stopping {
            self.stop_next();
        }
    }

    /// A node is done for good: nodes still waiting for it can never start.
    fn after_done(&mut self, idx: usize) {
        if self.stopping {
            return;
        }
        let stuck: Vec<usize> = (0..self.nodes.len())
            .filter(|&k| {
                matches!(self.nodes[k].st, St::Pending)
                    && self.nodes[k].edges.iter().any(|&(j, ci)| {
                        let c = &self.nodes[j].conds[ci];
                        // A delay still runs out after a good end.
                        let pending_delay =
                            matches!(c.rw.condition, Readiness::Delay(_)) && self.nodes[j].last_ok;
                        j == idx && !c.satisfied && !pending_delay
                    })
            })
            .collect();
        if stuck.is_empty() {
            return;
        }
        for &k in &stuck {
            let msg = format!(
                "cannot start: {} ended before it was ready for it",
                self.name(idx)
            );
            self.out.launch_error(&format!("{}: {msg}", self.name(k)));
            self.nodes[k].outcome = Some(Outcome::Failed(msg));
            self.nodes[k].st = St::Done;
        }
        self.begin_stop(
            &format!(
                "{} ended before the nodes that depend on it could start",
                self.name(idx)
            ),
            true,
        );
    }

    fn finish(mut self) -> LaunchSummary {
        let mut nodes = Vec::new();
        for idx in 0..self.nodes.len() {
            let rt = &mut self.nodes[idx];
            let mut o = rt
                .outcome
                .take()
                .unwrap_or_else(|| Outcome::NotStarted("never started".into()));
            if let Some(f) = rt.forced_failure.take() {
                let how = match &o {
                    Outcome::Ok(t) | Outcome::Failed(t) | Outcome::NotStarted(t) => t.clone(),
                };
                o = Outcome::Failed(format!("{f}; {how}"));
            }
            nodes.push((self.plan.processes[idx].name.clone(), o));
        }
        let any_failed = nodes.iter().any(|(_, o)| o.failed()) || self.failed;
        let width = nodes.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
        self.out.launch("summary:");
        for (name, o) in &nodes {
            let (word, text) = match o {
                Outcome::Ok(t) => ("ok", t),
                Outcome::Failed(t) => ("FAILED", t),
                Outcome::NotStarted(t) => ("not started", t),
            };
            let line = format!("  {name:<width$}  {word}: {text}");
            if o.failed() {
                self.out.launch_error(&line);
            } else {
                self.out.launch(&line);
            }
        }
        let failed: Vec<&str> = nodes
            .iter()
            .filter(|(_, o)| o.failed())
            .map(|(n, _)| n.as_str())
            .collect();
        if any_failed {
            if failed.is_empty() {
                self.out.launch_error("the launch failed");
            } else {
                self.out.launch_error(&format!(
                    "the launch failed: {} did not end well",
                    failed.join(", ")
                ));
            }
        } else {
            self.out.launch("every node ended well");
        }
        LaunchSummary {
            nodes,
            exit_code: if any_failed { 1 } else { 0 },
        }
    }
}

fn describe_condition(rw: &ReadyWhen) -> String {
    match &rw.condition {
        Readiness::Log(p) => format!("a line matching /{}/", p.0.as_str()),
        Readiness::Delay(d) => format!("{d} s"),
        Readiness::Started => "its start".into(),
        Readiness::Exited => "its exit with status 0".into(),
    }
}

type Watch = Arc<Vec<(usize, regex::Regex, AtomicBool)>>;

async fn pump<R: AsyncRead + Unpin>(
    r: R,
    idx: usize,
    inst: u32,
    name: Arc<str>,
    out: Output,
    watch: Watch,
    tx: mpsc::UnboundedSender<Ev>,
) {
    let mut br = BufReader::with_capacity(16 * 1024, r);
    let mut buf = Vec::new();
    while let Ok(true) = read_line(&mut br, &mut buf).await {
        let line = String::from_utf8_lossy(&buf);
        out.node_line(idx, &name, &line);
        if watch
            .iter()
            .any(|(_, _, done)| !done.load(Ordering::Relaxed))
        {
            let plain = strip_ansi(&line);
            for (ci, re, done) in watch.iter() {
                if !done.load(Ordering::Relaxed) && re.is_match(&plain) {
                    done.store(true, Ordering::Relaxed);
                    let _ = tx.send(Ev::Log {
                        idx,
                        inst,
                        cond: *ci,
                    });
                }
            }
        }
    }
}
