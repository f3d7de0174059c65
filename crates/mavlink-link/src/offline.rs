//! Offline conversion of a `.tlog`: the same [`LinkProcessor`] as the live bridge, fed with the
//! tlog's frames and stamped with the tlog's times, so a bag made from it has the same topics
//! (`imu/data`, `mavlink/from`, `link`, ...). `link` and `/diagnostics` are produced once per
//! `status_period` of log time, as the live bridge does once per second of wall time.
//!
//! The way back: [`tlog_record_of`] turns a `mavlink/from` message into the tlog record it came
//! from, byte for byte (the receive stamp is the tlog time, in whole microseconds).

use std::collections::BTreeMap;
use std::path::Path;

use morphwing_msgs::msg::{MavlinkFrame, VehicleState};

use crate::convert::{ConverterConfig, Output, RosMsg, topics};
use crate::link::LinkProcessor;
use crate::signing::Verifier;
use crate::stats::{LinkSnapshot, LinkStatsConfig};
use crate::tlog::{TlogError, TlogReader, TlogStats};

/// Settings of an offline conversion.
#[derive(Debug, Clone)]
pub struct OfflineConfig {
    /// Statistics (target system, heartbeat timeout, ...).
    pub stats: LinkStatsConfig,
    /// Conversion.
    pub converter: ConverterConfig,
    /// Period of `link` and `/diagnostics` in log time [s]. Default 1 s, as the live bridge.
    pub status_period: f64,
    /// The link name written into `mavlink/from` frame ids and LinkStatus.url. Default
    /// `tlog:<file name>`.
    pub url: Option<String>,
}

impl Default for OfflineConfig {
    fn default() -> Self {
        OfflineConfig {
            stats: LinkStatsConfig::default(),
            converter: ConverterConfig::default(),
            status_period: 1.0,
            url: None,
        }
    }
}

/// What a tlog contained.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TlogSummary {
    /// Byte accounting of the reader.
    pub tlog: TlogStats,
    /// Frames per message id.
    pub msg_counts: BTreeMap<u32, u64>,
    /// The vehicle from its last HEARTBEAT (type, autopilot, mode), if it sent one.
    pub vehicle: Option<VehicleState>,
    /// Link statistics at the end (frames, losses, CRC and parse errors, per peer).
    pub link: LinkSnapshot,
    /// First and last record time [ns since the Unix epoch].
    pub first_ns: Option<i64>,
    /// Last record time.
    pub last_ns: Option<i64>,
    /// Damage found (file, offset, length), as messages.
    pub damage: Vec<String>,
    /// ROS messages produced.
    pub messages: u64,
}

/// Converts a tlog: every ROS message goes to `sink` with its stamp [ns]; `progress` gets
/// (bytes read, file size) now and then. Damage is reported in the summary and does not stop
/// the conversion; only a read error of the file does.
pub fn convert_tlog(
    path: &Path,
    cfg: &OfflineConfig,
    verifier: Option<Verifier>,
    mut sink: impl FnMut(i64, Output),
    mut progress: impl FnMut(u64, u64),
) -> Result<TlogSummary, TlogError> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let url = cfg.url.clone().unwrap_or_else(|| {
        format!(
            "tlog:{}",
            path.file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        )
    });
    let mut proc = LinkProcessor::new(&url, cfg.stats.clone(), cfg.converter.clone(), verifier);
    let mut reader = TlogReader::open(path)?;
    let period_ns = (cfg.status_period.max(1e-3) * 1e9) as i64;
    let (mut events, mut outs) = (Vec::new(), Vec::new());
    let mut counts: BTreeMap<u32, u64> = BTreeMap::new();
    let (mut first, mut last) = (None, None);
    let mut next_status: Option<i64> = None;
    let mut damage = Vec::new();
    let mut messages = 0u64;
    let mut n = 0u64;
    let mut emit = |stamp: i64, o: Output, messages: &mut u64| {
        *messages += 1;
        sink(stamp, o);
    };
    while let Some(item) = reader.next() {
        let rec = match item {
            Ok(r) => r,
            Err(e @ TlogError::Damaged { .. }) => {
                tracing::warn!("{e}");
                damage.push(e.to_string());
                continue;
            }
            Err(e) => return Err(e),
        };
        let t = rec.unix_ns();
        first.get_or_insert(t);
        last = Some(t);
        // Status messages for each period boundary passed before this record.
        let due = next_status.get_or_insert(t + period_ns);
        while t >= *due {
            let at = *due;
            proc.poll(at, &mut events, &mut outs);
            outs.push(Output {
                topic: topics::LINK,
                msg: RosMsg::LinkStatus(proc.link_status(at)),
            });
            outs.push(Output {
                topic: topics::DIAGNOSTICS,
                msg: RosMsg::Diagnostics(proc.diagnostics(at)),
            });
            for o in outs.drain(..) {
                emit(at, o, &mut messages);
            }
            *due += period_ns;
        }
        *counts.entry(rec.frame.msgid()).or_default() += 1;
        // The record's bytes are what the "transport" delivered.
        proc.stats_mut()
            .on_bytes(crate::tlog::TIMESTAMP_LEN + rec.frame.len(), t);
        proc.on_frame(rec.frame, t, &mut events, &mut outs);
        events.clear();
        for o in outs.drain(..) {
            emit(t, o, &mut messages);
        }
        n += 1;
        if n.is_multiple_of(4096) {
            progress(reader.stats().bytes_read, size);
        }
    }
    progress(reader.stats().bytes_read, size);
    let end = last.unwrap_or(0);
    let link = proc.stats_mut().snapshot(end);
    let vehicle = proc.converter().state(end, link.connected);
    Ok(TlogSummary {
        tlog: reader.stats().clone(),
        msg_counts: counts,
        vehicle,
        link,
        first_ns: first,
        last_ns: last,
        damage,
        messages,
    })
}

/// The tlog record a `mavlink/from` message came from: (timestamp [us], frame bytes). Exact when
/// the message was made from a tlog (its stamp is the record time in whole microseconds).
pub fn tlog_record_of(m: &MavlinkFrame) -> (u64, &[u8]) {
    let ns = m.header.stamp.sec as i64 * 1_000_000_000 + m.header.stamp.nanosec as i64;
    ((ns.max(0) / 1000) as u64, &m.data)
}
