//! A serde `Deserializer` over the located YAML tree of [`crate::yaml`].
//!
//! What it adds to a plain YAML deserializer:
//! - every error carries the location (line and column, or the `--set` argument) and the key path
//!   (`nodes[2] (recorder).stop.grace_s`) of the value that caused it;
//! - `${...}` substitution is applied to every scalar value (not to keys) before it is typed, so a
//!   variable can stand for a number or a boolean as well as a string;
//! - scalars are typed by what the target asks for: `args: [--units, 5]` gives the string `"5"`,
//!   `grace_s: "30"` gives 30.0;
//! - [`Located<T>`] records where a value was written, for the checks made after
//!   deserialization (unknown dependencies, cycles, duplicate names).

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeSeed, IntoDeserializer, Visitor};

use crate::yaml::{Kind, Loc, Node, Style, is_null_text};

/// `${...}` substitution applied to scalar values.
pub trait Substitute {
    /// The text with its substitutions made, or why not.
    fn substitute(&self, raw: &str) -> Result<String, String>;
}

/// No substitution: the text as written.
pub struct Verbatim;

impl Substitute for Verbatim {
    fn substitute(&self, raw: &str) -> Result<String, String> {
        Ok(raw.to_string())
    }
}

/// A deserialization error: what was wrong, where, and under which key.
#[derive(Debug, Clone, PartialEq)]
pub struct DeError {
    /// What was wrong.
    pub message: String,
    /// Where the offending value was written (set by the innermost value that failed).
    pub loc: Option<Loc>,
    /// The key path of the offending value.
    pub path: Option<String>,
}

impl DeError {
    fn new(message: impl Into<String>) -> Self {
        DeError {
            message: message.into(),
            loc: None,
            path: None,
        }
    }

    fn locate(mut self, loc: &Loc, path: &str) -> Self {
        if self.loc.is_none() {
            self.loc = Some(loc.clone());
            self.path = Some(path.to_string());
        }
        self
    }
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError::new(msg.to_string())
    }

    fn invalid_type(unexp: de::Unexpected<'_>, exp: &dyn de::Expected) -> Self {
        DeError::new(format!("expected {exp}, got {unexp}"))
    }

    fn invalid_value(unexp: de::Unexpected<'_>, exp: &dyn de::Expected) -> Self {
        DeError::new(format!("invalid value {unexp}: expected {exp}"))
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        DeError::new(format!(
            "unknown key `{field}` (known keys here: {})",
            expected.join(", ")
        ))
    }

    fn missing_field(field: &'static str) -> Self {
        DeError::new(format!("missing key `{field}`"))
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        DeError::new(format!(
            "unknown value `{variant}` (expected one of: {})",
            expected.join(", ")
        ))
    }

    fn duplicate_field(field: &'static str) -> Self {
        DeError::new(format!("key `{field}` given twice"))
    }
}

/// Deserializes `T` from `node`; `path` is the key path of `node` (empty for the document).
pub fn from_node<'de, T: de::Deserialize<'de>>(
    node: &Node,
    path: &str,
    subst: &dyn Substitute,
) -> Result<T, DeError> {
    T::deserialize(De {
        node,
        path: path.to_string(),
        subst,
    })
}

/// A value together with where it was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Located<T> {
    /// The value.
    pub value: T,
    /// Where it was written.
    pub loc: Loc,
    /// Its key path.
    pub path: String,
}

const LOCATED: &str = "$morphwing_launch::Located";
const LOC_KEY: &str = "$loc";
const PATH_KEY: &str = "$path";
const VALUE_KEY: &str = "$value";

impl<'de, T: de::Deserialize<'de>> de::Deserialize<'de> for Located<T> {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: de::Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Located<T>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a located value")
            }
            fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<Located<T>, A::Error> {
                let mut loc = None;
                let mut path = None;
                let mut value = None;
                while let Some(k) = map.next_key::<String>()? {
                    match k.as_str() {
                        LOC_KEY => loc = Some(decode_loc(&map.next_value::<String>()?)),
                        PATH_KEY => path = Some(map.next_value::<String>()?),
                        VALUE_KEY => value = Some(map.next_value::<T>()?),
                        _ => return Err(de::Error::custom("Located: unexpected key")),
                    }
                }
                match (value, loc, path) {
                    (Some(value), Some(loc), Some(path)) => Ok(Located { value, loc, path }),
                    _ => Err(de::Error::custom(
                        "Located needs the morphwing launch deserializer",
                    )),
                }
            }
        }
        d.deserialize_struct(LOCATED, &[LOC_KEY, PATH_KEY, VALUE_KEY], V(PhantomData))
    }
}

