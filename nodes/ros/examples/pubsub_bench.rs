//! Publish-to-receive benchmark of morphwing_ros (ros2-client) with WingDeploymentState messages
//! of 5 units, between two processes. Run by tests/bench/ros/run.sh next to the same benchmark
//! in rclpy; not a test.
//!
//! ```text
//! pubsub_bench sub TOPIC                  # prints one JSON summary when it sees the end marker
//! pubsub_bench pub TOPIC RATE_HZ COUNT    # RATE_HZ 0 = flat out
//! ```

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use futures::StreamExt;
use morphwing_msgs::builtin_interfaces::msg::Time;
use morphwing_msgs::msg::{UnitState, WingDeploymentState};
use morphwing_ros::clock::system_now_ns;
use morphwing_ros::qos::QosProfile;
use morphwing_ros::{NodeSpec, RosArgs, RosNode};
use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};

fn bench_qos() -> QosProfile {
    // Reliable, keep last 1000: nothing overwritten in the reader at these rates, so losses
    // would show.
    QosProfile {
        reliability: Reliability::Reliable {
            when_full: WhenFull::Wait(Duration::from_millis(100)),
        },
        durability: Durability::Volatile,
        history: History::KeepLast { depth: 1000 },
        deadline: None,
        lifespan: None,
        liveliness: Liveliness::Automatic,
        liveliness_lease: None,
    }
}

fn message(seq: u32) -> WingDeploymentState {
    WingDeploymentState {
        phase: WingDeploymentState::DEPLOYING,
        time_since_release: seq as f64 * 1e-3,
        morphing_segment_length: 0.6,
        semi_span: 1.0,
        span_ratio: 1.6,
        model: "coupled".into(),
        units: (1..=5)
            .map(|i| UnitState {
                index: i,
                theta: 0.5,
                theta_rate: -3.0,
                rib_spacing: 0.1,
                lock_state: UnitState::UNLOCKED,
                lock_time: f64::NAN,
                lock_kinetic_energy: f64::NAN,
            })
            .collect(),
        ..Default::default()
    }
}

#[tokio::main]
async fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).context("pub|sub")?.as_str();
    let topic = args.get(2).context("TOPIC")?.clone();
    let ros = RosArgs::default();
    match mode {
        "sub" => {
            let mut node = RosNode::new(NodeSpec::new("bench_sub", "/"), &ros)?;
            node.start()?;
            let sub = node.subscription::<WingDeploymentState>(&topic, &bench_qos())?;
            println!("READY");
            let mut lat = Vec::with_capacity(100_000);
            let mut first: Option<Instant> = None;
            let mut last = Instant::now();
            let mut expected = 0u64;
            let mut s = Box::pin(sub.async_stream());
            while let Some(m) = s.next().await {
                let (m, _) = m.map_err(|e| anyhow::anyhow!("{e:?}"))?;
                let now = system_now_ns();
                if m.model == "END" {
                    expected = m.header.stamp.nanosec as u64;
                    break;
                }
                first.get_or_insert_with(Instant::now);
                last = Instant::now();
                lat.push((now - m.header.stamp.to_nanos()) as f64 * 1e-3);
            }
            lat.sort_by(|a, b| a.total_cmp(b));
            let q = |p: f64| {
                lat.get(((lat.len() as f64 - 1.0) * p).round() as usize)
                    .copied()
                    .unwrap_or(f64::NAN)
            };
            let secs = first.map(|f| (last - f).as_secs_f64()).unwrap_or(0.0);
            println!(
                "{}",
                serde_json::json!({
                    "received": lat.len(), "sent": expected,
                    "p50_us": q(0.5), "p99_us": q(0.99), "max_us": q(1.0),
                    "rate_hz": if secs > 0.0 { (lat.len().saturating_sub(1)) as f64 / secs } else { 0.0 },
                })
            );
        }
        "pub" => {
            let rate: f64 = args.get(3).context("RATE_HZ")?.parse()?;
            let count: u32 = args.get(4).context("COUNT")?.parse()?;
            let mut node = RosNode::new(NodeSpec::new("bench_pub", "/"), &ros)?;
            node.start()?;
            let p = node.publisher::<WingDeploymentState>(&topic, &bench_qos())?;
            tokio::time::timeout(
                Duration::from_secs(30),
                p.wait_for_subscription(node.node()),
            )
            .await
            .context("no subscriber")?;
            tokio::time::sleep(Duration::from_millis(500)).await;
            let mut m = message(0);
            let start = Instant::now();
            for i in 0..count {
                if rate > 0.0 {
                    let due = start + Duration::from_secs_f64(i as f64 / rate);
                    let now = Instant::now();
                    if due > now {
                        // sleep most of the way, spin the rest for a steady 1 kHz
                        if due - now > Duration::from_micros(1500) {
                            tokio::time::sleep(due - now - Duration::from_micros(1000)).await;
                        }
                        while Instant::now() < due {
                            std::hint::spin_loop();
                        }
                    }
                }
                m.time_since_release = i as f64 * 1e-3;
                m.header.stamp = Time::from_nanos(system_now_ns());
                p.async_publish(m.clone())
                    .await
                    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            }
            let elapsed = start.elapsed().as_secs_f64();
            let mut end = message(0);
            end.model = "END".into();
            end.header.stamp = Time {
                sec: 0,
                nanosec: count,
            };
            tokio::time::sleep(Duration::from_millis(300)).await;
            p.async_publish(end)
                .await
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            println!(
                "{}",
                serde_json::json!({"sent": count, "send_rate_hz": count as f64 / elapsed})
            );
            tokio::time::sleep(Duration::from_secs(2)).await;
        }
        _ => bail!("pub|sub"),
    }
    Ok(())
}
