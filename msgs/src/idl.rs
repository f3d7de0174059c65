//! The ROS 2 `.msg` / `.srv` interface language, as far as morphwing needs it: a parser for the
//! field and constant lines, and the rosbag2 rule for assembling a type's full `ros2msg`
//! definition text (the type's own file, then every dependency once, depth first, in the sorted
//! order rosbag2's `LocalMessageDefinitionSource` uses, each after an 80-`=` delimiter and a
//! `MSG: pkg/Type` line).
//!
//! This file is compiled twice: by `build.rs` (to generate the Rust types) and as the module
//! `morphwing_msgs::idl` (so the recorder can assemble definitions of types found under
//! `AMENT_PREFIX_PATH` at run time with exactly the same rule).

use std::collections::{BTreeSet, HashSet};
use std::fmt;

/// A primitive ROS 2 interface type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `bool`: one byte, 0 or 1.
    Bool,
    /// `byte`: an octet.
    Byte,
    /// `char`: an 8-bit character (uint8 in ROS 2).
    Char,
    /// `float32`.
    Float32,
    /// `float64`.
    Float64,
    /// `int8`.
    Int8,
    /// `uint8`.
    Uint8,
    /// `int16`.
    Int16,
    /// `uint16`.
    Uint16,
    /// `int32`.
    Int32,
    /// `uint32`.
    Uint32,
    /// `int64`.
    Int64,
    /// `uint64`.
    Uint64,
}

impl Primitive {
    /// Parses a primitive type keyword.
    pub fn from_keyword(s: &str) -> Option<Primitive> {
        Some(match s {
            "bool" => Primitive::Bool,
            "byte" => Primitive::Byte,
            "char" => Primitive::Char,
            "float32" => Primitive::Float32,
            "float64" => Primitive::Float64,
            "int8" => Primitive::Int8,
            "uint8" => Primitive::Uint8,
            "int16" => Primitive::Int16,
            "uint16" => Primitive::Uint16,
            "int32" => Primitive::Int32,
            "uint32" => Primitive::Uint32,
            "int64" => Primitive::Int64,
            "uint64" => Primitive::Uint64,
            _ => return None,
        })
    }

    /// The Rust type this primitive maps to in CDR (ROS 2 `char` and `byte` are octets).
    pub fn rust_type(self) -> &'static str {
        match self {
            Primitive::Bool => "bool",
            Primitive::Byte | Primitive::Char | Primitive::Uint8 => "u8",
            Primitive::Float32 => "f32",
            Primitive::Float64 => "f64",
            Primitive::Int8 => "i8",
            Primitive::Int16 => "i16",
            Primitive::Uint16 => "u16",
            Primitive::Int32 => "i32",
            Primitive::Uint32 => "u32",
            Primitive::Int64 => "i64",
            Primitive::Uint64 => "u64",
        }
    }
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    /// A primitive.
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        /// Upper bound on the length in bytes, if any.
        bound: Option<usize>,
    },
    /// `wstring` or `wstring<=N` (UTF-16).
    WString {
        /// Upper bound on the length in characters, if any.
        bound: Option<usize>,
    },
    /// A nested message type.
    Named {
        /// Package of the type.
        package: String,
        /// Name of the type.
        name: String,
    },
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    /// A single element.
    Single,
    /// `T[N]`: exactly N elements, no length prefix in CDR.
    Fixed(usize),
    /// `T[]`: any number of elements, u32 length prefix in CDR.
    Unbounded,
    /// `T[<=N]`: at most N elements, u32 length prefix in CDR.
    Bounded(usize),
}

/// A field of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Field name as in the file.
    pub name: String,
    /// Element type.
    pub base: BaseType,
    /// Array kind.
    pub arity: Arity,
    /// Default value text, if the file gives one.
    pub default: Option<String>,
    /// Comment text attached to the field (trailing comment, and comment lines just above it).
    pub doc: String,
}

/// A constant of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    /// Constant name.
    pub name: String,
    /// Constant type (a primitive or a string).
    pub base: BaseType,
    /// Value text as in the file.
    pub value: String,
    /// Comment text attached to the constant.
    pub doc: String,
}

/// A parsed message definition.
#[derive(Debug, Clone, PartialEq)]
pub struct MsgSpec {
    /// Package name.
    pub package: String,
    /// Type name.
    pub name: String,
    /// Fields in file order.
    pub fields: Vec<Field>,
    /// Constants in file order.
    pub constants: Vec<Constant>,
    /// The comment block at the top of the file.
    pub doc: String,
}

/// An error in an interface file, naming the file, the line and what was wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IdlError {
    /// The file (or type) being parsed.
    pub file: String,
    /// 1-based line number.
    pub line: usize,
    /// What was wrong.
    pub message: String,
}

impl fmt::Display for IdlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

impl std::error::Error for IdlError {}