/// A YAML value kept as the text it will have on a command line (a ROS parameter value): a
/// scalar with its substituted text and whether it was quoted (a quoted `'5'` stays a string), or
/// a list of them.
#[derive(Debug, Clone, PartialEq)]
pub enum YamlText {
    /// A scalar.
    Scalar {
        /// The text after substitution.
        text: String,
        /// Whether it was written quoted (or as a block scalar): a string whatever it looks like.
        quoted: bool,
    },
    /// A list.
    List(Vec<YamlText>),
}

const YAML_TEXT: &str = "$morphwing_launch::YamlText";
const TEXT_KEY: &str = "$text";
const QUOTED_KEY: &str = "$quoted";

impl<'de> de::Deserialize<'de> for YamlText {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = YamlText;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a scalar or a list of scalars")
            }
            fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<YamlText, A::Error> {
                let mut text = None;
                let mut quoted = false;
                while let Some(k) = map.next_key::<String>()? {
                    match k.as_str() {
                        TEXT_KEY => text = Some(map.next_value::<String>()?),
                        QUOTED_KEY => quoted = map.next_value::<bool>()?,
                        _ => return Err(de::Error::custom("YamlText: unexpected key")),
                    }
                }
                let text = text.ok_or_else(|| {
                    de::Error::custom("YamlText needs the morphwing launch deserializer")
                })?;
                Ok(YamlText::Scalar { text, quoted })
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<YamlText, A::Error> {
                let mut items = Vec::new();
                while let Some(x) = seq.next_element::<YamlText>()? {
                    items.push(x);
                }
                Ok(YamlText::List(items))
            }
        }
        d.deserialize_struct(YAML_TEXT, &[TEXT_KEY, QUOTED_KEY], V)
    }
}

impl YamlText {
    /// The value as YAML text for a command line (`-p name:=TEXT`): plain scalars as written,
    /// quoted ones single-quoted when YAML would otherwise read them as something else.
    pub fn to_yaml(&self) -> String {
        match self {
            YamlText::Scalar { text, quoted } => scalar_yaml(text, *quoted, false),
            YamlText::List(items) => {
                let parts: Vec<String> = items
                    .iter()
                    .map(|i| match i {
                        YamlText::Scalar { text, quoted } => scalar_yaml(text, *quoted, true),
                        l => l.to_yaml(),
                    })
                    .collect();
                format!("[{}]", parts.join(", "))
            }
        }
    }
}

fn scalar_yaml(text: &str, quoted: bool, in_flow: bool) -> String {
    // Text that YAML would not read back as the same plain string.
    let breaks_plain = text.contains(": ")
        || text.ends_with(':')
        || text.contains(" #")
        || text != text.trim()
        || (in_flow && text.contains(|c: char| ",[]{}".contains(c)));
    let needs_quotes = if quoted {
        // A string, whatever it looks like: quote what YAML would type otherwise.
        text.is_empty()
            || breaks_plain
            || parse_bool(text).is_some()
            || parse_float(text).is_some()
            || is_null_text(text)
            || text.starts_with(|c: char| "[]{}&*!|>'\"%@`#,?-".contains(c))
    } else {
        // Written plain: YAML types it as the user wrote it; only protect the syntax.
        breaks_plain
    };
    if needs_quotes {
        format!("'{}'", text.replace('\'', "''"))
    } else {
        text.to_string()
    }
}

fn encode_loc(loc: &Loc) -> String {
    match loc {
        Loc::File { line, col } => format!("F{line}:{col}"),
        Loc::Set { arg } => format!("S{arg}"),
    }
}

fn decode_loc(s: &str) -> Loc {
    if let Some(rest) = s.strip_prefix('F') {
        let mut it = rest.splitn(2, ':').map(|x| x.parse::<usize>().unwrap_or(0));
        Loc::File {
            line: it.next().unwrap_or(0),
            col: it.next().unwrap_or(0),
        }
    } else {
        Loc::Set {
            arg: s.strip_prefix('S').unwrap_or(s).to_string(),
        }
    }
}

