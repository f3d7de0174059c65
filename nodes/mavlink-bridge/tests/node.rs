//! The node in-process on a domain of its own: a UDP vehicle (frames built with
//! morphwing_mavlink's encoder, answering the deploy command) and a ROS 2 peer node (morphwing_ros)
//! subscribing to the bridge's topics and calling its service. The ROS-level tests with real
//! rclpy and pymavlink peers are in tests/bridge (pytest).

use std::time::Duration;

use anyhow::{Context, Result, bail};
use futures::StreamExt;
use morphwing_mavlink::ardupilotmega as apm;
use morphwing_mavlink::{FrameEncoder, MavMessage, RawFrame};
use morphwing_mavlink_bridge::{BridgeArgs, RunOptions, run_with};
use morphwing_msgs::msg::VehicleState;
use morphwing_msgs::sensor_msgs::msg::Imu;
use morphwing_msgs::std_msgs::msg::Empty;
use morphwing_msgs::std_srvs::srv::{Trigger, Trigger_Request};
use morphwing_ros::shutdown::Shutdown;
use morphwing_ros::{NodeSpec, RosArgs, RosNode, qos, testing::claim_domain};
use tokio::net::UdpSocket;
use tokio::time::timeout;

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 10, // ArduPlane AUTO
        mavtype: apm::MavType::MAV_TYPE_FIXED_WING,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn attitude(t_ms: u32) -> MavMessage {
    // Level, nose north, rolling at 0.1 rad/s.
    MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
        time_boot_ms: t_ms,
        roll: 0.0,
        pitch: 0.0,
        yaw: 0.0,
        rollspeed: 0.1,
        pitchspeed: 0.2,
        yawspeed: 0.3,
    })
}

