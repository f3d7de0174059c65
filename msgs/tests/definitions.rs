//! The schema texts against the `.msg` files the ROS 2 Jazzy wheels install, and the Rust types
//! against the `.msg` files they are generated from.
//!
//! Needs the Jazzy venv (`MORPHWING_VENV`, set by `. tests/setup-env.sh`): without it these tests
//! fail and say so.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use morphwing_msgs::RosMessage;
use morphwing_msgs::idl;

fn venv_share() -> PathBuf {
    let venv = std::env::var("MORPHWING_VENV").unwrap_or_else(|_| {
        panic!(
            "MORPHWING_VENV is not set: these tests compare with the .msg files of the ROS 2 \
             Jazzy wheels; run `. tests/setup-env.sh` first (or tests/run-all.sh)"
        )
    });
    let share = Path::new(&venv).join("share");
    assert!(
        share.join("std_msgs/msg/Header.msg").is_file(),
        "{} has no std_msgs/msg/Header.msg: the Jazzy venv is incomplete",
        share.display()
    );
    share
}

fn repo_msgs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file under msgs/ros_std is byte-identical to the one the Jazzy wheels install.
#[test]
fn ros_std_copies_equal_the_jazzy_wheels() {
    let share = venv_share();
    let root = repo_msgs().join("ros_std");
    let mut n = 0;
    for pkg in std::fs::read_dir(&root).expect("msgs/ros_std") {
        let pkg = pkg.expect("dir entry").path();
        for kind in ["msg", "srv"] {
            let Ok(rd) = std::fs::read_dir(pkg.join(kind)) else {
                continue;
            };
            for f in rd {
                let f = f.expect("dir entry").path();
                let rel = f.strip_prefix(&root).expect("prefix");
                let theirs = share.join(rel);
                let ours = std::fs::read(&f).expect("read ours");
                let jazzy =
                    std::fs::read(&theirs).unwrap_or_else(|e| panic!("{}: {e}", theirs.display()));
                assert_eq!(
                    ours,
                    jazzy,
                    "{} differs from {}",
                    f.display(),
                    theirs.display()
                );
                n += 1;
            }
        }
    }
    assert!(n >= 20, "only {n} standard interface files compared");
}

/// Splits a rosbag2 ros2msg definition into (type name, text) sections.
fn sections(root: &str, def: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut current = (root.to_string(), String::new());
    let mut lines = def.split_inclusive('\n').peekable();
    while let Some(line) = lines.next() {
        if line == idl::DELIMITER {
            let name_line = lines.next().expect("MSG: line after the delimiter");
            let name = name_line
                .strip_prefix("MSG: ")
                .expect("MSG: prefix")
                .trim_end()
                .to_string();
            // rosbag2 appends "\n" before each delimiter.
            let mut text = std::mem::take(&mut current.1);
            assert!(
                text.ends_with('\n'),
                "no newline before the delimiter in {root}"
            );
            text.pop();
            out.push((current.0.clone(), text));
            current = (name, String::new());
        } else {
            current.1.push_str(line);
        }
    }
    out.push(current);
    out
}

