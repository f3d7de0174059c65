//! The playback engine: paces the bag's messages by their log time on the monotonic clock and
//! hands them to a [`Sink`] (the DDS publishers in `morphwing play`; anything in tests), with
//! rate, pause, step, seek, loop, start offset, playback duration and delay, and the latched
//! topics' last messages re-sent whenever playback starts at a later point of the bag.
//!
//! Pacing: the engine waits for a message's wall instant by sleeping on its control channel
//! (so a command interrupts the wait at once) until a spin window before it, then spins for the
//! rest, so that a 1 kHz stream keeps its intervals to a few microseconds (the thread's timer
//! slack is set to 1 ns on Linux). The window is [`EngineOptions::spin`] ([`DEFAULT_SPIN`]) but
//! never more than half the interval since the previous message, so the timing thread spins at
//! most half of a core at any rate. Each wall instant is computed from the clock's one anchor,
//! so no drift accumulates; a late message does not shift the ones after it.
//!
//! The engine runs on a thread of its own; the bag is read on another one (see
//! [`crate::source`]), so chunk decompression never delays a message.

use std::collections::HashSet;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::time::{Duration, Instant};

use tracing::{error, info, warn};

use crate::PlayerError;
use crate::source::{BagSet, Item, ItemKind, Msg, Reader, ReaderCmd, spawn_reader};
use crate::timeline::{PlayClock, SharedClock};

/// Default spin time before a message's instant: 0.5 ms, capped at half the interval since the
/// previous message. Even a `SCHED_FIFO` thread with 1 ns timer slack wakes up to ~1 ms late
/// now and then on a shared VM (measured in-process, tests/engine.rs at 1 kHz, runs side by
/// side: p99 interval error 1.3-1.8 us spinning 0.5 ms, 54-729 us spinning 0.1 ms, 28-990 us
/// spinning 20 us), so the window has to be this long for 1 kHz. The cap keeps a real-time
/// thread from spinning on a whole core when messages come closer than the window (10 kHz at
/// `--rate 10` of a 1 kHz bag), which starved the subscribers on 2 cores: an rclpy subscriber
/// in another process received 5000 messages at 10 kHz in 0.45-1.15 s instead of 0.50 s with
/// an uncapped 0.5 ms window, in 0.500 s in 6 of 6 runs with the cap (50 us at 10 kHz;
/// tests/player/test_play_timing.py).
pub const DEFAULT_SPIN: Duration = Duration::from_micros(500);

/// How often the engine looks at its commands while the reader has nothing queued (the reader
/// is starved, or the bag ended): 2 ms, well below a human's notice.
const STARVED_POLL: Duration = Duration::from_millis(2);

/// Where played messages go.
pub trait Sink {
    /// Publishes one message of played topic `topic` (index into [`BagSet::topics`]).
    fn publish(&mut self, topic: usize, data: &[u8]) -> Result<(), String>;
}

/// A reply to a command (a oneshot so that async service handlers can wait for it).
pub type Reply<T> = Option<tokio::sync::oneshot::Sender<T>>;

fn reply<T>(r: Reply<T>, v: T) {
    if let Some(r) = r {
        let _ = r.send(v);
    }
}

/// A command to the engine (from the services, the keyboard or the signal handler).
#[derive(Debug)]
pub enum Control {
    /// Pause (the bag time holds); replies with a description of the state.
    Pause(Reply<String>),
    /// Resume; replies with a description of the state.
    Resume(Reply<String>),
    /// Pause or resume.
    TogglePause,
    /// Set the rate [1] (> 0).
    SetRate(f64, Reply<Result<String, String>>),
    /// Multiply the rate by a factor (the keyboard's up/down).
    ScaleRate(f64),
    /// Continue from bag time [ns since the Unix epoch] (must lie inside the bags).
    Seek(i64, Reply<Result<String, String>>),
    /// While paused: publish the next message now.
    PlayNext(Reply<Result<String, String>>),
    /// Stop playing.
    Quit,
}

