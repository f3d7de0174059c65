//! Real-time headroom of the wing_deploy_sim node (issue 3 benchmark): how many simulated
//! seconds the node produces per wall second, when it (a) computes the deployment and (b)
//! samples it and publishes the three messages for every state at the node's 1 kHz sampling,
//! as fast as it can, on DDS (no subscriber needed: serialization and the writer run anyway).
//! Run by tests/bench/wing/node_headroom.sh; not a test.

use std::time::Instant;

use morphwing_msgs::msg::{LockStatus, WingDeploymentState, WingSpan};
use morphwing_ros::{NodeSpec, RosArgs, RosNode, qos};
use morphwing_wing::{Model, SimOptions, WingParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rt = tokio::runtime::Runtime::new()?;
    rt.block_on(async {
        let params = WingParams::default();
        let states = 20_000usize;
        let dt = 1e-3; // the node's default sampling while deploying (1 kHz)
        println!(
            "{:<12}{:>14}{:>16}{:>18}{:>18}",
            "model", "compute ms", "sim s/wall s", "publish states/s", "sim s/wall s"
        );
        let mut node = RosNode::new(NodeSpec::new("headroom", "/"), &RosArgs::default())?;
        node.start()?;
        let sp =
            node.publisher::<WingDeploymentState>("deployment_state", &qos::default_profile())?;
        let pp = node.publisher::<WingSpan>("span", &qos::default_profile())?;
        let lp = node.publisher::<LockStatus>("lock_status", &qos::latched())?;
        for model in [Model::PaperChain, Model::Nonlinear, Model::Coupled] {
            let t0 = Instant::now();
            let n = 20;
            let mut dep = None;
            for _ in 0..n {
                dep = Some(morphwing_wing::simulate(
                    &params,
                    model,
                    5,
                    SimOptions { lock: true },
                )?);
            }
            let compute = t0.elapsed().as_secs_f64() / n as f64;
            let dep = dep.ok_or("no run")?;
            let dur = dep.fully_deployed_time_s.unwrap_or(dep.end_time_s());
            let mut snap = dep.sample(0.0);
            let t1 = Instant::now();
            for i in 0..states {
                let t = (i as f64 * dt) % dur;
                let header = morphwing_msgs::std_msgs::msg::Header::new(i as i64, "wing_root");
                let out = morphwing_wing_deploy_sim::messages_at(&dep, &mut snap, Some(t), header);
                let _ = sp.publish(out.state);
                let _ = pp.publish(out.span);
                let _ = lp.publish(out.lock);
            }
            let per_s = states as f64 / t1.elapsed().as_secs_f64();
            println!(
                "{:<12}{:>14.3}{:>16.0}{:>18.0}{:>18.1}",
                model.as_str(),
                compute * 1e3,
                dur / compute,
                per_s,
                per_s * dt
            );
        }
        Ok::<_, Box<dyn std::error::Error>>(())
    })
}