/// Parses a YAML 1.2 core-schema boolean.
pub fn parse_bool(s: &str) -> Option<bool> {
    match s {
        "true" | "True" | "TRUE" => Some(true),
        "false" | "False" | "FALSE" => Some(false),
        _ => None,
    }
}

/// Parses a YAML 1.2 core-schema integer (decimal, `0x` hex, `0o` octal).
pub fn parse_int(s: &str) -> Option<i128> {
    let (neg, body) = match s.as_bytes().first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
        _ => (false, s),
    };
    let v = if let Some(h) = body.strip_prefix("0x") {
        i128::from_str_radix(h, 16).ok()?
    } else if let Some(o) = body.strip_prefix("0o") {
        i128::from_str_radix(o, 8).ok()?
    } else {
        if body.is_empty() || !body.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        body.parse::<i128>().ok()?
    };
    Some(if neg { -v } else { v })
}

/// Parses a YAML 1.2 core-schema float (also `.inf`, `-.inf`, `.nan`); integers are accepted.
pub fn parse_float(s: &str) -> Option<f64> {
    match s {
        ".inf" | ".Inf" | ".INF" | "+.inf" | "+.Inf" | "+.INF" => return Some(f64::INFINITY),
        "-.inf" | "-.Inf" | "-.INF" => return Some(f64::NEG_INFINITY),
        ".nan" | ".NaN" | ".NAN" => return Some(f64::NAN),
        _ => {}
    }
    let ok = !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'+' | b'-'))
        && s.bytes().any(|b| b.is_ascii_digit());
    if !ok {
        return parse_int(s).map(|i| i as f64);
    }
    s.parse::<f64>().ok()
}

struct De<'a> {
    node: &'a Node,
    path: String,
    subst: &'a dyn Substitute,
}

impl<'a> De<'a> {
    fn child(&self, node: &'a Node, path: String) -> De<'a> {
        De {
            node,
            path,
            subst: self.subst,
        }
    }

    fn err(&self, msg: impl Into<String>) -> DeError {
        DeError::new(msg).locate(&self.node.loc, &self.path)
    }

    fn locate<T>(&self, r: Result<T, DeError>) -> Result<T, DeError> {
        r.map_err(|e| e.locate(&self.node.loc, &self.path))
    }

    /// The scalar's text after substitution, or an error naming what the target expected.
    fn text(&self, expected: &str) -> Result<String, DeError> {
        match &self.node.kind {
            Kind::Scalar(raw, _) => self.subst.substitute(raw).map_err(|e| self.err(e)),
            _ => Err(self.err(format!("expected {expected}, got {}", self.node.shape()))),
        }
    }

    fn scalar_for(&self, expected: &str) -> Result<String, DeError> {
        if self.node.is_null() {
            return Err(self.err(format!("expected {expected}, got null (nothing)")));
        }
        self.text(expected)
    }

    fn seq_label(&self, i: usize, item: &Node) -> String {
        let name = item.get("name").and_then(|n| n.as_scalar()).map(|raw| {
            self.subst
                .substitute(raw)
                .unwrap_or_else(|_| raw.to_string())
        });
        match name {
            Some(n) if !n.is_empty() => format!("{}[{i}] ({n})", self.path),
            _ => format!("{}[{i}]", self.path),
        }
    }

    fn key_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }
}

macro_rules! de_int {
    ($($m:ident),*) => {$(
        fn $m<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
            let t = self.scalar_for("an integer")?;
            let Some(i) = parse_int(&t) else {
                return Err(self.err(format!("expected an integer, got `{t}`")));
            };
            let r = if let Ok(x) = i64::try_from(i) { v.visit_i64(x) } else if let Ok(x) = u64::try_from(i) { v.visit_u64(x) } else {
                return Err(self.err(format!("integer `{t}` is out of range")));
            };
            self.locate(r)
        }
    )*};
}

