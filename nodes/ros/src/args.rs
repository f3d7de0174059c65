//! `--ros-args` parsing as rcl does it (rcl/src/rcl/arguments.c): remapping rules, parameter
//! assignments, parameter files and log levels, with an error naming any argument rcl would also
//! refuse.
//!
//! Our own clap options stay in front of the first `--ros-args`; everything from `--ros-args` to
//! a lone `--` (or the end) belongs to ROS. Several `--ros-args` sections are allowed, as in rcl.

use std::path::PathBuf;

use crate::params::{ParamValue, parse_param_value};

/// A remapping rule `[node:]from:=to` given with `-r`/`--remap`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Node name the rule is limited to (`node:from:=to`), if any.
    pub node: Option<String>,
    /// The name matched (after expansion against the node's namespace), or the special
    /// `__ns`, `__node`/`__name`.
    pub from: String,
    /// The replacement.
    pub to: String,
}

/// A parameter assignment `[node:]name:=value` given with `-p`/`--param`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamAssignment {
    /// Node name the assignment is limited to, if any.
    pub node: Option<String>,
    /// Parameter name.
    pub name: String,
    /// Value, parsed as YAML like rcl does.
    pub value: ParamValue,
}

/// A log-level setting given with `--log-level [logger:=]level`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLevel {
    /// The logger the level applies to (`None` = the default level).
    pub logger: Option<String>,
    /// One of debug, info, warn, error, fatal (rcl's names; case-insensitive on input).
    pub level: String,
}

/// Everything found in the `--ros-args` sections of a command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// Remapping rules, in command-line order.
    pub remaps: Vec<Remap>,
    /// Parameter assignments, in command-line order (later ones win).
    pub params: Vec<ParamAssignment>,
    /// Parameter files, in command-line order (assignments with `-p` win over them).
    pub params_files: Vec<PathBuf>,
    /// Log levels.
    pub log_levels: Vec<LogLevel>,
    /// `--enclave` value (accepted for compatibility; morphwing runs without DDS security).
    pub enclave: Option<String>,
    /// `--disable-rosout-logs` was given.
    pub disable_rosout_logs: bool,
    /// `--disable-stdout-logs` was given.
    pub disable_stdout_logs: bool,
    /// Whether any `--ros-args` section was present.
    pub present: bool,
}

/// An error in the `--ros-args` part of a command line.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum RosArgsError {
    /// A flag that needs a value came last.
    #[error("--ros-args: '{0}' needs a value")]
    MissingValue(String),
    /// A remap rule without `:=`.
    #[error("--ros-args: bad remapping rule '{0}' (expected [node:]from:=to)")]
    BadRemap(String),
    /// A parameter assignment without `:=` or with a value that is not valid YAML.
    #[error("--ros-args: bad parameter assignment '{arg}': {reason}")]
    BadParam {
        /// The argument.
        arg: String,
        /// Why it was refused.
        reason: String,
    },
    /// A log level that rcl does not know.
    #[error("--ros-args: unknown log level '{0}' (expected debug, info, warn, error or fatal)")]
    BadLogLevel(String),
    /// Any argument rcl does not know.
    #[error(
        "--ros-args: unknown ROS argument '{0}' (known: -r/--remap, -p/--param, --params-file, \
         --log-level, -e/--enclave, --disable-rosout-logs, --disable-stdout-logs, \
         --disable-external-lib-logs, --log-config-file, --log-file-name)"
    )]
    Unknown(String),
}

/// Splits a command line into the arguments for our own parser (program name first) and the ROS
/// arguments, and parses the latter.
pub fn split_ros_args<I, S>(args: I) -> Result<(Vec<String>, RosArgs), RosArgsError>
where
    I: IntoIterator<Item = S>,
    S: Into<String>,
{
    let mut ours = Vec::new();
    let mut ros = RosArgs::default();
    let mut it = args.into_iter().map(Into::into).peekable();
    let mut in_ros = false;
    while let Some(a) = it.next() {
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
                ros.present = true;
            } else {
                ours.push(a);
            }
            continue;
        }
        let mut value = |flag: &str| -> Result<String, RosArgsError> {
            it.next()
                .ok_or_else(|| RosArgsError::MissingValue(flag.to_string()))
        };
        match a.as_str() {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-r" | "--remap" => ros.remaps.push(parse_remap(&value(&a)?)?),
            "-p" | "--param" => ros.params.push(parse_param(&value(&a)?)?),
            "--params-file" => ros.params_files.push(PathBuf::from(value(&a)?)),
            "--log-level" => ros.log_levels.push(parse_log_level(&value(&a)?)?),
            "-e" | "--enclave" => ros.enclave = Some(value(&a)?),
            "--log-config-file" | "--log-file-name" => {
                value(&a)?;
            }
            "--disable-rosout-logs" => ros.disable_rosout_logs = true,
            "--enable-rosout-logs" => ros.disable_rosout_logs = false,
            "--disable-stdout-logs" => ros.disable_stdout_logs = true,
            "--enable-stdout-logs" => ros.disable_stdout_logs = false,
            "--disable-external-lib-logs" | "--enable-external-lib-logs" => {}
            other => return Err(RosArgsError::Unknown(other.to_string())),
        }
    }
    Ok((ours, ros))
}