/// Options of a playback.
#[derive(Debug, Clone)]
pub struct EngineOptions {
    /// Rate [1] (1 = real time).
    pub rate: f64,
    /// Play again from the start point when the end is reached.
    pub loop_playback: bool,
    /// Start this far into the bag.
    pub start_offset: Duration,
    /// Play only this much bag time from the start point.
    pub playback_duration: Option<Duration>,
    /// Wait this long (wall time) before each pass, as rosbag2's `--delay`.
    pub delay: Duration,
    /// Start paused.
    pub start_paused: bool,
    /// Spin this long before each message instant instead of sleeping, but at most half the
    /// interval since the previous message.
    pub spin: Duration,
    /// Read-ahead queue length [messages].
    pub read_ahead: usize,
    /// Scheduling of the engine's thread.
    pub priority: Priority,
}

impl Default for EngineOptions {
    fn default() -> Self {
        EngineOptions {
            rate: 1.0,
            loop_playback: false,
            start_offset: Duration::ZERO,
            playback_duration: None,
            delay: Duration::ZERO,
            start_paused: false,
            spin: DEFAULT_SPIN,
            read_ahead: crate::source::DEFAULT_READ_AHEAD,
            priority: Priority::Inherit,
        }
    }
}

/// Histogram of how late messages were handed to the sink after their instant: 10 us buckets
/// up to 100 ms, and an overflow count.
#[derive(Debug, Clone)]
pub struct Lateness {
    buckets: Vec<u64>,
    overflow: u64,
    max_ns: u64,
    count: u64,
}

const BUCKET_NS: u64 = 10_000;
const BUCKETS: usize = 10_000;

impl Default for Lateness {
    fn default() -> Self {
        Lateness {
            buckets: vec![0; BUCKETS],
            overflow: 0,
            max_ns: 0,
            count: 0,
        }
    }
}

impl Lateness {
    fn add(&mut self, late: Duration) {
        let ns = late.as_nanos().min(u64::MAX as u128) as u64;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        match self.buckets.get_mut((ns / BUCKET_NS) as usize) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
    }

    /// Messages counted.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest lateness [s].
    pub fn max_s(&self) -> f64 {
        self.max_ns as f64 * 1e-9
    }

    /// The `q` quantile (0..=1) of the lateness [s], to the bucket's upper edge (10 us).
    pub fn quantile_s(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let want = ((self.count as f64) * q).ceil().max(1.0) as u64;
        let mut acc = 0;
        for (i, b) in self.buckets.iter().enumerate() {
            acc += b;
            if acc >= want {
                return ((i as u64 + 1) * BUCKET_NS) as f64 * 1e-9;
            }
        }
        self.max_s()
    }

    /// Messages later than `s` seconds (to the 10 us bucket).
    pub fn later_than(&self, s: f64) -> u64 {
        let from = ((s * 1e9) as u64 / BUCKET_NS) as usize;
        self.buckets.iter().skip(from + 1).sum::<u64>() + self.overflow
    }
}

/// What a playback did.
#[derive(Debug, Clone, Default)]
pub struct PlayReport {
    /// Messages published per played topic.
    pub published: Vec<u64>,
    /// Of them, latched messages re-sent at a start point.
    pub latched_resent: u64,
    /// Publish calls that failed.
    pub publish_errors: u64,
    /// Passes through the bag completed.
    pub passes: u64,
    /// Damage met (file and offset), once each.
    pub damage: Vec<String>,
    /// Lateness of the paced messages.
    pub lateness: Lateness,
    /// Wall time of the playback.
    pub wall: Duration,
    /// Stopped by a Quit command (SIGINT, Ctrl-C) before the end.
    pub interrupted: bool,
}

impl PlayReport {
    /// Messages published in all.
    pub fn total(&self) -> u64 {
        self.published.iter().sum()
    }
}

enum Flow {
    Continue,
    Restart,
    Quit,
    PublishNow,
}

enum Next {
    Item(ItemKind),
    Restart,
    Quit,
}

enum Wait {
    At(Instant),
    Stepped,
    Restart,
    Quit,
}