fn split_comment(line: &str) -> (&str, &str) {
    // A '#' starts a comment unless it is inside a quoted string constant/default.
    let mut quote: Option<char> = None;
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '"') | (None, '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') => return (&line[..i], line[i + 1..].trim()),
            _ => {}
        }
    }
    (line, "")
}

fn parse_type(spec: &str, package: &str) -> Result<(BaseType, Arity), String> {
    let (elem, arity) = match spec.find('[') {
        Some(i) => {
            let inner = spec[i + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("unterminated array bracket in '{spec}'"))?;
            let arity = if inner.is_empty() {
                Arity::Unbounded
            } else if let Some(n) = inner.strip_prefix("<=") {
                Arity::Bounded(
                    n.parse()
                        .map_err(|_| format!("bad array bound '{n}' in '{spec}'"))?,
                )
            } else {
                Arity::Fixed(
                    inner
                        .parse()
                        .map_err(|_| format!("bad array size '{inner}' in '{spec}'"))?,
                )
            };
            (&spec[..i], arity)
        }
        None => (spec, Arity::Single),
    };
    let base = if let Some(p) = Primitive::from_keyword(elem) {
        BaseType::Primitive(p)
    } else if elem == "string" || elem.starts_with("string<=") {
        let bound = match elem.strip_prefix("string<=") {
            Some(n) => Some(
                n.parse()
                    .map_err(|_| format!("bad string bound in '{elem}'"))?,
            ),
            None => None,
        };
        BaseType::String { bound }
    } else if elem == "wstring" || elem.starts_with("wstring<=") {
        let bound = match elem.strip_prefix("wstring<=") {
            Some(n) => Some(
                n.parse()
                    .map_err(|_| format!("bad wstring bound in '{elem}'"))?,
            ),
            None => None,
        };
        BaseType::WString { bound }
    } else {
        let parts: Vec<&str> = elem.split('/').collect();
        let valid = |s: &str| {
            !s.is_empty()
                && s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        };
        match parts.as_slice() {
            [name] if valid(name) => {
                // `Header` alone means std_msgs/Header (a ROS 1 legacy the parser keeps).
                let pkg = if *name == "Header" {
                    "std_msgs"
                } else {
                    package
                };
                BaseType::Named {
                    package: pkg.to_string(),
                    name: name.to_string(),
                }
            }
            [pkg, name] if valid(pkg) && valid(name) => BaseType::Named {
                package: pkg.to_string(),
                name: name.to_string(),
            },
            [pkg, "msg", name] if valid(pkg) && valid(name) => BaseType::Named {
                package: pkg.to_string(),
                name: name.to_string(),
            },
            _ => return Err(format!("unknown type '{elem}'")),
        }
    };
    Ok((base, arity))
}

/// Parses the text of a `.msg` file (or one half of a `.srv` file).
pub fn parse_msg(package: &str, name: &str, text: &str) -> Result<MsgSpec, IdlError> {
    let file = format!("{package}/{name}");
    let mut spec = MsgSpec {
        package: package.to_string(),
        name: name.to_string(),
        fields: Vec::new(),
        constants: Vec::new(),
        doc: String::new(),
    };
    let mut pending_doc: Vec<String> = Vec::new();
    let mut header_done = false;
    for (idx, raw) in text.lines().enumerate() {
        let err = |message: String| IdlError {
            file: file.clone(),
            line: idx + 1,
            message,
        };
        let (content, comment) = split_comment(raw);
        let content = content.trim();
        if content.is_empty() {
            if raw.trim_start().starts_with('#') {
                pending_doc.push(comment.to_string());
            } else if !header_done && !pending_doc.is_empty() {
                // A blank line ends the file's leading comment block.
                spec.doc = pending_doc.join("\n");
                pending_doc.clear();
                header_done = true;
            } else {
                pending_doc.clear();
            }
            continue;
        }
        if !header_done {
            header_done = true;
            if spec.doc.is_empty() && !pending_doc.is_empty() {
                // Comment lines directly above the first field document the field, not the type.
            }
        }
        let mut doc_lines: Vec<String> = std::mem::take(&mut pending_doc);
        if !comment.is_empty() {
            doc_lines.push(comment.to_string());
        }
        let doc = doc_lines.join("\n");
        let mut parts = content.splitn(2, char::is_whitespace);
        let ty = parts.next().unwrap_or_default();
        let rest = parts.next().unwrap_or_default().trim();
        if rest.is_empty() {
            return Err(err(format!("field '{ty}' has no name")));
        }
        let (base, arity) = parse_type(ty, package).map_err(err)?;
        // Constant: NAME=VALUE (spaces around '=' allowed). Field: name [default].
        let is_constant = match rest.find('=') {
            Some(eq) => {
                let before = rest[..eq].trim();
                !before.is_empty() && !before.contains(char::is_whitespace)
            }
            None => false,
        };
        if is_constant {
            let eq = rest.find('=').unwrap_or(0);
            let cname = rest[..eq].trim().to_string();
            let value = rest[eq + 1..].trim().to_string();
            if arity != Arity::Single {
                return Err(err(format!("constant '{cname}' cannot be an array")));
            }
            if matches!(base, BaseType::Named { .. }) {
                return Err(err(format!(
                    "constant '{cname}' must have a primitive or string type"
                )));
            }
            spec.constants.push(Constant {
                name: cname,
                base,
                value,
                doc,
            });
        } else {
            let mut fparts = rest.splitn(2, char::is_whitespace);
            let fname = fparts.next().unwrap_or_default().to_string();
            let default = fparts
                .next()
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty());
            if !fname
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
                || !fname.chars().next().is_some_and(|c| c.is_ascii_lowercase())
            {
                return Err(err(format!("bad field name '{fname}'")));
            }
            spec.fields.push(Field {
                name: fname,
                base,
                arity,
                default,
                doc,
            });
        }
    }
    if spec.doc.is_empty() && !header_done && !pending_doc.is_empty() {
        spec.doc = pending_doc.join("\n");
    }
    Ok(spec)
}

