//! Link health per (sysid, compid): frames, bytes, sequence loss, errors by kind, rates over a
//! sliding window, heartbeat age of the target and connected/lost transitions.
//!
//! Sequence loss follows MAVProxy's rule (`mavutil.py`, per (sysid, compid)): the gap
//! `(seq - (last + 1)) mod 256` is counted as lost, so a gap across the 255 -> 0 wrap counts
//! correctly. Refinements over MAVProxy, which counts a duplicate or a late frame as 255 lost:
//! - a frame whose sequence number is 1 ..= `reorder_window` behind the newest one is *late*: if
//!   it was counted lost when the gap opened, that loss is taken back (`reordered`); if it had
//!   already arrived, it is a `duplicate`. Either way it does not move the newest sequence number.
//! - a frame with the same sequence number as the newest is a duplicate.
//! - frames of the SiK radio (sysid 51 '3', compid 68 'D': RADIO_STATUS injected by the radio)
//!   and frames of unknown message ids are left out of sequence counting, as MAVProxy does
//!   (configurable).
//!
//! Checksum errors are attributed to the (sysid, compid) of the failed frame's header only when
//! that peer was already seen with valid frames (a corrupted header must not invent peers); all
//! are counted on the link.

use std::collections::{BTreeMap, VecDeque};

use crate::frame::RawFrame;
use crate::parser::{FrameError, FrameErrorKind, ParseEvent};
use crate::signing::SignatureError;

/// Statistics settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct LinkStatsConfig {
    /// System id of the vehicle whose HEARTBEAT makes the link connected. Default 1, as MAVROS's
    /// `target_system_id`.
    pub target_sysid: u8,
    /// Component id of that HEARTBEAT; 0 accepts any component of the target system. Default 1
    /// (the autopilot), as MAVROS's `target_component_id`.
    pub target_compid: u8,
    /// The link is lost when no target HEARTBEAT arrived for this long [s]. Default 10 s, as
    /// MAVROS's `conn/timeout`.
    pub heartbeat_timeout: f64,
    /// Sliding window of the receive rates [s]. Default 5 s: long enough to average a 1 Hz
    /// HEARTBEAT over several periods, short enough to show a link degrading within seconds.
    pub rate_window: f64,
    /// A frame up to this many sequence numbers behind the newest is late (reordered or
    /// duplicated), not the start of a 255-frame loss. Default 32: UDP reordering and radio
    /// retransmits stay far below this, while a real loss of more than 224 frames in a row is
    /// indistinguishable from a restart anyway. At most 63.
    pub reorder_window: u8,
    /// Leave SiK radio frames (sysid 51, compid 68) out of sequence counting. Default true.
    pub skip_radio_sequence: bool,
}

impl Default for LinkStatsConfig {
    fn default() -> Self {
        LinkStatsConfig {
            target_sysid: 1,
            target_compid: 1,
            heartbeat_timeout: 10.0,
            rate_window: 5.0,
            reorder_window: 32,
            skip_radio_sequence: true,
        }
    }
}

/// SiK radio system id ('3').
pub const RADIO_SYSID: u8 = b'3';
/// SiK radio component id ('D').
pub const RADIO_COMPID: u8 = b'D';

/// Sequence accounting of one peer.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct SeqCounter {
    last: Option<u8>,
    /// Receive time of `last` [ns] (only through [`SeqCounter::update_at`]).
    last_t: Option<i64>,
    /// Bit k set: sequence number `last - k` was counted lost and has not arrived.
    missing: u64,
    /// Frames counted lost.
    pub lost: u64,
    /// Late frames that had been counted lost (loss taken back).
    pub reordered: u64,
    /// Frames received twice.
    pub duplicates: u64,
}

/// A frame up to the reorder window behind the newest is taken as late (or a duplicate) only if
/// it arrives within this time of the newest [ns]; later, the sender has restarted or resumed
/// its sequence after an outage and the jump is counted as a gap, as MAVProxy and pymavlink count
/// every jump. Our choice: reordering on a UDP or radio link is a matter of milliseconds, and
/// 1 s is more than any link delays one frame behind its successors.
pub const LATE_FRAME_LIMIT_NS: i64 = 1_000_000_000;

impl SeqCounter {
    /// Accounts for a frame with sequence number `seq`, without receive times (every frame up
    /// to `reorder_window` behind the newest is late or a duplicate).
    pub fn update(&mut self, seq: u8, reorder_window: u8) {
        self.update_inner(seq, reorder_window, false);
    }

