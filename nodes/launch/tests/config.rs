//! The configuration parser: errors name file, line and key; variables, `--set`, order and the
//! command lines built from a configuration.

use std::path::{Path, PathBuf};

use morphwing_launch::config::{Config, LoadOptions, OnExit, Readiness, RespawnPolicy, StopSignal};
use morphwing_launch::{ConfigError, Plan};

const FILE: &str = "/configs/test.yaml";

fn parse(text: &str, sets: &[&str]) -> Result<Config, ConfigError> {
    Config::parse(
        text,
        Path::new(FILE),
        &LoadOptions {
            sets: sets.iter().map(|s| s.to_string()).collect(),
            launch_stamp: "2026_01_02-03_04_05".into(),
        },
    )
}

fn plan(text: &str, sets: &[&str]) -> Plan {
    let cfg = parse(text, sets).unwrap_or_else(|e| panic!("{e}"));
    Plan::build(&cfg, &PathBuf::from("/bin/morphwing"))
}

fn err(text: &str, sets: &[&str]) -> ConfigError {
    match parse(text, sets) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

const BASE: &str = "\
name: t
variables:
  units: \"5\"
  model: coupled
  url: udpin:127.0.0.1:${port}
  port: \"14550\"
nodes:
  - name: wing
    node: wing-deploy-sim
    args: [--units, \"${units}\", --model, \"${model}\"]
    parameters: {realtime_factor: 2.0, frame_id: 'root', count: 3, flag: true, quoted_num: '5', list: [1, 2]}
    ready_when: {log: STOWED}
  - name: bridge
    node: mavlink-bridge
    args: [--url, \"${url}\"]
    depends_on: [wing]
    namespace: /uav
    remaps: {/wing/release: /test/release}
    respawn: on-failure
  - name: sim
    node: uav-sim
    args: [--url, udpout:127.0.0.1:14550, --exit-after-landing]
    depends_on: [bridge]
    on_exit: shutdown
";

#[test]
fn command_lines_of_nodes() {
    let p = plan(BASE, &[]);
    let names: Vec<&str> = p.processes.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["wing", "bridge", "sim"]);
    assert_eq!(
        p.processes[0].argv,
        [
            "/bin/morphwing",
            "node",
            "wing-deploy-sim",
            "--units",
            "5",
            "--model",
            "coupled",
            "--ros-args",
            "-r",
            "__node:=wing",
            "-p",
            "realtime_factor:=2.0",
            "-p",
            "frame_id:=root",
            "-p",
            "count:=3",
            "-p",
            "flag:=true",
            "-p",
            "quoted_num:='5'",
            "-p",
            "list:=[1, 2]",
        ]
    );
    assert_eq!(
        p.processes[1].argv,
        [
            "/bin/morphwing",
            "node",
            "mavlink-bridge",
            "--url",
            "udpin:127.0.0.1:14550",
            "--ros-args",
            "-r",
            "__node:=bridge",
            "-r",
            "__ns:=/uav",
            "-r",
            "/wing/release:=/test/release",
        ]
    );
    // uav-sim is not a ROS node: no --ros-args.
    assert_eq!(
        p.processes[2].argv,
        [
            "/bin/morphwing",
            "node",
            "uav-sim",
            "--url",
            "udpout:127.0.0.1:14550",
            "--exit-after-landing"
        ]
    );
    assert_eq!(p.processes[1].respawn.policy, RespawnPolicy::OnFailure);
    assert_eq!(p.processes[1].respawn.max_restarts, 3);
    assert_eq!(p.processes[2].on_exit, OnExit::Shutdown);
    assert_eq!(p.processes[1].depends_on[0].node, "wing");
    assert!(matches!(
        p.processes[1].depends_on[0].ready_when.condition,
        Readiness::Log(_)
    ));
    assert_eq!(
        p.processes[1].depends_on[0].ready_when.timeout_s,
        Some(60.0)
    );
}

#[test]
fn start_order_follows_dependencies_then_file_order() {
    let p = plan(
        "nodes:\n  - {name: c, command: [sh, -c, 'true'], depends_on: [b]}\n  - {name: a, command: [sh]}\n  - {name: b, command: [sh], depends_on: [a]}\n  - {name: d, command: [sh]}\n",
        &[],
    );
    let names: Vec<&str> = p.processes.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["a", "b", "c", "d"]);
    assert!(!p.processes[0].morphwing);
    assert_eq!(p.processes[2].argv, ["sh", "-c", "true"]);
}

#[test]
fn set_variable_and_node_fields() {
    let p = plan(
        BASE,
        &[
            "units=7",
            "port=15000",
            "bridge.respawn={policy: always, max_restarts: 9}",
            "sim.args+=[--seed, 4]",
            "wing.parameters.rate_hz=500.0",
            "wing.stop.grace_s=30",
            "environment.RUST_LOG=debug",
            "ros_domain=42",
        ],
    );
    assert_eq!(p.processes[0].argv[4], "7");
    assert!(p.processes[0].argv.contains(&"rate_hz:=500.0".to_string()));
    assert_eq!(p.processes[0].stop.grace_s, 30.0);
    assert_eq!(p.processes[1].argv[4], "udpin:127.0.0.1:15000");
    assert_eq!(p.processes[1].respawn.policy, RespawnPolicy::Always);
    assert_eq!(p.processes[1].respawn.max_restarts, 9);
    assert_eq!(&p.processes[2].argv[6..], ["--seed", "4"]);
    for pr in &p.processes {
        assert_eq!(
            pr.environment,
            [
                ("RUST_LOG".to_string(), "debug".to_string()),
                ("ROS_DOMAIN_ID".to_string(), "42".to_string())
            ]
        );
    }
    let v = p.variables.iter().find(|v| v.name == "units").unwrap();
    assert!(v.overridden);
}

#[test]
fn disabled_nodes_are_left_out_with_their_edges() {
    let p = plan(BASE, &["wing.enabled=false"]);
    let names: Vec<&str> = p.processes.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["bridge", "sim"]);
    assert!(p.processes[0].depends_on.is_empty());
    assert_eq!(p.disabled, ["wing"]);
    // `enabled` from a variable.
    let p = plan(
        "variables: {rec: \"false\"}\nnodes:\n  - {name: a, command: [sh], enabled: \"${rec}\"}\n  - {name: b, command: [sh]}\n",
        &[],
    );
    assert_eq!(p.processes.len(), 1);
}

