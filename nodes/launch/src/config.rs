//! The launch configuration: its YAML schema, variables and `${...}` substitution, `--set`
//! overrides, and the checks that need the whole file (names, dependencies, cycles).
//!
//! See the crate documentation for the schema. Every error is a [`ConfigError`] naming the file,
//! the line and column (or the `--set` argument) and the key.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde::de::{self, Visitor};

use crate::de::{DeError, Located, Substitute, YamlText, from_node};
use crate::yaml::{self, Kind, Loc, Node, Style};

/// A configuration error: what was wrong, in which file, where, and under which key.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The configuration file.
    pub file: PathBuf,
    /// Where in it (line and column), or the `--set` argument; `None` for the whole file.
    pub loc: Option<Loc>,
    /// The key path (`nodes[2] (recorder).stop.grace_s`), when there is one.
    pub key: Option<String>,
    /// What was wrong.
    pub message: String,
}

impl ConfigError {
    fn new(file: &Path, loc: Option<&Loc>, key: Option<&str>, message: impl Into<String>) -> Self {
        ConfigError {
            file: file.to_path_buf(),
            loc: loc.cloned(),
            key: key.filter(|k| !k.is_empty()).map(str::to_string),
            message: message.into(),
        }
    }

    fn from_de(file: &Path, e: DeError) -> Self {
        ConfigError {
            file: file.to_path_buf(),
            loc: e.loc,
            key: e.path.filter(|k| !k.is_empty()),
            message: e.message,
        }
    }

    /// The line, when the error points into the file.
    pub fn line(&self) -> Option<usize> {
        match &self.loc {
            Some(Loc::File { line, .. }) => Some(*line),
            _ => None,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        match &self.loc {
            Some(Loc::File { line, col }) => write!(f, ":{line}:{col}")?,
            Some(Loc::Set { arg }) => write!(f, ": --set {arg}")?,
            None => {}
        }
        if let Some(k) = &self.key {
            write!(f, ": {k}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ConfigError {}

/// The nodes of morphwing that `node:` names, run as `morphwing node <kind>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NodeKind {
    /// The wing deployment simulation (a ROS 2 node).
    WingDeploySim,
    /// The MAVLink bridge (a ROS 2 node).
    MavlinkBridge,
    /// The simulated flight-test UAV (a MAVLink vehicle, no ROS).
    UavSim,
    /// The recorder (a ROS 2 node).
    Recorder,
}

impl NodeKind {
    /// The subcommand name (`morphwing node <name>`).
    pub fn as_str(self) -> &'static str {
        match self {
            NodeKind::WingDeploySim => "wing-deploy-sim",
            NodeKind::MavlinkBridge => "mavlink-bridge",
            NodeKind::UavSim => "uav-sim",
            NodeKind::Recorder => "recorder",
        }
    }

    /// Whether the node is a ROS 2 node (takes `--ros-args`).
    pub fn is_ros(self) -> bool {
        !matches!(self, NodeKind::UavSim)
    }
}

/// The `morphwing` subcommands a `command:` may start with, and whether each is a ROS 2 node.
pub const MORPHWING_SUBCOMMANDS: &[(&str, bool)] = &[
    ("node", true),
    ("record", true),
    ("play", true),
    ("monitor", true),
    ("report", false),
    ("info", false),
    ("convert", false),
    ("bag", false),
    ("sim", false),
];

/// When a dependency counts as ready for the nodes that depend on it.
#[derive(Debug, Clone, PartialEq)]
pub enum Readiness {
    /// As soon as its process is started.
    Started,
    /// When it prints a line (stdout or stderr, colour codes removed) matching the pattern.
    Log(Pattern),
    /// This many seconds after its process started.
    Delay(f64),
    /// When its process has exited with status 0 (a one-shot task).
    Exited,
}

/// A readiness condition and how long to wait for it.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadyWhen {
    /// The condition.
    pub condition: Readiness,
    /// Seconds after the dependency's start after which not being ready fails the launch;
    /// `None`: wait for ever.
    pub timeout_s: Option<f64>,
}

/// Default readiness timeout, s: a node that has not printed its readiness line a minute after
/// it started is stuck (morphwing's nodes are up within a few seconds, DDS discovery on
/// loopback included). Set `timeout_s: 0` to wait for ever.
pub const DEFAULT_READY_TIMEOUT_S: f64 = 60.0;

impl Default for ReadyWhen {
    fn default() -> Self {
        ReadyWhen {
            condition: Readiness::Started,
            timeout_s: None,
        }
    }
}

impl fmt::Display for ReadyWhen {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.condition {
            Readiness::Started => write!(f, "started")?,
            Readiness::Log(p) => write!(f, "log /{}/", p.0.as_str())?,
            Readiness::Delay(d) => write!(f, "{d} s after start")?,
            Readiness::Exited => write!(f, "exited with status 0")?,
        }
        if let Some(t) = self.timeout_s {
            write!(f, " (within {t} s)")?;
        }
        Ok(())
    }
}

/// A compiled regular expression (the `regex` crate's syntax).
#[derive(Debug, Clone)]
pub struct Pattern(pub regex::Regex);

impl PartialEq for Pattern {
    fn eq(&self, other: &Self) -> bool {
        self.0.as_str() == other.0.as_str()
    }
}

impl<'de> Deserialize<'de> for Pattern {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        regex::Regex::new(&s)
            .map(Pattern)
            .map_err(|e| de::Error::custom(format!("not a valid regular expression: {e}")))
    }
}