impl<'de> de::Deserializer<'de> for De<'_> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        let r = match &self.node.kind {
            Kind::Scalar(raw, Style::Plain) => {
                if is_null_text(raw) {
                    v.visit_unit()
                } else {
                    let t = self.text("a value")?;
                    if let Some(b) = parse_bool(&t) {
                        v.visit_bool(b)
                    } else if let Some(i) = parse_int(&t) {
                        match i64::try_from(i) {
                            Ok(x) => v.visit_i64(x),
                            Err(_) => v.visit_string(t),
                        }
                    } else if let Some(f) = parse_float(&t) {
                        v.visit_f64(f)
                    } else {
                        v.visit_string(t)
                    }
                }
            }
            Kind::Scalar(_, Style::Quoted) => v.visit_string(self.text("a value")?),
            Kind::Seq(_) => return self.deserialize_seq(v),
            Kind::Map(_) => return self.deserialize_map(v),
        };
        self.locate(r)
    }

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        let t = self.scalar_for("true or false")?;
        match parse_bool(&t) {
            Some(b) => self.locate(v.visit_bool(b)),
            None => Err(self.err(format!("expected true or false, got `{t}`"))),
        }
    }

    de_int!(
        deserialize_i8,
        deserialize_i16,
        deserialize_i32,
        deserialize_i64,
        deserialize_u8,
        deserialize_u16,
        deserialize_u32,
        deserialize_u64
    );

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_f64(v)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        let t = self.scalar_for("a number")?;
        match parse_float(&t) {
            Some(f) => self.locate(v.visit_f64(f)),
            None => Err(self.err(format!("expected a number, got `{t}`"))),
        }
    }

    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        let t = self.scalar_for("a string")?;
        self.locate(v.visit_string(t))
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        if self.node.is_null() {
            self.locate(v.visit_none())
        } else {
            let (loc, path) = (self.node.loc.clone(), self.path.clone());
            v.visit_some(self).map_err(|e| e.locate(&loc, &path))
        }
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        if self.node.is_null() {
            self.locate(v.visit_unit())
        } else {
            Err(self.err(format!(
                "expected nothing (null), got {}",
                self.node.shape()
            )))
        }
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_unit(v)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value, DeError> {
        let (loc, path) = (self.node.loc.clone(), self.path.clone());
        v.visit_newtype_struct(self)
            .map_err(|e| e.locate(&loc, &path))
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match &self.node.kind {
            Kind::Seq(items) => {
                let access = SeqAccess {
                    de: &self,
                    items,
                    i: 0,
                };
                self.locate(v.visit_seq(access))
            }
            _ => Err(self.err(format!("expected a list, got {}", self.node.shape()))),
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, _len: usize, v: V) -> Result<V::Value, DeError> {
        self.deserialize_seq(v)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _len: usize,
        v: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_seq(v)
    }

    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match &self.node.kind {
            Kind::Map(entries) => {
                let access = MapAccess {
                    de: &self,
                    entries,
                    i: 0,
                };
                self.locate(v.visit_map(access))
            }
            _ if self.node.is_null() => {
                // An empty value where a mapping is expected (`environment:` with nothing under
                // it) is an empty mapping.
                let access = MapAccess {
                    de: &self,
                    entries: &[],
                    i: 0,
                };
                self.locate(v.visit_map(access))
            }
            _ => Err(self.err(format!("expected a mapping, got {}", self.node.shape()))),
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, DeError> {
        if name == LOCATED {
            let access = LocatedAccess { de: &self, i: 0 };
            return self.locate(v.visit_map(access));
        }
        if name == YAML_TEXT {
            return match &self.node.kind {
                Kind::Scalar(_, style) => {
                    let text = self.scalar_for("a value")?;
                    let access = TextAccess {
                        text: Some(text),
                        quoted: Some(*style == Style::Quoted),
                    };
                    self.locate(v.visit_map(access))
                }
                Kind::Seq(_) => self.deserialize_seq(v),
                Kind::Map(_) => Err(self.err(
                    "expected a scalar or a list of scalars, got a mapping (nested parameters go in a params_file)",
                )),
            };
        }
        let _ = fields;
        self.deserialize_map(v)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, DeError> {
        match &self.node.kind {
            Kind::Scalar(..) => {
                let t = self.scalar_for("a value")?;
                self.locate(v.visit_enum(UnitOnly {
                    de: &self,
                    variant: t,
                }))
            }
            Kind::Map(entries) if entries.len() == 1 => {
                let (k, val) = &entries[0];
                let key = k.as_scalar().unwrap_or_default().to_string();
                let access = MapVariant {
                    de: &self,
                    key,
                    value: val,
                };
                self.locate(v.visit_enum(access))
            }
            _ => Err(self.err(format!(
                "expected a name or a one-key mapping, got {}",
                self.node.shape()
            ))),
        }
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        self.deserialize_string(v)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        v.visit_unit()
    }
}

struct SeqAccess<'a, 'b> {
    de: &'b De<'a>,
    items: &'a [Node],
    i: usize,
}

impl<'de> de::SeqAccess<'de> for SeqAccess<'_, '_> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        let Some(item) = self.items.get(self.i) else {
            return Ok(None);
        };
        let path = self.de.seq_label(self.i, item);
        self.i += 1;
        seed.deserialize(self.de.child(item, path)).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.items.len() - self.i)
    }
}