    /// Accounts for a frame with sequence number `seq` received at `now` [ns]: as
    /// [`SeqCounter::update`], but a frame behind the newest by more than
    /// [`LATE_FRAME_LIMIT_NS`] of receive time is a new start of the sequence, counted as a gap.
    pub fn update_at(&mut self, seq: u8, reorder_window: u8, now: i64) {
        let stale = self
            .last_t
            .is_some_and(|t| now.saturating_sub(t) > LATE_FRAME_LIMIT_NS);
        self.update_inner(seq, reorder_window, stale);
        self.last_t = Some(now);
    }

    fn update_inner(&mut self, seq: u8, reorder_window: u8, stale: bool) {
        let window = if stale { 0 } else { reorder_window.min(63) };
        let Some(last) = self.last else {
            self.last = Some(seq);
            return;
        };
        let behind = last.wrapping_sub(seq);
        if behind == 0 && !stale {
            self.duplicates += 1;
            return;
        }
        if behind <= window {
            let bit = 1u64 << behind;
            if self.missing & bit != 0 {
                self.missing &= !bit;
                self.lost -= 1;
                self.reordered += 1;
            } else {
                self.duplicates += 1;
            }
            return;
        }
        let gap = seq.wrapping_sub(last).wrapping_sub(1) as u32;
        self.lost += gap as u64;
        let shift = gap + 1;
        self.missing = if shift >= 64 {
            0
        } else {
            self.missing << shift
        };
        // Bits 1 ..= gap are the missing numbers seq-1 ... seq-gap.
        let mark = gap.min(63);
        if mark > 0 {
            self.missing |= (u64::MAX >> (64 - mark)) << 1;
        }
        self.last = Some(seq);
    }

    /// Newest sequence number.
    pub fn last(&self) -> Option<u8> {
        self.last
    }
}

#[derive(Debug, Clone, Default)]
struct Window {
    /// (time [ns], msgid, bytes)
    items: VecDeque<(i64, u32, u32)>,
}

impl Window {
    fn push(&mut self, t: i64, msgid: u32, bytes: u32, window_ns: i64) {
        self.items.push_back((t, msgid, bytes));
        self.trim(t, window_ns);
    }
    fn trim(&mut self, now: i64, window_ns: i64) {
        while let Some(&(t, _, _)) = self.items.front() {
            if t < now - window_ns {
                self.items.pop_front();
            } else {
                break;
            }
        }
    }
}

/// Statistics of one (sysid, compid).
#[derive(Debug, Clone, Default)]
pub struct PeerStats {
    /// Valid frames.
    pub frames: u64,
    /// Bytes of valid frames.
    pub bytes: u64,
    /// Sequence accounting.
    pub seq: SeqCounter,
    /// Checksum failures with this peer's header.
    pub crc_errors: u64,
    /// Frames of this peer rejected by signing.
    pub signature_errors: u64,
    /// Frames per message id.
    pub msg_counts: BTreeMap<u32, u64>,
    last_seen: i64,
    window: Window,
}

/// A change of the link's connection state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkTransition {
    /// The target's HEARTBEAT arrived (first one, or after a loss).
    Connected {
        /// Target system.
        sysid: u8,
        /// Component of the HEARTBEAT.
        compid: u8,
    },
    /// No target HEARTBEAT within the timeout.
    Lost {
        /// Time since the last HEARTBEAT [s].
        heartbeat_age: f64,
    },
}

/// Per-peer view of [`LinkSnapshot`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PeerSnapshot {
    /// System id.
    pub sysid: u8,
    /// Component id.
    pub compid: u8,
    /// Valid frames.
    pub frames_received: u64,
    /// Frames lost by sequence gap.
    pub frames_lost: u64,
    /// frames_lost / (frames_received + frames_lost) [1].
    pub loss_fraction: f64,
    /// Late frames whose loss was taken back.
    pub reordered: u64,
    /// Duplicated frames.
    pub duplicates: u64,
    /// Checksum errors with this peer's header.
    pub crc_errors: u64,
    /// Frames rejected by signing.
    pub signature_errors: u64,
    /// Bytes of valid frames [bytes].
    pub bytes_received: u64,
    /// Valid frames per second over the window [1/s].
    pub receive_rate: f64,
    /// Time since the last valid frame [s].
    pub last_seen_age: f64,
    /// Message ids seen (ascending).
    pub msg_ids: Vec<u32>,
    /// Rate of each of `msg_ids` over the window [1/s].
    pub msg_rates: Vec<f64>,
    /// Frames of each of `msg_ids` since the start.
    pub msg_counts: Vec<u64>,
}

