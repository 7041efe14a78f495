//! A YAML document as an untyped tree, read by serde-saphyr (a pure-Rust,
//! panic-free parser with alias and size budgets).
//!
//! camera_info files are walked key by key rather than deserialised into a
//! struct, so every error can name the key and say what was expected.

use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};

/// One YAML node. Mapping keys keep their order; a key that is not a
/// string is kept as a node so it never matches a string key.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum YamlValue {
    Null,
    Bool(bool),
    /// Integers that fit in 64 bits, signed or not.
    Integer(i128),
    Float(f64),
    String(String),
    Sequence(Vec<YamlValue>),
    Mapping(Vec<(YamlValue, YamlValue)>),
}

impl YamlValue {
    /// Parses one YAML document under serde-saphyr's default budget (a
    /// bounded number of nodes, aliases and nesting levels). `.nan` and
    /// `.inf` are read as numbers so the caller can say which entry is not
    /// finite; errors are one line (line and column, no source excerpt).
    pub(crate) fn parse(text: &str) -> Result<Self, serde_saphyr::Error> {
        let options = serde_saphyr::options! {
            reject_non_finite_typeless_float: false,
            with_snippet: false,
        };
        serde_saphyr::from_str_with_options(text, options)
    }

    /// The value under a string key of a mapping.
    pub(crate) fn get(&self, key: &str) -> Option<&YamlValue> {
        match self {
            YamlValue::Mapping(entries) => entries
                .iter()
                .find(|(k, _)| matches!(k, YamlValue::String(s) if s == key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    pub(crate) fn is_mapping(&self) -> bool {
        matches!(self, YamlValue::Mapping(_))
    }

    pub(crate) fn as_str(&self) -> Option<&str> {
        match self {
            YamlValue::String(s) => Some(s),
            _ => None,
        }
    }

    /// A non-negative integer.
    pub(crate) fn as_u64(&self) -> Option<u64> {
        match self {
            YamlValue::Integer(n) => u64::try_from(*n).ok(),
            _ => None,
        }
    }

    /// A number: floats as they are, integers converted (as YAML readers
    /// treat `700` and `700.0` in a float list alike). serde-saphyr hands
    /// a non-finite float to an untyped reader as its canonical spelling
    /// (`.nan`, `.inf`, `-.inf`), so those strings are numbers here too, and
    /// the caller can refuse them as not finite rather than not numbers.
    pub(crate) fn as_f64(&self) -> Option<f64> {
        match self {
            YamlValue::Float(x) => Some(*x),
            YamlValue::Integer(n) => Some(*n as f64),
            YamlValue::String(s) => match s.as_str() {
                ".nan" => Some(f64::NAN),
                ".inf" => Some(f64::INFINITY),
                "-.inf" => Some(f64::NEG_INFINITY),
                _ => None,
            },
            _ => None,
        }
    }

    pub(crate) fn as_sequence(&self) -> Option<&[YamlValue]> {
        match self {
            YamlValue::Sequence(items) => Some(items),
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for YamlValue {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(ValueVisitor)
    }
}

struct ValueVisitor;

impl<'de> Visitor<'de> for ValueVisitor {
    type Value = YamlValue;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any YAML value")
    }

    fn visit_unit<E: de::Error>(self) -> Result<YamlValue, E> {
        Ok(YamlValue::Null)
    }

    fn visit_none<E: de::Error>(self) -> Result<YamlValue, E> {
        Ok(YamlValue::Null)
    }

    fn visit_some<D: Deserializer<'de>>(self, deserializer: D) -> Result<YamlValue, D::Error> {
        YamlValue::deserialize(deserializer)
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<YamlValue, E> {
        Ok(YamlValue::Bool(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<YamlValue, E> {
        Ok(YamlValue::Integer(i128::from(v)))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<YamlValue, E> {
        Ok(YamlValue::Integer(i128::from(v)))
    }

    fn visit_i128<E: de::Error>(self, v: i128) -> Result<YamlValue, E> {
        Ok(YamlValue::Integer(v))
    }

    fn visit_u128<E: de::Error>(self, v: u128) -> Result<YamlValue, E> {
        i128::try_from(v)
            .map(YamlValue::Integer)
            .or(Ok(YamlValue::Float(v as f64)))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<YamlValue, E> {
        Ok(YamlValue::Float(v))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<YamlValue, E> {
        Ok(YamlValue::String(v.to_owned()))
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<YamlValue, E> {
        Ok(YamlValue::String(v))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<YamlValue, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element()? {
            items.push(item);
        }
        Ok(YamlValue::Sequence(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<YamlValue, A::Error> {
        let mut entries = Vec::new();
        while let Some(entry) = map.next_entry()? {
            entries.push(entry);
        }
        Ok(YamlValue::Mapping(entries))
    }
}

#[cfg(test)]
mod tests {
    use super::YamlValue;

    #[test]
    fn scalars_collections_and_keys_are_typed() {
        let doc = YamlValue::parse(
            "w: 768\nneg: -3\nf: 1.5e-3\nnan: .nan\nninf: -.Inf\nname: \"ceiling\"\n\
             m: {rows: 1, data: [1, 2.5]}\nflag: true\nnothing: ~\n",
        )
        .unwrap();
        assert!(doc.is_mapping());
        assert_eq!(doc.get("w").and_then(YamlValue::as_u64), Some(768));
        assert_eq!(doc.get("neg").and_then(YamlValue::as_u64), None);
        assert_eq!(doc.get("neg").and_then(YamlValue::as_f64), Some(-3.0));
        assert_eq!(doc.get("f").and_then(YamlValue::as_f64), Some(1.5e-3));
        assert!(doc.get("nan").and_then(YamlValue::as_f64).unwrap().is_nan());
        assert_eq!(
            doc.get("ninf").and_then(YamlValue::as_f64),
            Some(f64::NEG_INFINITY)
        );
        assert_eq!(doc.get("name").and_then(YamlValue::as_f64), None);
        assert_eq!(doc.get("name").and_then(YamlValue::as_str), Some("ceiling"));
        let data = doc.get("m").and_then(|m| m.get("data")).unwrap();
        let numbers: Vec<f64> = data
            .as_sequence()
            .unwrap()
            .iter()
            .filter_map(YamlValue::as_f64)
            .collect();
        assert_eq!(numbers, [1.0, 2.5]);
        assert_eq!(doc.get("flag"), Some(&YamlValue::Bool(true)));
        assert_eq!(doc.get("nothing"), Some(&YamlValue::Null));
        assert_eq!(doc.get("missing"), None);
    }

    #[test]
    fn syntax_errors_are_errors() {
        assert!(YamlValue::parse("a: [1, 2\n").is_err());
        assert!(YamlValue::parse("a: b: c\n").is_err());
    }
}
