//! ROS 2 type descriptions and their RIHS01 type hashes (REP 2011), as rosidl computes them.
//!
//! A type description lists a message's fields, each with a numeric type id
//! (`type_description_interfaces/msg/FieldType`), a capacity (array size or sequence bound), a
//! string capacity (string bound) and the name of a nested type, plus the descriptions of all
//! nested types it references (sorted by name). The type hash is the SHA-256 of that
//! description serialised as JSON the way rosidl's `rosidl_generator_type_description` does it
//! (Python's `json.dumps` with separators `", "` and `": "`, keys in declaration order, ASCII
//! only, default values left out), written `RIHS01_<64 hex digits>`. ROS 2 nodes announce it in
//! discovery and rosbag2 records it per topic.
//!
//! `.msg` field types map as rosidl's `.msg`-to-IDL conversion maps them: `char` is `uint8` and
//! `byte` is `octet` (FIELD_TYPE_BYTE), `float32`/`float64` are `float`/`double`.
//!
//! This file is self-contained: `build.rs` includes it to compute each message's hash at build
//! time, and the crate exports it.

use std::fmt::Write as _;

use sha2::{Digest, Sha256};

/// The prefix of a RIHS version 1 hash string.
pub const RIHS01_PREFIX: &str = "RIHS01_";

/// The field rosidl adds to a message without fields (C structs cannot be empty).
pub const EMPTY_STRUCT_FIELD: &str = "structure_needs_at_least_one_member";

/// A field type that has no type description here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TypeDescriptionError {
    /// A type that is neither primitive nor a string, nor an array or sequence of them.
    #[error("`{0}` is not a primitive or string type (nested message types are not supported)")]
    Unsupported(String),
    /// A nested type whose fields are not known.
    #[error("no description of the nested type `{0}` is known")]
    UnknownType(String),
    /// A bound or array size that is not a positive integer.
    #[error("`{ros_type}`: the bound `{bound}` is not a positive integer")]
    BadBound {
        /// The field type as written.
        ros_type: String,
        /// The bound as written.
        bound: String,
    },
}

/// The type of one field (`type_description_interfaces/msg/FieldType`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldType {
    /// The FieldType id: the element's id, plus 48 for an array, 96 for a bounded sequence,
    /// 144 for an unbounded sequence.
    pub type_id: u8,
    /// The array size or sequence bound; 0 otherwise.
    pub capacity: u64,
    /// The string bound of a bounded string (or of the strings of an array); 0 otherwise.
    pub string_capacity: u64,
    /// The nested type (`pkg/msg/Type`) of a nested field; empty otherwise.
    pub nested_type_name: String,
}

/// One field of a type description.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// The field name.
    pub name: String,
    /// Its type.
    pub field_type: FieldType,
}

/// The description of one type without the types it references.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndividualTypeDescription {
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// The fields in declaration order.
    pub fields: Vec<Field>,
}

/// A type's description with every type it references (`type_description_interfaces/msg/
/// TypeDescription`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeDescription {
    /// The type itself.
    pub type_description: IndividualTypeDescription,
    /// The nested types it references, directly or not, sorted by type name.
    pub referenced_type_descriptions: Vec<IndividualTypeDescription>,
}

