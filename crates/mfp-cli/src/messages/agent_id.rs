//! The one rule for agent ids, wherever a file or a message names an agent (SCENE.json,
//! FUT.json keys, PLANS.json `ego`, `mfp.AgentStates`, `mfp.Predictions`, dataset columns):
//!
//! - an integer is an integer id (beyond `i64`, its decimal text, as [`AgentId::from`] keeps it);
//! - an integral float below 9e15 is that integer (some exporters write `3.0` for 3);
//! - a non-empty string is a string id;
//! - anything else (a fraction, `""`, null, a list, ...) is no id.
//!
//! An id's text ([`key`]) is what JSON object keys and `--agent` compare with, so `7` and
//! `"7"` name the same agent there.

use mfp_core::AgentId;
use serde::{Deserialize, Deserializer, Serializer};
use serde_json::Value;

/// Integral floats at or beyond this are refused: past 2^53 they no longer count by one.
const MAX_INTEGRAL_FLOAT: f64 = 9e15;

/// Why a JSON value is not an agent id (the text is the scene file's message).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdError {
    #[error("id {0} is not an integer")]
    NotInteger(String),
    #[error("id is an empty string")]
    Empty,
    #[error("id is {0}, expected an integer or a string")]
    Kind(&'static str),
}

/// What a JSON value is, for messages ("a boolean", "an array", ...): the core's wording.
pub use mfp_core::json::kind;

/// An id from its JSON value, or why it is none.
pub fn parse(v: &Value) -> Result<AgentId, IdError> {
    match v {
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                Ok(AgentId::Int(i))
            } else if let Some(u) = n.as_u64() {
                Ok(AgentId::from(u))
            } else {
                integral(n.as_f64().unwrap_or(f64::NAN)).ok_or(IdError::NotInteger(n.to_string()))
            }
        }
        Value::String(s) if s.is_empty() => Err(IdError::Empty),
        Value::String(s) => Ok(AgentId::Str(s.clone())),
        other => Err(IdError::Kind(kind(other))),
    }
}

/// An id from its JSON value, if it is one.
pub fn from_value(v: &Value) -> Option<AgentId> {
    parse(v).ok()
}

/// An id from a text field (a dataset column, trimmed): a number under the same rule as in
/// JSON, any other non-empty text a string id.
pub fn from_text(s: &str) -> Option<AgentId> {
    let s = s.trim();
    if s.is_empty() {
        return None;
    }
    if let Ok(i) = s.parse::<i64>() {
        return Some(AgentId::Int(i));
    }
    if let Some(id) = s.parse::<f64>().ok().and_then(integral) {
        return Some(id);
    }
    Some(AgentId::Str(s.to_string()))
}

fn integral(f: f64) -> Option<AgentId> {
    (f.fract() == 0.0 && f.abs() < MAX_INTEGRAL_FLOAT).then_some(AgentId::Int(f as i64))
}

/// The id as JSON: a number or a string.
pub fn to_value(id: &AgentId) -> Value {
    match id {
        AgentId::Int(i) => Value::from(*i),
        AgentId::Str(s) => Value::from(s.as_str()),
    }
}

/// The id's text: what a JSON object key or `--agent` holds (`7` for both `7` and `"7"`).
pub fn key(id: &AgentId) -> String {
    id.to_string()
}

/// The id as it reads in messages: `17` or `"car-3"` (JSON).
pub fn display(id: &AgentId) -> String {
    to_value(id).to_string()
}

/// serde `with`: a message's `id` field. Read: any JSON value, kept as the id it is under the
/// rule (`None`: not an id; the field itself is required). Written: a number or a string.
pub mod lenient {
    use super::*;

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<AgentId>, D::Error> {
        Value::deserialize(d).map(|v| from_value(&v))
    }

    pub fn serialize<S: Serializer>(id: &Option<AgentId>, s: S) -> Result<S::Ok, S::Error> {
        match id {
            Some(AgentId::Int(i)) => s.serialize_i64(*i),
            Some(AgentId::Str(t)) => s.serialize_str(t),
            None => s.serialize_none(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn integers_integral_floats_and_non_empty_strings_are_ids() {
        assert_eq!(parse(&json!(7)), Ok(AgentId::Int(7)));
        assert_eq!(parse(&json!(-7)), Ok(AgentId::Int(-7)));
        assert_eq!(parse(&json!("ped")), Ok(AgentId::from("ped")));
        assert_eq!(parse(&json!("7")), Ok(AgentId::from("7")));
        assert_eq!(parse(&json!(3.0)), Ok(AgentId::Int(3)));
        assert_eq!(parse(&json!(-2e3)), Ok(AgentId::Int(-2000)));
        // u64 beyond i64 keeps its digits.
        assert_eq!(
            parse(&json!(u64::MAX)),
            Ok(AgentId::from(u64::MAX.to_string()))
        );
    }

    #[test]
    fn fractions_huge_floats_empty_strings_and_other_values_are_not() {
        assert_eq!(parse(&json!(3.5)), Err(IdError::NotInteger("3.5".into())));
        assert_eq!(
            parse(&json!(1e16)),
            Err(IdError::NotInteger("1e+16".into()))
        );
        assert_eq!(parse(&json!("")), Err(IdError::Empty));
        for (v, k) in [
            (json!(null), "null"),
            (json!(true), "a boolean"),
            (json!([1]), "an array"),
            (json!({"a": 1}), "an object"),
        ] {
            assert_eq!(parse(&v), Err(IdError::Kind(k)));
            assert_eq!(from_value(&v), None);
        }
        assert_eq!(
            IdError::NotInteger("1.5".into()).to_string(),
            "id 1.5 is not an integer"
        );
        assert_eq!(
            IdError::Kind("a boolean").to_string(),
            "id is a boolean, expected an integer or a string"
        );
    }

    #[test]
    fn text_fields_follow_the_same_rule() {
        assert_eq!(from_text(" 12 "), Some(AgentId::Int(12)));
        assert_eq!(from_text("12.0"), Some(AgentId::Int(12)));
        assert_eq!(from_text("1e3"), Some(AgentId::Int(1000)));
        assert_eq!(from_text("12.5"), Some(AgentId::from("12.5")));
        assert_eq!(from_text("NaN"), Some(AgentId::from("NaN")));
        assert_eq!(from_text("car-3"), Some(AgentId::from("car-3")));
        assert_eq!(from_text("  "), None);
        // The same digits as a JSON number and as text are the same id.
        assert_eq!(
            from_text(&u64::MAX.to_string()),
            from_value(&json!(u64::MAX))
        );
    }

    #[test]
    fn keys_and_json_round_trip() {
        assert_eq!(key(&AgentId::Int(7)), key(&AgentId::from("7")));
        assert_eq!(display(&AgentId::from("car")), "\"car\"");
        assert_eq!(display(&AgentId::Int(7)), "7");
        for id in [AgentId::Int(-4), AgentId::from("a b")] {
            assert_eq!(from_value(&to_value(&id)), Some(id));
        }
    }
}
