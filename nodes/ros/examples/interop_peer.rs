//! The Rust side of the interop tests with a real ROS 2 Jazzy (tests/interop): serializes,
//! publishes and receives every morphwing_msgs type through morphwing_ros, and runs a small node
//! whose behaviour follows its parameters.
//!
//! ```text
//! interop_peer cdr TYPE < values.yaml            # one hex line per value (our CDR)
//! interop_peer decode TYPE < HEX                 # YAML of the decoded value, then the re-encoded hex
//! interop_peer publish BATCH.yaml                # [{type, topic, values}], waits for subscribers
//! interop_peer echo BATCH.yaml                   # [{type, topic, count}], prints JSON lines
//! interop_peer node [--ros-args ...]             # a node 'peer' publishing std_msgs/String on 'chatter'
//! ```

use std::io::{BufRead, Read, Write};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use futures::StreamExt;
use morphwing_msgs::RosMessage;
use morphwing_ros::{NodeSpec, ParamDecl, ParamValue, RosNode, qos, split_ros_args};
use serde::{Deserialize, Serialize};

macro_rules! for_types {
    ($m:ident, $($args:tt)*) => {
        $m!($($args)*;
            morphwing_msgs::msg::UnitState,
            morphwing_msgs::msg::WingDeploymentState,
            morphwing_msgs::msg::WingSpan,
            morphwing_msgs::msg::LockStatus,
            morphwing_msgs::msg::VehicleState,
            morphwing_msgs::msg::Airdata,
            morphwing_msgs::msg::LinkPeer,
            morphwing_msgs::msg::LinkStatus,
            morphwing_msgs::msg::MavlinkFrame,
            morphwing_msgs::msg::StatusText,
            morphwing_msgs::msg::LoadFactor,
            morphwing_msgs::msg::OverloadEvent,
            morphwing_msgs::std_msgs::msg::String,
            morphwing_msgs::std_msgs::msg::Empty,
            morphwing_msgs::sensor_msgs::msg::Imu,
            morphwing_msgs::sensor_msgs::msg::NavSatFix,
            morphwing_msgs::sensor_msgs::msg::BatteryState,
            morphwing_msgs::diagnostic_msgs::msg::DiagnosticArray,
            morphwing_msgs::rosgraph_msgs::msg::Clock
        )
    };
}

#[derive(Deserialize)]
struct PubEntry {
    #[serde(rename = "type")]
    type_name: String,
    topic: String,
    values: Vec<serde_yaml::Value>,
    #[serde(default)]
    qos: Option<String>,
}

#[derive(Deserialize)]
struct EchoEntry {
    #[serde(rename = "type")]
    type_name: String,
    topic: String,
    count: usize,
    #[serde(default)]
    qos: Option<String>,
}

#[derive(Serialize)]
struct Received<'a> {
    topic: &'a str,
    yaml: String,
    cdr: String,
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Result<Vec<u8>> {
    let s = s.trim();
    if !s.len().is_multiple_of(2) {
        bail!("odd hex length");
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).context("bad hex"))
        .collect()
}

fn cdr_of<M: RosMessage>(v: &serde_yaml::Value) -> Result<String> {
    let m: M = serde_yaml::from_value(v.clone())
        .with_context(|| format!("value does not fit {}", M::TYPE_NAME))?;
    Ok(hex(&m.to_cdr()?))
}

fn decode_of<M: RosMessage>(h: &str) -> Result<(String, String)> {
    let m = M::from_cdr(&unhex(h)?)?;
    Ok((serde_yaml::to_string(&m)?, hex(&m.to_cdr()?)))
}

macro_rules! dispatch_cdr {
    ($tn:expr, $v:expr; $($t:ty),*) => {
        match $tn {
            $( n if n == <$t as RosMessage>::TYPE_NAME => cdr_of::<$t>($v), )*
            other => bail!("unknown type {other}"),
        }
    };
}