/// The FieldType id of a primitive or string element type of a `.msg` file.
fn element_type_id(element: &str) -> Option<u8> {
    Some(match element {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

fn parse_bound(ros_type: &str, bound: &str) -> Result<u64, TypeDescriptionError> {
    bound
        .parse::<u64>()
        .ok()
        .filter(|b| *b > 0)
        .ok_or_else(|| TypeDescriptionError::BadBound {
            ros_type: ros_type.to_string(),
            bound: bound.to_string(),
        })
}

/// The field type of a `.msg` field type: a primitive or (bounded) string, optionally as an
/// array `T[N]`, a bounded sequence `T[<=N]` or an unbounded sequence `T[]`.
pub fn field_type(ros_type: &str) -> Result<FieldType, TypeDescriptionError> {
    let (element, offset, capacity) = match ros_type.split_once('[') {
        None => (ros_type, 0, 0),
        Some((element, rest)) => {
            let Some(inside) = rest.strip_suffix(']') else {
                return Err(TypeDescriptionError::Unsupported(ros_type.to_string()));
            };
            match inside.strip_prefix("<=") {
                _ if inside.is_empty() => (element, 144, 0),
                Some(bound) => (element, 96, parse_bound(ros_type, bound)?),
                None => (element, 48, parse_bound(ros_type, inside)?),
            }
        }
    };
    let (base, string_capacity) = match element.split_once("<=") {
        Some((base @ ("string" | "wstring"), bound)) => (base, parse_bound(ros_type, bound)?),
        Some(_) => return Err(TypeDescriptionError::Unsupported(ros_type.to_string())),
        None => (element, 0),
    };
    let Some(mut id) = element_type_id(base) else {
        return Err(TypeDescriptionError::Unsupported(ros_type.to_string()));
    };
    if string_capacity > 0 {
        // FIELD_TYPE_BOUNDED_STRING, FIELD_TYPE_BOUNDED_WSTRING.
        id += 4;
    }
    Ok(FieldType {
        type_id: id + offset,
        capacity,
        string_capacity,
        nested_type_name: String::new(),
    })
}

/// The field type of a `.msg` field type that may also name a nested message type,
/// `pkg/Type` or `pkg/msg/Type` (FIELD_TYPE_NESTED_TYPE, id 1), alone or as an array or
/// sequence; primitives and strings as [`field_type`].
pub fn any_field_type(ros_type: &str) -> Result<FieldType, TypeDescriptionError> {
    let (element, suffix) = match ros_type.find('[') {
        Some(i) => ros_type.split_at(i),
        None => (ros_type, ""),
    };
    let Some((package, name)) = element.split_once('/') else {
        return field_type(ros_type);
    };
    let name = name.strip_prefix("msg/").unwrap_or(name);
    if package.is_empty() || name.is_empty() || name.contains('/') {
        return Err(TypeDescriptionError::Unsupported(ros_type.to_string()));
    }
    // The container part reads as that of a primitive of the same shape.
    let shape = field_type(&format!("uint8{suffix}"))?;
    Ok(FieldType {
        type_id: shape.type_id - 3 + NESTED_TYPE_ID,
        capacity: shape.capacity,
        string_capacity: 0,
        nested_type_name: format!("{package}/msg/{name}"),
    })
}

/// A type's fields, `(name, .msg type)` in declaration order.
pub type FieldList<'a> = Vec<(&'a str, &'a str)>;

/// FIELD_TYPE_NESTED_TYPE of `type_description_interfaces/msg/FieldType`.
pub const NESTED_TYPE_ID: u8 = 1;

impl TypeDescription {
    /// The description of `type_name` (`pkg/msg/Type`) whose fields, `(name, .msg type)` in
    /// declaration order, are all primitives, strings, or arrays and sequences of them. A type
    /// without fields gets rosidl's placeholder field [`EMPTY_STRUCT_FIELD`] (`uint8`).
    pub fn of_flat_message<'a>(
        type_name: &str,
        fields: impl IntoIterator<Item = (&'a str, &'a str)>,
    ) -> Result<TypeDescription, TypeDescriptionError> {
        let mut described = Vec::new();
        for (name, ros_type) in fields {
            described.push(Field {
                name: name.to_string(),
                field_type: field_type(ros_type)?,
            });
        }
        if described.is_empty() {
            described.push(Field {
                name: EMPTY_STRUCT_FIELD.to_string(),
                field_type: field_type("uint8")?,
            });
        }
        Ok(TypeDescription {
            type_description: IndividualTypeDescription {
                type_name: type_name.to_string(),
                fields: described,
            },
            referenced_type_descriptions: Vec::new(),
        })
    }

    /// The description of `type_name` (`pkg/msg/Type`) with fields `(name, .msg type)` that
    /// may name nested types (written `pkg/Type` or `pkg/msg/Type`), given `individual`, the
    /// fields of every type it may reference by that `pkg/msg/Type` name. The referenced types
    /// are those reached from `type_name`, directly or not, sorted by name; a nested type
    /// missing from `individual` is an error that names it.
    pub fn of_message<'a>(
        type_name: &str,
        individual: &dyn Fn(&str) -> Option<FieldList<'a>>,
    ) -> Result<TypeDescription, TypeDescriptionError> {
        let describe = |name: &str| -> Result<IndividualTypeDescription, TypeDescriptionError> {
            let fields = individual(name)
                .ok_or_else(|| TypeDescriptionError::UnknownType(name.to_string()))?;
            let mut described = Vec::new();
            for (field, ros_type) in fields {
                described.push(Field {
                    name: field.to_string(),
                    field_type: any_field_type(ros_type)?,
                });
            }
            if described.is_empty() {
                described.push(Field {
                    name: EMPTY_STRUCT_FIELD.to_string(),
                    field_type: field_type("uint8")?,
                });
            }
            Ok(IndividualTypeDescription {
                type_name: name.to_string(),
                fields: described,
            })
        };
        let own = describe(type_name)?;
        let mut referenced: std::collections::BTreeMap<String, IndividualTypeDescription> =
            std::collections::BTreeMap::new();
        let mut pending: Vec<String> = nested_names(&own);
        while let Some(name) = pending.pop() {
            if name == type_name || referenced.contains_key(&name) {
                continue;
            }
            let t = describe(&name)?;
            pending.extend(nested_names(&t));
            referenced.insert(name, t);
        }
        Ok(TypeDescription {
            type_description: own,
            referenced_type_descriptions: referenced.into_values().collect(),
        })
    }

    /// The JSON text the hash is taken of (REP 2011; rosidl's `calculate_type_hash`).
    pub fn hashable_json(&self) -> String {
        let mut out = String::from("{\"type_description\": ");
        individual_json(&mut out, &self.type_description);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, t) in self.referenced_type_descriptions.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            individual_json(&mut out, t);
        }
        out.push_str("]}");
        out
    }

    /// The RIHS01 type hash, `RIHS01_` and 64 lower-case hex digits.
    pub fn type_hash(&self) -> String {
        let digest = Sha256::digest(self.hashable_json().as_bytes());
        let mut out = String::from(RIHS01_PREFIX);
        for byte in digest {
            let _ = write!(out, "{byte:02x}");
        }
        out
    }
}

