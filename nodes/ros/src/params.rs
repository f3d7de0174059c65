//! ROS 2 parameters: values, the YAML syntax of `-p name:=value`, and the ROS 2 parameter file
//! format (`--params-file`), including node-name wildcards (`/**`, `*`) and nested namespaces.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ros2_client::ParameterValue;

/// A parameter value, as the rcl_interfaces ParameterValue types.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `PARAMETER_BOOL`.
    Bool(bool),
    /// `PARAMETER_INTEGER`.
    Integer(i64),
    /// `PARAMETER_DOUBLE`.
    Double(f64),
    /// `PARAMETER_STRING`.
    String(String),
    /// `PARAMETER_BYTE_ARRAY`.
    ByteArray(Vec<u8>),
    /// `PARAMETER_BOOL_ARRAY`.
    BoolArray(Vec<bool>),
    /// `PARAMETER_INTEGER_ARRAY`.
    IntegerArray(Vec<i64>),
    /// `PARAMETER_DOUBLE_ARRAY`.
    DoubleArray(Vec<f64>),
    /// `PARAMETER_STRING_ARRAY`.
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The rcl_interfaces type name of the value (`bool`, `integer`, ...), for error messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::ByteArray(_) => "byte_array",
            ParamValue::BoolArray(_) => "bool_array",
            ParamValue::IntegerArray(_) => "integer_array",
            ParamValue::DoubleArray(_) => "double_array",
            ParamValue::StringArray(_) => "string_array",
        }
    }

    /// The value as f64 (integers widen), if numeric.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Double(v) => Some(*v),
            ParamValue::Integer(v) => Some(*v as f64),
            _ => None,
        }
    }

    /// The value as i64, if an integer.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            ParamValue::Integer(v) => Some(*v),
            _ => None,
        }
    }

    /// The value as bool, if a bool.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            ParamValue::Bool(v) => Some(*v),
            _ => None,
        }
    }

    /// The value as a string slice, if a string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            ParamValue::String(v) => Some(v),
            _ => None,
        }
    }

    /// Converts a YAML value the way rcl's parameter parser does (homogeneous arrays; an array
    /// mixing integers and doubles becomes a double array).
    pub fn from_yaml(v: &serde_yaml::Value) -> Result<ParamValue, String> {
        use serde_yaml::Value as Y;
        Ok(match v {
            Y::Bool(b) => ParamValue::Bool(*b),
            Y::Number(n) => {
                if let Some(i) = n.as_i64() {
                    ParamValue::Integer(i)
                } else if let Some(f) = n.as_f64() {
                    ParamValue::Double(f)
                } else {
                    return Err(format!("number {n} out of range"));
                }
            }
            Y::String(s) => ParamValue::String(s.clone()),
            Y::Sequence(items) => {
                if items.is_empty() {
                    return Err("empty arrays have no type; give at least one element".into());
                }
                let vals: Vec<ParamValue> = items
                    .iter()
                    .map(ParamValue::from_yaml)
                    .collect::<Result<_, _>>()?;
                if vals.iter().all(|v| matches!(v, ParamValue::Bool(_))) {
                    ParamValue::BoolArray(vals.iter().filter_map(ParamValue::as_bool).collect())
                } else if vals.iter().all(|v| matches!(v, ParamValue::Integer(_))) {
                    ParamValue::IntegerArray(vals.iter().filter_map(ParamValue::as_i64).collect())
                } else if vals
                    .iter()
                    .all(|v| matches!(v, ParamValue::Integer(_) | ParamValue::Double(_)))
                {
                    ParamValue::DoubleArray(vals.iter().filter_map(ParamValue::as_f64).collect())
                } else if vals.iter().all(|v| matches!(v, ParamValue::String(_))) {
                    ParamValue::StringArray(
                        vals.iter()
                            .filter_map(|v| v.as_str().map(str::to_string))
                            .collect(),
                    )
                } else {
                    return Err("array elements must all have the same type".into());
                }
            }
            Y::Null => return Err("null is not a parameter value".into()),
            Y::Mapping(_) => return Err("a mapping is not a parameter value".into()),
            Y::Tagged(t) => return ParamValue::from_yaml(&t.value),
        })
    }

    /// The value as YAML (for logs and `--params-file` output).
    pub fn to_yaml(&self) -> serde_yaml::Value {
        use serde_yaml::Value as Y;
        match self {
            ParamValue::Bool(b) => Y::Bool(*b),
            ParamValue::Integer(i) => Y::Number((*i).into()),
            ParamValue::Double(f) => Y::Number((*f).into()),
            ParamValue::String(s) => Y::String(s.clone()),
            ParamValue::ByteArray(v) => {
                Y::Sequence(v.iter().map(|b| Y::Number((*b).into())).collect())
            }
            ParamValue::BoolArray(v) => Y::Sequence(v.iter().map(|b| Y::Bool(*b)).collect()),
            ParamValue::IntegerArray(v) => {
                Y::Sequence(v.iter().map(|b| Y::Number((*b).into())).collect())
            }
            ParamValue::DoubleArray(v) => {
                Y::Sequence(v.iter().map(|b| Y::Number((*b).into())).collect())
            }
            ParamValue::StringArray(v) => {
                Y::Sequence(v.iter().map(|b| Y::String(b.clone())).collect())
            }
        }
    }
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Bool(v) => write!(f, "{v}"),
            ParamValue::Integer(v) => write!(f, "{v}"),
            ParamValue::Double(v) => write!(f, "{v}"),
            ParamValue::String(v) => write!(f, "{v:?}"),
            other => write!(
                f,
                "{}",
                serde_yaml::to_string(&other.to_yaml())
                    .unwrap_or_default()
                    .trim_end()
                    .replace('\n', " ")
            ),
        }
    }
}