/// The playback engine.
pub struct Engine<'a, S: Sink> {
    sink: &'a mut S,
    set: Arc<BagSet>,
    clock: SharedClock,
    ctrl: Receiver<Control>,
    reader: Reader,
    opts: EngineOptions,
    /// Wall instant of the previous paced message (for the spin window's cap).
    last_target: Option<Instant>,
    generation: u64,
    from: u64,
    until: Option<u64>,
    step: Reply<Result<String, String>>,
    /// The caller of a step being published now, answered once it is out.
    stepped: Reply<Result<String, String>>,
    pending_jump: Option<i64>,
    report: PlayReport,
    damage_seen: HashSet<String>,
    publish_warned: HashSet<usize>,
    /// The clock is held for the start-up (not paused by the user).
    holding: bool,
}

fn fmt_bag_time(ns: i64) -> String {
    format!(
        "{}.{:09}",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

fn set_timer_slack() {
    #[cfg(target_os = "linux")]
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long and changes only this thread's slack.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
}

/// Default real-time priority of the player's timing thread: `SCHED_FIFO` 10 (the DDS event
/// loop that sends the samples gets 11, so it always preempts the timing thread). Any real-time
/// priority is above every normal thread; 10 leaves room below the kernel's and audio threads.
/// Under the fair scheduler a loaded 2-core machine wakes a sleeping thread several ms late
/// (measured: p99 interval error 4-16 ms at 1 kHz with 12 runnable tasks, against 3 us with
/// SCHED_FIFO); without CAP_SYS_NICE the player falls back to [`FALLBACK_NICE`].
pub const DEFAULT_REALTIME_PRIORITY: i32 = 10;

/// Nice value tried when real-time scheduling is not permitted: -10 (a ~10x larger CPU share
/// under the fair scheduler; also needs CAP_SYS_NICE, else scheduling is left as it is).
pub const FALLBACK_NICE: i32 = -10;

/// How the threads that time and send messages are scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Priority {
    /// As the process was started.
    Inherit,
    /// Real-time `SCHED_FIFO` at this priority (1 ..= 98), falling back to nice
    /// [`FALLBACK_NICE`], then to no change, when not permitted.
    Realtime(i32),
}

/// The calling thread's id.
pub fn thread_id() -> i32 {
    #[cfg(target_os = "linux")]
    // SAFETY: gettid has no preconditions.
    unsafe {
        libc::syscall(libc::SYS_gettid) as i32
    }
    #[cfg(not(target_os = "linux"))]
    0
}

/// Applies `p` to thread `tid`; returns a description of what was applied.
pub fn apply_priority(tid: i32, p: Priority) -> String {
    let Priority::Realtime(prio) = p else {
        return "normal scheduling".into();
    };
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: sched_setscheduler with a valid sched_param for one thread id.
        if unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) } == 0 {
            return format!("SCHED_FIFO {prio}");
        }
        let fifo = std::io::Error::last_os_error();
        // SAFETY: setpriority on one thread id (Linux: PRIO_PROCESS with a tid).
        if unsafe { libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, FALLBACK_NICE) } == 0 {
            return format!("nice {FALLBACK_NICE} (SCHED_FIFO refused: {fifo})");
        }
        format!(
            "normal scheduling (SCHED_FIFO refused: {fifo}; timing may suffer on a loaded machine)"
        )
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (tid, prio);
        "normal scheduling".into()
    }
}

impl<'a, S: Sink> Engine<'a, S> {
    /// An engine playing `set` into `sink`, controlled through `ctrl`, sharing its clock as
    /// `clock` (whose rate and pause state `opts` sets).
    pub fn new(
        set: Arc<BagSet>,
        sink: &'a mut S,
        ctrl: Receiver<Control>,
        clock: SharedClock,
        opts: EngineOptions,
    ) -> Result<Self, PlayerError> {
        if !(opts.rate.is_finite() && opts.rate > 0.0) {
            return Err(PlayerError::Invalid {
                what: "--rate".into(),
                problem: format!("must be a finite number > 0, got {}", opts.rate),
            });
        }
        let from = set
            .start
            .saturating_add(opts.start_offset.as_nanos().min(u64::MAX as u128) as u64);
        let until = opts
            .playback_duration
            .map(|d| from.saturating_add(d.as_nanos().min(u64::MAX as u128) as u64));
        // The clock holds at the start point until the first pass starts (after --delay), then
        // runs unless --start-paused.
        clock.update(|c| *c = PlayClock::new(from as i64, opts.rate, true));
        let holding = !opts.start_paused;
        let reader = spawn_reader(Arc::clone(&set), opts.read_ahead)?;
        let n = set.topics.len();
        Ok(Engine {
            sink,
            set,
            clock,
            ctrl,
            reader,
            opts,
            last_target: None,
            generation: 0,
            from,
            until,
            step: None,
            stepped: None,
            pending_jump: None,
            report: PlayReport {
                published: vec![0; n],
                ..Default::default()
            },
            damage_seen: HashSet::new(),
            publish_warned: HashSet::new(),
            holding,
        })
    }