fn split_node_prefix(s: &str) -> (Option<String>, &str) {
    // `node:from:=to`: a ':' before the ':=' that is not part of it.
    let assign = s.find(":=").unwrap_or(s.len());
    match s[..assign].find(':') {
        Some(i) => (Some(s[..i].to_string()), &s[i + 1..]),
        None => (None, s),
    }
}

fn parse_remap(s: &str) -> Result<Remap, RosArgsError> {
    let (node, rule) = split_node_prefix(s);
    let (from, to) = rule
        .split_once(":=")
        .ok_or_else(|| RosArgsError::BadRemap(s.to_string()))?;
    if from.is_empty() || to.is_empty() {
        return Err(RosArgsError::BadRemap(s.to_string()));
    }
    Ok(Remap {
        node,
        from: from.to_string(),
        to: to.to_string(),
    })
}

fn parse_param(s: &str) -> Result<ParamAssignment, RosArgsError> {
    let (node, rule) = split_node_prefix(s);
    let (name, value) = rule
        .split_once(":=")
        .ok_or_else(|| RosArgsError::BadParam {
            arg: s.to_string(),
            reason: "expected name:=value".into(),
        })?;
    if name.is_empty() {
        return Err(RosArgsError::BadParam {
            arg: s.to_string(),
            reason: "empty parameter name".into(),
        });
    }
    let value = parse_param_value(value).map_err(|reason| RosArgsError::BadParam {
        arg: s.to_string(),
        reason,
    })?;
    Ok(ParamAssignment {
        node,
        name: name.to_string(),
        value,
    })
}

fn parse_log_level(s: &str) -> Result<LogLevel, RosArgsError> {
    let (logger, level) = match s.split_once(":=") {
        Some((l, v)) => (Some(l.to_string()), v),
        None => (None, s),
    };
    let level = level.to_ascii_lowercase();
    let level = match level.as_str() {
        "debug" | "info" | "warn" | "error" | "fatal" => level,
        "warning" => "warn".to_string(),
        _ => return Err(RosArgsError::BadLogLevel(s.to_string())),
    };
    Ok(LogLevel { logger, level })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_ours_from_ros() {
        let (ours, ros) = split_ros_args([
            "morphwing",
            "node",
            "x",
            "--rate",
            "5",
            "--ros-args",
            "-r",
            "__ns:=/a",
            "-r",
            "chatter:=/b/c",
            "-p",
            "rate_hz:=20.5",
            "--params-file",
            "p.yaml",
            "--log-level",
            "debug",
            "--",
            "--tail",
        ])
        .unwrap();
        assert_eq!(ours, ["morphwing", "node", "x", "--rate", "5", "--tail"]);
        assert!(ros.present);
        assert_eq!(ros.remaps.len(), 2);
        assert_eq!(ros.remaps[0].from, "__ns");
        assert_eq!(ros.remaps[1].to, "/b/c");
        assert_eq!(ros.params[0].value, ParamValue::Double(20.5));
        assert_eq!(ros.params_files, [PathBuf::from("p.yaml")]);
        assert_eq!(ros.log_levels[0].level, "debug");
    }

    #[test]
    fn node_prefixed_rules() {
        let (_, ros) = split_ros_args([
            "x",
            "--ros-args",
            "-r",
            "talker:chatter:=foo",
            "-p",
            "n:a:=1",
        ])
        .unwrap();
        assert_eq!(ros.remaps[0].node.as_deref(), Some("talker"));
        assert_eq!(ros.remaps[0].from, "chatter");
        assert_eq!(ros.params[0].node.as_deref(), Some("n"));
        assert_eq!(ros.params[0].value, ParamValue::Integer(1));
    }

    #[test]
    fn errors_name_the_argument() {
        assert_eq!(
            split_ros_args(["x", "--ros-args", "--frobnicate"]).unwrap_err(),
            RosArgsError::Unknown("--frobnicate".into())
        );
        assert_eq!(
            split_ros_args(["x", "--ros-args", "-r", "nonsense"]).unwrap_err(),
            RosArgsError::BadRemap("nonsense".into())
        );
        assert!(matches!(
            split_ros_args(["x", "--ros-args", "-p", "a:=[1, "]).unwrap_err(),
            RosArgsError::BadParam { .. }
        ));
        assert_eq!(
            split_ros_args(["x", "--ros-args", "-r"]).unwrap_err(),
            RosArgsError::MissingValue("-r".into())
        );
        assert_eq!(
            split_ros_args(["x", "--ros-args", "--log-level", "loud"]).unwrap_err(),
            RosArgsError::BadLogLevel("loud".into())
        );
    }

    #[test]
    fn several_sections() {
        let (ours, ros) = split_ros_args([
            "x",
            "--ros-args",
            "-p",
            "a:=1",
            "--",
            "mid",
            "--ros-args",
            "-p",
            "b:=true",
        ])
        .unwrap();
        assert_eq!(ours, ["x", "mid"]);
        assert_eq!(ros.params[1].value, ParamValue::Bool(true));
    }
}
