//! Keyboard controls while playing in a terminal, as `ros2 bag play`'s: SPACE pauses and
//! resumes, RIGHT publishes the next message while paused, UP / DOWN multiply / divide the rate
//! by [`RATE_STEP`].
//!
//! The terminal is put in raw mode (crossterm) for single key presses, with output processing
//! and signal keys left on, so log lines still start at the left margin and Ctrl-C still sends
//! SIGINT; the original mode is restored when [`Keyboard`] is dropped (also on a panic).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::thread::JoinHandle;
use std::time::Duration;

use crossterm::event::{self, Event, KeyCode, KeyEventKind};
use tracing::{info, warn};

use crate::engine::Control;

/// Factor of one UP / DOWN key press on the rate: 1.1. rosbag2 labels its keys "Increase /
/// Decrease Rate 10%" (and adds or subtracts 0.1); a factor keeps the rate positive and gives
/// the same relative step at every rate.
pub const RATE_STEP: f64 = 1.1;

/// The keyboard reader; restores the terminal when dropped.
pub struct Keyboard {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

#[cfg(unix)]
fn keep_output_and_signals() {
    // SAFETY: tcgetattr/tcsetattr on stdin with a zeroed, then filled, termios struct.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(libc::STDIN_FILENO, &mut t) == 0 {
            t.c_oflag |= libc::OPOST | libc::ONLCR;
            t.c_lflag |= libc::ISIG;
            libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, &t);
        }
    }
}

#[cfg(not(unix))]
fn keep_output_and_signals() {}

impl Keyboard {
    /// Starts reading keys when stdin is a terminal (else `None`), sending commands to `ctrl`.
    pub fn start(ctrl: Sender<Control>) -> Option<Keyboard> {
        use std::io::IsTerminal;
        if !std::io::stdin().is_terminal() {
            return None;
        }
        if let Err(e) = crossterm::terminal::enable_raw_mode() {
            warn!("keyboard controls unavailable: cannot set the terminal to raw mode: {e}");
            return None;
        }
        keep_output_and_signals();
        info!(
            "keys: SPACE pause/resume, RIGHT play next message (paused), UP/DOWN rate x{RATE_STEP} / /{RATE_STEP}"
        );
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("keyboard".into())
            .spawn(move || {
                while !s.load(Ordering::Relaxed) {
                    match event::poll(Duration::from_millis(100)) {
                        Ok(true) => {}
                        Ok(false) => continue,
                        Err(e) => {
                            warn!("keyboard: {e}; keyboard controls off");
                            return;
                        }
                    }
                    let ev = match event::read() {
                        Ok(ev) => ev,
                        Err(e) => {
                            warn!("keyboard: {e}; keyboard controls off");
                            return;
                        }
                    };
                    let Event::Key(k) = ev else { continue };
                    if k.kind != KeyEventKind::Press {
                        continue;
                    }
                    let c = match k.code {
                        KeyCode::Char(' ') => Control::TogglePause,
                        KeyCode::Right => Control::PlayNext(None),
                        KeyCode::Up => Control::ScaleRate(RATE_STEP),
                        KeyCode::Down => Control::ScaleRate(1.0 / RATE_STEP),
                        _ => continue,
                    };
                    if ctrl.send(c).is_err() {
                        return;
                    }
                }
            });
        match thread {
            Ok(t) => Some(Keyboard {
                stop,
                thread: Some(t),
            }),
            Err(e) => {
                let _ = crossterm::terminal::disable_raw_mode();
                warn!("keyboard controls unavailable: {e}");
                None
            }
        }
    }
}

impl Drop for Keyboard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = crossterm::terminal::disable_raw_mode();
    }
}
