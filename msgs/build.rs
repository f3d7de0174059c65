//! Generates the Rust types of morphwing_msgs from the interface files, so that the .msg files
//! are the one source of truth: `msg/*.msg` and `srv/*.srv` (package `morphwing_msgs`) and
//! `ros_std/<pkg>/{msg,srv}/*` (verbatim copies of the ROS 2 Jazzy standard interfaces that
//! morphwing uses; a test compares them with the files the Jazzy wheels install).

#[path = "src/idl.rs"]
#[allow(dead_code)]
mod idl;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use idl::{Arity, BaseType, MsgSpec, Primitive};

/// One interface to generate.
struct Item {
    package: String,
    /// "msg" or "srv"
    kind: &'static str,
    name: String,
    text: String,
}

fn collect(dir: &Path, package: &str, kind: &'static str, out: &mut Vec<Item>) {
    let Ok(rd) = fs::read_dir(dir) else { return };
    let mut paths: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for p in paths {
        let ext = if kind == "msg" { "msg" } else { "srv" };
        if p.extension().and_then(|e| e.to_str()) != Some(ext) {
            continue;
        }
        println!("cargo:rerun-if-changed={}", p.display());
        let name = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_else(|| panic!("bad file name {}", p.display()))
            .to_string();
        let text = fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        out.push(Item {
            package: package.to_string(),
            kind,
            name,
            text,
        });
    }
}

