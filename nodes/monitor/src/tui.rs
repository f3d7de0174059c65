//! The interactive screen: raw mode and the alternate screen (ratatui + crossterm), redrawn at
//! the refresh rate from a snapshot of the state, keys read between frames. It runs on its own
//! thread; the data path only ever waits for the short state lock.
//!
//! While the screen is up, the process's stderr (where `tracing` writes) goes to a log file,
//! because anything written to the terminal would tear the picture; it is restored on exit.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use morphwing_ros::shutdown::Shutdown;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};

use crate::MonitorError;
use crate::model::Model;
use crate::ui::{self, ScreenInfo};

/// The default log file: `$ROS_LOG_DIR`, else `$ROS_HOME/log`, else `~/.ros/log` (where ROS 2
/// nodes log), else the temporary directory; named `morphwing_monitor_<pid>.log`.
pub fn default_log_path() -> PathBuf {
    let dir = std::env::var_os("ROS_LOG_DIR")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("ROS_HOME").map(|h| PathBuf::from(h).join("log")))
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".ros").join("log")))
        .unwrap_or_else(std::env::temp_dir);
    dir.join(format!("morphwing_monitor_{}.log", std::process::id()))
}

/// stderr sent to a file until dropped.
pub struct StderrRedirect {
    saved: libc::c_int,
    _file: File,
}

impl StderrRedirect {
    /// Sends stderr to `path` (created or appended, parent directories made).
    pub fn to_file(path: &Path) -> Result<StderrRedirect, MonitorError> {
        let io = |e: std::io::Error| MonitorError::LogFile(path.display().to_string(), e);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        // SAFETY: dup/dup2 on valid descriptors; fd 2 stays open throughout.
        let saved = unsafe { libc::dup(2) };
        if saved < 0 {
            return Err(io(std::io::Error::last_os_error()));
        }
        if unsafe { libc::dup2(file.as_raw_fd(), 2) } < 0 {
            let e = std::io::Error::last_os_error();
            unsafe { libc::close(saved) };
            return Err(io(e));
        }
        Ok(StderrRedirect { saved, _file: file })
    }
}

impl Drop for StderrRedirect {
    fn drop(&mut self) {
        // SAFETY: `saved` is the descriptor dup'ed in `to_file`.
        unsafe {
            libc::dup2(self.saved, 2);
            libc::close(self.saved);
        }
    }
}

fn lock(model: &Mutex<Model>) -> std::sync::MutexGuard<'_, Model> {
    match model.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

/// Runs the screen until q / Esc / Ctrl-C or `shutdown`; triggers `shutdown` when the user
/// quits. Blocking: call on a thread of its own.
pub fn run(
    model: Arc<Mutex<Model>>,
    shutdown: Shutdown,
    info: ScreenInfo,
) -> Result<(), MonitorError> {
    let period = Duration::from_secs_f64(1.0 / info.refresh_hz.clamp(0.5, 60.0));
    let mut terminal = ratatui::try_init().map_err(MonitorError::Terminal)?;
    let result = (|| -> Result<(), MonitorError> {
        loop {
            if shutdown.is_triggered() {
                return Ok(());
            }
            let frame_start = Instant::now();
            let snapshot = lock(&model).state().clone();
            let now = morphwing_ros::clock::system_now_ns();
            terminal
                .draw(|f| ui::draw(f, &snapshot, now, &info))
                .map_err(MonitorError::Terminal)?;
            // Keys until the next frame is due.
            loop {
                let left = period.saturating_sub(frame_start.elapsed());
                if left.is_zero() || shutdown.is_triggered() {
                    break;
                }
                if !event::poll(left).map_err(MonitorError::Terminal)? {
                    break;
                }
                match event::read().map_err(MonitorError::Terminal)? {
                    Event::Key(k) if k.kind != KeyEventKind::Release => match k.code {
                        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => {
                            shutdown.trigger();
                            return Ok(());
                        }
                        KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => {
                            shutdown.trigger();
                            return Ok(());
                        }
                        KeyCode::Char('r') | KeyCode::Char('R') => {
                            lock(&model).reset_peaks();
                            tracing::info!("load-factor peaks reset");
                            break;
                        }
                        _ => {}
                    },
                    Event::Resize(..) => break,
                    _ => {}
                }
            }
        }
    })();
    ratatui::restore();
    result
}
