//! From a checked [`Config`] to the processes to start: command lines, environment additions,
//! start order, and the `--dry-run` renderings (text and JSON).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::ser::SerializeMap;

use crate::config::{
    Config, NodeConfig, OnExit, Readiness, ReadyWhen, Respawn, RespawnPolicy, Stop, Variable,
    morphwing_subcommand,
};

/// One process the launch starts.
#[derive(Debug, Clone, Serialize)]
pub struct Process {
    /// The node's name: the label of its output and its ROS node name.
    pub name: String,
    /// Its description, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The command line; `argv[0]` is the program (the morphwing executable for morphwing's
    /// nodes and subcommands).
    pub argv: Vec<String>,
    /// Whether `argv[0]` is the morphwing executable.
    pub morphwing: bool,
    /// Whether it is a ROS 2 node (has a `--ros-args` section).
    pub ros_node: bool,
    /// Environment variables added to the launcher's own environment, in order (the launch's
    /// `environment`, then the node's, then `ROS_DOMAIN_ID` from `ros_domain`).
    #[serde(serialize_with = "ser_pairs")]
    pub environment: Vec<(String, String)>,
    /// Working directory (`None`: the launcher's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cwd: Option<PathBuf>,
    /// What must be ready first.
    pub depends_on: Vec<Dependency>,
    /// When it counts as ready for the nodes that depend on it.
    pub ready_when: ReadyWhen,
    /// Restart policy.
    pub respawn: Respawn,
    /// What its end does to the launch.
    pub on_exit: OnExit,
    /// How it is stopped.
    pub stop: Stop,
}

/// A dependency edge: the node waited for, and the condition.
#[derive(Debug, Clone, Serialize)]
pub struct Dependency {
    /// The dependency's name.
    pub node: String,
    /// What it must reach.
    pub ready_when: ReadyWhen,
}

/// Everything the launch will start, in start order.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The configuration's name.
    pub name: String,
    /// Its description.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The configuration file.
    pub file: PathBuf,
    /// The variables with their final values.
    #[serde(serialize_with = "ser_variables")]
    pub variables: Vec<Variable>,
    /// The launch's ROS domain (`None`: the caller's `ROS_DOMAIN_ID`).
    pub ros_domain: Option<u32>,
    /// The processes, in start order (every process after its dependencies; otherwise in file
    /// order).
    pub processes: Vec<Process>,
    /// Nodes left out with `enabled: false`.
    pub disabled: Vec<String>,
}

fn ser_pairs<S: serde::Serializer>(v: &[(String, String)], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, val) in v {
        m.serialize_entry(k, val)?;
    }
    m.end()
}

fn ser_variables<S: serde::Serializer>(v: &[Variable], s: S) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(Some(v.len()))?;
    for var in v {
        m.serialize_entry(&var.name, &var.value)?;
    }
    m.end()
}

impl Serialize for ReadyWhen {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        match &self.condition {
            Readiness::Started => m.serialize_entry("started", &true)?,
            Readiness::Log(p) => m.serialize_entry("log", p.0.as_str())?,
            Readiness::Delay(d) => m.serialize_entry("delay", d)?,
            Readiness::Exited => m.serialize_entry("exited", &true)?,
        }
        if let Some(t) = self.timeout_s {
            m.serialize_entry("timeout_s", &t)?;
        }
        m.end()
    }
}

impl Plan {
    /// The plan of `cfg`, with `morphwing` the executable that runs morphwing's nodes.
    pub fn build(cfg: &Config, morphwing: &Path) -> Plan {
        let mut processes = Vec::new();
        let mut disabled = Vec::new();
        for i in cfg.start_order() {
            let n = &cfg.nodes[i];
            if !cfg.enabled(i) {
                disabled.push(n.name.value.clone());
                continue;
            }
            processes.push(process(cfg, n, morphwing));
        }
        Plan {
            name: cfg.name.clone(),
            description: cfg.description.clone(),
            file: cfg.file.clone(),
            variables: cfg.variables.clone(),
            ros_domain: cfg.ros_domain,
            processes,
            disabled,
        }
    }

