//! JSON read strictly: a key given twice in one object is an error naming the key (with
//! the keys above it, `ppo.epochs`), where `serde_json::Value` silently keeps the last.
//!
//! Typed reads (`#[derive(Deserialize)]` structs) already refuse a duplicate field; this is
//! for text read as a [`Value`] first, such as a configuration merged over a preset.

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};
use std::fmt;

/// Parses `text` as one JSON value, refusing an object that gives a key twice.
///
/// # Errors
/// serde_json's error (with its line and column): a syntax error, or "duplicate key"
/// naming the key by its path from the top (`ppo.epochs`, `maps[2].name`).
pub fn parse(text: &str) -> Result<Value, serde_json::Error> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = Strict {
        path: String::new(),
    }
    .deserialize(&mut de)?;
    de.end()?;
    Ok(value)
}

/// A value at `path` (empty at the top).
struct Strict {
    path: String,
}

impl Strict {
    /// The value at `key` of this one.
    fn key(&self, key: &str) -> Strict {
        Strict {
            path: if self.path.is_empty() {
                key.to_owned()
            } else {
                format!("{}.{key}", self.path)
            },
        }
    }

    /// The value at `index` of this array.
    fn index(&self, index: usize) -> Strict {
        Strict {
            path: format!("{}[{index}]", self.path),
        }
    }
}

impl<'de> DeserializeSeed<'de> for Strict {
    type Value = Value;

    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<Value, D::Error> {
        deserializer.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Strict {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Number(v.into()))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::Number(v.into()))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        // JSON text holds finite numbers only.
        Ok(Number::from_f64(v).map_or(Value::Null, Value::Number))
    }

    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }

    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }

    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element_seed(self.index(items.len()))? {
            items.push(item);
        }
        Ok(Value::Array(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut object = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let at = self.key(&key);
            if object.contains_key(&key) {
                return Err(de::Error::custom(format_args!(
                    "duplicate key `{}`",
                    at.path
                )));
            }
            let value = map.next_value_seed(at)?;
            object.insert(key, value);
        }
        Ok(Value::Object(object))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_read_as_serde_json_reads_them() {
        let text = r#"{"a": [1, -2, 3.5, "x", null, true], "b": {"c": {}}, "d": 1e-7}"#;
        assert_eq!(
            parse(text).unwrap(),
            serde_json::from_str::<Value>(text).unwrap()
        );
    }

    #[test]
    fn a_key_given_twice_is_named_by_its_path() {
        let err = parse("{\"ppo\": {\"epochs\": 1,\n \"epochs\": 2}}").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("duplicate key `ppo.epochs` at line 2"),
            "{err}"
        );
        let err = parse(r#"{"maps": [{"a": 1}, {"a": 1, "a": 2}]}"#).unwrap_err();
        assert!(err.to_string().contains("`maps[1].a`"), "{err}");
        let err = parse(r#"{"a": 1} {"#).unwrap_err();
        assert!(err.to_string().contains("trailing characters"), "{err}");
    }
}
