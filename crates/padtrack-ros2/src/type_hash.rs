//! RIHS01 type hashes (REP 2016), computed as ROS 2 computes them.
//!
//! rosidl_generator_type_description describes a message as
//! `{"type_description": T, "referenced_type_descriptions": [R…]}`, where
//! each description is `{"type_name": "pkg/msg/Name", "fields": [F…]}`,
//! each field `{"name": …, "type": {"type_id": …, "capacity": …,
//! "string_capacity": …, "nested_type_name": …}}` (default values
//! removed), and the referenced types are every type reachable through
//! nested fields, each once, sorted by name. The hash is
//! `RIHS01_` + hex(SHA-256(that JSON)), the JSON written as Python's
//! `json.dumps(…, separators=(", ", ": "))` writes it: no indentation, a
//! space after every comma and colon. Constants are not part of it.
//!
//! The field type ids are those of type_description_interfaces/FieldType:
//! a primitive's id, +48 for a fixed array (capacity = its length), +144
//! for an unbounded sequence.

use std::collections::BTreeMap;
use std::fmt;

use sha2::{Digest, Sha256};

/// Prefix of a version-1 type hash's text form.
pub const RIHS01_PREFIX: &str = "RIHS01_";

/// A primitive field type, with its type_description_interfaces id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `uint8`.
    Uint8,
    /// `int32`.
    Int32,
    /// `uint32`.
    Uint32,
    /// `uint64`.
    Uint64,
    /// `float64`.
    Float64,
    /// `bool`.
    Bool,
    /// `string` (unbounded).
    String,
}

impl Primitive {
    /// Id in type_description_interfaces/msg/FieldType.
    pub const fn type_id(self) -> u8 {
        match self {
            Primitive::Uint8 => 3,
            Primitive::Int32 => 6,
            Primitive::Uint32 => 7,
            Primitive::Uint64 => 9,
            Primitive::Float64 => 11,
            Primitive::Bool => 15,
            Primitive::String => 17,
        }
    }
}

/// FieldType id of a nested message.
const NESTED_TYPE_ID: u8 = 1;
/// Added to an element's id for a fixed-size array.
const ARRAY_ID_OFFSET: u8 = 48;
/// Added to an element's id for an unbounded sequence.
const UNBOUNDED_SEQUENCE_ID_OFFSET: u8 = 144;

/// What a field holds.
#[derive(Debug, Clone, Copy)]
pub enum FieldKind {
    /// One primitive.
    Primitive(Primitive),
    /// A fixed array of a primitive (`float64[9]`).
    PrimitiveArray(Primitive, u32),
    /// An unbounded sequence of a primitive (`float64[]`).
    PrimitiveSequence(Primitive),
    /// One nested message.
    Nested(&'static TypeDescription),
    /// An unbounded sequence of a nested message (`geometry_msgs/Pose[]`).
    NestedSequence(&'static TypeDescription),
}

/// One field of a message.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// The field's name.
    pub name: &'static str,
    /// Its type.
    pub kind: FieldKind,
}

impl Field {
    /// A field named `name` of kind `kind`.
    pub const fn new(name: &'static str, kind: FieldKind) -> Self {
        Self { name, kind }
    }

    fn type_id(&self) -> u8 {
        match self.kind {
            FieldKind::Primitive(p) => p.type_id(),
            FieldKind::PrimitiveArray(p, _) => p.type_id() + ARRAY_ID_OFFSET,
            FieldKind::PrimitiveSequence(p) => p.type_id() + UNBOUNDED_SEQUENCE_ID_OFFSET,
            FieldKind::Nested(_) => NESTED_TYPE_ID,
            FieldKind::NestedSequence(_) => NESTED_TYPE_ID + UNBOUNDED_SEQUENCE_ID_OFFSET,
        }
    }

    fn capacity(&self) -> u32 {
        match self.kind {
            FieldKind::PrimitiveArray(_, len) => len,
            _ => 0,
        }
    }

    fn nested(&self) -> Option<&'static TypeDescription> {
        match self.kind {
            FieldKind::Nested(t) | FieldKind::NestedSequence(t) => Some(t),
            _ => None,
        }
    }
}

/// A message type's description: its name and fields.
#[derive(Debug)]
pub struct TypeDescription {
    /// `pkg/msg/Name`.
    pub type_name: &'static str,
    /// The fields, in order.
    pub fields: &'static [Field],
}

/// A version-1 ROS interface type hash: SHA-256 of the type description.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TypeHash(pub [u8; 32]);

impl fmt::Display for TypeHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(RIHS01_PREFIX)?;
        for byte in self.0 {
            write!(f, "{byte:02x}")?;
        }
        Ok(())
    }
}

impl TypeDescription {
    /// Every type reachable through nested fields, once each, by name.
    pub fn referenced_types(&'static self) -> Vec<&'static TypeDescription> {
        let mut found = BTreeMap::new();
        let mut pending: Vec<&'static TypeDescription> =
            self.fields.iter().filter_map(Field::nested).collect();
        while let Some(t) = pending.pop() {
            if found.insert(t.type_name, t).is_none() {
                pending.extend(t.fields.iter().filter_map(Field::nested));
            }
        }
        found.into_values().collect()
    }

    /// The canonical JSON that the RIHS01 hash is taken over.
    pub fn hashable_json(&'static self) -> String {
        let mut json = String::from("{\"type_description\": ");
        self.write_individual(&mut json);
        json.push_str(", \"referenced_type_descriptions\": [");
        for (i, t) in self.referenced_types().into_iter().enumerate() {
            if i > 0 {
                json.push_str(", ");
            }
            t.write_individual(&mut json);
        }
        json.push_str("]}");
        json
    }

    /// The RIHS01 hash of this type.
    pub fn type_hash(&'static self) -> TypeHash {
        TypeHash(Sha256::digest(self.hashable_json().as_bytes()).into())
    }

    fn write_individual(&self, json: &mut String) {
        json.push_str("{\"type_name\": ");
        push_json_string(json, self.type_name);
        json.push_str(", \"fields\": [");
        for (i, field) in self.fields.iter().enumerate() {
            if i > 0 {
                json.push_str(", ");
            }
            json.push_str("{\"name\": ");
            push_json_string(json, field.name);
            json.push_str(&format!(
                ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": 0, \"nested_type_name\": ",
                field.type_id(),
                field.capacity()
            ));
            push_json_string(json, field.nested().map_or("", |t| t.type_name));
            json.push_str("}}");
        }
        json.push_str("]}");
    }
}

/// Appends `text` as a JSON string, escaped as Python's `ensure_ascii`
/// escapes it.
fn push_json_string(json: &mut String, text: &str) {
    json.push('"');
    for c in text.chars() {
        match c {
            '"' => json.push_str("\\\""),
            '\\' => json.push_str("\\\\"),
            '\n' => json.push_str("\\n"),
            c if c.is_ascii() && !c.is_ascii_control() => json.push(c),
            c => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    json.push_str(&format!("\\u{unit:04x}"));
                }
            }
        }
    }
    json.push('"');
}
