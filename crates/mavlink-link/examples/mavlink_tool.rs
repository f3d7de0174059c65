//! Command-line access to morphwing_mavlink for tests and benchmarks (JSON lines on stdout).
//!
//! ```text
//! mavlink_tool convert FILE [--tlog] [--key KEYFILE] [--target-sysid N]   converted messages
//! mavlink_tool parse FILE                    frames and errors of a raw byte stream
//! mavlink_tool tlog-count FILE               per-msgid counts, byte accounting, damage
//! mavlink_tool tlog-copy IN OUT              read and rewrite a tlog (round trip)
//! mavlink_tool sign --key KEYFILE --link-id N IN OUT    sign every frame of a raw stream
//! mavlink_tool verify --key KEYFILE FILE     signature verdict per frame
//! mavlink_tool link-status FILE              LinkStatus after a raw stream
//! mavlink_tool bench FILE [--repeat N]       parse + convert + CDR-serialize rate
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use morphwing_mavlink::convert::{ConverterConfig, Output};
use morphwing_mavlink::link::{LinkEvent, LinkProcessor};
use morphwing_mavlink::stats::LinkStatsConfig;
use morphwing_mavlink::tlog::{TlogReader, TlogWriter};
use morphwing_mavlink::{FrameParser, ParseEvent, Signer, SigningKey, Verifier};
use serde_json::json;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    Convert {
        file: PathBuf,
        #[arg(long)]
        tlog: bool,
        #[arg(long)]
        key: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        target_sysid: u8,
    },
    Parse {
        file: PathBuf,
    },
    TlogCount {
        file: PathBuf,
    },
    TlogCopy {
        input: PathBuf,
        output: PathBuf,
    },
    Sign {
        #[arg(long)]
        key: PathBuf,
        #[arg(long, default_value_t = 0)]
        link_id: u8,
        input: PathBuf,
        output: PathBuf,
    },
    Verify {
        #[arg(long)]
        key: PathBuf,
        file: PathBuf,
    },
    LinkStatus {
        file: PathBuf,
    },
    /// Offline conversion of a tlog: summary, messages per topic, and optionally the
    /// `mavlink/from` messages (through CDR and back) written out as a tlog again.
    TlogConvert {
        file: PathBuf,
        #[arg(long)]
        roundtrip: Option<PathBuf>,
        /// Print every message of these topics (comma separated).
        #[arg(long)]
        print: Option<String>,
    },
    /// Runs the bridge core for a while, printing what it would publish.
    Bridge {
        #[arg(long)]
        url: String,
        #[arg(long)]
        gcs: Option<String>,
        #[arg(long, default_value_t = 5.0)]
        duration: f64,
        /// Send the wing deploy command this many seconds after start.
        #[arg(long)]
        deploy_after: Option<f64>,
        #[arg(long)]
        key: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        target_sysid: u8,
        /// Only print these topics (comma separated).
        #[arg(long)]
        topics: Option<String>,
        /// Retry policy: ACK timeout [s].
        #[arg(long, default_value_t = 1.5)]
        ack_timeout: f64,
        #[arg(long, default_value_t = 3)]
        retries: u32,
    },
    Bench {
        file: PathBuf,
        #[arg(long, default_value_t = 5)]
        repeat: u32,
    },
}

fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