#[test]
fn builtins_env_and_escapes() {
    unsafe { std::env::set_var("MW_LAUNCH_TEST_VAR", "from-env") };
    let p = plan(
        "variables:\n  stamp: ${launch_stamp}\nnodes:\n  - name: a\n    command: [echo, '${config_dir}', '${stamp}', '${env:MW_LAUNCH_TEST_VAR}', '${env:MW_LAUNCH_UNSET_VAR:-dflt}', '$${literal}', 'cost: $5']\n",
        &[],
    );
    assert_eq!(
        p.processes[0].argv,
        [
            "echo",
            "/configs",
            "2026_01_02-03_04_05",
            "from-env",
            "dflt",
            "${literal}",
            "cost: $5"
        ]
    );
}

#[test]
fn ready_when_forms() {
    let p = plan(
        "nodes:\n  - {name: a, command: [sh], ready_when: {delay: 1.5}}\n  - {name: b, command: [sh], ready_when: exited}\n  - {name: c, command: [sh], ready_when: {started}}\n  - {name: d, command: [sh], ready_when: {log: 'up', timeout_s: 0}, depends_on: [a, b, c, {node: a, ready_when: {log: x, timeout_s: 5}}]}\n",
        &[],
    );
    let d = &p.processes[3];
    assert!(matches!(d.depends_on[0].ready_when.condition, Readiness::Delay(x) if x == 1.5));
    assert!(matches!(
        d.depends_on[1].ready_when.condition,
        Readiness::Exited
    ));
    assert!(matches!(
        d.depends_on[2].ready_when.condition,
        Readiness::Started
    ));
    assert!(matches!(
        d.depends_on[3].ready_when.condition,
        Readiness::Log(_)
    ));
    assert_eq!(d.depends_on[3].ready_when.timeout_s, Some(5.0));
    assert_eq!(d.ready_when.timeout_s, None);
}

#[test]
fn stop_defaults_and_signal() {
    let p = plan(
        "nodes:\n  - {name: a, command: [sh], stop: {signal: SIGTERM, grace_s: 2}}\n  - {name: b, command: [sh]}\n",
        &[],
    );
    assert_eq!(p.processes[0].stop.signal, StopSignal::SIGTERM);
    assert_eq!(p.processes[0].stop.grace_s, 2.0);
    assert_eq!(p.processes[1].stop.signal, StopSignal::SIGINT);
    assert_eq!(p.processes[1].stop.grace_s, 5.0);
    assert_eq!(p.processes[1].stop.term_grace_s, 5.0);
}

// ---- errors: file, line, key ----

fn assert_at(e: &ConfigError, line: usize, key: &str, words: &[&str]) {
    let shown = e.to_string();
    assert_eq!(e.line(), Some(line), "{shown}");
    assert_eq!(e.key.as_deref(), Some(key), "{shown}");
    assert!(shown.starts_with(&format!("{FILE}:{line}:")), "{shown}");
    for w in words {
        assert!(shown.contains(w), "`{w}` not in: {shown}");
    }
}

