//! A YAML document read into a tree that keeps where every key and value came from.
//!
//! The launch configuration is parsed with `saphyr-parser` (a YAML 1.2 event parser) into
//! [`Node`]s carrying their [`Loc`]: the line and column in the file, or the `--set` argument that
//! put the value there. `crate::de` then deserializes the tree with serde, so that every error can
//! name the file, the line and the key.

use std::collections::HashMap;
use std::fmt;

use saphyr_parser::{Event, Parser, ScalarStyle, Span};

/// Where a value came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Loc {
    /// A position in the configuration file: line and column, both 1-based.
    File {
        /// Line, 1-based.
        line: usize,
        /// Column, 1-based.
        col: usize,
    },
    /// A `--set` argument of the command line.
    Set {
        /// The argument as given (`KEY=VALUE`).
        arg: String,
    },
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Loc::File { line, col } => write!(f, "line {line}, column {col}"),
            Loc::Set { arg } => write!(f, "--set {arg}"),
        }
    }
}

/// How a scalar was written: plain scalars are typed by their text (`5`, `true`, `null`), quoted
/// and block scalars are always strings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Plain (unquoted).
    Plain,
    /// Single- or double-quoted, literal or folded block.
    Quoted,
}

/// A YAML value with its location.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The value.
    pub kind: Kind,
    /// Where it was written.
    pub loc: Loc,
}

/// The shapes a YAML value takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// A scalar: its text (before `${...}` substitution) and how it was written.
    Scalar(String, Style),
    /// A sequence.
    Seq(Vec<Node>),
    /// A mapping, in document order. Keys are scalars (checked when the tree is built).
    Map(Vec<(Node, Node)>),
}

impl Node {
    /// A plain or quoted scalar.
    pub fn scalar(text: impl Into<String>, style: Style, loc: Loc) -> Node {
        Node {
            kind: Kind::Scalar(text.into(), style),
            loc,
        }
    }

    /// An empty mapping.
    pub fn map(loc: Loc) -> Node {
        Node {
            kind: Kind::Map(Vec::new()),
            loc,
        }
    }

    /// The scalar text, if a scalar.
    pub fn as_scalar(&self) -> Option<&str> {
        match &self.kind {
            Kind::Scalar(s, _) => Some(s),
            _ => None,
        }
    }

    /// Whether this is the YAML null (`~`, `null`, or nothing, written plain).
    pub fn is_null(&self) -> bool {
        matches!(&self.kind, Kind::Scalar(s, Style::Plain) if is_null_text(s))
    }