fn rust_ident(name: &str) -> String {
    const KEYWORDS: [&str; 40] = [
        "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn",
        "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref",
        "return", "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe",
        "use", "where", "while", "async", "await", "dyn", "box", "yield",
    ];
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

/// Where a package's modules live in the crate: our own at the root, the others under their name.
fn pkg_path(package: &str) -> String {
    if package == "morphwing_msgs" {
        "crate".to_string()
    } else {
        format!("crate::{package}")
    }
}

fn elem_type(base: &BaseType) -> String {
    match base {
        BaseType::Primitive(p) => p.rust_type().to_string(),
        BaseType::String { .. } => "::std::string::String".to_string(),
        BaseType::WString { .. } => "crate::WString".to_string(),
        BaseType::Named { package, name } => format!("{}::msg::{name}", pkg_path(package)),
    }
}

fn field_type(f: &idl::Field) -> String {
    let e = elem_type(&f.base);
    match f.arity {
        Arity::Single => e,
        Arity::Fixed(n) => format!("[{e}; {n}]"),
        Arity::Unbounded | Arity::Bounded(_) => format!("::std::vec::Vec<{e}>"),
    }
}

fn literal(base: &BaseType, value: &str) -> String {
    let v = value.trim();
    match base {
        BaseType::Primitive(Primitive::Bool) => match v.to_ascii_lowercase().as_str() {
            "true" | "1" => "true".into(),
            _ => "false".into(),
        },
        BaseType::Primitive(Primitive::Float32) | BaseType::Primitive(Primitive::Float64) => {
            let mut s = v.to_string();
            if !s.contains(['.', 'e', 'E']) && !s.contains("inf") && !s.contains("nan") {
                s.push_str(".0");
            }
            let t = if matches!(base, BaseType::Primitive(Primitive::Float32)) {
                "f32"
            } else {
                "f64"
            };
            match s.to_ascii_lowercase().as_str() {
                "inf" | "+inf" => format!("{t}::INFINITY"),
                "-inf" => format!("{t}::NEG_INFINITY"),
                "nan" => format!("{t}::NAN"),
                _ => format!("{s}_{t}"),
            }
        }
        BaseType::Primitive(p) => format!("{v}_{}", p.rust_type()),
        BaseType::String { .. } | BaseType::WString { .. } => {
            let inner = v
                .strip_prefix('"')
                .and_then(|s| s.strip_suffix('"'))
                .or_else(|| v.strip_prefix('\'').and_then(|s| s.strip_suffix('\'')))
                .unwrap_or(v);
            format!("{inner:?}")
        }
        BaseType::Named { .. } => panic!("named types have no literal"),
    }
}

fn default_expr(f: &idl::Field) -> String {
    match (&f.default, f.arity) {
        (None, Arity::Fixed(n)) => {
            let e = elem_default(&f.base);
            format!("[{}]", vec![e; n].join(", "))
        }
        (None, _) => "::core::default::Default::default()".into(),
        (Some(d), Arity::Single) => {
            let l = literal(&f.base, d);
            if matches!(f.base, BaseType::String { .. }) {
                format!("{l}.to_string()")
            } else {
                l
            }
        }
        (Some(d), arity) => {
            let inner = d.trim().trim_start_matches('[').trim_end_matches(']');
            let items: Vec<String> = inner
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(|s| {
                    let l = literal(&f.base, s);
                    if matches!(f.base, BaseType::String { .. }) {
                        format!("{l}.to_string()")
                    } else {
                        l
                    }
                })
                .collect();
            match arity {
                Arity::Fixed(_) => format!("[{}]", items.join(", ")),
                _ => format!("vec![{}]", items.join(", ")),
            }
        }
    }
}

fn elem_default(base: &BaseType) -> String {
    match base {
        BaseType::Primitive(Primitive::Bool) => "false".into(),
        BaseType::Primitive(Primitive::Float32) => "0.0_f32".into(),
        BaseType::Primitive(Primitive::Float64) => "0.0_f64".into(),
        BaseType::Primitive(p) => format!("0_{}", p.rust_type()),
        _ => "::core::default::Default::default()".into(),
    }
}

fn doc_lines(out: &mut String, indent: &str, doc: &str) {
    for line in doc.lines() {
        let line = line.trim_end();
        if line.is_empty() {
            let _ = writeln!(out, "{indent}///");
        } else {
            let _ = writeln!(
                out,
                "{indent}/// {}",
                line.replace('[', "\\[").replace(']', "\\]")
            );
        }
    }
}

fn gen_struct(out: &mut String, spec: &MsgSpec, type_name: &str, definition: &str) {
    let name = &spec.name;
    let mut doc = format!("`{type_name}`");
    if !spec.doc.trim().is_empty() {
        doc.push_str("\n\n");
        doc.push_str(&spec.doc);
    }
    doc_lines(out, "    ", &doc);
    let _ = writeln!(
        out,
        "    #[derive(Debug, Clone, PartialEq, ::serde::Serialize, ::serde::Deserialize)]"
    );
    let _ = writeln!(out, "    #[serde(default)]");
    let _ = writeln!(out, "    pub struct {name} {{");
    let mut fields = spec.fields.clone();
    if fields.is_empty() {
        // rosidl gives an empty message one uint8 member so that its C struct is not empty; the
        // CDR of such a message is that one byte.
        fields.push(idl::Field {
            name: "structure_needs_at_least_one_member".into(),
            base: BaseType::Primitive(Primitive::Uint8),
            arity: Arity::Single,
            default: None,
            doc: "Placeholder member rosidl adds to an empty message (always 0).".into(),
        });
    }
    for f in &fields {
        let d = if f.doc.is_empty() {
            format!("`{}`", f.name)
        } else {
            f.doc.clone()
        };
        doc_lines(out, "        ", &d);
        let _ = writeln!(
            out,
            "        pub {}: {},",
            rust_ident(&f.name),
            field_type(f)
        );
    }
    let _ = writeln!(out, "    }}");
    // Default
    let _ = writeln!(out, "    impl ::core::default::Default for {name} {{");
    let _ = writeln!(out, "        fn default() -> Self {{");
    let _ = writeln!(out, "            Self {{");
    for f in &fields {
        let _ = writeln!(
            out,
            "                {}: {},",
            rust_ident(&f.name),
            default_expr(f)
        );
    }
    let _ = writeln!(out, "            }}\n        }}\n    }}");
    if !spec.constants.is_empty() {
        let _ = writeln!(out, "    impl {name} {{");
        for c in &spec.constants {
            let d = if c.doc.is_empty() {
                format!("`{} = {}`", c.name, c.value)
            } else {
                format!("{} (`{}`)", c.doc, c.value)
            };
            doc_lines(out, "        ", &d);
            let (ty, val) = match &c.base {
                BaseType::String { .. } | BaseType::WString { .. } => {
                    ("&'static str".to_string(), literal(&c.base, &c.value))
                }
                b => (elem_type(b), literal(b, &c.value)),
            };
            let _ = writeln!(out, "        pub const {}: {ty} = {val};", c.name);
        }
        let _ = writeln!(out, "    }}");
    }
    let _ = writeln!(
        out,
        "    #[cfg(feature = \"ros2-client\")]\n    impl ::ros2_client::Message for {name} {{}}"
    );
    let _ = writeln!(out, "    impl crate::RosMessage for {name} {{");
    let _ = writeln!(
        out,
        "        const TYPE_NAME: &'static str = {type_name:?};"
    );
    let _ = writeln!(
        out,
        "        const DEFINITION: &'static str = {definition:?};"
    );
    let _ = writeln!(out, "    }}");
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/idl.rs");
    // Directories: cargo rescans them, so added files count too.
    for d in ["msg", "srv", "ros_std"] {
        println!("cargo:rerun-if-changed={d}");
    }
    let mut items = Vec::new();
    collect(&root.join("msg"), "morphwing_msgs", "msg", &mut items);
    collect(&root.join("srv"), "morphwing_msgs", "srv", &mut items);
    let std_root = root.join("ros_std");
    let mut pkgs: Vec<PathBuf> = fs::read_dir(&std_root)
        .unwrap_or_else(|e| panic!("{}: {e}", std_root.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    pkgs.sort();
    for p in &pkgs {
        let pkg = p
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_string();
        collect(&p.join("msg"), &pkg, "msg", &mut items);
        collect(&p.join("srv"), &pkg, "srv", &mut items);
    }

    // Every message text by (package, type), for the definition assembly. Services contribute
    // their request/response halves as <Srv>_Request / <Srv>_Response messages.
    let mut texts: BTreeMap<(String, String), String> = BTreeMap::new();
    for it in &items {
        if it.kind == "msg" {
            texts.insert((it.package.clone(), it.name.clone()), it.text.clone());
        } else {
            let (req, resp) = idl::split_srv(&it.text)
                .unwrap_or_else(|| panic!("{}/srv/{}: no '---' separator", it.package, it.name));
            texts.insert(
                (it.package.clone(), format!("{}_Request", it.name)),
                req.to_string(),
            );
            texts.insert(
                (it.package.clone(), format!("{}_Response", it.name)),
                resp.to_string(),
            );
        }
    }
    let lookup = |p: &str, t: &str| texts.get(&(p.to_string(), t.to_string())).cloned();

    // Group by package and kind.
    let mut by_pkg: BTreeMap<String, (String, String)> = BTreeMap::new();
    let mut registry = String::new();
    for it in &items {
        let entry = by_pkg.entry(it.package.clone()).or_default();
        if it.kind == "msg" {
            let spec =
                idl::parse_msg(&it.package, &it.name, &it.text).unwrap_or_else(|e| panic!("{e}"));
            let type_name = format!("{}/msg/{}", it.package, it.name);
            let def = idl::full_definition(&format!("{}/{}", it.package, it.name), &lookup)
                .unwrap_or_else(|missing| panic!("{type_name}: definition of {missing} not found"));
            gen_struct(&mut entry.0, &spec, &type_name, &def);
            let _ = writeln!(
                registry,
                "        {type_name:?} | \"{}/{}\" => Some(<{}::msg::{} as crate::RosMessage>::DEFINITION),",
                it.package,
                it.name,
                pkg_path(&it.package),
                it.name
            );
        } else {
            let (req, resp) = idl::split_srv(&it.text).unwrap_or_default();
            for (suffix, text) in [("Request", req), ("Response", resp)] {
                let n = format!("{}_{suffix}", it.name);
                let spec = idl::parse_msg(&it.package, &n, text).unwrap_or_else(|e| panic!("{e}"));
                let type_name = format!("{}/srv/{}", it.package, n);
                let def = idl::full_definition(&format!("{}/{}", it.package, n), &lookup)
                    .unwrap_or_else(|missing| {
                        panic!("{type_name}: definition of {missing} not found")
                    });
                gen_struct(&mut entry.1, &spec, &type_name, &def);
            }
            let _ = writeln!(
                entry.1,
                "    /// The service `{}/srv/{}`.",
                it.package, it.name
            );
            let _ = writeln!(
                entry.1,
                "    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]"
            );
            let _ = writeln!(entry.1, "    pub struct {};", it.name);
            let _ = writeln!(entry.1, "    impl crate::RosService for {} {{", it.name);
            let _ = writeln!(entry.1, "        type Request = {}_Request;", it.name);
            let _ = writeln!(entry.1, "        type Response = {}_Response;", it.name);
            let _ = writeln!(
                entry.1,
                "        const TYPE_NAME: &'static str = \"{}/srv/{}\";",
                it.package, it.name
            );
            let _ = writeln!(entry.1, "    }}");
        }
    }

    let mut out = String::new();
    let _ = writeln!(
        out,
        "// Generated by msgs/build.rs from the interface files. Do not edit.\n"
    );
    for (pkg, (msgs, srvs)) in &by_pkg {
        let (open, close) = if pkg == "morphwing_msgs" {
            (String::new(), String::new())
        } else {
            (
                format!("/// The ROS 2 package `{pkg}`.\npub mod {pkg} {{\n"),
                "}\n".to_string(),
            )
        };
        out.push_str(&open);
        if !msgs.is_empty() {
            let _ = writeln!(
                out,
                "/// Messages of `{pkg}`.\n#[allow(non_camel_case_types, clippy::all)]\npub mod msg {{"
            );
            out.push_str(msgs);
            let _ = writeln!(out, "}}");
        }
        if !srvs.is_empty() {
            let _ = writeln!(
                out,
                "/// Services of `{pkg}`.\n#[allow(non_camel_case_types, clippy::all)]\npub mod srv {{"
            );
            out.push_str(srvs);
            let _ = writeln!(out, "}}");
        }
        out.push_str(&close);
    }
    let _ = writeln!(
        out,
        "/// The full ros2msg definition (with dependencies, as rosbag2 writes it) of any message \
         type this crate knows, by `pkg/msg/Type` or `pkg/Type`.\n\
         pub fn definition_for(type_name: &str) -> Option<&'static str> {{\n    match type_name {{\n{registry}        _ => None,\n    }}\n}}"
    );
    let dest =
        PathBuf::from(std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into())).join("generated.rs");
    fs::write(&dest, out).unwrap_or_else(|e| panic!("{}: {e}", dest.display()));
}