/// Everything [`LinkStats`] knows at one instant (the content of LinkStatus).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LinkSnapshot {
    /// Link address.
    pub url: String,
    /// Target HEARTBEAT within the timeout.
    pub connected: bool,
    /// Time since the target's last HEARTBEAT [s]; +inf before the first.
    pub heartbeat_age: f64,
    /// Target HEARTBEATs received.
    pub heartbeats: u64,
    /// Transport re-opened after a drop.
    pub reconnects: u32,
    /// Valid frames, all peers.
    pub frames_received: u64,
    /// Lost by sequence gap, all peers.
    pub frames_lost: u64,
    /// frames_lost / (frames_received + frames_lost) [1].
    pub loss_fraction: f64,
    /// Checksum errors.
    pub crc_errors: u64,
    /// Junk runs, truncated frames and bad lengths.
    pub parse_errors: u64,
    /// Frames of unknown message ids.
    pub unknown_msgids: u64,
    /// Frames rejected by signing.
    pub signature_errors: u64,
    /// All bytes read from the transport [bytes].
    pub bytes_received: u64,
    /// Bytes written to the transport [bytes].
    pub bytes_sent: u64,
    /// Frames written to the transport.
    pub frames_sent: u64,
    /// Valid frames per second over the window [1/s].
    pub receive_rate: f64,
    /// Transport bytes per second over the window [bytes/s].
    pub byte_rate: f64,
    /// Per peer, ascending (sysid, compid).
    pub peers: Vec<PeerSnapshot>,
}

/// Link statistics, fed with parser events, signature results and transport byte counts. All
/// times are receive times in nanoseconds since the Unix epoch (ROS time), passed in so the same
/// code serves live links and tlog replay.
#[derive(Debug, Clone)]
pub struct LinkStats {
    cfg: LinkStatsConfig,
    url: String,
    peers: BTreeMap<(u8, u8), PeerStats>,
    crc_errors: u64,
    parse_errors: u64,
    unknown_msgids: u64,
    signature_errors: u64,
    bytes_received: u64,
    bytes_sent: u64,
    frames_sent: u64,
    reconnects: u32,
    byte_window: VecDeque<(i64, u64)>,
    last_heartbeat: Option<i64>,
    heartbeats: u64,
    connected: bool,
}