    /// The bag time playback starts from [ns].
    pub fn start_point(&self) -> u64 {
        self.from
    }

    fn handle(&mut self, c: Control, held: bool) -> Flow {
        if matches!(
            c,
            Control::Pause(_) | Control::Resume(_) | Control::TogglePause
        ) {
            // The user decides from now on.
            self.holding = false;
        }
        match c {
            Control::Pause(r) => {
                self.clock.update(|c| c.pause());
                let t = self.clock.now();
                info!("paused at bag time {}", fmt_bag_time(t));
                reply(r, format!("paused at bag time {}", fmt_bag_time(t)));
            }
            Control::Resume(r) => {
                self.clock.update(|c| c.resume());
                let t = self.clock.now();
                info!("resumed at bag time {}", fmt_bag_time(t));
                reply(r, format!("playing from bag time {}", fmt_bag_time(t)));
            }
            Control::TogglePause => {
                let paused = self.clock.update(|c| {
                    if c.is_paused() {
                        c.resume();
                        false
                    } else {
                        c.pause();
                        true
                    }
                });
                info!(
                    "{} at bag time {}",
                    if paused { "paused" } else { "resumed" },
                    fmt_bag_time(self.clock.now())
                );
            }
            Control::SetRate(rate, r) => {
                let res = self.clock.update(|c| c.set_rate(rate));
                match &res {
                    Ok(()) => info!("rate set to {rate}"),
                    Err(e) => warn!("set_rate refused: {e}"),
                }
                reply(r, res.map(|()| format!("rate {rate}")));
            }
            Control::ScaleRate(f) => {
                let rate = self.clock.get().rate() * f;
                match self.clock.update(|c| c.set_rate(rate)) {
                    Ok(()) => info!("rate {rate:.3}"),
                    Err(e) => warn!("rate change refused: {e}"),
                }
            }
            Control::Seek(t, r) => {
                let (a, b) = (self.set.start as i64, self.set.end as i64);
                if t < a || t > b {
                    let m = format!(
                        "bag time {} lies outside the bag ({} .. {})",
                        fmt_bag_time(t),
                        fmt_bag_time(a),
                        fmt_bag_time(b)
                    );
                    warn!("seek refused: {m}");
                    reply(r, Err(m));
                    return Flow::Continue;
                }
                self.generation += 1;
                let _ = self.reader.cmd.send(ReaderCmd::Start {
                    generation: self.generation,
                    from: t as u64,
                    until: self.until,
                    prefix: true,
                });
                self.clock.update(|c| c.jump(t));
                self.pending_jump = Some(t);
                info!("seek to bag time {}", fmt_bag_time(t));
                reply(
                    r,
                    Ok(format!("continuing from bag time {}", fmt_bag_time(t))),
                );
                if let Some(s) = self.step.take() {
                    reply(Some(s), Err("a seek came first".into()));
                }
                return Flow::Restart;
            }
            Control::PlayNext(r) => {
                if !self.clock.get().is_paused() {
                    reply(
                        r,
                        Err("not paused: play_next steps one message while paused".into()),
                    );
                } else if held {
                    // Answered once the message is out and the clock stands at its time.
                    self.stepped = r;
                    return Flow::PublishNow;
                } else {
                    let old = std::mem::replace(&mut self.step, r);
                    reply(old, Err("another play_next came first".into()));
                }
            }
            Control::Quit => return Flow::Quit,
        }
        Flow::Continue
    }

    fn drain_controls(&mut self, held: bool) -> Flow {
        loop {
            match self.ctrl.try_recv() {
                Ok(c) => match self.handle(c, held) {
                    Flow::Continue => {}
                    f => return f,
                },
                Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => {
                    return Flow::Continue;
                }
            }
        }
    }