macro_rules! dispatch_decode {
    ($tn:expr, $h:expr; $($t:ty),*) => {
        match $tn {
            $( n if n == <$t as RosMessage>::TYPE_NAME => decode_of::<$t>($h), )*
            other => bail!("unknown type {other}"),
        }
    };
}

fn qos_named(n: &Option<String>) -> Result<qos::QosProfile> {
    let name = n.as_deref().unwrap_or("default");
    qos::by_name(name).with_context(|| format!("unknown QoS profile {name}"))
}

async fn publish_all<M: RosMessage + ros2_client::Message + 'static>(
    node: &mut RosNode,
    e: &PubEntry,
) -> Result<(Vec<M>, ros2_client::Publisher<M>)> {
    let p = node.publisher::<M>(&e.topic, &qos_named(&e.qos)?)?;
    let vals = e
        .values
        .iter()
        .map(|v| serde_yaml::from_value::<M>(v.clone()).with_context(|| e.topic.to_string()))
        .collect::<Result<Vec<_>>>()?;
    Ok((vals, p))
}

macro_rules! dispatch_publish {
    ($node:expr, $e:expr, $keep:expr; $($t:ty),*) => {
        match $e.type_name.as_str() {
            $( n if n == <$t as RosMessage>::TYPE_NAME => {
                let (vals, p) = publish_all::<$t>($node, &$e).await?;
                let topic = $e.topic.clone();
                tokio::time::timeout(Duration::from_secs(30), p.wait_for_subscription($node.node()))
                    .await
                    .map_err(|_| anyhow::anyhow!("{topic}: no subscriber within 30 s"))?;
                for v in vals {
                    p.async_publish(v).await.map_err(|e| anyhow::anyhow!("{topic}: {e:?}"))?;
                }
                eprintln!("published {topic}");
                $keep.push(Box::new(p) as Box<dyn std::any::Any>);
            } )*
            other => bail!("unknown type {other}"),
        }
    };
}

macro_rules! dispatch_echo {
    ($node:expr, $e:expr, $tx:expr, $tasks:expr; $($t:ty),*) => {
        match $e.type_name.as_str() {
            $( n if n == <$t as RosMessage>::TYPE_NAME => {
                let sub = $node.subscription::<$t>(&$e.topic, &qos_named(&$e.qos)?)?;
                let topic = $e.topic.clone();
                let count = $e.count;
                let tx = $tx.clone();
                $tasks.push(tokio::spawn(async move {
                    let mut s = Box::pin(sub.async_stream());
                    let mut n = 0;
                    while n < count {
                        match s.next().await {
                            Some(Ok((m, _))) => {
                                let line = serde_json::to_string(&Received {
                                    topic: &topic,
                                    yaml: serde_yaml::to_string(&m)?,
                                    cdr: hex(&m.to_cdr()?),
                                })?;
                                let _ = tx.send(line);
                                n += 1;
                            }
                            Some(Err(e)) => eprintln!("{topic}: {e:?}"),
                            None => break,
                        }
                    }
                    Ok::<_, anyhow::Error>(())
                }));
            } )*
            other => bail!("unknown type {other}"),
        }
    };
}