fn secs(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

impl LinkStats {
    /// Statistics for the link `url`.
    pub fn new(url: &str, cfg: LinkStatsConfig) -> LinkStats {
        LinkStats {
            cfg,
            url: url.to_string(),
            peers: BTreeMap::new(),
            crc_errors: 0,
            parse_errors: 0,
            unknown_msgids: 0,
            signature_errors: 0,
            bytes_received: 0,
            bytes_sent: 0,
            frames_sent: 0,
            reconnects: 0,
            byte_window: VecDeque::new(),
            last_heartbeat: None,
            heartbeats: 0,
            connected: false,
        }
    }

    /// The settings.
    pub fn config(&self) -> &LinkStatsConfig {
        &self.cfg
    }

    fn window_ns(&self) -> i64 {
        (self.cfg.rate_window.max(1e-3) * 1e9) as i64
    }

    /// `n` bytes read from the transport at `now`.
    pub fn on_bytes(&mut self, n: usize, now: i64) {
        self.bytes_received += n as u64;
        self.byte_window.push_back((now, n as u64));
        let w = self.window_ns();
        while let Some(&(t, _)) = self.byte_window.front() {
            if t < now - w {
                self.byte_window.pop_front();
            } else {
                break;
            }
        }
    }

    /// A frame of `n` bytes was sent.
    pub fn on_sent(&mut self, n: usize) {
        self.bytes_sent += n as u64;
        self.frames_sent += 1;
    }

    /// The transport was re-opened after a drop.
    pub fn on_reconnect(&mut self) {
        self.reconnects += 1;
    }

    /// Accounts for a parser event (a frame that passed signing, or an error).
    pub fn on_event(&mut self, ev: &ParseEvent, now: i64) -> Option<LinkTransition> {
        match ev {
            ParseEvent::Frame { frame, .. } => self.on_frame(frame, now),
            ParseEvent::Error(e) => {
                self.on_error(e);
                None
            }
        }
    }

    /// Accounts for a parse error.
    pub fn on_error(&mut self, e: &FrameError) {
        match e.kind {
            FrameErrorKind::CrcMismatch { .. } => {
                self.crc_errors += 1;
                if let Some(h) = e.header
                    && let Some(p) = self.peers.get_mut(&(h.sysid, h.compid))
                {
                    p.crc_errors += 1;
                }
            }
            FrameErrorKind::Junk
            | FrameErrorKind::Truncated { .. }
            | FrameErrorKind::BadLength { .. } => self.parse_errors += 1,
        }
    }

    /// A frame rejected by signing.
    pub fn on_signature_error(&mut self, frame: &RawFrame, _err: &SignatureError) {
        self.signature_errors += 1;
        if let Some(p) = self.peers.get_mut(&(frame.sysid(), frame.compid())) {
            p.signature_errors += 1;
        }
    }

    /// Accounts for an accepted frame received at `now`; returns a transition when it is the
    /// target's HEARTBEAT after silence.
    pub fn on_frame(&mut self, frame: &RawFrame, now: i64) -> Option<LinkTransition> {
        if frame.check() != crate::frame::FrameCheck::Verified {
            self.unknown_msgids += 1;
            return None;
        }
        let (sysid, compid, msgid) = (frame.sysid(), frame.compid(), frame.msgid());
        let w = self.window_ns();
        let reorder = self.cfg.reorder_window;
        let skip_seq =
            self.cfg.skip_radio_sequence && sysid == RADIO_SYSID && compid == RADIO_COMPID;
        let p = self.peers.entry((sysid, compid)).or_default();
        p.frames += 1;
        p.bytes += frame.len() as u64;
        *p.msg_counts.entry(msgid).or_default() += 1;
        p.last_seen = now;
        p.window.push(now, msgid, frame.len() as u32, w);
        if !skip_seq {
            p.seq.update_at(frame.seq(), reorder, now);
        }
        let is_target_hb = msgid == 0
            && sysid == self.cfg.target_sysid
            && (self.cfg.target_compid == 0 || compid == self.cfg.target_compid);
        if is_target_hb {
            self.heartbeats += 1;
            self.last_heartbeat = Some(now);
            if !self.connected {
                self.connected = true;
                tracing::info!(url = %self.url, sysid, compid, "MAVLink link connected: HEARTBEAT of the target received");
                return Some(LinkTransition::Connected { sysid, compid });
            }
        }
        None
    }

    /// Checks the heartbeat timeout at `now`; returns the transition to lost once.
    pub fn poll(&mut self, now: i64) -> Option<LinkTransition> {
        if !self.connected {
            return None;
        }
        let age = self.heartbeat_age(now);
        if age > self.cfg.heartbeat_timeout {
            self.connected = false;
            tracing::warn!(url = %self.url, heartbeat_age = age, timeout = self.cfg.heartbeat_timeout, "MAVLink link lost: no HEARTBEAT of the target within the timeout");
            return Some(LinkTransition::Lost { heartbeat_age: age });
        }
        None
    }

    /// Whether the link is connected (as of the last frame or poll).
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// Time since the target's last HEARTBEAT [s]; +inf before the first.
    pub fn heartbeat_age(&self, now: i64) -> f64 {
        match self.last_heartbeat {
            Some(t) => secs(now - t).max(0.0),
            None => f64::INFINITY,
        }
    }

    /// Per-peer statistics.
    pub fn peers(&self) -> &BTreeMap<(u8, u8), PeerStats> {
        &self.peers
    }

    /// The state at `now`.
    pub fn snapshot(&mut self, now: i64) -> LinkSnapshot {
        let w = self.window_ns();
        let span = secs(w);
        let mut peers = Vec::with_capacity(self.peers.len());
        let (mut frames, mut lost, mut rate) = (0u64, 0u64, 0.0);
        for (&(sysid, compid), p) in self.peers.iter_mut() {
            p.window.trim(now, w);
            let mut per: BTreeMap<u32, u64> = BTreeMap::new();
            for &(_, id, _) in &p.window.items {
                *per.entry(id).or_default() += 1;
            }
            let msg_ids: Vec<u32> = p.msg_counts.keys().copied().collect();
            let msg_rates = msg_ids
                .iter()
                .map(|id| *per.get(id).unwrap_or(&0) as f64 / span)
                .collect();
            let msg_counts = p.msg_counts.values().copied().collect();
            let r = p.window.items.len() as f64 / span;
            frames += p.frames;
            lost += p.seq.lost;
            rate += r;
            peers.push(PeerSnapshot {
                sysid,
                compid,
                frames_received: p.frames,
                frames_lost: p.seq.lost,
                loss_fraction: fraction(p.seq.lost, p.frames),
                reordered: p.seq.reordered,
                duplicates: p.seq.duplicates,
                crc_errors: p.crc_errors,
                signature_errors: p.signature_errors,
                bytes_received: p.bytes,
                receive_rate: r,
                last_seen_age: secs(now - p.last_seen).max(0.0),
                msg_ids,
                msg_rates,
                msg_counts,
            });
        }
        while let Some(&(t, _)) = self.byte_window.front() {
            if t < now - w {
                self.byte_window.pop_front();
            } else {
                break;
            }
        }
        let byte_rate = self.byte_window.iter().map(|&(_, n)| n).sum::<u64>() as f64 / span;
        LinkSnapshot {
            url: self.url.clone(),
            connected: self.connected,
            heartbeat_age: self.heartbeat_age(now),
            heartbeats: self.heartbeats,
            reconnects: self.reconnects,
            frames_received: frames,
            frames_lost: lost,
            loss_fraction: fraction(lost, frames),
            crc_errors: self.crc_errors,
            parse_errors: self.parse_errors,
            unknown_msgids: self.unknown_msgids,
            signature_errors: self.signature_errors,
            bytes_received: self.bytes_received,
            bytes_sent: self.bytes_sent,
            frames_sent: self.frames_sent,
            receive_rate: rate,
            byte_rate,
            peers,
        }
    }
}

fn fraction(lost: u64, received: u64) -> f64 {
    if lost + received == 0 {
        0.0
    } else {
        lost as f64 / (lost + received) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seqs: &[u8]) -> SeqCounter {
        let mut c = SeqCounter::default();
        for &s in seqs {
            c.update(s, 32);
        }
        c
    }

    #[test]
    fn loss_across_the_wrap() {
        // 250..=255, 0..=4 without loss.
        let s: Vec<u8> = (250..=255).chain(0..=4).collect();
        assert_eq!(run(&s).lost, 0);
        // 254, then 1: 255 and 0 missing = 2 lost (mavlink-router counts 1 or 257 here).
        assert_eq!(run(&[253, 254, 1, 2]).lost, 2);
        // 255 -> 0 is no loss; 255 -> 5 is 5 lost.
        assert_eq!(run(&[255, 0]).lost, 0);
        assert_eq!(run(&[255, 5]).lost, 5);
        // A gap of 100.
        assert_eq!(run(&[10, 111]).lost, 100);
        // Full cycle skipped is indistinguishable from no loss (mod 256): counted 0.
        assert_eq!(run(&[7, 7 + 1]).lost, 0);
    }

    #[test]
    fn a_backward_jump_after_an_outage_is_a_gap_as_mavproxy_counts_it() {
        let ms = 1_000_000;
        // 50 Hz, then 4 s of silence, then the sender's sequence 22 behind: 233 lost, as
        // MAVProxy's (seq - last - 1) mod 256.
        let mut c = SeqCounter::default();
        for (i, s) in (100u8..110).enumerate() {
            c.update_at(s, 32, i as i64 * 20 * ms);
        }
        c.update_at(87, 32, 9 * 20 * ms + 4000 * ms);
        c.update_at(88, 32, 9 * 20 * ms + 4020 * ms);
        assert_eq!((c.lost, c.duplicates, c.reordered), (233, 0, 0));
        // The same jump within milliseconds is a duplicate (87 .. 109 were all received).
        let mut c = SeqCounter::default();
        for (i, s) in (80u8..110).enumerate() {
            c.update_at(s, 32, i as i64 * 20 * ms);
        }
        c.update_at(87, 32, 29 * 20 * ms + 5 * ms);
        assert_eq!((c.lost, c.duplicates), (0, 1));
        // A late frame within the limit still takes its loss back.
        let mut c = SeqCounter::default();
        c.update_at(1, 32, 0);
        c.update_at(3, 32, 20 * ms);
        c.update_at(2, 32, 25 * ms);
        assert_eq!((c.lost, c.reordered), (0, 1));
    }

    #[test]
    fn reordering_and_duplicates() {
        // 1 2 4 3 5: 3 arrives late: lost counted at 4, taken back at 3.
        let c = run(&[1, 2, 4, 3, 5]);
        assert_eq!((c.lost, c.reordered, c.duplicates), (0, 1, 0));
        // Duplicate of the newest and of an older one.
        let c = run(&[1, 2, 2, 3, 1]);
        assert_eq!((c.lost, c.reordered, c.duplicates), (0, 0, 2));
        // Late across the wrap: 254 0 255 1.
        let c = run(&[254, 0, 255, 1]);
        assert_eq!((c.lost, c.reordered), (0, 1));
        // A real loss stays a loss.
        let c = run(&[1, 5, 6]);
        assert_eq!(c.lost, 3);
        // 40 behind is beyond the window: a loss of 215.
        let c = run(&[100, 60]);
        assert_eq!(c.lost, 215);
    }
}
