//! Generates the Rust message types from `msg/*.msg`, the single source of truth of the
//! `sprl_msgs` interface package.
//!
//! Each `.msg` file becomes one serde struct whose fields appear in the file's order (the order
//! CDR serialises them in), with the file's comments as documentation, an
//! `impl ros2_client::Message` and an `impl SprlMessage` that carries the file's text. Only the
//! subset of the .msg grammar this package uses is accepted (primitive types and unbounded
//! sequences of them, no constants or defaults); anything else fails the build with the file and
//! line, as does a field name that breaks the ROS 2 naming rules or a message without the
//! `run_id` and `iteration` fields every message of a run must carry. Each type also gets its
//! RIHS01 type hash (`TYPE_HASH`), computed from the file's fields as rosidl computes it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

// The type hashes are computed here, by the same code the crate exports.
#[allow(dead_code)]
#[path = "src/type_description.rs"]
mod type_description;

struct Field {
    name: String,
    ros_type: String,
    rust_type: String,
    doc: Vec<String>,
    float: Float,
}

#[derive(PartialEq)]
enum Float {
    No,
    Scalar,
    Sequence,
}

/// How a float field's value becomes an `f64` in the generated code.
fn widen(ros_type: &str, value: &str) -> String {
    if ros_type.starts_with("float32") {
        format!("f64::from({value})")
    } else {
        value.to_string()
    }
}

struct Msg {
    name: String,
    file: PathBuf,
    doc: Vec<String>,
    fields: Vec<Field>,
}

fn primitive(ros: &str) -> Option<&'static str> {
    Some(match ros {
        "bool" => "bool",
        "byte" | "uint8" | "char" => "u8",
        "int8" => "i8",
        "int16" => "i16",
        "uint16" => "u16",
        "int32" => "i32",
        "uint32" => "u32",
        "int64" => "i64",
        "uint64" => "u64",
        "float32" => "f32",
        "float64" => "f64",
        "string" => "String",
        _ => return None,
    })
}

/// ROS 2 field names: lower case letter first, then lower case letters, digits and single
/// underscores, no trailing underscore.
fn valid_field_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some('a'..='z'))
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !name.contains("__")
        && !name.ends_with('_')
}

/// ROS 2 message names: upper camel case, letters and digits.
fn valid_type_name(name: &str) -> bool {
    matches!(name.chars().next(), Some('A'..='Z'))
        && name.chars().all(|c| c.is_ascii_alphanumeric())
}

fn parse(file: &Path) -> Result<Msg, String> {
    let name = file
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| format!("{}: no file name", file.display()))?
        .to_string();
    if !valid_type_name(&name) {
        return Err(format!(
            "{}: `{name}` is not a valid message name",
            file.display()
        ));
    }
    let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
    let mut doc = Vec::new();
    let mut header_done = false;
    let mut pending: Vec<String> = Vec::new();
    let mut fields = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let at = || format!("{}:{}", file.display(), number + 1);
        let trimmed = line.trim();
        if trimmed.is_empty() {
            if !header_done && !doc.is_empty() {
                header_done = true;
            }
            pending.clear();
            continue;
        }
        if let Some(comment) = trimmed.strip_prefix('#') {
            let comment = comment.strip_prefix(' ').unwrap_or(comment).to_string();
            if header_done {
                pending.push(comment);
            } else {
                doc.push(comment);
            }
            continue;
        }
        header_done = true;
        let (decl, trailing) = match trimmed.split_once('#') {
            Some((d, c)) => (d.trim(), Some(c.trim().to_string())),
            None => (trimmed, None),
        };
        if decl.contains('=') {
            return Err(format!(
                "{}: constants and defaults are not supported",
                at()
            ));
        }
        let mut parts = decl.split_whitespace();
        let (Some(ros_type), Some(field), None) = (parts.next(), parts.next(), parts.next()) else {
            return Err(format!("{}: expected `type name`, found `{decl}`", at()));
        };
        if !valid_field_name(field) {
            return Err(format!(
                "{}: `{field}` breaks the ROS 2 field name rules",
                at()
            ));
        }
        let (base, sequence) = match ros_type.strip_suffix("[]") {
            Some(base) => (base, true),
            None => (ros_type, false),
        };
        let Some(rust) = primitive(base) else {
            return Err(format!("{}: type `{ros_type}` is not supported here", at()));
        };
        let rust_type = if sequence {
            format!("Vec<{rust}>")
        } else {
            rust.to_string()
        };
        let float = match (base, sequence) {
            ("float32" | "float64", false) => Float::Scalar,
            ("float32" | "float64", true) => Float::Sequence,
            _ => Float::No,
        };
        let mut field_doc = std::mem::take(&mut pending);
        field_doc.extend(trailing);
        if fields.iter().any(|f: &Field| f.name == field) {
            return Err(format!("{}: field `{field}` appears twice", at()));
        }
        fields.push(Field {
            name: field.to_string(),
            ros_type: ros_type.to_string(),
            rust_type,
            doc: field_doc,
            float,
        });
    }
    for (required, ty) in [("run_id", "string"), ("iteration", "int64")] {
        if !fields
            .iter()
            .any(|f| f.name == required && f.ros_type == ty)
        {
            return Err(format!(
                "{}: every sprl message carries `{ty} {required}`",
                file.display()
            ));
        }
    }
    Ok(Msg {
        name,
        file: file.to_path_buf(),
        doc,
        fields,
    })
}