fn share_text(share: &Path, name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    let (pkg, kind, ty) = match parts.as_slice() {
        [p, t] => (*p, "msg", *t),
        [p, k, t] => (*p, *k, *t),
        _ => panic!("bad type name {name}"),
    };
    if kind == "srv" {
        // Request/Response halves of a .srv
        let (srv, half) = ty.rsplit_once('_').expect("srv half");
        let text = std::fs::read_to_string(share.join(pkg).join("srv").join(format!("{srv}.srv")))
            .expect("srv file");
        let (req, resp) = idl::split_srv(&text).expect("---");
        return if half == "Request" {
            req.to_string()
        } else {
            resp.to_string()
        };
    }
    let p = share.join(pkg).join("msg").join(format!("{ty}.msg"));
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn check_definition<M: RosMessage>(share: &Path) {
    let secs = sections(M::TYPE_NAME, M::DEFINITION);
    // Each section is exactly the installed file.
    let mut names = BTreeSet::new();
    for (name, text) in &secs {
        assert_eq!(
            text,
            &share_text(share, name),
            "section {name} of the {} schema differs from the Jazzy .msg file",
            M::TYPE_NAME
        );
        assert!(
            names.insert(name.clone()),
            "{name} appears twice in {}",
            M::TYPE_NAME
        );
    }
    // The sections are exactly the transitive dependencies (independently collected here from
    // the parsed fields, not with rosbag2's line regex).
    let mut want = BTreeSet::new();
    let mut stack = vec![M::TYPE_NAME.to_string()];
    while let Some(t) = stack.pop() {
        let text = share_text(share, &t);
        let parts: Vec<&str> = t.split('/').collect();
        let pkg = parts[0];
        let spec = idl::parse_msg(pkg, parts[parts.len() - 1], &text).expect("parse");
        for f in spec.fields {
            if let idl::BaseType::Named { package, name } = f.base {
                let dep = format!("{package}/{name}");
                if want.insert(dep.clone()) {
                    stack.push(dep);
                }
            }
        }
    }
    let got: BTreeSet<String> = secs.iter().skip(1).map(|(n, _)| n.clone()).collect();
    assert_eq!(got, want, "dependency set of {}", M::TYPE_NAME);
}

macro_rules! check_all {
    ($share:expr, $($t:ty),* $(,)?) => { $( check_definition::<$t>($share); )* };
}

#[test]
fn standard_schema_texts_equal_the_jazzy_msg_files() {
    use morphwing_msgs::*;
    let share = venv_share();
    check_all!(
        &share,
        std_msgs::msg::Header,
        std_msgs::msg::Empty,
        std_msgs::msg::Float64,
        std_msgs::msg::String,
        builtin_interfaces::msg::Time,
        builtin_interfaces::msg::Duration,
        sensor_msgs::msg::Imu,
        sensor_msgs::msg::NavSatFix,
        sensor_msgs::msg::NavSatStatus,
        sensor_msgs::msg::BatteryState,
        sensor_msgs::msg::FluidPressure,
        sensor_msgs::msg::TimeReference,
        geometry_msgs::msg::Quaternion,
        geometry_msgs::msg::Vector3,
        geometry_msgs::msg::Twist,
        geometry_msgs::msg::TwistStamped,
        diagnostic_msgs::msg::DiagnosticArray,
        diagnostic_msgs::msg::DiagnosticStatus,
        diagnostic_msgs::msg::KeyValue,
        rosgraph_msgs::msg::Clock,
        std_srvs::srv::Trigger_Request,
        std_srvs::srv::Trigger_Response,
    );
}

/// Our own schemas, checked against the colcon-installed copy of our package (which is what a
/// ROS 2 user's rosbag2 would read) when it is there, else against msgs/msg.
#[test]
fn morphwing_schema_texts_equal_the_msg_files() {
    use morphwing_msgs::msg::*;
    let share = venv_share();
    // Our package's files come from the colcon install if present, the repo otherwise; the
    // standard dependencies from the venv.
    let install = std::env::var("MORPHWING_MSGS_INSTALL")
        .map(|p| PathBuf::from(p).join("morphwing_msgs/share"))
        .unwrap_or_else(|_| repo_msgs().join("__missing__"));
    let tmp = std::env::temp_dir().join(format!("morphwing-share-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(tmp.join("morphwing_msgs")).expect("tmp share");
    let src = if install.join("morphwing_msgs/msg").is_dir() {
        install.join("morphwing_msgs")
    } else {
        repo_msgs()
    };
    for kind in ["msg", "srv"] {
        std::os::unix::fs::symlink(src.join(kind), tmp.join("morphwing_msgs").join(kind))
            .expect("symlink");
    }
    for pkg in std::fs::read_dir(&share).expect("share") {
        let pkg = pkg.expect("entry");
        let _ = std::os::unix::fs::symlink(pkg.path(), tmp.join(pkg.file_name()));
    }
    check_all!(
        &tmp,
        UnitState,
        WingDeploymentState,
        WingSpan,
        LockStatus,
        VehicleState,
        Airdata,
        LinkPeer,
        LinkStatus,
        MavlinkFrame,
        StatusText,
        LoadFactor,
        OverloadEvent,
    );
    let _ = std::fs::remove_dir_all(&tmp);
}
