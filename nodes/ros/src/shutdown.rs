//! Clean shutdown on SIGINT and SIGTERM: a future that resolves on the first of them, and a
//! cheap, clonable flag that long-running loops poll.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Which signal asked the process to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM.
    Terminate,
}

/// Waits for SIGINT or SIGTERM. Must be called inside a tokio runtime.
pub async fn wait_for_signal() -> std::io::Result<StopSignal> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut int = signal(SignalKind::interrupt())?;
    let mut term = signal(SignalKind::terminate())?;
    tokio::select! {
        _ = int.recv() => Ok(StopSignal::Interrupt),
        _ = term.recv() => Ok(StopSignal::Terminate),
    }
}

/// A stop flag set by SIGINT/SIGTERM (or by the program itself).
#[derive(Clone, Debug, Default)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
    notify: Arc<tokio::sync::Notify>,
}

impl Shutdown {
    /// A flag that nothing sets yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag set by the first SIGINT or SIGTERM (spawns a tokio task; call inside a runtime).
    pub fn on_signals() -> std::io::Result<Self> {
        use tokio::signal::unix::{SignalKind, signal};
        let s = Self::new();
        let mut int = signal(SignalKind::interrupt())?;
        let mut term = signal(SignalKind::terminate())?;
        let s2 = s.clone();
        tokio::spawn(async move {
            let which = tokio::select! {
                _ = int.recv() => "SIGINT",
                _ = term.recv() => "SIGTERM",
            };
            tracing::info!("{which} received, shutting down");
            s2.trigger();
        });
        Ok(s)
    }

    /// Sets the flag.
    pub fn trigger(&self) {
        self.flag.store(true, Ordering::SeqCst);
        self.notify.notify_waiters();
    }

    /// Whether the flag is set.
    pub fn is_triggered(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }

    /// Resolves once the flag is set.
    pub async fn wait(&self) {
        loop {
            let n = self.notify.notified();
            if self.is_triggered() {
                return;
            }
            n.await;
        }
    }
}