fn doc_lines(out: &mut String, indent: &str, lines: &[String]) {
    for line in lines {
        if line.is_empty() {
            let _ = writeln!(out, "{indent}///");
        } else {
            let _ = writeln!(out, "{indent}/// {line}");
        }
    }
}

fn generate(msg: &Msg) -> Result<String, String> {
    let mut out = String::new();
    let name = &msg.name;
    let type_hash = type_description::TypeDescription::of_flat_message(
        &format!("sprl_msgs/msg/{name}"),
        msg.fields
            .iter()
            .map(|f| (f.name.as_str(), f.ros_type.as_str())),
    )
    .map_err(|e| format!("{}: no type description: {e}", msg.file.display()))?
    .type_hash();
    doc_lines(&mut out, "", &msg.doc);
    let _ = writeln!(
        out,
        "///\n/// Generated from `msg/{name}.msg` (`sprl_msgs/msg/{name}`)."
    );
    let _ = writeln!(
        out,
        "#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]"
    );
    let _ = writeln!(out, "pub struct {name} {{");
    for f in &msg.fields {
        doc_lines(&mut out, "    ", &f.doc);
        let _ = writeln!(out, "    pub {}: {},", f.name, f.rust_type);
    }
    let _ = writeln!(out, "}}\n");
    let _ = writeln!(out, "impl {name} {{");
    let _ = writeln!(
        out,
        "    /// The text of `msg/{name}.msg`, as ROS 2 tools and MCAP store it."
    );
    let _ = writeln!(
        out,
        "    pub const DEFINITION: &'static str = include_str!({:?});",
        msg.file.display().to_string()
    );
    let _ = writeln!(
        out,
        "    /// The RIHS01 type hash of `sprl_msgs/msg/{name}` (REP 2011), as rosidl computes it."
    );
    let _ = writeln!(
        out,
        "    pub const TYPE_HASH: &'static str = {type_hash:?};"
    );
    let _ = writeln!(out, "}}\n");
    let _ = writeln!(out, "impl ros2_client::Message for {name} {{}}\n");
    let _ = writeln!(out, "impl crate::SprlMessage for {name} {{");
    let _ = writeln!(out, "    const NAME: &'static str = {name:?};");
    let _ = writeln!(
        out,
        "    const DEFINITION: &'static str = Self::DEFINITION;"
    );
    let _ = writeln!(out, "    const TYPE_HASH: &'static str = Self::TYPE_HASH;");
    let _ = writeln!(out, "    const FIELDS: &'static [crate::FieldSpec] = &[");
    for f in &msg.fields {
        let _ = writeln!(
            out,
            "        crate::FieldSpec {{ name: {:?}, ros_type: {:?} }},",
            f.name, f.ros_type
        );
    }
    let _ = writeln!(out, "    ];");
    let _ = writeln!(out, "    fn run_id(&self) -> &str {{ &self.run_id }}");
    let _ = writeln!(out, "    fn iteration(&self) -> i64 {{ self.iteration }}");
    let _ = writeln!(
        out,
        "    fn first_non_finite(&self) -> Option<crate::NonFinite> {{"
    );
    for f in &msg.fields {
        match f.float {
            Float::No => {}
            Float::Scalar => {
                let _ = writeln!(
                    out,
                    "        if !self.{0}.is_finite() {{ return Some(crate::NonFinite {{ field: {0:?}, index: None, value: {1} }}); }}",
                    f.name,
                    widen(&f.ros_type, &format!("self.{}", f.name))
                );
            }
            Float::Sequence => {
                let _ = writeln!(
                    out,
                    "        if let Some((i, v)) = self.{0}.iter().enumerate().find(|(_, v)| !v.is_finite()) {{ return Some(crate::NonFinite {{ field: {0:?}, index: Some(i), value: {1} }}); }}",
                    f.name,
                    widen(&f.ros_type, "*v")
                );
            }
        }
    }
    let _ = writeln!(out, "        None\n    }}\n}}\n");
    Ok(out)
}

fn main() -> Result<(), String> {
    let dir =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?).join("msg");
    println!("cargo::rerun-if-changed={}", dir.display());
    println!("cargo::rerun-if-changed=src/type_description.rs");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "msg"))
        .collect();
    files.sort();
    let mut out = String::from("// Generated by build.rs from msg/*.msg; do not edit.\n\n");
    let mut names = Vec::new();
    for file in &files {
        println!("cargo::rerun-if-changed={}", file.display());
        let msg = parse(file)?;
        out.push_str(&generate(&msg)?);
        names.push(msg.name);
    }
    let _ = writeln!(
        out,
        "/// The names of all messages of the package, in file order.\npub const MESSAGE_NAMES: &[&str] = &{names:?};"
    );
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    std::fs::write(out_dir.join("messages.rs"), out).map_err(|e| e.to_string())
}