impl From<ParamValue> for ParameterValue {
    fn from(v: ParamValue) -> Self {
        match v {
            ParamValue::Bool(b) => ParameterValue::Boolean(b),
            ParamValue::Integer(i) => ParameterValue::Integer(i),
            ParamValue::Double(d) => ParameterValue::Double(d),
            ParamValue::String(s) => ParameterValue::String(s),
            ParamValue::ByteArray(v) => ParameterValue::ByteArray(v),
            ParamValue::BoolArray(v) => ParameterValue::BooleanArray(v),
            ParamValue::IntegerArray(v) => ParameterValue::IntegerArray(v),
            ParamValue::DoubleArray(v) => ParameterValue::DoubleArray(v),
            ParamValue::StringArray(v) => ParameterValue::StringArray(v),
        }
    }
}

impl TryFrom<&ParameterValue> for ParamValue {
    type Error = ();
    fn try_from(v: &ParameterValue) -> Result<Self, ()> {
        Ok(match v {
            ParameterValue::NotSet => return Err(()),
            ParameterValue::Boolean(b) => ParamValue::Bool(*b),
            ParameterValue::Integer(i) => ParamValue::Integer(*i),
            ParameterValue::Double(d) => ParamValue::Double(*d),
            ParameterValue::String(s) => ParamValue::String(s.clone()),
            ParameterValue::ByteArray(v) => ParamValue::ByteArray(v.clone()),
            ParameterValue::BooleanArray(v) => ParamValue::BoolArray(v.clone()),
            ParameterValue::IntegerArray(v) => ParamValue::IntegerArray(v.clone()),
            ParameterValue::DoubleArray(v) => ParamValue::DoubleArray(v.clone()),
            ParameterValue::StringArray(v) => ParamValue::StringArray(v.clone()),
        })
    }
}

/// Parses the value of `-p name:=value` as rcl does: as a YAML scalar or flow sequence.
pub fn parse_param_value(text: &str) -> Result<ParamValue, String> {
    let y: serde_yaml::Value =
        serde_yaml::from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
    if matches!(y, serde_yaml::Value::Null) {
        // An empty value is an empty string, as rcl treats `name:=`.
        if text.trim().is_empty() {
            return Ok(ParamValue::String(String::new()));
        }
    }
    ParamValue::from_yaml(&y)
}