fn print_outputs(out: &mut Vec<Output>) -> Result<()> {
    for o in out.drain(..) {
        let v = serde_json::to_value(&o.msg)?;
        let line = json!({"topic": o.topic, "type": o.msg.type_name(), "msg": v["msg"]});
        println!("{line}");
    }
    Ok(())
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Bridge {
            url,
            gcs,
            duration,
            deploy_after,
            key,
            target_sysid,
            topics,
            ack_timeout,
            retries,
        } => {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            rt.block_on(async move {
                let mut cfg = morphwing_mavlink::bridge::BridgeConfig::new(url.parse()?);
                cfg.gcs = gcs.map(|g| g.parse()).transpose()?;
                cfg.target_sysid = target_sysid;
                cfg.retry.ack_timeout = ack_timeout;
                cfg.retry.retries = retries;
                cfg.transport.reconnect_min = 0.2;
                cfg.transport.reconnect_max = 1.0;
                if let Some(k) = key {
                    cfg.signing_key = Some(SigningKey::from_file(&k)?);
                }
                let filter: Option<Vec<String>> = topics.map(|t| t.split(',').map(str::to_string).collect());
                let h = std::sync::Arc::new(tokio::sync::Mutex::new(morphwing_mavlink::bridge::start(cfg).await?));
                let end = tokio::time::Instant::now() + std::time::Duration::from_secs_f64(duration);
                if let Some(after) = deploy_after {
                    let h2 = h.clone();
                    tokio::spawn(async move {
                        tokio::time::sleep(std::time::Duration::from_secs_f64(after)).await;
                        // Take the handle only to clone what deploy needs: the lock is short.
                        let fut = { let g = h2.lock().await; g.deploy_request() };
                        let r = fut.await;
                        let v = match r {
                            Ok(a) => json!({"deploy": {"ok": true, "result": a.result, "command": a.command}}),
                            Err(e) => json!({"deploy": {"ok": false, "error": e.to_string()}}),
                        };
                        println!("{v}");
                    });
                }
                loop {
                    let next = { let mut g = h.lock().await; tokio::time::timeout_at(end.min(tokio::time::Instant::now() + std::time::Duration::from_millis(50)), g.outputs.recv()).await };
                    match next {
                        Ok(Some(o)) => {
                            if filter.as_ref().is_none_or(|f| f.iter().any(|t| t == o.topic)) {
                                let v = serde_json::to_value(&o.msg)?;
                                println!("{}", json!({"topic": o.topic, "type": o.msg.type_name(), "msg": v["msg"]}));
                            }
                        }
                        Ok(None) => break,
                        Err(_) => if tokio::time::Instant::now() >= end { break },
                    }
                }
                anyhow::Ok(())
            })?;
        }
        Cmd::Convert {
            file,
            tlog,
            key,
            target_sysid,
        } => {
            let verifier = match key {
                Some(k) => Some(Verifier::new(SigningKey::from_file(&k)?)),
                None => None,
            };
            let conv = ConverterConfig {
                target_sysid,
                ..Default::default()
            };
            let stats = LinkStatsConfig {
                target_sysid,
                ..Default::default()
            };
            let mut p = LinkProcessor::new("file", stats, conv, verifier);
            let (mut events, mut out) = (Vec::new(), Vec::new());
            if tlog {
                for rec in TlogReader::open(&file)? {
                    match rec {
                        Ok(r) => {
                            let t = r.unix_ns();
                            p.on_frame(r.frame, t, &mut events, &mut out)
                        }
                        Err(e) => eprintln!("{e}"),
                    }
                    print_outputs(&mut out)?;
                }
            } else {
                let data =
                    std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
                let t = now_ns();
                p.on_bytes(&data, t, &mut events, &mut out);
                p.finish(t, &mut events, &mut out);
                print_outputs(&mut out)?;
            }
            let rejected = events
                .iter()
                .filter(|e| matches!(e, LinkEvent::Rejected(..)))
                .count();
            let t = now_ns();
            println!(
                "{}",
                json!({"topic": "link", "type": "morphwing_msgs/msg/LinkStatus", "msg": p.link_status(t), "rejected": rejected, "parser": p.parser().stats()})
            );
        }
        Cmd::TlogConvert {
            file,
            roundtrip,
            print,
        } => {
            use morphwing_msgs::RosMessage;
            let mut per_topic: BTreeMap<String, u64> = BTreeMap::new();
            let mut w = match &roundtrip {
                Some(p) => Some(TlogWriter::create(p)?),
                None => None,
            };
            let print: Vec<String> = print
                .map(|p| p.split(',').map(str::to_string).collect())
                .unwrap_or_default();
            let mut failure: Option<anyhow::Error> = None;
            let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
                indicatif::ProgressBar::new(0)
            } else {
                indicatif::ProgressBar::hidden()
            };
            let summary = morphwing_mavlink::offline::convert_tlog(
                &file,
                &morphwing_mavlink::offline::OfflineConfig::default(),
                None,
                |stamp, o| {
                    *per_topic.entry(o.topic.to_string()).or_default() += 1;
                    if print.iter().any(|t| t == o.topic)
                        && let Ok(v) = serde_json::to_value(&o.msg)
                    {
                        println!(
                            "{}",
                            json!({"topic": o.topic, "stamp_ns": stamp, "msg": v["msg"]})
                        );
                    }
                    if let (Some(w), morphwing_mavlink::convert::RosMsg::MavlinkFrame(m)) =
                        (&mut w, &o.msg)
                    {
                        // Through CDR and back, as a bag would store it.
                        let r = m.to_cdr().map_err(anyhow::Error::from).and_then(|c| {
                            let back = morphwing_msgs::msg::MavlinkFrame::from_cdr(&c)?;
                            let (ts, data) = morphwing_mavlink::offline::tlog_record_of(&back);
                            w.write_frame(ts, data)?;
                            Ok(())
                        });
                        if let Err(e) = r {
                            failure.get_or_insert(e);
                        }
                    }
                },
                |done, total| {
                    bar.set_length(total);
                    bar.set_position(done);
                },
            )?;
            bar.finish_and_clear();
            if let Some(e) = failure {
                return Err(e);
            }
            if let Some(w) = w {
                w.finish()?;
            }
            println!("{}", json!({"summary": summary, "per_topic": per_topic}));
        }
        Cmd::Parse { file } => {
            let data =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let mut parser = FrameParser::new();
            let mut ev = Vec::new();
            parser.feed(&data, &mut ev);
            parser.finish();
            while let Some(e) = parser.next_event() {
                ev.push(e);
            }
            for e in ev {
                match e {
                    ParseEvent::Frame { frame, offset } => println!(
                        "{}",
                        json!({"event": "frame", "offset": offset, "len": frame.len(), "msgid": frame.msgid(),
                               "sysid": frame.sysid(), "compid": frame.compid(), "seq": frame.seq(),
                               "version": frame.version().number(), "check": frame.check(),
                               "hex": hex(frame.bytes())})
                    ),
                    ParseEvent::Error(err) => println!(
                        "{}",
                        json!({"event": "error", "error": err, "text": err.to_string()})
                    ),
                }
            }
            println!(
                "{}",
                json!({"event": "stats", "stats": parser.stats(), "parse_errors": parser.stats().parse_errors()})
            );
        }
        Cmd::TlogCount { file } => {
            let size = std::fs::metadata(&file)?.len();
            let mut r = TlogReader::open(&file)?;
            let mut counts: BTreeMap<u32, u64> = BTreeMap::new();
            let mut errors = Vec::new();
            let (mut first, mut last) = (None, None);
            for rec in &mut r {
                match rec {
                    Ok(rec) => {
                        *counts.entry(rec.frame.msgid()).or_default() += 1;
                        first.get_or_insert(rec.timestamp_us);
                        last = Some(rec.timestamp_us);
                    }
                    Err(e) => errors.push(e.to_string()),
                }
            }
            println!(
                "{}",
                json!({"file_size": size, "counts": counts, "stats": r.stats(), "errors": errors, "first_us": first, "last_us": last})
            );
        }
        Cmd::TlogCopy { input, output } => {
            let mut w = TlogWriter::create(&output)?;
            let mut errors = 0;
            for rec in TlogReader::open(&input)? {
                match rec {
                    Ok(r) => w.write_record(&r)?,
                    Err(e) => {
                        eprintln!("{e}");
                        errors += 1;
                    }
                }
            }
            let n = w.records();
            w.finish()?;
            println!("{}", json!({"records": n, "errors": errors}));
        }
        Cmd::Sign {
            key,
            link_id,
            input,
            output,
        } => {
            let mut signer = Signer::new(SigningKey::from_file(&key)?, link_id, now_ns());
            let data = std::fs::read(&input)?;
            let mut parser = FrameParser::new();
            let mut ev = Vec::new();
            parser.feed(&data, &mut ev);
            let mut out = Vec::new();
            for e in ev {
                if let ParseEvent::Frame { frame, .. } = e {
                    out.extend_from_slice(signer.sign(&frame).bytes());
                }
            }
            std::fs::write(&output, out)?;
        }
        Cmd::Verify { key, file } => {
            let mut v = Verifier::new(SigningKey::from_file(&key)?);
            let data = std::fs::read(&file)?;
            let mut parser = FrameParser::new();
            let mut ev = Vec::new();
            parser.feed(&data, &mut ev);
            let t = now_ns();
            for e in ev {
                if let ParseEvent::Frame { frame, .. } = e {
                    let r = v.verify(&frame, t);
                    println!(
                        "{}",
                        json!({"msgid": frame.msgid(), "seq": frame.seq(), "signed": frame.is_signed(),
                        "ok": r.is_ok(), "error": r.err().map(|e| e.to_string())})
                    );
                }
            }
        }
        Cmd::LinkStatus { file } => {
            let data = std::fs::read(&file)?;
            let mut p = LinkProcessor::new(
                "file",
                LinkStatsConfig::default(),
                ConverterConfig::default(),
                None,
            );
            let (mut events, mut out) = (Vec::new(), Vec::new());
            let t = now_ns();
            p.on_bytes(&data, t, &mut events, &mut out);
            p.finish(t, &mut events, &mut out);
            let peers: Vec<_> = p.stats().peers().iter().map(|(k, v)| json!({"sysid": k.0, "compid": k.1,
                "lost": v.seq.lost, "reordered": v.seq.reordered, "duplicates": v.seq.duplicates, "frames": v.frames})).collect();
            println!(
                "{}",
                json!({"link": p.link_status(t), "peers": peers, "parser": p.parser().stats()})
            );
        }
        Cmd::Bench { file, repeat } => {
            let data = std::fs::read(&file)?;
            // Accept a tlog (strip timestamps through the reader) or a raw stream.
            let stream: Vec<u8> = if file.extension().is_some_and(|e| e == "tlog") {
                let mut s = Vec::new();
                for rec in TlogReader::open(&file)? {
                    s.extend_from_slice(rec?.frame.bytes());
                }
                s
            } else {
                data
            };
            let mut best = f64::INFINITY;
            let (mut frames, mut msgs, mut cdr_bytes) = (0u64, 0u64, 0u64);
            for _ in 0..repeat.max(1) {
                let mut p = LinkProcessor::new(
                    "bench",
                    LinkStatsConfig::default(),
                    ConverterConfig::default(),
                    None,
                );
                let (mut events, mut out) = (Vec::with_capacity(64), Vec::with_capacity(64));
                let t0 = Instant::now();
                let (mut f, mut m, mut b) = (0u64, 0u64, 0u64);
                let t = now_ns();
                for chunk in stream.chunks(4096) {
                    p.on_bytes(chunk, t, &mut events, &mut out);
                    f += events
                        .iter()
                        .filter(|e| matches!(e, LinkEvent::Frame(_)))
                        .count() as u64;
                    events.clear();
                    for o in out.drain(..) {
                        b += o.msg.to_cdr()?.len() as u64;
                        m += 1;
                    }
                }
                let dt = t0.elapsed().as_secs_f64();
                best = best.min(dt);
                (frames, msgs, cdr_bytes) = (f, m, b);
            }
            println!(
                "{}",
                json!({"frames": frames, "messages": msgs, "cdr_bytes": cdr_bytes, "seconds": best,
                "frames_per_s": frames as f64 / best, "bytes": stream.len()})
            );
        }
    }
    Ok(())
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}