/// The nested types one type's fields name.
fn nested_names(t: &IndividualTypeDescription) -> Vec<String> {
    t.fields
        .iter()
        .map(|f| f.field_type.nested_type_name.clone())
        .filter(|n| !n.is_empty())
        .collect()
}

fn individual_json(out: &mut String, t: &IndividualTypeDescription) {
    out.push_str("{\"type_name\": ");
    json_string(out, &t.type_name);
    out.push_str(", \"fields\": [");
    for (i, f) in t.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_string(out, &f.name);
        let ft = &f.field_type;
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \
             \"nested_type_name\": ",
            ft.type_id, ft.capacity, ft.string_capacity
        );
        json_string(out, &ft.nested_type_name);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// A JSON string as Python's `json.dumps(..., ensure_ascii=True)` writes it.
fn json_string(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            ' '..='~' => out.push(c),
            _ => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    let _ = write!(out, "\\u{unit:04x}");
                }
            }
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_type_serialises_as_rosidl_does() {
        // `string name` and `float64[] values` in test_pkg/msg/Pair: the JSON and hash that
        // rosidl_generator_type_description 4.9.5 (Kilted) computes for that .msg file.
        let t = TypeDescription::of_flat_message(
            "test_pkg/msg/Pair",
            [("name", "string"), ("values", "float64[]")],
        )
        .unwrap();
        assert_eq!(
            t.hashable_json(),
            "{\"type_description\": {\"type_name\": \"test_pkg/msg/Pair\", \"fields\": [\
             {\"name\": \"name\", \"type\": {\"type_id\": 17, \"capacity\": 0, \
             \"string_capacity\": 0, \"nested_type_name\": \"\"}}, \
             {\"name\": \"values\", \"type\": {\"type_id\": 155, \"capacity\": 0, \
             \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
             \"referenced_type_descriptions\": []}"
        );
        assert_eq!(
            t.type_hash(),
            "RIHS01_c550b2555a29e994204ba1dccb4481cf5a86518b478a9683c556e4351b13b1e6"
        );
    }

    #[test]
    fn every_kind_of_field_hashes_as_rosidl_does() {
        // A .msg with every primitive kind, bounds, arrays and sequences; the hash rosidl
        // computed for it (its default value and constant do not enter the hash).
        let fields = [
            ("flag", "bool"),
            ("raw", "byte"),
            ("letter", "char"),
            ("a", "int8"),
            ("b", "uint16"),
            ("c", "float32"),
            ("d", "float64[]"),
            ("name", "string"),
            ("short_name", "string<=10"),
            ("wide", "wstring"),
            ("triple", "int32[3]"),
            ("few", "uint8[<=4]"),
            ("names", "string[]"),
            ("with_default", "float64"),
        ];
        let t = TypeDescription::of_flat_message("test_pkg/msg/Sample", fields).unwrap();
        let ids: Vec<(u8, u64, u64)> = t
            .type_description
            .fields
            .iter()
            .map(|f| {
                (
                    f.field_type.type_id,
                    f.field_type.capacity,
                    f.field_type.string_capacity,
                )
            })
            .collect();
        assert_eq!(
            ids,
            [
                (15, 0, 0),
                (16, 0, 0),
                (3, 0, 0),
                (2, 0, 0),
                (5, 0, 0),
                (10, 0, 0),
                (155, 0, 0),
                (17, 0, 0),
                (21, 0, 10),
                (18, 0, 0),
                (54, 3, 0),
                (99, 4, 0),
                (161, 0, 0),
                (11, 0, 0),
            ]
        );
        assert_eq!(
            t.type_hash(),
            "RIHS01_3ed8521446903e7dc75c27095a36d2b425bd877272606a10a917153c183c53e5"
        );
    }

    #[test]
    fn an_empty_message_gets_the_placeholder_field() {
        let t = TypeDescription::of_flat_message("p/msg/Empty", []).unwrap();
        assert_eq!(t.type_description.fields[0].name, EMPTY_STRUCT_FIELD);
        assert_eq!(t.type_description.fields[0].field_type.type_id, 3);
    }

    #[test]
    fn unsupported_types_are_named() {
        for bad in [
            "geometry_msgs/Point",
            "float128",
            "int32[0]",
            "string<=x",
            "int32<=3",
            "int32[3",
        ] {
            let e = field_type(bad).unwrap_err();
            assert!(e.to_string().contains(bad), "{bad}: {e}");
        }
    }

    #[test]
    fn strings_escape_as_python_json_does() {
        let mut out = String::new();
        json_string(&mut out, "a\"b\\c\nd\u{1}é😀");
        assert_eq!(out, "\"a\\\"b\\\\c\\nd\\u0001\\u00e9\\ud83d\\ude00\"");
    }
}
