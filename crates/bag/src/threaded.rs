//! A [`BagWriter`] on its own thread: callers hand messages over a bounded queue (memory stays
//! bounded), compression and disk writes happen off their thread, and the flush deadline is kept
//! even when messages pause (the thread wakes every tenth of the flush interval).

use crate::error::{BagError, Result};
use crate::writer::{BagSummary, BagWriter, TopicInfo};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// Default queue length, messages (our choice: 1 s of 65 kHz traffic; at Imu size ~22 MB).
pub const DEFAULT_QUEUE_LEN: usize = 65_536;

enum Cmd {
    Topic(TopicInfo),
    Msg {
        topic: Arc<str>,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    },
    Split,
    Flush(SyncSender<Result<()>>),
    Close,
}

/// Handle to a writer thread. Dropping it closes the bag.
pub struct ThreadedWriter {
    tx: Option<SyncSender<Cmd>>,
    thread: Option<JoinHandle<Result<BagSummary>>>,
    error: Arc<Mutex<Option<String>>>,
}

/// The queue is full (the disk can't keep up); the message was not accepted.
#[derive(Debug, thiserror::Error)]
#[error("bag writer queue full: message on {0} dropped")]
pub struct QueueFull(pub String);

impl ThreadedWriter {
    /// Move `writer` onto a thread with a queue of `queue_len` messages.
    pub fn spawn(writer: BagWriter, queue_len: usize, flush_interval: Duration) -> ThreadedWriter {
        let (tx, rx) = mpsc::sync_channel(queue_len.max(1));
        let error = Arc::new(Mutex::new(None));
        let err2 = error.clone();
        let tick = (flush_interval / 10).max(Duration::from_millis(1));
        let thread = std::thread::Builder::new()
            .name("bag-writer".into())
            .spawn(move || run(writer, rx, tick, err2));
        match thread {
            Ok(t) => ThreadedWriter {
                tx: Some(tx),
                thread: Some(t),
                error,
            },
            Err(e) => {
                if let Ok(mut g) = error.lock() {
                    *g = Some(format!("could not start the writer thread: {e}"));
                }
                ThreadedWriter {
                    tx: None,
                    thread: None,
                    error,
                }
            }
        }
    }

    fn send(&self, c: Cmd) -> Result<()> {
        match &self.tx {
            Some(tx) => tx.send(c).map_err(|_| self.dead()),
            None => Err(self.dead()),
        }
    }

    fn dead(&self) -> BagError {
        let e = self
            .error
            .lock()
            .ok()
            .and_then(|g| g.clone())
            .unwrap_or_else(|| "writer thread stopped".into());
        BagError::Invalid {
            what: "bag writer".into(),
            problem: e,
        }
    }

    /// The first error the writer thread met, if any (it keeps going after I/O errors).
    pub fn last_error(&self) -> Option<String> {
        self.error.lock().ok().and_then(|g| g.clone())
    }

    /// Add a topic.
    pub fn add_topic(&self, t: TopicInfo) -> Result<()> {
        self.send(Cmd::Topic(t))
    }

    /// Queue a message, waiting if the queue is full.
    pub fn write(
        &self,
        topic: Arc<str>,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    ) -> Result<()> {
        self.send(Cmd::Msg {
            topic,
            log_time,
            publish_time,
            data,
        })
    }

    /// Queue a message without waiting; `Err(QueueFull)` if the queue is full.
    pub fn try_write(
        &self,
        topic: Arc<str>,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    ) -> std::result::Result<(), QueueFull> {
        match &self.tx {
            Some(tx) => match tx.try_send(Cmd::Msg {
                topic,
                log_time,
                publish_time,
                data,
            }) {
                Ok(()) => Ok(()),
                Err(TrySendError::Full(Cmd::Msg { topic, .. }))
                | Err(TrySendError::Disconnected(Cmd::Msg { topic, .. })) => {
                    Err(QueueFull(topic.to_string()))
                }
                Err(_) => Err(QueueFull(String::new())),
            },
            None => Err(QueueFull(topic.to_string())),
        }
    }

    /// Split the bag at this point of the queue.
    pub fn split(&self) -> Result<()> {
        self.send(Cmd::Split)
    }

    /// Write everything queued so far and sync; waits for it.
    pub fn flush(&self) -> Result<()> {
        let (tx, rx) = mpsc::sync_channel(1);
        self.send(Cmd::Flush(tx))?;
        rx.recv().map_err(|_| self.dead())?
    }

    /// Drain the queue, close the bag, and return its summary.
    pub fn close(mut self) -> Result<BagSummary> {
        self.close_inner()
    }

    fn close_inner(&mut self) -> Result<BagSummary> {
        if let Some(tx) = self.tx.take() {
            let _ = tx.send(Cmd::Close);
        }
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| BagError::Invalid {
                what: "bag writer".into(),
                problem: "writer thread panicked".into(),
            })?,
            None => Err(self.dead()),
        }
    }
}

impl Drop for ThreadedWriter {
    fn drop(&mut self) {
        if self.thread.is_some()
            && let Err(e) = self.close_inner()
        {
            tracing::error!("closing bag on drop: {e}");
        }
    }
}

fn run(
    mut w: BagWriter,
    rx: Receiver<Cmd>,
    tick: Duration,
    error: Arc<Mutex<Option<String>>>,
) -> Result<BagSummary> {
    let note = |e: &BagError| {
        tracing::error!("{e}");
        if let Ok(mut g) = error.lock()
            && g.is_none()
        {
            *g = Some(e.to_string());
        }
    };
    loop {
        match rx.recv_timeout(tick) {
            Ok(Cmd::Msg {
                topic,
                log_time,
                publish_time,
                data,
            }) => {
                if let Err(e) = w.write(&topic, log_time, publish_time, &data) {
                    note(&e);
                }
            }
            Ok(Cmd::Topic(t)) => {
                if let Err(e) = w.add_topic(t) {
                    note(&e);
                }
            }
            Ok(Cmd::Split) => {
                if let Err(e) = w.split() {
                    note(&e);
                }
            }
            Ok(Cmd::Flush(reply)) => {
                let _ = reply.send(w.flush());
            }
            Ok(Cmd::Close) | Err(RecvTimeoutError::Disconnected) => return w.close(),
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = w.flush_if_due() {
                    note(&e);
                }
            }
        }
    }
}