struct MapAccess<'a, 'b> {
    de: &'b De<'a>,
    entries: &'a [(Node, Node)],
    i: usize,
}

impl<'de> de::MapAccess<'de> for MapAccess<'_, '_> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let Some((k, _)) = self.entries.get(self.i) else {
            return Ok(None);
        };
        let key = k.as_scalar().unwrap_or_default();
        let path = self.de.key_path(key);
        let kd = De {
            node: k,
            path,
            subst: &Verbatim,
        };
        seed.deserialize(kd).map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let (k, v) = &self.entries[self.i];
        self.i += 1;
        let path = self.de.key_path(k.as_scalar().unwrap_or_default());
        seed.deserialize(self.de.child(v, path))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.entries.len() - self.i)
    }
}

struct LocatedAccess<'a, 'b> {
    de: &'b De<'a>,
    i: usize,
}

impl<'de> de::MapAccess<'de> for LocatedAccess<'_, '_> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let key = match self.i {
            0 => LOC_KEY,
            1 => PATH_KEY,
            2 => VALUE_KEY,
            _ => return Ok(None),
        };
        seed.deserialize(key.into_deserializer()).map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        self.i += 1;
        match self.i {
            1 => seed.deserialize(encode_loc(&self.de.node.loc).into_deserializer()),
            2 => seed.deserialize(self.de.path.clone().into_deserializer()),
            _ => seed.deserialize(self.de.child(self.de.node, self.de.path.clone())),
        }
    }
}

struct TextAccess {
    text: Option<String>,
    quoted: Option<bool>,
}

impl<'de> de::MapAccess<'de> for TextAccess {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let key = if self.text.is_some() {
            TEXT_KEY
        } else if self.quoted.is_some() {
            QUOTED_KEY
        } else {
            return Ok(None);
        };
        seed.deserialize(key.into_deserializer()).map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        if let Some(t) = self.text.take() {
            seed.deserialize(t.into_deserializer())
        } else {
            let q = self.quoted.take().unwrap_or(false);
            seed.deserialize(q.into_deserializer())
        }
    }
}

struct UnitOnly<'a, 'b> {
    de: &'b De<'a>,
    variant: String,
}

impl<'de, 'a, 'b> de::EnumAccess<'de> for UnitOnly<'a, 'b> {
    type Error = DeError;
    type Variant = UnitVariant<'a, 'b>;

    fn variant_seed<V: DeserializeSeed<'de>>(
        self,
        seed: V,
    ) -> Result<(V::Value, Self::Variant), DeError> {
        let v = seed.deserialize(self.variant.clone().into_deserializer())?;
        Ok((
            v,
            UnitVariant {
                de: self.de,
                name: self.variant,
            },
        ))
    }
}

struct UnitVariant<'a, 'b> {
    de: &'b De<'a>,
    name: String,
}

impl<'de> de::VariantAccess<'de> for UnitVariant<'_, '_> {
    type Error = DeError;

    fn unit_variant(self) -> Result<(), DeError> {
        Ok(())
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, _seed: T) -> Result<T::Value, DeError> {
        Err(self.de.err(format!(
            "`{}` needs a value: write `{{{}: VALUE}}`",
            self.name, self.name
        )))
    }

    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, _v: V) -> Result<V::Value, DeError> {
        Err(self
            .de
            .err(format!("`{}` needs a list of values", self.name)))
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        _fields: &'static [&'static str],
        _v: V,
    ) -> Result<V::Value, DeError> {
        Err(self
            .de
            .err(format!("`{}` needs a mapping of settings", self.name)))
    }
}

struct MapVariant<'a, 'b> {
    de: &'b De<'a>,
    key: String,
    value: &'a Node,
}

impl<'de, 'a, 'b> de::EnumAccess<'de> for MapVariant<'a, 'b> {
    type Error = DeError;
    type Variant = ValueVariant<'a, 'b>;

    fn variant_seed<V: DeserializeSeed<'de>>(
        self,
        seed: V,
    ) -> Result<(V::Value, Self::Variant), DeError> {
        let v = seed.deserialize(self.key.clone().into_deserializer())?;
        let path = self.de.key_path(&self.key);
        Ok((
            v,
            ValueVariant {
                de: self.de,
                value: self.value,
                path,
            },
        ))
    }
}