/// The vehicle: waits for the bridge's first frame (udpout speaks first), then streams
/// HEARTBEAT + ATTITUDE at 20 Hz and answers MAV_CMD_DO_GRIPPER with ACCEPTED and the release
/// announcement. Returns the COMMAND_LONGs it got.
async fn vehicle(sock: UdpSocket, run_for: Duration) -> Result<Vec<apm::COMMAND_LONG_DATA>> {
    let mut enc = FrameEncoder::new(1, 1);
    let mut buf = vec![0u8; 2048];
    let (_, bridge) = timeout(Duration::from_secs(30), sock.recv_from(&mut buf))
        .await
        .context("no frame from the bridge within 30 s")??;
    let mut commands = Vec::new();
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    let end = tokio::time::Instant::now() + run_for;
    let mut t_ms = 0u32;
    while tokio::time::Instant::now() < end {
        tokio::select! {
            _ = tick.tick() => {
                t_ms += 50;
                for m in [heartbeat(), attitude(t_ms)] {
                    sock.send_to(enc.encode(&m).bytes(), bridge).await?;
                }
            }
            r = sock.recv_from(&mut buf) => {
                let (n, _) = r?;
                let Ok(f) = RawFrame::from_bytes(&buf[..n]) else { continue };
                if let Ok(MavMessage::COMMAND_LONG(c)) = f.decode()
                    && c.command == apm::MavCmd::MAV_CMD_DO_GRIPPER
                {
                    let ack = MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
                        command: c.command,
                        result: apm::MavResult::MAV_RESULT_ACCEPTED,
                        target_system: f.sysid(),
                        target_component: f.compid(),
                        ..Default::default()
                    });
                    sock.send_to(enc.encode(&ack).bytes(), bridge).await?;
                    let mut name = [0u8; 10];
                    name[..8].copy_from_slice(b"WING_REL");
                    let rel = MavMessage::NAMED_VALUE_INT(apm::NAMED_VALUE_INT_DATA {
                        time_boot_ms: t_ms,
                        value: 1,
                        name: name.into(),
                    });
                    sock.send_to(enc.encode(&rel).bytes(), bridge).await?;
                    commands.push(c);
                }
            }
        }
    }
    Ok(commands)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn telemetry_state_imu_and_the_deploy_service_through_the_node() -> Result<()> {
    let domain = claim_domain();
    let sock = UdpSocket::bind("127.0.0.1:0").await?;
    let port = sock.local_addr()?.port();
    let stop = Shutdown::new();
    let args = BridgeArgs {
        url: Some(format!("udpout:127.0.0.1:{port}")),
        no_stream_requests: true,
        ..Default::default()
    };
    let node_task = tokio::spawn(run_with(
        args,
        RosArgs::default(),
        RunOptions {
            domain: Some(domain),
            shutdown: Some(stop.clone()),
        },
    ));
    let veh = tokio::spawn(vehicle(sock, Duration::from_secs(40)));

    let mut peer = RosNode::with_domain(NodeSpec::new("peer", "/"), &RosArgs::default(), domain)?;
    peer.start()?;
    let state_sub = peer.subscription::<VehicleState>("/uav/state", &qos::latched())?;
    let imu_sub = peer.subscription::<Imu>("/uav/imu/data", &qos::default_profile())?;
    let rel_sub = peer.subscription::<Empty>("/wing/release", &qos::default_profile())?;
    let client = peer.client::<Trigger>("/uav/cmd/deploy_wing")?;

    // The latched state reaches connected, ArduPlane AUTO.
    let mut states = Box::pin(state_sub.async_stream());
    let st = timeout(Duration::from_secs(30), async {
        while let Some(Ok((s, _))) = states.next().await {
            if s.connected {
                return Some(s);
            }
        }
        None
    })
    .await
    .context("no connected state within 30 s")?
    .context("state stream ended")?;
    assert_eq!((st.sysid, st.compid, st.mode.as_str()), (1, 1, "AUTO"));

    // Level, nose north = ENU yaw +90 deg: q = +-(0, 0, sin 45, cos 45); rates FRD -> FLU.
    let mut imus = Box::pin(imu_sub.async_stream());
    let (imu, _) = timeout(Duration::from_secs(20), imus.next())
        .await
        .context("no imu/data within 20 s")?
        .context("imu stream ended")??;
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let q = imu.orientation;
    let d = (q.x.abs() + q.y.abs() + (q.z.abs() - h).abs() + (q.w.abs() - h).abs()).max(0.0);
    assert!(d < 1e-12 && q.z * q.w > 0.0, "orientation {q:?}");
    let w = imu.angular_velocity;
    assert_eq!(
        (w.x, w.y, w.z),
        (0.1f32 as f64, -(0.2f32 as f64), -(0.3f32 as f64))
    );
    assert_eq!(imu.header.frame_id, "base_link");

    // The service: ACCEPTED -> success, then /wing/release.
    timeout(
        Duration::from_secs(30),
        client.wait_for_service(peer.node()),
    )
    .await
    .context("deploy_wing service not found within 30 s")?;
    let resp = timeout(
        Duration::from_secs(20),
        client.async_call_service(Trigger_Request::default()),
    )
    .await
    .context("no deploy answer within 20 s")?
    .map_err(|e| anyhow::anyhow!("deploy call: {e:?}"))?;
    assert!(resp.success, "{}", resp.message);
    assert!(resp.message.contains("ACCEPTED by 1/1"), "{}", resp.message);
    let mut rels = Box::pin(rel_sub.async_stream());
    timeout(Duration::from_secs(10), rels.next())
        .await
        .context("no /wing/release within 10 s")?;

    stop.trigger();
    match timeout(Duration::from_secs(10), node_task).await {
        Ok(Ok(Ok(()))) => {}
        Ok(Ok(Err(e))) => bail!("the node failed: {e}"),
        Ok(Err(e)) => bail!("the node task: {e}"),
        Err(_) => bail!("the node did not stop within 10 s"),
    }
    veh.abort();
    Ok(())
}