#[test]
fn unknown_key() {
    let text = BASE.replace(
        "    on_exit: shutdown\n",
        "    on_exit: shutdown\n    on_exti: ignore\n",
    );
    let e = err(&text, &[]);
    assert_at(
        &e,
        25,
        "nodes[2] (sim).on_exti",
        &["unknown key `on_exti`", "on_exit"],
    );
}

#[test]
fn unknown_top_level_key() {
    let e = err("nodes: []\nnode: x\n", &[]);
    assert_at(&e, 2, "node", &["unknown key `node`"]);
}

#[test]
fn wrong_type() {
    let text = BASE.replace(
        "    respawn: on-failure\n",
        "    respawn: {policy: on-failure, max_restarts: lots}\n",
    );
    let e = err(&text, &[]);
    assert_at(
        &e,
        19,
        "nodes[1] (bridge).respawn.max_restarts",
        &["expected an integer, got `lots`"],
    );
    let e = err("nodes:\n  - name: a\n    command: sh -c true\n", &[]);
    assert_at(&e, 3, "nodes[0] (a).command", &["expected a list"]);
    let e = err(
        "nodes:\n  - name: a\n    command: [sh]\n    stop: {grace_s: -1}\n",
        &[],
    );
    assert_at(&e, 4, "nodes[0] (a).stop.grace_s", &["finite number >= 0"]);
}

#[test]
fn wrong_type_through_a_variable() {
    let e = err(
        "variables: {grace: soon}\nnodes:\n  - name: a\n    command: [sh]\n    stop: {grace_s: '${grace}'}\n",
        &[],
    );
    assert_at(
        &e,
        5,
        "nodes[0] (a).stop.grace_s",
        &["expected a number, got `soon`"],
    );
}

#[test]
fn unknown_node_kind() {
    let e = err("nodes:\n  - name: a\n    node: wing-sim\n", &[]);
    assert_at(
        &e,
        3,
        "nodes[0] (a).node",
        &["unknown value `wing-sim`", "wing-deploy-sim", "uav-sim"],
    );
}

#[test]
fn missing_node_and_missing_name() {
    let e = err("nodes:\n  - name: a\n    args: [x]\n", &[]);
    assert_at(
        &e,
        2,
        "nodes[0] (a).name",
        &["neither `node`", "nor `command`"],
    );
    let e = err("nodes:\n  - node: uav-sim\n", &[]);
    assert_at(&e, 2, "nodes[0]", &["missing key `name`"]);
    let e = err("name: x\n", &[]);
    assert!(e.to_string().contains("missing key `nodes`"), "{e}");
    let e = err("nodes: []\n", &[]);
    assert_at(&e, 1, "nodes", &["no nodes"]);
}

#[test]
fn dependency_cycle() {
    let e = err(
        "nodes:\n  - name: a\n    command: [sh]\n    depends_on: [c]\n  - name: b\n    command: [sh]\n    depends_on: [a]\n  - name: c\n    command: [sh]\n    depends_on: [b]\n",
        &[],
    );
    assert_at(
        &e,
        7,
        "nodes[1] (b).depends_on[0]",
        &["dependency cycle: a -> c -> b -> a"],
    );
    let e = err(
        "nodes:\n  - name: a\n    command: [sh]\n    depends_on: [a]\n",
        &[],
    );
    assert_at(&e, 4, "nodes[0] (a).depends_on[0]", &["depends on itself"]);
}

#[test]
fn unknown_dependency() {
    let e = err(
        &BASE.replace("depends_on: [bridge]", "depends_on: [brigde]"),
        &[],
    );
    assert_at(
        &e,
        23,
        "nodes[2] (sim).depends_on[0]",
        &["unknown dependency `brigde`", "bridge"],
    );
}

#[test]
fn duplicate_names_and_bad_names() {
    let e = err(
        "nodes:\n  - {name: a, command: [sh]}\n  - {name: a, command: [sh]}\n",
        &[],
    );
    assert_at(
        &e,
        3,
        "nodes[1] (a).name",
        &["two nodes are named `a`", "line 2"],
    );
    let e = err("nodes:\n  - {name: wing-sim, node: wing-deploy-sim}\n", &[]);
    assert_at(
        &e,
        2,
        "nodes[0] (wing-sim).name",
        &["not a valid node name", "`-`"],
    );
}

#[test]
fn duplicate_yaml_key() {
    let e = err("nodes:\n  - name: a\n    command: [sh]\n    name: b\n", &[]);
    assert_eq!(e.line(), Some(4), "{e}");
    assert!(e.to_string().contains("duplicate key `name`"), "{e}");
}

#[test]
fn yaml_syntax_error_has_a_line() {
    let e = err("nodes:\n  - name: a\n    command: [sh\n  - name: b\n", &[]);
    assert!(e.line().is_some(), "{e}");
    assert!(e.to_string().starts_with(FILE), "{e}");
}