    /// The value of `key` in a mapping.
    pub fn get(&self, key: &str) -> Option<&Node> {
        match &self.kind {
            Kind::Map(entries) => entries
                .iter()
                .find(|(k, _)| k.as_scalar() == Some(key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// The value of `key` in a mapping, mutably.
    pub fn get_mut(&mut self, key: &str) -> Option<&mut Node> {
        match &mut self.kind {
            Kind::Map(entries) => entries
                .iter_mut()
                .find(|(k, _)| k.as_scalar() == Some(key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// A short name of the node's shape, for error messages.
    pub fn shape(&self) -> &'static str {
        match &self.kind {
            Kind::Scalar(..) if self.is_null() => "null",
            Kind::Scalar(..) => "a scalar",
            Kind::Seq(_) => "a list",
            Kind::Map(_) => "a mapping",
        }
    }
}

/// Whether a plain scalar's text is the YAML 1.2 core-schema null.
pub fn is_null_text(s: &str) -> bool {
    matches!(s, "" | "~" | "null" | "Null" | "NULL")
}

/// A YAML syntax error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyntaxError {
    /// Where the parser stopped.
    pub loc: Loc,
    /// The parser's message.
    pub message: String,
}

/// Parses one YAML document into a tree. `origin` is the location given to every value when the
/// text comes from the command line (a `--set` value); `None` means a file (lines and columns).
pub fn parse(text: &str, origin: Option<&Loc>) -> Result<Node, SyntaxError> {
    let mut parser = Parser::new_from_str(text);
    let mut b = Builder {
        origin: origin.cloned(),
        stack: Vec::new(),
        anchors: HashMap::new(),
        docs: Vec::new(),
    };
    loop {
        let next = match parser.next_event() {
            None => break,
            Some(Ok(ev)) => ev,
            Some(Err(e)) => {
                let m = e.marker();
                return Err(SyntaxError {
                    loc: b.loc_at(m.line(), m.col()),
                    message: e.info().to_string(),
                });
            }
        };
        let (event, span) = next;
        if matches!(event, Event::StreamEnd) {
            break;
        }
        b.event(event, span)?;
    }
    let mut docs = b.docs;
    match docs.len() {
        0 => Ok(Node::scalar(
            "",
            Style::Plain,
            b.origin.unwrap_or(Loc::File { line: 1, col: 1 }),
        )),
        1 => Ok(docs.remove(0)),
        _ => Err(SyntaxError {
            loc: docs[1].loc.clone(),
            message: "more than one YAML document (`---`): a launch configuration is one document"
                .into(),
        }),
    }
}

enum Frame {
    Seq(Vec<Node>, Loc, usize),
    Map(Vec<(Node, Node)>, Option<Node>, Loc, usize),
}

struct Builder {
    origin: Option<Loc>,
    stack: Vec<Frame>,
    anchors: HashMap<usize, Node>,
    docs: Vec<Node>,
}

impl Builder {
    fn loc_at(&self, line: usize, col0: usize) -> Loc {
        match &self.origin {
            Some(o) => o.clone(),
            None => Loc::File {
                line,
                col: col0 + 1,
            },
        }
    }

    fn loc(&self, span: &Span) -> Loc {
        self.loc_at(span.start.line(), span.start.col())
    }

    fn event(&mut self, event: Event<'_>, span: Span) -> Result<(), SyntaxError> {
        match event {
            Event::Nothing | Event::StreamStart | Event::StreamEnd => Ok(()),
            Event::DocumentStart(_) | Event::DocumentEnd => Ok(()),
            Event::Alias(id) => {
                let node = self.anchors.get(&id).cloned().ok_or_else(|| SyntaxError {
                    loc: self.loc(&span),
                    message: "alias to an unknown anchor".into(),
                })?;
                self.push_value(node)
            }
            Event::Scalar(text, style, anchor, _tag) => {
                let style = match style {
                    ScalarStyle::Plain => Style::Plain,
                    _ => Style::Quoted,
                };
                let node = Node::scalar(text.into_owned(), style, self.loc(&span));
                if anchor > 0 {
                    self.anchors.insert(anchor, node.clone());
                }
                self.push_value(node)
            }
            Event::SequenceStart(anchor, _) => {
                let loc = self.loc(&span);
                self.stack.push(Frame::Seq(Vec::new(), loc, anchor));
                Ok(())
            }
            Event::MappingStart(anchor, _) => {
                let loc = self.loc(&span);
                self.stack.push(Frame::Map(Vec::new(), None, loc, anchor));
                Ok(())
            }
            Event::SequenceEnd => match self.stack.pop() {
                Some(Frame::Seq(items, loc, anchor)) => {
                    let node = Node {
                        kind: Kind::Seq(items),
                        loc,
                    };
                    if anchor > 0 {
                        self.anchors.insert(anchor, node.clone());
                    }
                    self.push_value(node)
                }
                _ => Err(SyntaxError {
                    loc: self.loc(&span),
                    message: "unbalanced sequence end".into(),
                }),
            },
            Event::MappingEnd => match self.stack.pop() {
                Some(Frame::Map(entries, None, loc, anchor)) => {
                    let node = Node {
                        kind: Kind::Map(entries),
                        loc,
                    };
                    if anchor > 0 {
                        self.anchors.insert(anchor, node.clone());
                    }
                    self.push_value(node)
                }
                _ => Err(SyntaxError {
                    loc: self.loc(&span),
                    message: "unbalanced mapping end".into(),
                }),
            },
        }
    }

    fn push_value(&mut self, node: Node) -> Result<(), SyntaxError> {
        match self.stack.last_mut() {
            None => {
                self.docs.push(node);
                Ok(())
            }
            Some(Frame::Seq(items, ..)) => {
                items.push(node);
                Ok(())
            }
            Some(Frame::Map(entries, pending, ..)) => match pending.take() {
                None => {
                    let Kind::Scalar(key, _) = &node.kind else {
                        return Err(SyntaxError {
                            loc: node.loc.clone(),
                            message: format!(
                                "a mapping key must be a scalar, not {}",
                                node.shape()
                            ),
                        });
                    };
                    if let Some((first, _)) =
                        entries.iter().find(|(k, _)| k.as_scalar() == Some(key))
                    {
                        return Err(SyntaxError {
                            loc: node.loc.clone(),
                            message: format!(
                                "duplicate key `{key}` (first given at {})",
                                first.loc
                            ),
                        });
                    }
                    *pending = Some(node);
                    Ok(())
                }
                Some(key) => {
                    entries.push((key, node));
                    Ok(())
                }
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_lines_and_columns() {
        let n = parse("a: 1\nb:\n  - x\n  - 'y'\n", None).unwrap();
        let b = n.get("b").unwrap();
        let Kind::Seq(items) = &b.kind else { panic!() };
        assert_eq!(items[0].loc, Loc::File { line: 3, col: 5 });
        assert_eq!(items[1].kind, Kind::Scalar("y".into(), Style::Quoted));
        assert_eq!(n.get("a").unwrap().loc, Loc::File { line: 1, col: 4 });
    }

    #[test]
    fn duplicate_keys_are_refused_with_both_lines() {
        let e = parse("a: 1\nb: 2\na: 3\n", None).unwrap_err();
        assert_eq!(e.loc, Loc::File { line: 3, col: 1 });
        assert!(e.message.contains("duplicate key `a`"), "{}", e.message);
        assert!(e.message.contains("line 1"), "{}", e.message);
    }

    #[test]
    fn syntax_errors_have_a_line() {
        let e = parse("a: [1, 2\nb: 3\n", None).unwrap_err();
        assert!(matches!(e.loc, Loc::File { line, .. } if line >= 1));
    }

    #[test]
    fn aliases_copy_the_anchored_value() {
        let n = parse("a: &x {k: v}\nb: *x\n", None).unwrap();
        assert_eq!(n.get("b").unwrap().get("k").unwrap().as_scalar(), Some("v"));
    }

    #[test]
    fn two_documents_are_refused() {
        assert!(parse("a: 1\n---\nb: 2\n", None).is_err());
    }
}
