//! A small YAML emitter that writes block YAML the way yaml-cpp (what rosbag2 uses) does, so that
//! `metadata.yaml`, the `rosbag2` metadata record and `offered_qos_profiles` come out as Jazzy's
//! rosbag2 writes them: two-space indentation, sequences under a mapping key indented by two,
//! empty sequences as `[]` on the next line, null as `~`, empty strings as `""`, no trailing
//! newline.

/// A YAML node to emit.
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    /// `~`.
    Null,
    /// A string scalar (quoted when plain style would change its meaning).
    Str(String),
    /// An integer scalar.
    Int(i128),
    /// A boolean scalar.
    Bool(bool),
    /// A block sequence.
    Seq(Vec<Node>),
    /// A block mapping, in insertion order.
    Map(Vec<(String, Node)>),
}

impl Node {
    /// A string node.
    pub fn s(v: impl Into<String>) -> Node {
        Node::Str(v.into())
    }
    /// An integer node.
    pub fn i(v: impl Into<i128>) -> Node {
        Node::Int(v.into())
    }
}

/// Builder for mapping nodes.
#[derive(Default)]
pub struct MapBuilder(Vec<(String, Node)>);

impl MapBuilder {
    /// An empty mapping.
    pub fn new() -> Self {
        MapBuilder(Vec::new())
    }
    /// Add a key.
    pub fn kv(mut self, k: &str, v: Node) -> Self {
        self.0.push((k.to_string(), v));
        self
    }
    /// The node.
    pub fn build(self) -> Node {
        Node::Map(self.0)
    }
}

/// Emit `node` as a YAML document, yaml-cpp style (no trailing newline).
pub fn emit(node: &Node) -> String {
    let mut out = String::new();
    match node {
        Node::Map(m) if !m.is_empty() => emit_map(&mut out, m, 0, false),
        Node::Seq(s) if !s.is_empty() => emit_seq(&mut out, s, 0, false),
        other => out.push_str(&scalar(other)),
    }
    while out.ends_with('\n') {
        out.pop();
    }
    out
}

fn pad(out: &mut String, n: usize) {
    for _ in 0..n {
        out.push(' ');
    }
}

/// `first_inline`: the first key goes on the current line (after `- `).
fn emit_map(out: &mut String, m: &[(String, Node)], indent: usize, first_inline: bool) {
    for (i, (k, v)) in m.iter().enumerate() {
        if !(i == 0 && first_inline) {
            pad(out, indent);
        }
        out.push_str(&quote(k));
        out.push(':');
        match v {
            Node::Map(c) if !c.is_empty() => {
                out.push('\n');
                emit_map(out, c, indent + 2, false);
            }
            Node::Seq(c) if !c.is_empty() => {
                out.push('\n');
                emit_seq(out, c, indent + 2, false);
            }
            Node::Seq(_) | Node::Map(_) => {
                out.push('\n');
                pad(out, indent + 2);
                out.push_str(&scalar(v));
                out.push('\n');
            }
            _ => {
                out.push(' ');
                out.push_str(&scalar(v));
                out.push('\n');
            }
        }
    }
}

fn emit_seq(out: &mut String, s: &[Node], indent: usize, first_inline: bool) {
    for (i, v) in s.iter().enumerate() {
        if !(i == 0 && first_inline) {
            pad(out, indent);
        }
        out.push_str("- ");
        match v {
            Node::Map(c) if !c.is_empty() => emit_map(out, c, indent + 2, true),
            Node::Seq(c) if !c.is_empty() => emit_seq(out, c, indent + 2, true),
            _ => {
                out.push_str(&scalar(v));
                out.push('\n');
            }
        }
    }
}

fn scalar(n: &Node) -> String {
    match n {
        Node::Null => "~".into(),
        Node::Int(i) => i.to_string(),
        Node::Bool(b) => if *b { "true" } else { "false" }.into(),
        Node::Str(s) => quote(s),
        Node::Seq(_) => "[]".into(),
        Node::Map(_) => "{}".into(),
    }
}

/// Whether a plain scalar `s` would be read back as the same string by YAML 1.1/1.2 readers
/// (yaml-cpp, PyYAML, ruamel).
fn plain_ok(s: &str) -> bool {
    if s.is_empty() || s.trim() != s {
        return false;
    }
    let lower = s.to_ascii_lowercase();
    const SPECIAL: &[&str] = &[
        "~", "null", "true", "false", "yes", "no", "on", "off", "y", "n", ".nan", ".inf", "-.inf",
        "+.inf",
    ];
    if SPECIAL.contains(&lower.as_str()) {
        return false;
    }
    if s.parse::<f64>().is_ok() || s.starts_with("0x") || s.starts_with("0o") {
        return false;
    }
    // Numbers with underscores or sexagesimal forms (YAML 1.1).
    if s.chars()
        .all(|c| c.is_ascii_digit() || c == '_' || c == ':' || c == '.' || c == '-' || c == '+')
    {
        return false;
    }
    let first = s.chars().next().unwrap_or(' ');
    if "-?:,[]{}#&*!|>'\"%@`".contains(first) {
        // `/topic` and `-x` etc.: `-` and `:` are allowed as first char only when followed by a
        // non-space, but keep it simple except for the very common leading '/'.
        if !(first == '-' && s.len() > 1 && !s[1..].starts_with(' ')) {
            return false;
        }
        if s.parse::<f64>().is_ok() {
            return false;
        }
    }
    if s.contains(": ") || s.contains(" #") || s.ends_with(':') {
        return false;
    }
    s.chars()
        .all(|c| !c.is_control() && (c.is_ascii() || !c.is_whitespace()))
        && !s.contains(['\n', '\r', '\t'])
}

/// Quote a string for YAML if needed (double quotes with escapes).
pub fn quote(s: &str) -> String {
    if plain_ok(s) {
        return s.to_string();
    }
    let mut o = String::with_capacity(s.len() + 2);
    o.push('"');
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            '\r' => o.push_str("\\r"),
            '\t' => o.push_str("\\t"),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => {
                o.push_str(&format!("\\x{:02x}", c as u32))
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_cpp_layout() {
        let n = MapBuilder::new()
            .kv("version", Node::i(9))
            .kv(
                "topics",
                Node::Seq(vec![
                    MapBuilder::new()
                        .kv(
                            "topic_metadata",
                            MapBuilder::new()
                                .kv("name", Node::s("/a"))
                                .kv("q", Node::Seq(vec![]))
                                .build(),
                        )
                        .kv("message_count", Node::i(3))
                        .build(),
                ]),
            )
            .kv("empty", Node::Seq(vec![]))
            .kv("s", Node::s(""))
            .kv("custom_data", Node::Null)
            .build();
        assert_eq!(
            emit(&n),
            "version: 9\ntopics:\n  - topic_metadata:\n      name: /a\n      q:\n        []\n    message_count: 3\nempty:\n  []\ns: \"\"\ncustom_data: ~"
        );
    }

    #[test]
    fn quoting_keeps_strings_strings() {
        for s in [
            "true", "1.5", "10", "", " x", "a: b", "null", "~", "x\ny", "\"q\"",
        ] {
            let q = quote(s);
            let back: serde_yaml::Value = serde_yaml::from_str(&format!("k: {q}")).unwrap();
            assert_eq!(back["k"].as_str(), Some(s), "{s:?} -> {q}");
        }
        assert_eq!(quote("/imu/data"), "/imu/data");
        assert_eq!(quote("RIHS01_ab"), "RIHS01_ab");
    }
}
