//! The playback clock: bag time (the recorded log time, ns since the Unix epoch) as a function
//! of the monotonic clock, with a rate, pause and jumps (as rosbag2's `TimeControllerClock`).
//!
//! `bag(t) = anchor_bag + (t - anchor_wall) * rate` while playing; `anchor_bag` while paused.
//! Every change (rate, pause, resume, jump) re-anchors, so a message's wall time is always
//! computed from one anchor: no drift accumulates over a long bag.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The state of the playback clock.
#[derive(Debug, Clone, Copy)]
pub struct PlayClock {
    rate: f64,
    paused: bool,
    anchor_bag: i64,
    anchor_wall: Instant,
}

impl PlayClock {
    /// A clock at bag time `bag_ns` [ns] now, running at `rate` (unless `paused`).
    pub fn new(bag_ns: i64, rate: f64, paused: bool) -> Self {
        PlayClock {
            rate,
            paused,
            anchor_bag: bag_ns,
            anchor_wall: Instant::now(),
        }
    }

    /// Bag time at wall instant `at` [ns].
    pub fn bag_at(&self, at: Instant) -> i64 {
        if self.paused {
            return self.anchor_bag;
        }
        let dt = at.saturating_duration_since(self.anchor_wall).as_nanos() as f64;
        self.anchor_bag + (dt * self.rate) as i64
    }

    /// Bag time now [ns].
    pub fn now(&self) -> i64 {
        self.bag_at(Instant::now())
    }

    /// The wall instant at which bag time `bag_ns` is reached; `None` while paused.
    pub fn wall_at(&self, bag_ns: i64) -> Option<Instant> {
        if self.paused {
            return None;
        }
        let d = (bag_ns - self.anchor_bag) as f64 / self.rate;
        if d <= 0.0 {
            Some(self.anchor_wall)
        } else {
            Some(self.anchor_wall + Duration::from_nanos(d as u64))
        }
    }

    /// Jumps to bag time `bag_ns` now (keeps pause and rate).
    pub fn jump(&mut self, bag_ns: i64) {
        self.anchor_bag = bag_ns;
        self.anchor_wall = Instant::now();
    }

    /// Pauses (the bag time holds).
    pub fn pause(&mut self) {
        if !self.paused {
            let now = Instant::now();
            self.anchor_bag = self.bag_at(now);
            self.anchor_wall = now;
            self.paused = true;
        }
    }

    /// Resumes from the held bag time.
    pub fn resume(&mut self) {
        if self.paused {
            self.anchor_wall = Instant::now();
            self.paused = false;
        }
    }

    /// Whether the clock is paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// The rate [1] (1 = real time).
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Changes the rate from now on, keeping the bag time continuous. `rate` must be finite
    /// and > 0.
    pub fn set_rate(&mut self, rate: f64) -> Result<(), String> {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(format!("rate must be a finite number > 0, got {rate}"));
        }
        let now = Instant::now();
        self.anchor_bag = self.bag_at(now);
        self.anchor_wall = now;
        self.rate = rate;
        Ok(())
    }
}

/// The playback clock shared between the player thread (which changes it) and readers such as
/// the `/clock` publisher. Cheap to clone.
#[derive(Debug, Clone)]
pub struct SharedClock(Arc<Mutex<PlayClock>>);

impl SharedClock {
    /// A shared clock.
    pub fn new(c: PlayClock) -> Self {
        SharedClock(Arc::new(Mutex::new(c)))
    }

    /// A copy of the current state.
    pub fn get(&self) -> PlayClock {
        match self.0.lock() {
            Ok(g) => *g,
            Err(p) => *p.into_inner(),
        }
    }

    /// Changes the state.
    pub fn update<R>(&self, f: impl FnOnce(&mut PlayClock) -> R) -> R {
        match self.0.lock() {
            Ok(mut g) => f(&mut g),
            Err(p) => f(&mut p.into_inner()),
        }
    }

    /// Bag time now [ns].
    pub fn now(&self) -> i64 {
        self.get().now()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_pause_jump() {
        let mut c = PlayClock::new(1_000_000_000, 2.0, false);
        let t0 = c.anchor_wall;
        assert_eq!(c.bag_at(t0 + Duration::from_millis(100)), 1_200_000_000);
        assert_eq!(
            c.wall_at(1_200_000_000),
            Some(t0 + Duration::from_millis(100))
        );
        c.pause();
        let held = c.now();
        std::thread::sleep(Duration::from_millis(5));
        assert_eq!(c.now(), held);
        assert_eq!(c.wall_at(held + 1), None);
        c.resume();
        assert!(c.now() >= held);
        c.jump(5);
        assert!(c.now() < 5 + 2 * 50_000_000);
        assert!(c.set_rate(0.0).is_err() && c.set_rate(f64::NAN).is_err());
        c.set_rate(0.5).unwrap();
        assert_eq!(c.rate(), 0.5);
    }
}