#[tokio::main]
async fn main() -> Result<()> {
    let (args, ros) = split_ros_args(std::env::args())?;
    morphwing_ros::logging::init(Some(&ros), "warn");
    let cmd = args.get(1).map(String::as_str).unwrap_or("");
    match cmd {
        "cdr" => {
            let tn = args.get(2).context("cdr TYPE")?;
            let mut s = String::new();
            std::io::stdin().read_to_string(&mut s)?;
            let vals: Vec<serde_yaml::Value> = serde_yaml::from_str(&s)?;
            let mut out = std::io::stdout().lock();
            for v in &vals {
                let h = for_types!(dispatch_cdr, tn.as_str(), v)?;
                writeln!(out, "{h}")?;
            }
        }
        "decode" => {
            let tn = args.get(2).context("decode TYPE < HEX")?;
            let mut h = String::new();
            std::io::stdin().read_to_string(&mut h)?;
            let (y, h2) = for_types!(dispatch_decode, tn.as_str(), h.trim())?;
            println!("{}", serde_json::json!({"yaml": y, "cdr": h2}));
        }
        "publish" => {
            let path = args.get(2).context("publish BATCH.yaml")?;
            let entries: Vec<PubEntry> = serde_yaml::from_str(&std::fs::read_to_string(path)?)?;
            let mut node = RosNode::new(NodeSpec::new("interop_pub", "/"), &ros)?;
            node.start()?;
            let mut keep: Vec<Box<dyn std::any::Any>> = Vec::new();
            for e in &entries {
                for_types!(dispatch_publish, &mut node, e, keep);
            }
            println!("ALL_PUBLISHED");
            std::io::stdout().flush()?;
            // Stay until the peer closes stdin (so retransmissions can complete).
            let mut line = String::new();
            let _ = std::io::stdin().lock().read_line(&mut line);
            drop(keep);
        }
        "echo" => {
            let path = args.get(2).context("echo BATCH.yaml")?;
            let entries: Vec<EchoEntry> = serde_yaml::from_str(&std::fs::read_to_string(path)?)?;
            let mut node = RosNode::new(NodeSpec::new("interop_echo", "/"), &ros)?;
            node.start()?;
            let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<String>();
            let mut tasks = Vec::new();
            for e in &entries {
                for_types!(dispatch_echo, node, e, tx, tasks);
            }
            drop(tx);
            println!("READY");
            std::io::stdout().flush()?;
            let printer = tokio::spawn(async move {
                while let Some(l) = rx.recv().await {
                    println!("{l}");
                    let _ = std::io::stdout().flush();
                }
            });
            for t in tasks {
                t.await??;
            }
            printer.await?;
            println!("DONE");
        }
        "node" => run_node(&ros).await?,
        _ => bail!("usage: interop_peer cdr|decode|publish|echo|node ..."),
    }
    Ok(())
}

/// A node `peer` (in `/`) publishing std_msgs/String "<label> <count> t=<clock ns>" on `chatter`
/// at `rate_hz`:
/// its behaviour follows its parameters, set at start (-p, --params-file) or at run time.
async fn run_node(ros: &morphwing_ros::RosArgs) -> Result<()> {
    let spec = NodeSpec::new("peer", "/")
        .param(ParamDecl::positive("rate_hz", 5.0, "publish rate [Hz]"))
        .param(ParamDecl::new(
            "label",
            ParamValue::String("hello".into()),
            "text prefix",
        ));
    let mut node = RosNode::new(spec, ros)?;
    node.start()?;
    let p = node
        .publisher::<morphwing_msgs::std_msgs::msg::String>("chatter", &qos::default_profile())?;
    let mut changes = node.take_param_changes().context("param changes")?;
    let shutdown = morphwing_ros::shutdown::Shutdown::on_signals()?;
    let mut n = 0u64;
    let mut next = Instant::now();
    println!(
        "NODE {} ns {} domain {}",
        node.fully_qualified_name(),
        node.namespace(),
        node.domain_id()
    );
    std::io::stdout().flush()?;
    while !shutdown.is_triggered() {
        let rate = node.param_f64("rate_hz")?;
        let label = node.param_string("label")?;
        let data = format!("{label} {n} t={}", node.clock().now_ns());
        let _ = p.publish(morphwing_msgs::std_msgs::msg::String { data });
        n += 1;
        next += Duration::from_secs_f64(1.0 / rate);
        tokio::select! {
            _ = tokio::time::sleep_until(next.into()) => {}
            Some(c) = changes.recv() => {
                println!("CHANGED {} {}", c.name, c.value);
                std::io::stdout().flush()?;
                next = Instant::now();
            }
            _ = shutdown.wait() => break,
        }
    }
    Ok(())
}
