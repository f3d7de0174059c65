//! A Rust (ros2-client) publisher of numbered sensor_msgs/Imu at a fixed rate, for the recorder
//! benchmark (tests/bench/recorder): faster than an rclpy publisher can go, so that the
//! recorder, not the publisher, is what runs out. Not a test.
//!
//! ```text
//! imu_flood TOPIC RATE_HZ SECONDS [--best-effort]    # RATE_HZ 0 = flat out
//! ```
//! Waits for a matched reader, prints `matched`, publishes `header.frame_id = "seq=<n>"`, then
//! prints `sent <count> <seconds>`.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use morphwing_msgs::sensor_msgs::msg::Imu;
use morphwing_msgs::std_msgs::msg::Header;
use morphwing_ros::{NodeSpec, RosArgs, RosNode};
use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};

#[tokio::main]
async fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        bail!("usage: imu_flood TOPIC RATE_HZ SECONDS [--best-effort]");
    }
    let topic = &args[1];
    let rate: f64 = args[2].parse().context("RATE_HZ")?;
    let secs: f64 = args[3].parse().context("SECONDS")?;
    let best_effort = args.iter().any(|a| a == "--best-effort");
    let mut node = RosNode::new(NodeSpec::new("imu_flood", "/"), &RosArgs::default())?;
    node.start()?;
    let qos = morphwing_ros::qos::QosProfile {
        reliability: if best_effort {
            Reliability::BestEffort
        } else {
            Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(100)),
            }
        },
        durability: Durability::Volatile,
        history: History::KeepLast { depth: 10_000 },
        deadline: None,
        lifespan: None,
        liveliness: Liveliness::Automatic,
        liveliness_lease: None,
    };
    let publisher = node.publisher::<Imu>(topic, &qos)?;
    tokio::time::timeout(
        Duration::from_secs(30),
        publisher.wait_for_subscription(node.node()),
    )
    .await
    .context("no subscriber within 30 s")?;
    // Discovery of the reader is mutual; give the reader side a moment to match us too.
    tokio::time::sleep(Duration::from_millis(500)).await;
    println!("matched");
    let count = if rate > 0.0 {
        (rate * secs).round() as u64
    } else {
        u64::MAX
    };
    let start = Instant::now();
    let mut sent = 0u64;
    let mut m = Imu::default();
    m.orientation.w = 1.0;
    m.linear_acceleration.z = 9.80665;
    while sent < count {
        if rate > 0.0 {
            let due = start + Duration::from_secs_f64(sent as f64 / rate);
            let now = Instant::now();
            if due > now {
                let d = due - now;
                if d > Duration::from_micros(500) {
                    tokio::time::sleep(d - Duration::from_micros(200)).await;
                }
                continue;
            }
        } else if start.elapsed().as_secs_f64() >= secs {
            break;
        }
        m.header = Header::new(
            morphwing_ros::clock::system_now_ns(),
            &format!("seq={sent}"),
        );
        if publisher.publish(m.clone()).is_err() {
            // Reliable and the window stayed full for 100 ms: retry the same number.
            continue;
        }
        sent += 1;
    }
    println!("sent {sent} {:.6}", start.elapsed().as_secs_f64());
    tokio::time::sleep(Duration::from_secs(1)).await;
    Ok(())
}