    /// Waits for the control channel up to `d` (a plain sleep when nobody can send commands).
    fn wait_control(&mut self, d: Option<Duration>, held: bool) -> Flow {
        let r = match d {
            Some(d) => self.ctrl.recv_timeout(d),
            None => self.ctrl.recv().map_err(|_| RecvTimeoutError::Disconnected),
        };
        match r {
            Ok(c) => self.handle(c, held),
            Err(RecvTimeoutError::Timeout) => Flow::Continue,
            Err(RecvTimeoutError::Disconnected) => {
                match d {
                    Some(d) => std::thread::sleep(d),
                    // Paused and nobody can resume: stop.
                    None => return Flow::Quit,
                }
                Flow::Continue
            }
        }
    }

    fn next_item(&mut self) -> Result<Next, PlayerError> {
        loop {
            match self.drain_controls(false) {
                Flow::Restart => return Ok(Next::Restart),
                Flow::Quit => return Ok(Next::Quit),
                _ => {}
            }
            match self.reader.data.recv_timeout(STARVED_POLL) {
                Ok(Item { generation, kind }) if generation == self.generation => {
                    if let Some(t) = self.pending_jump.take() {
                        // Start the timeline when the first item of the pass is here, so the
                        // reader's start-up does not make the first messages late.
                        self.clock.update(|c| c.jump(t));
                    }
                    return Ok(Next::Item(kind));
                }
                Ok(_) => {} // a stale generation (before a seek or loop)
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(PlayerError::Internal(
                        "the bag reader thread stopped".into(),
                    ));
                }
            }
        }
    }

    fn wait_until(&mut self, t: i64) -> Wait {
        loop {
            match self.drain_controls(true) {
                Flow::Restart => return Wait::Restart,
                Flow::Quit => return Wait::Quit,
                Flow::PublishNow => return Wait::Stepped,
                Flow::Continue => {}
            }
            let c = self.clock.get();
            if let Some(s) = self.step.take() {
                if c.is_paused() {
                    self.stepped = Some(s);
                    return Wait::Stepped;
                }
                reply(Some(s), Err("playback was resumed".into()));
            }
            let Some(target) = c.wall_at(t) else {
                match self.wait_control(None, true) {
                    Flow::Restart => return Wait::Restart,
                    Flow::Quit => return Wait::Quit,
                    Flow::PublishNow => return Wait::Stepped,
                    Flow::Continue => continue,
                }
            };
            let now = Instant::now();
            if now >= target {
                self.last_target = Some(target);
                return Wait::At(target);
            }
            let spin = match self.last_target {
                Some(prev) if target > prev => self.opts.spin.min((target - prev) / 2),
                _ => self.opts.spin,
            };
            let rem = target - now;
            if rem > spin {
                match self.wait_control(Some(rem - spin), true) {
                    Flow::Restart => return Wait::Restart,
                    Flow::Quit => return Wait::Quit,
                    Flow::PublishNow => return Wait::Stepped,
                    Flow::Continue => continue,
                }
            }
            while Instant::now() < target {
                std::hint::spin_loop();
            }
            self.last_target = Some(target);
            return Wait::At(target);
        }
    }

    fn publish(&mut self, m: &Msg, target: Option<Instant>) {
        if let Some(t) = target {
            self.report
                .lateness
                .add(Instant::now().saturating_duration_since(t));
        }
        match self.sink.publish(m.topic, &m.data) {
            Ok(()) => self.report.published[m.topic] += 1,
            Err(e) => {
                self.report.publish_errors += 1;
                if self.publish_warned.insert(m.topic) {
                    warn!(
                        "publishing on {} failed: {e} (further failures on this topic are counted, not logged)",
                        self.set.topics[m.topic].name
                    );
                }
            }
        }
    }

    fn damage(&mut self, e: String) {
        if self.damage_seen.insert(e.clone()) {
            error!("{e}");
            self.report.damage.push(e);
        }
    }

    fn start_pass(&mut self) {
        self.generation += 1;
        let _ = self.reader.cmd.send(ReaderCmd::Start {
            generation: self.generation,
            from: self.from,
            until: self.until,
            prefix: true,
        });
        let from = self.from as i64;
        let resume = std::mem::take(&mut self.holding);
        self.clock.update(|c| {
            c.jump(from);
            if resume {
                c.resume();
            }
        });
        self.pending_jump = Some(from);
    }

    /// Waits `opts.delay` (wall time), obeying commands meanwhile.
    fn delay(&mut self) -> Flow {
        if self.opts.delay.is_zero() {
            return Flow::Continue;
        }
        info!(
            "waiting {:.3} s before playing",
            self.opts.delay.as_secs_f64()
        );
        let end = Instant::now() + self.opts.delay;
        loop {
            let now = Instant::now();
            if now >= end {
                return Flow::Continue;
            }
            match self.wait_control(Some(end - now), false) {
                Flow::Continue | Flow::PublishNow => {}
                f => return f,
            }
        }
    }

    /// Paused at the end of the bag: waits for resume, seek or quit.
    fn hold_at_end(&mut self) -> Flow {
        loop {
            if let Some(s) = self.step.take() {
                reply(Some(s), Err("the end of the bag was reached".into()));
            }
            if !self.clock.get().is_paused() {
                return Flow::Continue;
            }
            match self.wait_control(None, false) {
                Flow::Continue | Flow::PublishNow => {}
                f => return f,
            }
        }
    }

    /// Plays until the end (or, with `loop_playback`, until a Quit command).
    pub fn run(mut self) -> Result<PlayReport, PlayerError> {
        set_timer_slack();
        if self.opts.priority != Priority::Inherit {
            let how = apply_priority(thread_id(), self.opts.priority);
            info!("player thread: {how}");
        }
        let t0 = Instant::now();
        let mut started = match self.delay() {
            Flow::Quit => {
                self.report.interrupted = true;
                return Ok(self.finish(t0));
            }
            Flow::Restart => true,
            _ => false,
        };
        loop {
            if !started {
                self.start_pass();
                started = true;
            }
            let next = self.next_item()?;
            match next {
                Next::Quit => {
                    self.report.interrupted = true;
                    break;
                }
                Next::Restart => continue,
                Next::Item(ItemKind::Latched(m)) => {
                    self.report.latched_resent += 1;
                    self.publish(&m, None);
                }
                Next::Item(ItemKind::Msg(m)) => {
                    if let Some(s) = self.step.take() {
                        if self.clock.get().is_paused() {
                            self.publish(&m, None);
                            self.clock.update(|c| c.jump(m.log_time as i64));
                            reply(Some(s), Ok("published the next message".into()));
                            reply(self.stepped.take(), Ok("published the next message".into()));
                            continue;
                        }
                        reply(Some(s), Err("playback was resumed".into()));
                    }
                    match self.wait_until(m.log_time as i64) {
                        Wait::At(target) => self.publish(&m, Some(target)),
                        Wait::Stepped => {
                            self.publish(&m, None);
                            self.clock.update(|c| c.jump(m.log_time as i64));
                            reply(self.stepped.take(), Ok("published the next message".into()));
                        }
                        Wait::Restart => continue,
                        Wait::Quit => {
                            self.report.interrupted = true;
                            break;
                        }
                    }
                }
                Next::Item(ItemKind::Damage(e)) => self.damage(e),
                Next::Item(ItemKind::End) => {
                    match self.hold_at_end() {
                        Flow::Restart => continue,
                        Flow::Quit => {
                            self.report.interrupted = true;
                            break;
                        }
                        _ => {}
                    }
                    self.report.passes += 1;
                    if !self.opts.loop_playback {
                        break;
                    }
                    match self.delay() {
                        Flow::Quit => {
                            self.report.interrupted = true;
                            break;
                        }
                        Flow::Restart => continue,
                        _ => {}
                    }
                    info!("loop {}: playing again", self.report.passes + 1);
                    started = false;
                }
            }
        }
        Ok(self.finish(t0))
    }

    fn finish(mut self, t0: Instant) -> PlayReport {
        self.report.wall = t0.elapsed();
        std::mem::take(&mut self.report)
    }
}

/// A control channel: the sender for services, keyboard and signals; the receiver for
/// [`Engine::new`].
pub fn control_channel() -> (Sender<Control>, Receiver<Control>) {
    std::sync::mpsc::channel()
}