    /// The `--dry-run --json` rendering.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// The `--dry-run` text rendering.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "launch {} ({})", self.name, self.file.display());
        if let Some(d) = &self.description {
            let _ = writeln!(s, "  {d}");
        }
        if !self.variables.is_empty() {
            let _ = writeln!(s, "variables:");
            for v in &self.variables {
                let _ = writeln!(
                    s,
                    "  {} = {}{}",
                    v.name,
                    shell_quote(&v.value),
                    if v.overridden { "   (--set)" } else { "" }
                );
            }
        }
        let _ = match self.ros_domain {
            Some(d) => writeln!(s, "ROS domain: {d}"),
            None => writeln!(
                s,
                "ROS domain: the caller's ROS_DOMAIN_ID ({})",
                std::env::var("ROS_DOMAIN_ID").unwrap_or_else(|_| "unset: 0".into())
            ),
        };
        let _ = writeln!(s, "processes, in start order:");
        for (k, p) in self.processes.iter().enumerate() {
            let _ = write!(s, "{:>3}. {}", k + 1, p.name);
            if !p.depends_on.is_empty() {
                let deps: Vec<String> = p
                    .depends_on
                    .iter()
                    .map(|d| format!("{} ({})", d.node, d.ready_when))
                    .collect();
                let _ = write!(s, "   after {}", deps.join(", "));
            }
            let _ = writeln!(s);
            if let Some(d) = &p.description {
                let _ = writeln!(s, "       {d}");
            }
            let argv: Vec<String> = p.argv.iter().map(|a| shell_quote(a)).collect();
            let _ = writeln!(s, "       $ {}", argv.join(" "));
            if !p.environment.is_empty() {
                let env: Vec<String> = p
                    .environment
                    .iter()
                    .map(|(k, v)| format!("{k}={}", shell_quote(v)))
                    .collect();
                let _ = writeln!(s, "       env: {}", env.join(" "));
            }
            if let Some(c) = &p.cwd {
                let _ = writeln!(s, "       cwd: {}", c.display());
            }
            let _ = writeln!(
                s,
                "       ready: {}; respawn: {}; on exit: {}; stop: {}",
                p.ready_when,
                respawn_text(&p.respawn),
                match p.on_exit {
                    OnExit::Ignore => "ignore",
                    OnExit::Shutdown => "shutdown (the launch stops)",
                },
                stop_text(&p.stop)
            );
        }
        if !self.disabled.is_empty() {
            let _ = writeln!(s, "disabled: {}", self.disabled.join(", "));
        }
        s
    }
}

/// The respawn policy in words.
pub fn respawn_text(r: &Respawn) -> String {
    match r.policy {
        RespawnPolicy::Never => "never".into(),
        RespawnPolicy::OnFailure => format!(
            "on failure, up to {} times, {} s apart",
            r.max_restarts, r.delay_s
        ),
        RespawnPolicy::Always => {
            format!(
                "always, up to {} times, {} s apart",
                r.max_restarts, r.delay_s
            )
        }
    }
}

/// The stop sequence in words.
pub fn stop_text(s: &Stop) -> String {
    match s.signal {
        crate::config::StopSignal::SIGINT => format!(
            "SIGINT, {} s, SIGTERM, {} s, SIGKILL",
            s.grace_s, s.term_grace_s
        ),
        crate::config::StopSignal::SIGTERM => format!("SIGTERM, {} s, SIGKILL", s.grace_s),
    }
}

fn process(cfg: &Config, n: &NodeConfig, exe: &Path) -> Process {
    let name = n.name.value.clone();
    let mut argv = Vec::new();
    let morphwing;
    match (&n.node, &n.command) {
        (Some(k), _) => {
            morphwing = true;
            argv.push(exe.display().to_string());
            argv.push("node".into());
            argv.push(k.value.as_str().into());
        }
        (None, Some(c)) => {
            morphwing = morphwing_subcommand(&c.value[0]).is_some();
            if morphwing {
                argv.push(exe.display().to_string());
            }
            argv.extend(c.value.iter().cloned());
        }
        (None, None) => {
            morphwing = false;
        }
    }
    argv.extend(n.args.iter().cloned());
    let ros_node = cfg.is_ros(n);
    if ros_node {
        argv.push("--ros-args".into());
        argv.push("-r".into());
        argv.push(format!("__node:={name}"));
        if let Some(ns) = &n.namespace {
            argv.push("-r".into());
            argv.push(format!("__ns:={}", ns.value));
        }
        if let Some(f) = &n.params_file {
            argv.push("--params-file".into());
            argv.push(f.value.clone());
        }
        for (k, v) in &n.parameters.0 {
            argv.push("-p".into());
            argv.push(format!("{}:={}", k.value, v.to_yaml()));
        }
        for (k, v) in &n.remaps.0 {
            argv.push("-r".into());
            argv.push(format!("{}:={v}", k.value));
        }
    }
    let mut environment: Vec<(String, String)> = Vec::new();
    let mut set_env = |k: &str, v: &str| {
        if let Some(e) = environment.iter_mut().find(|(ek, _)| ek == k) {
            e.1 = v.to_string();
        } else {
            environment.push((k.to_string(), v.to_string()));
        }
    };
    for (k, v) in &cfg.environment {
        set_env(k, v);
    }
    for (k, v) in &n.environment.0 {
        set_env(&k.value, v);
    }
    if let Some(d) = n.ros_domain.as_ref().map(|d| d.value.0).or(cfg.ros_domain) {
        set_env("ROS_DOMAIN_ID", &d.to_string());
    }
    let depends_on = n
        .depends_on
        .iter()
        .filter_map(|d| {
            let j = cfg.index_of(&d.value.node)?;
            if !cfg.enabled(j) {
                return None;
            }
            let dep = &cfg.nodes[j];
            Some(Dependency {
                node: d.value.node.clone(),
                ready_when: d
                    .value
                    .ready_when
                    .clone()
                    .or_else(|| dep.ready_when.clone())
                    .unwrap_or_default(),
            })
        })
        .collect();
    Process {
        name,
        description: n.description.clone(),
        argv,
        morphwing,
        ros_node,
        environment,
        cwd: n.cwd.as_ref().map(PathBuf::from),
        depends_on,
        ready_when: n.ready_when.clone().unwrap_or_default(),
        respawn: n.respawn.unwrap_or_default(),
        on_exit: n.on_exit.unwrap_or_default(),
        stop: n.stop.unwrap_or_default(),
    }
}

/// Quotes a word for a POSIX shell when it needs it.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=@%+,".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}