/// A duration or delay in seconds: finite and >= 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seconds(pub f64);

impl<'de> Deserialize<'de> for Seconds {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() && v >= 0.0 {
            Ok(Seconds(v))
        } else {
            Err(de::Error::custom(format!(
                "expected seconds (a finite number >= 0), got {v}"
            )))
        }
    }
}

/// A key present with no value (`{started}` is `{started: null}`), or `true`/`false`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Flag(bool);

impl<'de> Deserialize<'de> for Flag {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Flag;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("nothing, true or false")
            }
            fn visit_unit<E>(self) -> Result<Flag, E> {
                Ok(Flag(true))
            }
            fn visit_bool<E>(self, b: bool) -> Result<Flag, E> {
                Ok(Flag(b))
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for ReadyWhen {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Raw {
            log: Option<Pattern>,
            delay: Option<Seconds>,
            #[serde(default)]
            started: Flag,
            #[serde(default)]
            exited: Flag,
            timeout_s: Option<Seconds>,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ReadyWhen;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("started, exited, {log: REGEX}, {delay: SECONDS} or {exited}")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<ReadyWhen, E> {
                match s {
                    "started" => Ok(ReadyWhen::default()),
                    "exited" => Ok(ReadyWhen {
                        condition: Readiness::Exited,
                        timeout_s: None,
                    }),
                    other => Err(E::custom(format!(
                        "unknown readiness `{other}` (expected started, exited, {{log: REGEX}} or {{delay: SECONDS}})"
                    ))),
                }
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<ReadyWhen, A::Error> {
                let r = Raw::deserialize(de::value::MapAccessDeserializer::new(map))?;
                let mut conds = Vec::new();
                if let Some(p) = r.log {
                    conds.push(Readiness::Log(p));
                }
                if let Some(s) = r.delay {
                    conds.push(Readiness::Delay(s.0));
                }
                if r.started.0 {
                    conds.push(Readiness::Started);
                }
                if r.exited.0 {
                    conds.push(Readiness::Exited);
                }
                if conds.len() != 1 {
                    return Err(de::Error::custom(
                        "give exactly one of log, delay, started, exited",
                    ));
                }
                let condition = conds.remove(0);
                let timeout_s = match (r.timeout_s.map(|s| s.0), &condition) {
                    (Some(t), _) if t > 0.0 => Some(t),
                    (Some(_), _) => None, // 0: wait for ever
                    (None, Readiness::Log(_)) => Some(DEFAULT_READY_TIMEOUT_S),
                    (None, _) => None,
                };
                Ok(ReadyWhen {
                    condition,
                    timeout_s,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// One entry of `depends_on`: a node name, or `{node: NAME, ready_when: ...}` to wait for
/// something else than the dependency's own `ready_when`.
#[derive(Debug, Clone, PartialEq)]
pub struct DependsOn {
    /// The dependency's name.
    pub node: String,
    /// The condition for this edge (`None`: the dependency's own `ready_when`).
    pub ready_when: Option<ReadyWhen>,
}

impl<'de> Deserialize<'de> for DependsOn {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Raw {
            node: String,
            ready_when: Option<ReadyWhen>,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = DependsOn;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a node name or {node: NAME, ready_when: ...}")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<DependsOn, E> {
                Ok(DependsOn {
                    node: s.to_string(),
                    ready_when: None,
                })
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<DependsOn, A::Error> {
                let r = Raw::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(DependsOn {
                    node: r.node,
                    ready_when: r.ready_when,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// When a node that ended is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RespawnPolicy {
    /// Never.
    Never,
    /// When it ended with a non-zero status or was killed by a signal it was not sent by the
    /// launcher.
    OnFailure,
    /// Whenever it ends, while the launch is running.
    Always,
}

/// The respawn policy of a node.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Respawn {
    /// When to restart.
    pub policy: RespawnPolicy,
    /// Restarts allowed before giving up (the launch then stops and fails).
    pub max_restarts: u32,
    /// Seconds between an exit and the restart.
    pub delay_s: f64,
}

/// Default `max_restarts`: a node that crashed three times in one flight test has a persistent
/// fault; restarting it for ever would hide it (ROS 2 launch's default is unlimited).
pub const DEFAULT_MAX_RESTARTS: u32 = 3;
/// Default `delay_s`, s: long enough for a crashed node's sockets and DDS participant to go away
/// and to keep a crash loop from spinning (ROS 2 launch's default is 0).
pub const DEFAULT_RESPAWN_DELAY_S: f64 = 1.0;

impl Default for Respawn {
    fn default() -> Self {
        Respawn {
            policy: RespawnPolicy::Never,
            max_restarts: DEFAULT_MAX_RESTARTS,
            delay_s: DEFAULT_RESPAWN_DELAY_S,
        }
    }
}

impl<'de> Deserialize<'de> for Respawn {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Raw {
            policy: RespawnPolicy,
            max_restarts: Option<u32>,
            delay_s: Option<Seconds>,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Respawn;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("never, on-failure, always or {policy, max_restarts, delay_s}")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Respawn, E> {
                let policy = RespawnPolicy::deserialize(de::value::StrDeserializer::<E>::new(s))?;
                Ok(Respawn {
                    policy,
                    ..Respawn::default()
                })
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<Respawn, A::Error> {
                let r = Raw::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(Respawn {
                    policy: r.policy,
                    max_restarts: r.max_restarts.unwrap_or(DEFAULT_MAX_RESTARTS),
                    delay_s: r.delay_s.map_or(DEFAULT_RESPAWN_DELAY_S, |s| s.0),
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// What a node's end does to the launch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnExit {
    /// Nothing: the others go on.
    #[default]
    Ignore,
    /// The launch stops: the others are stopped in reverse start order.
    Shutdown,
}

/// The signal that asks a node to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
pub enum StopSignal {
    /// SIGINT (what Ctrl-C sends; ROS 2 nodes shut down cleanly on it).
    #[default]
    #[serde(alias = "INT")]
    SIGINT,
    /// SIGTERM.
    #[serde(alias = "TERM")]
    SIGTERM,
}

impl StopSignal {
    /// The signal number.
    pub fn number(self) -> i32 {
        match self {
            StopSignal::SIGINT => libc::SIGINT,
            StopSignal::SIGTERM => libc::SIGTERM,
        }
    }

    /// The name, `SIGINT` or `SIGTERM`.
    pub fn name(self) -> &'static str {
        match self {
            StopSignal::SIGINT => "SIGINT",
            StopSignal::SIGTERM => "SIGTERM",
        }
    }
}

/// How a node is stopped: `signal`, then `grace_s` to exit; then (after SIGINT) SIGTERM and
/// `term_grace_s`; then SIGKILL.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stop {
    /// The first signal.
    pub signal: StopSignal,
    /// Seconds the node has to exit after `signal`.
    pub grace_s: f64,
    /// Seconds the node has to exit after the SIGTERM that follows a SIGINT.
    pub term_grace_s: f64,
}

/// Default `grace_s` and `term_grace_s`, s: ROS 2 launch's `sigterm_timeout` and
/// `sigkill_timeout` defaults.
pub const DEFAULT_GRACE_S: f64 = 5.0;

impl Default for Stop {
    fn default() -> Self {
        Stop {
            signal: StopSignal::SIGINT,
            grace_s: DEFAULT_GRACE_S,
            term_grace_s: DEFAULT_GRACE_S,
        }
    }
}

impl<'de> Deserialize<'de> for Stop {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Raw {
            signal: Option<StopSignal>,
            grace_s: Option<Seconds>,
            term_grace_s: Option<Seconds>,
        }
        let r = Raw::deserialize(d)?;
        Ok(Stop {
            signal: r.signal.unwrap_or_default(),
            grace_s: r.grace_s.map_or(DEFAULT_GRACE_S, |s| s.0),
            term_grace_s: r.term_grace_s.map_or(DEFAULT_GRACE_S, |s| s.0),
        })
    }
}

/// A mapping that keeps its order (command lines are built in the order written).
#[derive(Debug, Clone, PartialEq)]
pub struct Ordered<V>(pub Vec<(Located<String>, V)>);

impl<V> Default for Ordered<V> {
    fn default() -> Self {
        Ordered(Vec::new())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for Ordered<V> {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Vis<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for Vis<V> {
            type Value = Ordered<V>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a mapping")
            }
            fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<Ordered<V>, A::Error> {
                let mut out = Vec::new();
                while let Some(k) = map.next_key::<Located<String>>()? {
                    let v = map.next_value::<V>()?;
                    out.push((k, v));
                }
                Ok(Ordered(out))
            }
        }
        d.deserialize_map(Vis(std::marker::PhantomData))
    }
}

/// A ROS domain id, 0..=232 (the range rmw_fastrtps and Cyclone DDS accept).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct DomainId(pub u32);

impl<'de> Deserialize<'de> for DomainId {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = i64::deserialize(d)?;
        if (0..=232).contains(&v) {
            Ok(DomainId(v as u32))
        } else {
            Err(de::Error::custom(format!(
                "a ROS domain id is 0..=232, got {v}"
            )))
        }
    }
}

/// One entry of `nodes:` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeConfig {
    /// Label of the output and ROS node name.
    pub name: Located<String>,
    /// One of morphwing's nodes.
    pub node: Option<Located<NodeKind>>,
    /// Another morphwing subcommand (`[play, BAG, --clock]`) or an executable and its arguments.
    pub command: Option<Located<Vec<String>>>,
    /// Arguments appended after the node or command.
    #[serde(default)]
    pub args: Vec<String>,
    /// Whether to start it (default true).
    pub enabled: Option<bool>,
    /// A line of description, shown by --dry-run.
    pub description: Option<String>,
    /// ROS namespace (`-r __ns:=`), absolute.
    pub namespace: Option<Located<String>>,
    /// ROS parameters (`-p name:=value`), in order.
    #[serde(default)]
    pub parameters: Ordered<YamlText>,
    /// A ROS parameters file (`--params-file`).
    pub params_file: Option<Located<String>>,
    /// ROS remappings (`-r from:=to`), in order.
    #[serde(default)]
    pub remaps: Ordered<String>,
    /// Environment variables of this node (added to the launch's `environment`).
    #[serde(default)]
    pub environment: Ordered<String>,
    /// ROS domain of this node (`ROS_DOMAIN_ID`).
    pub ros_domain: Option<Located<DomainId>>,
    /// Whether a `command:` that is not one of morphwing's is a ROS node (gets `--ros-args`).
    pub ros_node: Option<Located<bool>>,
    /// Working directory.
    pub cwd: Option<String>,
    /// Nodes that must be ready before this one starts.
    #[serde(default)]
    pub depends_on: Vec<Located<DependsOn>>,
    /// When this node counts as ready for the nodes that depend on it.
    pub ready_when: Option<ReadyWhen>,
    /// Restart policy.
    pub respawn: Option<Respawn>,
    /// What this node's end does to the launch.
    pub on_exit: Option<OnExit>,
    /// How it is stopped.
    pub stop: Option<Stop>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    name: Option<String>,
    description: Option<String>,
    /// Read before deserialization (see [`Variables`]); skipped here.
    #[serde(default)]
    #[allow(dead_code)]
    variables: de::IgnoredAny,
    ros_domain: Option<Located<DomainId>>,
    #[serde(default)]
    environment: Ordered<String>,
    nodes: Located<Vec<NodeConfig>>,
}

/// A variable of the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its value (substitutions made).
    pub value: String,
    /// Its default as written (before substitution).
    pub default: String,
    /// Its description, if given.
    pub description: Option<String>,
    /// Whether `--set` changed it.
    pub overridden: bool,
}

/// The built-in variables, which a configuration cannot redefine.
pub const BUILTINS: &[&str] = &["config_dir", "config_file", "launch_stamp"];

struct VarDef {
    raw: String,
    loc: Loc,
    path: String,
    description: Option<String>,
    overridden: bool,
    /// No default: `--set` must give it.
    required: bool,
}

/// The variables and the `${...}` substitution: `${name}`, `${env:NAME}`,
/// `${env:NAME:-default}`; `$${` writes a literal `${`.
pub struct Variables {
    defs: Vec<(String, VarDef)>,
    builtins: HashMap<String, String>,
    resolved: HashMap<String, String>,
}

impl Variables {
    fn index(&self, name: &str) -> Option<usize> {
        self.defs.iter().position(|(n, _)| n == name)
    }

    /// Substitutes `raw`, resolving variables (with cycle detection through `stack`).
    fn expand(&self, raw: &str, stack: &mut Vec<String>) -> Result<String, String> {
        let mut out = String::with_capacity(raw.len());
        let mut rest = raw;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            if let Some(a) = after.strip_prefix("${") {
                out.push_str("${");
                rest = a;
                continue;
            }
            let Some(body) = after.strip_prefix('{') else {
                out.push('$');
                rest = after;
                continue;
            };
            let Some(end) = body.find('}') else {
                return Err(format!("`${{` without a closing `}}` in `{raw}`"));
            };
            let expr = &body[..end];
            rest = &body[end + 1..];
            out.push_str(&self.lookup(expr, stack)?);
        }
        out.push_str(rest);
        Ok(out)
    }

    fn lookup(&self, expr: &str, stack: &mut Vec<String>) -> Result<String, String> {
        if let Some(env) = expr.strip_prefix("env:") {
            let (name, default) = match env.split_once(":-") {
                Some((n, d)) => (n, Some(d)),
                None => (env, None),
            };
            return match (std::env::var(name), default) {
                (Ok(v), _) => Ok(v),
                (Err(_), Some(d)) => self.expand(d, stack),
                (Err(_), None) => Err(format!(
                    "the environment variable {name} is not set (write ${{env:{name}:-DEFAULT}} for a default)"
                )),
            };
        }
        if let Some(v) = self.builtins.get(expr) {
            return Ok(v.clone());
        }
        if let Some(v) = self.resolved.get(expr) {
            return Ok(v.clone());
        }
        let Some(i) = self.index(expr) else {
            let mut known: Vec<&str> = self.defs.iter().map(|(n, _)| n.as_str()).collect();
            known.extend(BUILTINS);
            return Err(format!(
                "unknown variable `{expr}` (variables: {})",
                known.join(", ")
            ));
        };
        if stack.iter().any(|s| s == expr) {
            stack.push(expr.to_string());
            return Err(format!(
                "variables refer to each other in a cycle: {}",
                stack.join(" -> ")
            ));
        }
        stack.push(expr.to_string());
        let v = self.expand(&self.defs[i].1.raw, stack);
        stack.pop();
        v
    }
}

impl Substitute for Variables {
    fn substitute(&self, raw: &str) -> Result<String, String> {
        self.expand(raw, &mut Vec::new())
    }
}

/// A `--set` override as parsed.
#[derive(Debug, Clone, PartialEq)]
struct SetArg {
    arg: String,
    key: Vec<String>,
    append: bool,
    value: String,
}

fn parse_set(arg: &str) -> Result<SetArg, String> {
    let Some((k, v)) = arg.split_once('=') else {
        return Err("expected KEY=VALUE (a variable, or NODE.KEY for a node's field)".into());
    };
    let (k, append) = match k.strip_suffix('+') {
        Some(k) => (k, true),
        None => (k, false),
    };
    let key: Vec<String> = k.split('.').map(str::to_string).collect();
    if key.iter().any(|s| s.is_empty()) {
        return Err(format!("`{k}` is not a key (empty part)"));
    }
    Ok(SetArg {
        arg: arg.to_string(),
        key,
        append,
        value: v.to_string(),
    })
}

/// A configuration read, with its variables resolved and `--set` applied, checked as a whole.
#[derive(Debug, Clone)]
pub struct Config {
    /// The file it was read from.
    pub file: PathBuf,
    /// `name` (default: the file name without `.yaml`).
    pub name: String,
    /// `description`.
    pub description: Option<String>,
    /// The variables, in file order, with their final values.
    pub variables: Vec<Variable>,
    /// `ros_domain` (`None`: the caller's ROS_DOMAIN_ID).
    pub ros_domain: Option<u32>,
    /// `environment` for every node, in order.
    pub environment: Vec<(String, String)>,
    /// The nodes, in file order.
    pub nodes: Vec<NodeConfig>,
}

/// What `--set` and the built-in variables need besides the file.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// `--set` arguments, in order.
    pub sets: Vec<String>,
    /// The value of `${launch_stamp}` (`YYYY_MM_DD-HH_MM_SS`, local time, as rosbag2 names bags).
    pub launch_stamp: String,
}

impl Config {
    /// Reads and checks a configuration file.
    pub fn load(file: &Path, opts: &LoadOptions) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(file).map_err(|e| {
            ConfigError::new(file, None, None, format!("cannot read the file: {e}"))
        })?;
        Config::parse(&text, file, opts)
    }

    /// Parses and checks a configuration from its text (`file` names it in errors and gives
    /// `${config_dir}`).
    pub fn parse(text: &str, file: &Path, opts: &LoadOptions) -> Result<Config, ConfigError> {
        let mut root = yaml::parse(text, None)
            .map_err(|e| ConfigError::new(file, Some(&e.loc), None, e.message))?;
        if !matches!(root.kind, Kind::Map(_)) {
            return Err(ConfigError::new(
                file,
                Some(&root.loc),
                None,
                format!(
                    "a launch configuration is a mapping (name, variables, nodes, ...), got {}",
                    root.shape()
                ),
            ));
        }
        let sets = opts
            .sets
            .iter()
            .map(|a| {
                parse_set(a).map_err(|m| {
                    ConfigError::new(file, Some(&Loc::Set { arg: a.clone() }), None, m)
                })
            })
            .collect::<Result<Vec<_>, _>>()?;

        let mut vars = read_variables(&root, file, opts)?;
        // Variable overrides first: node names may use variables.
        let mut field_sets = Vec::new();
        for s in sets {
            if s.key.len() == 1 && !s.append {
                let name = &s.key[0];
                if BUILTINS.contains(&name.as_str()) {
                    return Err(ConfigError::new(
                        file,
                        Some(&Loc::Set { arg: s.arg.clone() }),
                        Some(name),
                        format!("`{name}` is a built-in variable and cannot be set"),
                    ));
                }
                if let Some(i) = vars.index(name) {
                    let d = &mut vars.defs[i].1;
                    d.raw = s.value.clone();
                    d.loc = Loc::Set { arg: s.arg.clone() };
                    d.overridden = true;
                    continue;
                }
            }
            field_sets.push(s);
        }
        let variables = resolve_variables(&mut vars, file)?;
        for s in &field_sets {
            apply_set(&mut root, s, &vars, file)?;
        }

        let fc: FileConfig =
            from_node(&root, "", &vars).map_err(|e| ConfigError::from_de(file, e))?;
        let name = fc.name.unwrap_or_else(|| {
            file.file_name()
                .and_then(|n| n.to_str())
                .map(|n| {
                    n.trim_end_matches(".yaml")
                        .trim_end_matches(".yml")
                        .to_string()
                })
                .unwrap_or_else(|| "launch".into())
        });
        let environment = check_environment(&fc.environment, file)?;
        let cfg = Config {
            file: file.to_path_buf(),
            name,
            description: fc.description,
            variables,
            ros_domain: fc.ros_domain.map(|d| d.value.0),
            environment,
            nodes: fc.nodes.value,
        };
        if cfg.nodes.is_empty() {
            return Err(ConfigError::new(
                file,
                Some(&fc.nodes.loc),
                Some("nodes"),
                "no nodes: the list is empty",
            ));
        }
        cfg.check()?;
        Ok(cfg)
    }

    fn err<T>(&self, at: &Located<T>, msg: impl Into<String>) -> ConfigError {
        ConfigError::new(&self.file, Some(&at.loc), Some(&at.path), msg)
    }

    /// Whether node `i` is enabled.
    pub fn enabled(&self, i: usize) -> bool {
        self.nodes[i].enabled.unwrap_or(true)
    }

    /// The index of the node named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name.value == name)
    }

    fn check(&self) -> Result<(), ConfigError> {
        let mut seen: HashMap<&str, &Located<String>> = HashMap::new();
        for n in &self.nodes {
            let name = &n.name;
            if !valid_label(&name.value) {
                return Err(self.err(
                    name,
                    format!(
                        "`{}` is not a valid node name: letters, digits and `_` (a ROS node name), starting with a letter or `_`{}",
                        name.value,
                        if name.value.contains('-') { "; `-` is not allowed in ROS names, use `_`" } else { "" }
                    ),
                ));
            }
            if let Some(first) = seen.insert(&name.value, name) {
                return Err(self.err(
                    name,
                    format!(
                        "two nodes are named `{}` (the first at {})",
                        name.value, first.loc
                    ),
                ));
            }
            match (&n.node, &n.command) {
                (Some(_), Some(c)) => {
                    return Err(self.err(c, "give either `node` or `command`, not both"));
                }
                (None, None) => {
                    return Err(self.err(
                        name,
                        format!(
                            "node `{}` has neither `node` (one of wing-deploy-sim, mavlink-bridge, uav-sim, recorder) nor `command`",
                            name.value
                        ),
                    ));
                }
                (None, Some(c)) => {
                    let Some(first) = c.value.first() else {
                        return Err(self.err(c, "`command` is empty"));
                    };
                    if first == "launch" {
                        return Err(self.err(
                            c,
                            "`morphwing launch` cannot be started by a launch: put its nodes in this configuration",
                        ));
                    }
                    if first.is_empty() {
                        return Err(self.err(c, "the program name is empty"));
                    }
                }
                (Some(_), None) => {}
            }
            let is_ros = self.is_ros(n);
            if !is_ros {
                let what = match (&n.node, &n.command) {
                    (Some(k), _) => format!("`{}` is not a ROS node", k.value.as_str()),
                    (_, Some(c)) => format!(
                        "`{}` is not a ROS node{}",
                        c.value.join(" "),
                        if morphwing_subcommand(&c.value[0]).is_none() {
                            " (set `ros_node: true` if it takes --ros-args)"
                        } else {
                            ""
                        }
                    ),
                    _ => String::new(),
                };
                let ros_key = [
                    n.namespace
                        .as_ref()
                        .map(|x| (x.loc.clone(), x.path.clone(), "namespace")),
                    n.params_file
                        .as_ref()
                        .map(|x| (x.loc.clone(), x.path.clone(), "params_file")),
                    n.parameters
                        .0
                        .first()
                        .map(|(k, _)| (k.loc.clone(), k.path.clone(), "parameters")),
                    n.remaps
                        .0
                        .first()
                        .map(|(k, _)| (k.loc.clone(), k.path.clone(), "remaps")),
                ]
                .into_iter()
                .flatten()
                .next();
                if let Some((loc, path, key)) = ros_key {
                    return Err(ConfigError::new(
                        &self.file,
                        Some(&loc),
                        Some(&path),
                        format!("{what}: `{key}` has no meaning for it"),
                    ));
                }
            }
            if let Some(ns) = &n.namespace
                && !ns.value.starts_with('/')
            {
                return Err(self.err(
                    ns,
                    format!(
                        "a namespace is absolute: `/{}`, not `{}`",
                        ns.value, ns.value
                    ),
                ));
            }
            if let Some(r) = &n.ros_node
                && (n.node.is_some()
                    || n.command
                        .as_ref()
                        .is_some_and(|c| morphwing_subcommand(&c.value[0]).is_some()))
            {
                return Err(self.err(
                    r,
                    "`ros_node` is only for commands that are not morphwing's",
                ));
            }
            check_environment(&n.environment, &self.file)?;
            let env_domain = self.environment.iter().any(|(k, _)| k == "ROS_DOMAIN_ID")
                || n.environment
                    .0
                    .iter()
                    .any(|(k, _)| k.value == "ROS_DOMAIN_ID");
            if env_domain && (n.ros_domain.is_some() || self.ros_domain.is_some()) {
                let at = n
                    .ros_domain
                    .as_ref()
                    .map(|d| (d.loc.clone(), d.path.clone()));
                let (loc, path) = at.unwrap_or((name.loc.clone(), name.path.clone()));
                return Err(ConfigError::new(
                    &self.file,
                    Some(&loc),
                    Some(&path),
                    "ROS_DOMAIN_ID is set both in `environment` and by `ros_domain`: keep one",
                ));
            }
        }
        // Dependencies: known, not itself.
        for n in &self.nodes {
            for d in &n.depends_on {
                if d.value.node == n.name.value {
                    return Err(self.err(d, format!("`{}` depends on itself", n.name.value)));
                }
                if self.index_of(&d.value.node).is_none() {
                    let names: Vec<&str> =
                        self.nodes.iter().map(|x| x.name.value.as_str()).collect();
                    return Err(self.err(
                        d,
                        format!(
                            "unknown dependency `{}` (nodes: {})",
                            d.value.node,
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        self.check_cycles()
    }

    fn check_cycles(&self) -> Result<(), ConfigError> {
        // Depth-first search; 0 = new, 1 = on the stack, 2 = done.
        let n = self.nodes.len();
        let mut mark = vec![0u8; n];
        let mut stack: Vec<(usize, usize)> = Vec::new();
        for start in 0..n {
            if mark[start] != 0 {
                continue;
            }
            stack.push((start, 0));
            mark[start] = 1;
            while let Some(&mut (v, ref mut next)) = stack.last_mut() {
                let deps = &self.nodes[v].depends_on;
                if *next < deps.len() {
                    let d = &deps[*next];
                    *next += 1;
                    let Some(w) = self.index_of(&d.value.node) else {
                        continue;
                    };
                    match mark[w] {
                        0 => {
                            mark[w] = 1;
                            stack.push((w, 0));
                        }
                        1 => {
                            let pos = stack.iter().position(|&(x, _)| x == w).unwrap_or(0);
                            let mut names: Vec<&str> = stack[pos..]
                                .iter()
                                .map(|&(x, _)| self.nodes[x].name.value.as_str())
                                .collect();
                            names.push(&self.nodes[w].name.value);
                            return Err(self.err(
                                d,
                                format!(
                                    "dependency cycle: {} (each waits for the next)",
                                    names.join(" -> ")
                                ),
                            ));
                        }
                        _ => {}
                    }
                } else {
                    mark[v] = 2;
                    stack.pop();
                }
            }
        }
        Ok(())
    }

    /// Whether a node is a ROS node (gets `--ros-args`).
    pub fn is_ros(&self, n: &NodeConfig) -> bool {
        match (&n.node, &n.command) {
            (Some(k), _) => k.value.is_ros(),
            (None, Some(c)) => match morphwing_subcommand(&c.value[0]) {
                Some(ros) => {
                    // `node uav-sim` is not a ROS node.
                    ros && !(c.value[0] == "node"
                        && c.value.get(1).map(String::as_str) == Some("uav-sim"))
                }
                None => n.ros_node.as_ref().is_some_and(|r| r.value),
            },
            (None, None) => false,
        }
    }

    /// The start order: every node after its dependencies, otherwise in file order. Disabled
    /// nodes are included (the plan leaves them out).
    pub fn start_order(&self) -> Vec<usize> {
        let n = self.nodes.len();
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        while order.len() < n {
            let Some(next) = (0..n).find(|&i| {
                !done[i]
                    && self.nodes[i]
                        .depends_on
                        .iter()
                        .all(|d| self.index_of(&d.value.node).is_none_or(|j| done[j]))
            }) else {
                break; // cycles are refused by check()
            };
            done[next] = true;
            order.push(next);
        }
        order
    }
}

/// Whether `s` is a morphwing subcommand, and if so whether it is a ROS node.
pub fn morphwing_subcommand(s: &str) -> Option<bool> {
    MORPHWING_SUBCOMMANDS
        .iter()
        .find(|(n, _)| *n == s)
        .map(|(_, ros)| *ros)
}

fn valid_label(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn valid_var_name(s: &str) -> bool {
    valid_label(s)
}

fn check_environment(
    env: &Ordered<String>,
    file: &Path,
) -> Result<Vec<(String, String)>, ConfigError> {
    let mut out = Vec::new();
    for (k, v) in &env.0 {
        if k.value.is_empty() || k.value.contains('=') || k.value.contains('\0') {
            return Err(ConfigError::new(
                file,
                Some(&k.loc),
                Some(&k.path),
                format!("`{}` is not an environment variable name", k.value),
            ));
        }
        if v.contains('\0') {
            return Err(ConfigError::new(
                file,
                Some(&k.loc),
                Some(&k.path),
                "an environment value cannot hold a NUL character",
            ));
        }
        out.push((k.value.clone(), v.clone()));
    }
    Ok(out)
}

fn read_variables(root: &Node, file: &Path, opts: &LoadOptions) -> Result<Variables, ConfigError> {
    let config_dir = file
        .canonicalize()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .or_else(|| file.parent().map(Path::to_path_buf))
        .unwrap_or_default();
    let config_file = file.canonicalize().unwrap_or_else(|_| file.to_path_buf());
    let mut builtins = HashMap::new();
    builtins.insert("config_dir".to_string(), config_dir.display().to_string());
    builtins.insert("config_file".to_string(), config_file.display().to_string());
    builtins.insert("launch_stamp".to_string(), opts.launch_stamp.clone());
    let mut defs = Vec::new();
    if let Some(vnode) = root.get("variables") {
        let entries: &[(Node, Node)] = match &vnode.kind {
            Kind::Map(e) => e,
            _ if vnode.is_null() => &[],
            _ => {
                return Err(ConfigError::new(
                    file,
                    Some(&vnode.loc),
                    Some("variables"),
                    format!("expected a mapping of NAME: DEFAULT, got {}", vnode.shape()),
                ));
            }
        };
        for (k, v) in entries {
            let name = k.as_scalar().unwrap_or_default().to_string();
            let path = format!("variables.{name}");
            if !valid_var_name(&name) {
                return Err(ConfigError::new(
                    file,
                    Some(&k.loc),
                    Some(&path),
                    format!("`{name}` is not a variable name (letters, digits, `_`)"),
                ));
            }
            if BUILTINS.contains(&name.as_str()) {
                return Err(ConfigError::new(
                    file,
                    Some(&k.loc),
                    Some(&path),
                    format!("`{name}` is a built-in variable"),
                ));
            }
            let (raw, description, loc, required) = match &v.kind {
                Kind::Scalar(s, _) if !v.is_null() => (s.clone(), None, v.loc.clone(), false),
                Kind::Scalar(..) => (String::new(), None, v.loc.clone(), true),
                Kind::Map(_) => {
                    #[derive(Deserialize)]
                    #[serde(deny_unknown_fields)]
                    struct Spec {
                        default: Option<YamlText>,
                        description: Option<String>,
                    }
                    let spec: Spec = from_node(v, &path, &crate::de::Verbatim)
                        .map_err(|e| ConfigError::from_de(file, e))?;
                    let raw = match spec.default {
                        Some(YamlText::Scalar { text, .. }) => text,
                        Some(YamlText::List(_)) => {
                            return Err(ConfigError::new(
                                file,
                                v.get("default").map(|d| &d.loc),
                                Some(&format!("{path}.default")),
                                "a variable is text, not a list",
                            ));
                        }
                        None => String::new(),
                    };
                    let required = match v.get("default") {
                        None => true,
                        Some(d) => d.is_null(),
                    };
                    let loc = v.get("default").map_or(v.loc.clone(), |d| d.loc.clone());
                    (raw, spec.description, loc, required)
                }
                Kind::Seq(_) => {
                    return Err(ConfigError::new(
                        file,
                        Some(&v.loc),
                        Some(&path),
                        "a variable is text, not a list",
                    ));
                }
            };
            defs.push((
                name,
                VarDef {
                    raw,
                    loc,
                    path,
                    description,
                    overridden: false,
                    required,
                },
            ));
        }
    }
    Ok(Variables {
        defs,
        builtins,
        resolved: HashMap::new(),
    })
}

fn resolve_variables(vars: &mut Variables, file: &Path) -> Result<Vec<Variable>, ConfigError> {
    let mut out = Vec::new();
    let mut resolved = HashMap::new();
    for (name, d) in &vars.defs {
        if d.required && !d.overridden {
            return Err(ConfigError::new(
                file,
                Some(&d.loc),
                Some(&d.path),
                format!(
                    "the variable `{name}` has no default and must be given: --set {name}=VALUE (or {name}:=VALUE){}",
                    d.description
                        .as_ref()
                        .map(|x| format!(" ({x})"))
                        .unwrap_or_default()
                ),
            ));
        }
        let mut stack = vec![name.clone()];
        let value = vars
            .expand(&d.raw, &mut stack)
            .map_err(|m| ConfigError::new(file, Some(&d.loc), Some(&d.path), m))?;
        resolved.insert(name.clone(), value.clone());
        out.push(Variable {
            name: name.clone(),
            value,
            default: d.raw.clone(),
            description: d.description.clone(),
            overridden: d.overridden,
        });
    }
    vars.resolved = resolved;
    Ok(out)
}

/// The top-level keys a `--set` may change directly.
const TOP_KEYS: &[&str] = &["name", "description", "ros_domain", "environment"];

fn apply_set(
    root: &mut Node,
    s: &SetArg,
    vars: &Variables,
    file: &Path,
) -> Result<(), ConfigError> {
    let loc = Loc::Set { arg: s.arg.clone() };
    let err = |key: &str, m: String| ConfigError::new(file, Some(&loc), Some(key), m);
    let value = yaml::parse(&s.value, Some(&loc)).map_err(|e| err(&s.key.join("."), e.message))?;
    let first = &s.key[0];
    // A node's field?
    let node_names: Vec<(usize, String)> = match root.get("nodes").map(|n| &n.kind) {
        Some(Kind::Seq(items)) => items
            .iter()
            .enumerate()
            .filter_map(|(i, it)| {
                let raw = it.get("name")?.as_scalar()?;
                Some((i, vars.substitute(raw).unwrap_or_else(|_| raw.to_string())))
            })
            .collect(),
        _ => Vec::new(),
    };
    if let Some((i, _)) = node_names.iter().find(|(_, n)| n == first) {
        if s.key.len() == 1 {
            return Err(err(
                first,
                format!("`{first}` is a node: say which field, e.g. `{first}.enabled=false`"),
            ));
        }
        let Some(Node {
            kind: Kind::Seq(items),
            ..
        }) = root.get_mut("nodes")
        else {
            return Err(err(first, "no nodes".into()));
        };
        let target = &mut items[*i];
        if s.key[1] == "name" {
            return Err(err(
                &s.key.join("."),
                "a node's name cannot be changed with --set".into(),
            ));
        }
        return set_path(target, &s.key, 1, value, s.append, &loc)
            .map_err(|m| err(&s.key.join("."), m));
    }
    if TOP_KEYS.contains(&first.as_str()) {
        return set_path(root, &s.key, 0, value, s.append, &loc)
            .map_err(|m| err(&s.key.join("."), m));
    }
    let vnames: Vec<&str> = vars.defs.iter().map(|(n, _)| n.as_str()).collect();
    let nnames: Vec<&str> = node_names.iter().map(|(_, n)| n.as_str()).collect();
    Err(err(
        first,
        format!(
            "`{first}` is neither a variable ({}) nor a node ({}) nor a top-level key ({})",
            if vnames.is_empty() {
                "none".to_string()
            } else {
                vnames.join(", ")
            },
            nnames.join(", "),
            TOP_KEYS.join(", ")
        ),
    ))
}

/// Sets (or appends to, `append`) the value at `full[depth..]` under `node`; `full[..depth]` is
/// the key path of `node`, for messages.
fn set_path(
    node: &mut Node,
    full: &[String],
    depth: usize,
    value: Node,
    append: bool,
    loc: &Loc,
) -> Result<(), String> {
    let here = full[..depth].join(".");
    let Some(head) = full.get(depth) else {
        if append {
            if node.is_null() {
                node.kind = Kind::Seq(Vec::new());
            }
            let Kind::Seq(items) = &mut node.kind else {
                return Err(format!(
                    "`+=` appends to a list, and `{here}` is {}",
                    node.shape()
                ));
            };
            match value.kind {
                Kind::Seq(more) => items.extend(more),
                _ => items.push(value),
            }
        } else {
            *node = value;
        }
        return Ok(());
    };
    if node.is_null() {
        *node = Node::map(loc.clone());
    }
    match &mut node.kind {
        Kind::Map(entries) => {
            if let Some((_, v)) = entries
                .iter_mut()
                .find(|(k, _)| k.as_scalar() == Some(head.as_str()))
            {
                return set_path(v, full, depth + 1, value, append, loc);
            }
            let mut child = Node::scalar("", Style::Plain, loc.clone());
            set_path(&mut child, full, depth + 1, value, append, loc)?;
            entries.push((Node::scalar(head.clone(), Style::Plain, loc.clone()), child));
            Ok(())
        }
        Kind::Seq(items) => {
            let Ok(i) = head.parse::<usize>() else {
                return Err(format!(
                    "`{here}` is a list: give an index (`{here}.0`), or append with `{here}+=`"
                ));
            };
            let len = items.len();
            let Some(item) = items.get_mut(i) else {
                return Err(format!(
                    "index {i} is past the end of `{here}` ({len} items); append with `{here}+=`"
                ));
            };
            set_path(item, full, depth + 1, value, append, loc)
        }
        Kind::Scalar(text, _) => Err(format!(
            "`{here}` is `{text}` (a scalar): set it whole instead, e.g. `--set {here}={{{head}: ...}}`"
        )),
    }
}

/// The variables as a sorted map (for JSON output).
pub fn variables_map(vars: &[Variable]) -> BTreeMap<String, String> {
    vars.iter()
        .map(|v| (v.name.clone(), v.value.clone()))
        .collect()
}