struct ValueVariant<'a, 'b> {
    de: &'b De<'a>,
    value: &'a Node,
    path: String,
}

impl<'de> de::VariantAccess<'de> for ValueVariant<'_, '_> {
    type Error = DeError;

    fn unit_variant(self) -> Result<(), DeError> {
        if self.value.is_null() {
            Ok(())
        } else {
            Err(DeError::new("this takes no value").locate(&self.value.loc, &self.path))
        }
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, DeError> {
        seed.deserialize(self.de.child(self.value, self.path))
    }

    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, v: V) -> Result<V::Value, DeError> {
        de::Deserializer::deserialize_seq(self.de.child(self.value, self.path), v)
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        _fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, DeError> {
        de::Deserializer::deserialize_map(self.de.child(self.value, self.path), v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::yaml::parse;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        grace_s: f64,
        #[serde(default)]
        flag: bool,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Item {
        name: String,
        #[serde(default)]
        args: Vec<String>,
        stop: Option<Inner>,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        items: Vec<Item>,
    }

    fn de(text: &str) -> Result<Doc, DeError> {
        let n = parse(text, None).unwrap();
        from_node(&n, "", &Verbatim)
    }

    #[test]
    fn scalars_take_the_type_asked_for() {
        let d =
            de("items:\n  - name: a\n    args: [--units, 5, true]\n    stop: {grace_s: '30'}\n")
                .unwrap();
        assert_eq!(d.items[0].args, vec!["--units", "5", "true"]);
        assert_eq!(d.items[0].stop.as_ref().unwrap().grace_s, 30.0);
    }

    #[test]
    fn unknown_key_names_line_and_path() {
        let e =
            de("items:\n  - name: rec\n    stop:\n      grace_s: 1\n      grace: 2\n").unwrap_err();
        assert_eq!(e.loc, Some(Loc::File { line: 5, col: 7 }));
        assert_eq!(e.path.as_deref(), Some("items[0] (rec).stop.grace"));
        assert!(e.message.contains("unknown key `grace`"), "{}", e.message);
    }

    #[test]
    fn wrong_type_names_the_value() {
        let e = de("items:\n  - name: rec\n    stop: {grace_s: soon}\n").unwrap_err();
        assert_eq!(e.loc, Some(Loc::File { line: 3, col: 21 }));
        assert_eq!(e.path.as_deref(), Some("items[0] (rec).stop.grace_s"));
        assert!(
            e.message.contains("expected a number, got `soon`"),
            "{}",
            e.message
        );
    }

    #[test]
    fn missing_key_is_located_at_its_mapping() {
        let e = de("items:\n  - args: []\n").unwrap_err();
        assert_eq!(e.loc, Some(Loc::File { line: 2, col: 5 }));
        assert_eq!(e.path.as_deref(), Some("items[0]"));
        assert!(e.message.contains("missing key `name`"));
    }

    #[test]
    fn list_expected() {
        let e = de("items:\n  - name: a\n    args: --units 5\n").unwrap_err();
        assert!(e.message.contains("expected a list"), "{}", e.message);
        assert_eq!(e.loc, Some(Loc::File { line: 3, col: 11 }));
    }

    #[test]
    fn located_records_where() {
        #[derive(Deserialize)]
        struct D {
            a: Vec<Located<String>>,
        }
        let n = parse("a:\n  - x\n  - y\n", None).unwrap();
        let d: D = from_node(&n, "", &Verbatim).unwrap();
        assert_eq!(d.a[1].loc, Loc::File { line: 3, col: 5 });
        assert_eq!(d.a[1].path, "a[1]");
        assert_eq!(d.a[1].value, "y");
    }

    #[test]
    fn numbers() {
        assert_eq!(parse_float("1e3"), Some(1000.0));
        assert_eq!(parse_float("5"), Some(5.0));
        assert_eq!(parse_float("-.inf"), Some(f64::NEG_INFINITY));
        assert_eq!(parse_float("1.2.3"), None);
        assert_eq!(parse_float("e"), None);
        assert_eq!(parse_int("0x1F"), Some(31));
        assert_eq!(parse_int("-12"), Some(-12));
        assert_eq!(parse_int("1.0"), None);
    }
}