#[test]
fn ros_fields_on_a_non_ros_node() {
    let e = err(
        "nodes:\n  - name: sim\n    node: uav-sim\n    namespace: /uav\n",
        &[],
    );
    assert_at(
        &e,
        4,
        "nodes[0] (sim).namespace",
        &["`uav-sim` is not a ROS node"],
    );
    let e = err(
        "nodes:\n  - name: r\n    command: [report, x.mcap]\n    parameters: {a: 1}\n",
        &[],
    );
    assert_at(
        &e,
        4,
        "nodes[0] (r).parameters.a",
        &["not a ROS node", "parameters"],
    );
    let e = err(
        "nodes:\n  - name: r\n    command: [./tool]\n    remaps: {a: b}\n",
        &[],
    );
    assert!(e.to_string().contains("ros_node: true"), "{e}");
    // With ros_node the same is accepted.
    let p = plan(
        "nodes:\n  - name: r\n    command: [./tool]\n    ros_node: true\n    remaps: {a: b}\n",
        &[],
    );
    assert_eq!(
        p.processes[0].argv,
        ["./tool", "--ros-args", "-r", "__node:=r", "-r", "a:=b"]
    );
}

#[test]
fn relative_namespace_and_domain_range() {
    let e = err(
        "nodes:\n  - name: w\n    node: wing-deploy-sim\n    namespace: wing\n",
        &[],
    );
    assert_at(&e, 4, "nodes[0] (w).namespace", &["absolute"]);
    let e = err(
        "ros_domain: 300\nnodes:\n  - {name: w, command: [sh]}\n",
        &[],
    );
    assert_at(&e, 1, "ros_domain", &["0..=232"]);
}

#[test]
fn bad_regex() {
    let e = err(
        "nodes:\n  - name: w\n    command: [sh]\n    ready_when: {log: 'up('}\n",
        &[],
    );
    assert_at(
        &e,
        4,
        "nodes[0] (w).ready_when.log",
        &["not a valid regular expression"],
    );
    let e = err(
        "nodes:\n  - name: w\n    command: [sh]\n    ready_when: {log: a, delay: 2}\n",
        &[],
    );
    assert_at(&e, 4, "nodes[0] (w).ready_when", &["exactly one of"]);
}

#[test]
fn unknown_variable() {
    let e = err("nodes:\n  - name: w\n    command: [echo, '${nope}']\n", &[]);
    assert_at(
        &e,
        3,
        "nodes[0] (w).command[1]",
        &["unknown variable `nope`", "config_dir"],
    );
    let e = err(
        "variables: {a: '${b}', b: '${a}'}\nnodes:\n  - {name: w, command: [sh]}\n",
        &[],
    );
    assert!(e.to_string().contains("cycle: a -> b -> a"), "{e}");
}

fn set_err(sets: &[&str]) -> String {
    let e = err(BASE, sets);
    let s = e.to_string();
    assert!(
        s.starts_with(&format!("{FILE}: --set {}", sets[sets.len() - 1])),
        "{s}"
    );
    s
}

#[test]
fn bad_set() {
    let s = set_err(&["nosuch=1"]);
    assert!(
        s.contains("neither a variable (units, model, url, port) nor a node (wing, bridge, sim)"),
        "{s}"
    );
    let s = set_err(&["units"]);
    assert!(s.contains("expected KEY=VALUE"), "{s}");
    let s = set_err(&["bridge.respwan=always"]);
    assert!(s.contains("unknown key `respwan`"), "{s}");
    let s = set_err(&["wing.stop.grace_s=many"]);
    assert!(s.contains("expected a number, got `many`"), "{s}");
    let s = set_err(&["bridge.respawn.max_restarts=5"]);
    assert!(s.contains("`bridge.respawn` is `on-failure`"), "{s}");
    let s = set_err(&["sim.args+={a: b}"]);
    assert!(
        s.contains("expected a string, got a mapping") || s.contains("expected a string"),
        "{s}"
    );
    let s = set_err(&["launch_stamp=x"]);
    assert!(s.contains("built-in"), "{s}");
    let s = set_err(&["bridge.args.9=x"]);
    assert!(s.contains("past the end"), "{s}");
    let s = set_err(&["bridge.name=x"]);
    assert!(s.contains("cannot be changed"), "{s}");
    let s = set_err(&["a..b=1"]);
    assert!(s.contains("empty part"), "{s}");
}

#[test]
fn error_display_names_file_line_column_key() {
    let e = err(
        "nodes:\n  - name: a\n    command: [sh]\n    stop: {signal: SIGKILL}\n",
        &[],
    );
    assert_eq!(
        e.to_string(),
        "/configs/test.yaml:4:20: nodes[0] (a).stop.signal: unknown value `SIGKILL` (expected one of: INT, SIGINT, SIGTERM, TERM)"
    );
}