/// Splits the text of a `.srv` file into its request and response halves.
pub fn split_srv(text: &str) -> Option<(&str, &str)> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if line.trim_end_matches(['\n', '\r']).trim() == "---" {
            return Some((&text[..offset], &text[offset + line.len()..]));
        }
        offset += line.len();
    }
    None
}

/// The types a definition text depends on, as rosbag2 finds them: every line that starts (after
/// whitespace) with a type name followed by whitespace, primitives excluded, names without a
/// package taken from `package`; sorted as a `std::set<std::string>`.
///
/// This reproduces rosbag2's `MSG_FIELD_TYPE_REGEX`
/// `(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+` with its non-overlapping match semantics.
pub fn rosbag2_dependencies(text: &str, package: &str) -> BTreeSet<String> {
    const PRIMITIVES: [&str; 14] = [
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
        "uint32", "int64", "uint64", "string",
    ];
    // The same pattern as rosbag2; the regex crate's captures_iter has the same leftmost,
    // non-overlapping semantics as std::sregex_iterator for it.
    static RE: std::sync::OnceLock<regex::Regex> = std::sync::OnceLock::new();
    let re = RE.get_or_init(|| {
        regex::Regex::new(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
            .unwrap_or_else(|e| panic!("constant regex does not compile: {e}"))
    });
    let mut deps = BTreeSet::new();
    for cap in re.captures_iter(text) {
        let Some(m) = cap.get(1) else { continue };
        let ty = m.as_str();
        if PRIMITIVES.contains(&ty) {
            continue;
        }
        if ty.contains('/') {
            deps.insert(ty.to_string());
        } else {
            deps.insert(format!("{package}/{ty}"));
        }
    }
    deps
}

/// The 80-character delimiter line rosbag2 writes between definitions.
pub const DELIMITER: &str =
    "================================================================================\n";

/// Assembles the full `ros2msg` definition of `root` (`pkg/Type` or `pkg/msg/Type`) exactly as
/// rosbag2's `LocalMessageDefinitionSource::get_full_text` does, with `lookup` giving the text of
/// a `.msg` file for `(package, type)`. Returns the name of the first type it could not find on
/// failure.
pub fn full_definition(
    root: &str,
    lookup: &dyn Fn(&str, &str) -> Option<String>,
) -> Result<String, String> {
    fn split_name(name: &str) -> Option<(&str, &str)> {
        let parts: Vec<&str> = name.split('/').collect();
        match parts.as_slice() {
            [p, t] => Some((p, t)),
            [p, "msg", t] => Some((p, t)),
            _ => None,
        }
    }
    fn rec(
        name: &str,
        depth: u32,
        seen: &mut HashSet<String>,
        lookup: &dyn Fn(&str, &str) -> Option<String>,
    ) -> Result<String, String> {
        if depth == 0 {
            return Err(format!("{name}: dependency recursion too deep"));
        }
        let (pkg, ty) = split_name(name).ok_or_else(|| name.to_string())?;
        let text = lookup(pkg, ty).ok_or_else(|| name.to_string())?;
        let mut result = text.clone();
        for dep in rosbag2_dependencies(&text, pkg) {
            if seen.insert(dep.clone()) {
                result.push('\n');
                result.push_str(DELIMITER);
                result.push_str("MSG: ");
                result.push_str(&dep);
                result.push('\n');
                result.push_str(&rec(&dep, depth - 1, seen, lookup)?);
            }
        }
        Ok(result)
    }
    let mut seen = HashSet::new();
    rec(root, 50, &mut seen, lookup)
}
