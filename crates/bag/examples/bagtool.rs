//! `bagtool`: drive the morphwing_bag library from the command line (used by the pytest interop
//! tests and the benchmarks).
//!
//! - `bagtool write --spec SPEC.json --out DIR`: write a bag from a JSON description (topics with
//!   types, schemas and QoS; messages with times and hex CDR).
//! - `bagtool stream --out DIR --rate HZ --duration S [--flush-interval S] [--payload BYTES]`:
//!   write `std_msgs/msg/String` messages `seq=<n>` at a fixed rate with log_time = now (the
//!   kill -9 test); prints `started <unix ns>` once the bag is open.
//! - `bagtool read BAG [--topic T]...`: one JSON line per message (`data` hex), `{"error": ...}`
//!   lines for damage; exit status 2 if there was any.
//! - `bagtool info BAG [--json]`, `bagtool recover BAG`.
//! - `bagtool bench-write --out DIR --count N --size BYTES [--compression zstd|none]`: write N
//!   messages of a payload and print a JSON line with the throughput.
//! - `bagtool bench-read BAG`: read all messages and print a JSON line with the throughput.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use morphwing_bag::definitions::DefinitionSource;
use morphwing_bag::qos::{QosProfile, parse_offered_qos_value};
use morphwing_bag::reader::ReadOptions;
use morphwing_bag::{
    BagInfo, BagReader, BagWriter, Compression, MessageFilter, Schema, TopicInfo, WriterOptions,
};
use serde::Deserialize;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[derive(Parser)]
#[command(
    name = "bagtool",
    about = "write, read, inspect and recover rosbag2 MCAP bags"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Write a bag from a JSON description.
    Write {
        #[arg(long)]
        spec: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Write String messages at a fixed rate until the duration ends (or the process is killed).
    Stream {
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        rate: f64,
        #[arg(long)]
        duration: f64,
        #[arg(long, default_value_t = 1.0)]
        flush_interval: f64,
        #[arg(long, default_value_t = 0)]
        payload: usize,
        #[arg(long)]
        compression: Option<String>,
        #[arg(long)]
        chunk_size: Option<u64>,
        #[arg(long)]
        max_bag_size: Option<u64>,
    },
    /// Print every message as a JSON line.
    Read {
        bag: PathBuf,
        #[arg(long = "topic")]
        topics: Vec<String>,
    },
    /// ros2 bag info.
    Info {
        bag: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Rebuild indexes and metadata.yaml.
    Recover { bag: PathBuf },
    /// Writer throughput.
    BenchWrite {
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        count: u64,
        #[arg(long)]
        size: usize,
        #[arg(long, default_value = "none")]
        compression: String,
        #[arg(long, default_value_t = false)]
        no_sync: bool,
    },
    /// Reader throughput.
    BenchRead { bag: PathBuf },
    /// Print the schema of each type as assembled from AMENT_PREFIX_PATH (as rosbag2 does) and
    /// as morphwing_msgs compiles it in, as JSON.
    Schema { types: Vec<String> },
}

#[derive(Deserialize)]
struct Spec {
    #[serde(default)]
    options: SpecOptions,
    topics: Vec<SpecTopic>,
    messages: Vec<SpecMessage>,
    #[serde(default)]
    splits_after: Vec<usize>,
}

#[derive(Deserialize, Default)]
struct SpecOptions {
    compression: Option<String>,
    chunk_size: Option<u64>,
    max_bag_size: Option<u64>,
    max_bag_duration: Option<f64>,
    name: Option<String>,
    #[serde(default)]
    custom_data: std::collections::BTreeMap<String, String>,
}

#[derive(Deserialize)]
struct SpecTopic {
    name: String,
    #[serde(rename = "type")]
    type_name: String,
    /// "ament" (look it up under AMENT_PREFIX_PATH), "none" (empty schema), or the text.
    #[serde(default = "ament")]
    schema: String,
    #[serde(default)]
    offered_qos_profiles: serde_yaml::Value,
    #[serde(default)]
    type_description_hash: Option<String>,
}

fn ament() -> String {
    "ament".into()
}

#[derive(Deserialize)]
struct SpecMessage {
    topic: String,
    log_time: u64,
    publish_time: u64,
    data_hex: String,
}

fn compression(s: Option<&str>) -> Result<Compression> {
    Ok(match s.unwrap_or("none") {
        "none" | "" => Compression::None,
        "zstd" => Compression::Zstd {
            level: morphwing_bag::writer::ZSTD_DEFAULT_LEVEL,
        },
        "zstd_fast" => Compression::Zstd {
            level: morphwing_bag::writer::ZSTD_FAST_LEVEL,
        },
        "lz4" => Compression::Lz4,
        o => bail!("unknown compression {o:?} (none, zstd, zstd_fast, lz4)"),
    })
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Result<Vec<u8>> {
    if !s.len().is_multiple_of(2) {
        bail!("odd hex length");
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).context("bad hex"))
        .collect()
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn progress() -> (ProgressBar, ReadOptions) {
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template("{msg} {bar:40} {bytes}/{total_bytes} ({bytes_per_sec})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message("scanning");
    let p2 = pb.clone();
    let opts = ReadOptions {
        progress: Some(Arc::new(move |d, t| {
            p2.set_length(t);
            p2.set_position(d);
        })),
    };
    (pb, opts)
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Write { spec, out } => {
            let spec: Spec = serde_json::from_str(
                &std::fs::read_to_string(&spec)
                    .with_context(|| format!("reading {}", spec.display()))?,
            )
            .with_context(|| format!("parsing {}", spec.display()))?;
            let opts = WriterOptions {
                name: spec.options.name.clone(),
                compression: compression(spec.options.compression.as_deref())?,
                chunk_size: spec
                    .options
                    .chunk_size
                    .unwrap_or(morphwing_bag::writer::DEFAULT_CHUNK_SIZE),
                max_bag_size: spec.options.max_bag_size,
                max_bag_duration: spec.options.max_bag_duration.map(Duration::from_secs_f64),
                custom_data: spec.options.custom_data.clone(),
                ..WriterOptions::default()
            };
            let mut defs = DefinitionSource::from_env().with_known(morphwing_msgs::definition_for);
            let mut w = BagWriter::create(&out, opts)?;
            for t in &spec.topics {
                let schema = match t.schema.as_str() {
                    "ament" => Some(defs.schema_for(&t.type_name)),
                    "none" => None,
                    text => Some(Schema::ros2msg(text)),
                };
                let qos: Vec<QosProfile> = parse_offered_qos_value(&t.offered_qos_profiles)?;
                let hash = t
                    .type_description_hash
                    .clone()
                    .or_else(|| defs.type_hash(&t.type_name))
                    .unwrap_or_default();
                w.add_topic(TopicInfo {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: qos,
                    type_description_hash: hash,
                    schema,
                })?;
            }
            for (i, m) in spec.messages.iter().enumerate() {
                w.write(&m.topic, m.log_time, m.publish_time, &unhex(&m.data_hex)?)?;
                if spec.splits_after.contains(&i) {
                    w.split()?;
                }
            }
            let s = w.close()?;
            println!("{}", serde_json::to_string(&s)?);
        }
        Cmd::Stream {
            out,
            rate,
            duration,
            flush_interval,
            payload,
            compression: c,
            chunk_size,
            max_bag_size,
        } => {
            let opts = WriterOptions {
                flush_interval: Duration::from_secs_f64(flush_interval),
                compression: compression(c.as_deref())?,
                chunk_size: chunk_size.unwrap_or(morphwing_bag::writer::DEFAULT_CHUNK_SIZE),
                max_bag_size,
                ..WriterOptions::default()
            };
            let mut w = BagWriter::create(&out, opts)?;
            let mut defs = DefinitionSource::from_env();
            let schema = defs
                .find("std_msgs/msg/String")
                .unwrap_or_else(|| Schema::ros2msg("string data\n"));
            w.add_topic(TopicInfo::new("/seq", "std_msgs/msg/String", Some(schema)))?;
            println!("started {}", now_ns());
            std::io::stdout().flush()?;
            let period = Duration::from_secs_f64(1.0 / rate);
            let t0 = Instant::now();
            let mut n: u64 = 0;
            let pad = "x".repeat(payload);
            while t0.elapsed().as_secs_f64() < duration {
                let due = t0 + period.mul_f64(n as f64);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
                let s = format!("seq={n}{pad}");
                let mut cdr = vec![0u8, 1, 0, 0];
                cdr.extend_from_slice(&((s.len() + 1) as u32).to_le_bytes());
                cdr.extend_from_slice(s.as_bytes());
                cdr.push(0);
                let t = now_ns();
                w.write("/seq", t, t, &cdr)?;
                n += 1;
            }
            let s = w.close()?;
            eprintln!(
                "wrote {n} messages, {} bytes, {} chunks, {} fdatasync totalling {:.1} ms (mean {:.2} ms)",
                s.bytes,
                s.io.chunks,
                s.io.syncs,
                s.io.sync_seconds * 1e3,
                if s.io.syncs > 0 {
                    s.io.sync_seconds * 1e3 / s.io.syncs as f64
                } else {
                    0.0
                }
            );
        }
        Cmd::Read { bag, topics } => {
            let r = BagReader::open(&bag)?;
            let filter = if topics.is_empty() {
                MessageFilter::all()
            } else {
                MessageFilter::topics(topics)
            };
            let out = std::io::stdout();
            let mut out = std::io::BufWriter::new(out.lock());
            let mut errors = 0;
            for m in r.messages(&filter) {
                match m {
                    Ok(m) => writeln!(
                        out,
                        "{}",
                        serde_json::json!({"topic": &*m.topic, "log_time": m.log_time, "publish_time": m.publish_time, "data": hex(&m.data)})
                    )?,
                    Err(e) => {
                        errors += 1;
                        writeln!(
                            out,
                            "{}",
                            serde_json::json!({"error": e.to_string(), "offset": e.offset()})
                        )?
                    }
                }
            }
            out.flush()?;
            drop(out);
            if errors > 0 {
                std::process::exit(2);
            }
        }
        Cmd::Info { bag, json } => {
            let (pb, opts) = progress();
            let r = BagReader::open_with(&bag, &opts)?;
            pb.finish_and_clear();
            let i = BagInfo::from_reader(&r);
            if json {
                println!("{}", i.to_json());
            } else {
                print!("{}", i.to_text());
            }
        }
        Cmd::Recover { bag } => {
            let (pb, opts) = progress();
            let rep = morphwing_bag::recover::recover_with(&bag, &opts)?;
            pb.finish_and_clear();
            println!("{}", serde_json::to_string_pretty(&rep)?);
        }
        Cmd::BenchWrite {
            out,
            count,
            size,
            compression: c,
            no_sync,
        } => {
            let opts = WriterOptions {
                compression: compression(Some(&c))?,
                sync: !no_sync,
                ..WriterOptions::default()
            };
            let mut w = BagWriter::create(&out, opts)?;
            w.add_topic(TopicInfo::new(
                "/bench",
                "std_msgs/msg/ByteMultiArray",
                Some(Schema::ros2msg("byte[] data\n")),
            ))?;
            let data: Vec<u8> = (0..size).map(|i| (i * 31 % 251) as u8).collect();
            let t0 = Instant::now();
            let base = now_ns();
            for i in 0..count {
                w.write("/bench", base + i * 1000, base + i * 1000, &data)?;
            }
            let s = w.close()?;
            let dt = t0.elapsed().as_secs_f64();
            println!(
                "{}",
                serde_json::json!({"messages": count, "seconds": dt, "msgs_per_s": count as f64 / dt,
                    "mb_per_s": (count as f64 * size as f64) / dt / 1e6, "file_bytes": s.bytes,
                    "chunks": s.io.chunks, "syncs": s.io.syncs, "sync_seconds": s.io.sync_seconds})
            );
        }
        Cmd::Schema { types } => {
            let mut defs = DefinitionSource::from_env();
            let mut out = serde_json::Map::new();
            for t in types {
                let ours = defs.find(&t).map(|s| s.text);
                let compiled = morphwing_msgs::definition_for(&t);
                out.insert(
                    t,
                    serde_json::json!({"ament": ours, "morphwing_msgs": compiled}),
                );
            }
            println!("{}", serde_json::Value::Object(out));
        }
        Cmd::BenchRead { bag } => {
            let t0 = Instant::now();
            let r = BagReader::open(&bag)?;
            let mut n = 0u64;
            let mut bytes = 0u64;
            for m in r.messages(&MessageFilter::all()) {
                let m = m?;
                n += 1;
                bytes += m.data.len() as u64;
            }
            let dt = t0.elapsed().as_secs_f64();
            let rss = std::fs::read_to_string("/proc/self/status")
                .ok()
                .and_then(|s| {
                    s.lines()
                        .find(|l| l.starts_with("VmHWM:"))
                        .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
                })
                .unwrap_or(0);
            println!(
                "{}",
                serde_json::json!({"messages": n, "seconds": dt, "msgs_per_s": n as f64 / dt, "mb_per_s": bytes as f64 / dt / 1e6, "peak_rss_kib": rss})
            );
        }
    }
    Ok(())
}