/// An error in a parameter file, naming the file and where in it.
#[derive(Debug, thiserror::Error)]
pub enum ParamsFileError {
    /// The file could not be read.
    #[error("{path}: cannot read the parameter file: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid YAML.
    #[error("{path}: {message}")]
    Yaml {
        /// The file.
        path: PathBuf,
        /// serde_yaml's message (with line and column).
        message: String,
    },
    /// The YAML does not have the ROS 2 parameter file structure, or a value is not a parameter.
    #[error("{path}: at '{at}': {message}")]
    Structure {
        /// The file.
        path: PathBuf,
        /// The key path where the problem is.
        at: String,
        /// What is wrong.
        message: String,
    },
}

/// The parameters of a parameter file: for each node-name pattern (absolute, possibly with
/// `*`/`**` wildcards), the parameter values by dotted name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamsFile {
    /// (node pattern, parameters) in file order.
    pub nodes: Vec<(String, BTreeMap<String, ParamValue>)>,
}

impl ParamsFile {
    /// Reads and parses a ROS 2 parameter file.
    pub fn read(path: &Path) -> Result<ParamsFile, ParamsFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamsFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a ROS 2 parameter file (`path` is used in error messages).
    pub fn parse(text: &str, path: &Path) -> Result<ParamsFile, ParamsFileError> {
        let y: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| ParamsFileError::Yaml {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let mut out = ParamsFile::default();
        let serde_yaml::Value::Mapping(top) = y else {
            return Err(ParamsFileError::Structure {
                path: path.to_path_buf(),
                at: "/".into(),
                message: "a parameter file is a mapping of node names to `ros__parameters`".into(),
            });
        };
        walk_nodes(path, &top, String::new(), &mut out)?;
        Ok(out)
    }

    /// The parameters that apply to the node with fully qualified name `fqn` (`/ns/name`), later
    /// entries overriding earlier ones.
    pub fn for_node(&self, fqn: &str) -> BTreeMap<String, ParamValue> {
        let mut out = BTreeMap::new();
        for (pattern, params) in &self.nodes {
            if node_pattern_matches(pattern, fqn) {
                for (k, v) in params {
                    out.insert(k.clone(), v.clone());
                }
            }
        }
        out
    }
}

fn key_str(path: &Path, at: &str, k: &serde_yaml::Value) -> Result<String, ParamsFileError> {
    match k {
        serde_yaml::Value::String(s) => Ok(s.clone()),
        serde_yaml::Value::Number(n) => Ok(n.to_string()),
        serde_yaml::Value::Bool(b) => Ok(b.to_string()),
        _ => Err(ParamsFileError::Structure {
            path: path.to_path_buf(),
            at: at.to_string(),
            message: "keys must be strings".into(),
        }),
    }
}

fn walk_nodes(
    path: &Path,
    map: &serde_yaml::Mapping,
    prefix: String,
    out: &mut ParamsFile,
) -> Result<(), ParamsFileError> {
    for (k, v) in map {
        let key = key_str(path, &prefix, k)?;
        if key == "ros__parameters" {
            let node = if prefix.is_empty() {
                "/**".to_string()
            } else if prefix.starts_with('/') {
                prefix.clone()
            } else {
                format!("/{prefix}")
            };
            let serde_yaml::Value::Mapping(pm) = v else {
                return Err(ParamsFileError::Structure {
                    path: path.to_path_buf(),
                    at: format!("{node}/ros__parameters"),
                    message: "ros__parameters must be a mapping of parameter names to values"
                        .into(),
                });
            };
            let mut params = BTreeMap::new();
            walk_params(path, pm, &node, String::new(), &mut params)?;
            out.nodes.push((node, params));
            continue;
        }
        let serde_yaml::Value::Mapping(inner) = v else {
            return Err(ParamsFileError::Structure {
                path: path.to_path_buf(),
                at: format!("{prefix}/{key}"),
                message: "expected a node name mapping containing `ros__parameters`".into(),
            });
        };
        let next = if prefix.is_empty() {
            key.clone()
        } else {
            format!(
                "{}/{}",
                prefix.trim_end_matches('/'),
                key.trim_start_matches('/')
            )
        };
        walk_nodes(path, inner, next, out)?;
    }
    Ok(())
}

fn walk_params(
    path: &Path,
    map: &serde_yaml::Mapping,
    node: &str,
    prefix: String,
    out: &mut BTreeMap<String, ParamValue>,
) -> Result<(), ParamsFileError> {
    for (k, v) in map {
        let key = key_str(path, node, k)?;
        let name = if prefix.is_empty() {
            key
        } else {
            format!("{prefix}.{key}")
        };
        if let serde_yaml::Value::Mapping(inner) = v {
            walk_params(path, inner, node, name, out)?;
        } else {
            let value = ParamValue::from_yaml(v).map_err(|message| ParamsFileError::Structure {
                path: path.to_path_buf(),
                at: format!("{node}/ros__parameters/{name}"),
                message,
            })?;
            out.insert(name, value);
        }
    }
    Ok(())
}

/// Whether a node-name pattern of a parameter file (`/ns/node`, `/**`, `/**/node`, `/*/node`)
/// matches the fully qualified node name `fqn`.
pub fn node_pattern_matches(pattern: &str, fqn: &str) -> bool {
    fn rec(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => rec(&p[1..], n) || (!n.is_empty() && rec(p, &n[1..])),
            (Some(&"*"), Some(_)) => rec(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => rec(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let p: Vec<&str> = pattern.split('/').filter(|s| !s.is_empty()).collect();
    let n: Vec<&str> = fqn.split('/').filter(|s| !s.is_empty()).collect();
    rec(&p, &n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_as_rcl() {
        assert_eq!(parse_param_value("true").unwrap(), ParamValue::Bool(true));
        assert_eq!(parse_param_value("5").unwrap(), ParamValue::Integer(5));
        assert_eq!(parse_param_value("5.0").unwrap(), ParamValue::Double(5.0));
        assert_eq!(
            parse_param_value("coupled").unwrap(),
            ParamValue::String("coupled".into())
        );
        assert_eq!(
            parse_param_value("'5'").unwrap(),
            ParamValue::String("5".into())
        );
        assert_eq!(
            parse_param_value("[1, 2]").unwrap(),
            ParamValue::IntegerArray(vec![1, 2])
        );
        assert_eq!(
            parse_param_value("[1, 2.5]").unwrap(),
            ParamValue::DoubleArray(vec![1.0, 2.5])
        );
        assert!(parse_param_value("[1, a]").is_err());
    }

    #[test]
    fn params_file_with_wildcards_and_nesting() {
        let text = r#"
/**:
  ros__parameters:
    use_sim_time: true
/wing/wing_deploy_sim:
  ros__parameters:
    units: 5
    rates:
      deploying_hz: 500.0
uav:
  mavlink_bridge:
    ros__parameters:
      url: "udpin:0.0.0.0:14550"
"#;
        let f = ParamsFile::parse(text, Path::new("p.yaml")).unwrap();
        let p = f.for_node("/wing/wing_deploy_sim");
        assert_eq!(p["use_sim_time"], ParamValue::Bool(true));
        assert_eq!(p["units"], ParamValue::Integer(5));
        assert_eq!(p["rates.deploying_hz"], ParamValue::Double(500.0));
        assert!(!p.contains_key("url"));
        let b = f.for_node("/uav/mavlink_bridge");
        assert_eq!(b["url"], ParamValue::String("udpin:0.0.0.0:14550".into()));
    }

    #[test]
    fn params_file_errors_say_where() {
        let e = ParamsFile::parse("/n:\n  ros__parameters:\n    a: ~\n", Path::new("f.yaml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("f.yaml") && e.contains("/n/ros__parameters/a"),
            "{e}"
        );
        let e = ParamsFile::parse("a: [1\n", Path::new("g.yaml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("g.yaml") && e.contains("line"), "{e}");
    }

    #[test]
    fn patterns() {
        assert!(node_pattern_matches("/**", "/a/b"));
        assert!(node_pattern_matches("/**/b", "/a/x/b"));
        assert!(node_pattern_matches("/*/b", "/a/b"));
        assert!(!node_pattern_matches("/*/b", "/b"));
        assert!(node_pattern_matches("/b", "/b"));
        assert!(!node_pattern_matches("/b", "/a/b"));
    }
}
