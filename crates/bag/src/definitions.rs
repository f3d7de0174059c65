//! Message definition texts for MCAP schemas, assembled from the `.msg`/`.srv`/`.idl` files
//! under `AMENT_PREFIX_PATH` exactly as rosbag2 Jazzy's `LocalMessageDefinitionSource`
//! (rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp):
//! the root text verbatim, then for each dependency not yet written, depth-first and in sorted
//! order within a file: `"\n" + 80 '=' + "\nMSG: pkg/Type\n" + text`. Service event types
//! (`pkg/srv/X_Event`) get the `.srv` text behind an `SRV:` delimiter. When nothing is found the
//! schema is empty (encoding `""`), as rosbag2 writes it.

use crate::writer::Schema;
use regex::Regex;
use std::collections::{BTreeSet, HashMap, HashSet};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Max dependency depth (rosbag2's `ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH`).
pub const MAX_RECURSION_DEPTH: u32 = 50;

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Format {
    Msg,
    Idl,
    Srv,
}

fn type_re() -> &'static Regex {
    static R: OnceLock<Regex> = OnceLock::new();
    R.get_or_init(|| {
        Regex::new(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
            .unwrap_or_else(|_| unreachable!())
    })
}
fn idl_include_re() -> &'static Regex {
    static R: OnceLock<Regex> = OnceLock::new();
    R.get_or_init(|| {
        Regex::new(r#"(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)"#)
            .unwrap_or_else(|_| unreachable!())
    })
}

/// The `.msg` dependencies by rosbag2's rule: the one implementation in `morphwing_msgs::idl`
/// (which also generates the compiled-in schema texts, so both agree by construction).
fn msg_deps(text: &str, pkg: &str) -> BTreeSet<String> {
    morphwing_msgs::idl::rosbag2_dependencies(text, pkg)
}

fn idl_deps(text: &str) -> BTreeSet<String> {
    idl_include_re()
        .captures_iter(text)
        .map(|c| c[1].to_string())
        .collect()
}

fn delimiter(format: Format, name: &str) -> String {
    let kind = match format {
        Format::Msg => "MSG: ",
        Format::Idl => "IDL: ",
        Format::Srv => "SRV: ",
    };
    format!("{}\n{kind}{name}\n", "=".repeat(80))
}

/// A definition text and the types it depends on.
type Spec = (String, BTreeSet<String>);

/// Finds definitions under package prefixes (`<prefix>/share/<pkg>/{msg,srv}/<Type>.<ext>`).
#[derive(Debug, Clone)]
pub struct DefinitionSource {
    prefixes: Vec<PathBuf>,
    cache: HashMap<(Format, String), Option<Spec>>,
    known: Option<KnownDefinitions>,
}

/// A lookup of built-in definition texts (full `ros2msg` text with dependencies), e.g.
/// `morphwing_msgs::definition_for`.
pub type KnownDefinitions = fn(&str) -> Option<&'static str>;

#[derive(Debug)]
enum Miss {
    NotFound,
    NotUnderstood,
}

impl DefinitionSource {
    /// Search the prefixes in `AMENT_PREFIX_PATH` (`:`-separated).
    pub fn from_env() -> DefinitionSource {
        let prefixes = std::env::var_os("AMENT_PREFIX_PATH")
            .map(|v| std::env::split_paths(&v).collect())
            .unwrap_or_default();
        DefinitionSource::with_prefixes(prefixes)
    }

    /// Search the given prefixes, in order.
    pub fn with_prefixes(prefixes: Vec<PathBuf>) -> DefinitionSource {
        DefinitionSource {
            prefixes,
            cache: HashMap::new(),
            known: None,
        }
    }

    /// Consult `known` first (types compiled into the program), then the prefixes.
    pub fn with_known(mut self, known: KnownDefinitions) -> DefinitionSource {
        self.known = Some(known);
        self
    }

    fn load(
        &mut self,
        format: Format,
        type_name: &str,
    ) -> Result<(String, BTreeSet<String>), Miss> {
        let key = (format, type_name.to_string());
        if let Some(c) = self.cache.get(&key) {
            return c.clone().ok_or(Miss::NotFound);
        }
        let caps = type_re().captures(type_name).ok_or(Miss::NotUnderstood)?;
        let (pkg, name) = (caps[1].to_string(), caps[2].to_string());
        let (sub, ext) = match format {
            Format::Msg => ("msg", "msg"),
            Format::Idl => ("msg", "idl"),
            Format::Srv => ("srv", "srv"),
        };
        let mut found = None;
        for p in &self.prefixes {
            let f = p
                .join("share")
                .join(&pkg)
                .join(sub)
                .join(format!("{name}.{ext}"));
            if let Ok(text) = std::fs::read_to_string(&f) {
                let deps = match format {
                    Format::Msg => msg_deps(&text, &pkg),
                    Format::Idl => idl_deps(&text),
                    Format::Srv => {
                        let d = msg_deps(&text, &pkg);
                        if d.is_empty() { idl_deps(&text) } else { d }
                    }
                };
                found = Some((text, deps));
                break;
            }
        }
        self.cache.insert(key, found.clone());
        found.ok_or(Miss::NotFound)
    }

    fn append_recursive(
        &mut self,
        format: Format,
        name: &str,
        depth: u32,
        seen: &mut HashSet<(Format, String)>,
    ) -> Result<String, Miss> {
        if depth == 0 {
            return Err(Miss::NotFound);
        }
        let (text, deps) = self.load(format, name)?;
        let mut out = text;
        for d in deps {
            if seen.insert((format, d.clone())) {
                out.push('\n');
                out.push_str(&delimiter(format, &d));
                out.push_str(&self.append_recursive(format, &d, depth - 1, seen)?);
            }
        }
        Ok(out)
    }

    /// The schema for a type, as rosbag2 would write it; the empty schema when not found.
    pub fn schema_for(&mut self, type_name: &str) -> Schema {
        self.find(type_name).unwrap_or_else(Schema::empty)
    }

    /// The schema for a type, or `None` when no definition was found.
    pub fn find(&mut self, type_name: &str) -> Option<Schema> {
        if let Some(text) = self.known.and_then(|k| k(type_name)) {
            return Some(Schema {
                encoding: "ros2msg".into(),
                text: text.to_string(),
            });
        }
        // Service event topics carry the service's definition (SequentialWriter::create_topic).
        let root = if type_name.contains("/srv/") && type_name.ends_with("_Event") {
            type_name.trim_end_matches("_Event").to_string()
        } else {
            type_name.to_string()
        };
        let mut seen = HashSet::new();
        if !root.contains("/srv/") {
            match self.append_recursive(Format::Msg, &root, MAX_RECURSION_DEPTH, &mut seen) {
                Ok(t) => Some(Schema {
                    encoding: "ros2msg".into(),
                    text: t,
                }),
                Err(Miss::NotUnderstood) => None,
                Err(Miss::NotFound) => {
                    let mut seen = HashSet::new();
                    let t = self
                        .append_recursive(Format::Idl, &root, MAX_RECURSION_DEPTH, &mut seen)
                        .ok()?;
                    Some(Schema {
                        encoding: "ros2idl".into(),
                        text: delimiter(Format::Idl, &root) + &t,
                    })
                }
            }
        } else {
            seen.insert((Format::Srv, root.clone()));
            let (text, deps) = self.load(Format::Srv, &root).ok()?;
            let mut out = delimiter(Format::Srv, &root) + &text;
            let mut enc = "unknown";
            for d in deps {
                if seen.insert((Format::Msg, d.clone())) {
                    out.push('\n');
                    out.push_str(&delimiter(Format::Msg, &d));
                    match self.append_recursive(Format::Msg, &d, MAX_RECURSION_DEPTH, &mut seen) {
                        Ok(t) => {
                            out.push_str(&t);
                            enc = "ros2msg";
                        }
                        Err(_) => return None,
                    }
                }
            }
            Some(Schema {
                encoding: if enc == "unknown" {
                    "ros2msg".into()
                } else {
                    enc.into()
                },
                text: out,
            })
        }
    }

    /// The REP-2011 type hash (`RIHS01_...`) from the `.json` type description that rosidl
    /// installs next to the `.msg` file, if any.
    pub fn type_hash(&self, type_name: &str) -> Option<String> {
        let caps = type_re().captures(type_name)?;
        let sub = if type_name.contains("/srv/") {
            "srv"
        } else {
            "msg"
        };
        let base = caps[2].trim_end_matches("_Event");
        for p in &self.prefixes {
            let f = p
                .join("share")
                .join(&caps[1])
                .join(sub)
                .join(format!("{base}.json"));
            if let Ok(t) = std::fs::read_to_string(&f) {
                let v: serde_json::Value = serde_json::from_str(&t).ok()?;
                let want = if sub == "srv" {
                    type_name.to_string()
                } else {
                    format!("{}/msg/{}", &caps[1], &caps[2])
                };
                return v["type_hashes"]
                    .as_array()?
                    .iter()
                    .find(|h| h["type_name"].as_str() == Some(want.as_str()))
                    .and_then(|h| h["hash_string"].as_str().map(str::to_string));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dependency_parsing_as_rosbag2() {
        let t = "# comment Foo bar\nstd_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\nVector3 v\nstring<=22 s\nuint8 X=1\n";
        let d: Vec<_> = msg_deps(t, "sensor_msgs").into_iter().collect();
        assert_eq!(
            d,
            vec![
                "geometry_msgs/Quaternion",
                "sensor_msgs/Vector3",
                "std_msgs/Header"
            ]
        );
    }

    #[test]
    fn assembles_from_a_prefix() {
        let dir = std::env::temp_dir().join(format!("mwdefs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let w = |p: &str, t: &str| {
            let f = dir.join("share").join(p);
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(f, t).unwrap();
        };
        w("a/msg/Root.msg", "b/Leaf leaf\na/Mid mid\n");
        w("a/msg/Mid.msg", "b/Leaf l2\nint32 x\n");
        w("b/msg/Leaf.msg", "float64 y\n");
        let mut s = DefinitionSource::with_prefixes(vec![dir.clone()]);
        let sch = s.schema_for("a/msg/Root");
        let sep = "=".repeat(80);
        assert_eq!(sch.encoding, "ros2msg");
        assert_eq!(
            sch.text,
            format!(
                "b/Leaf leaf\na/Mid mid\n\n{sep}\nMSG: a/Mid\nb/Leaf l2\nint32 x\n\n{sep}\nMSG: b/Leaf\nfloat64 y\n"
            )
        );
        assert_eq!(s.schema_for("c/msg/Missing"), Schema::empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
