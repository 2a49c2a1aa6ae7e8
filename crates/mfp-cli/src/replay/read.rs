//! Reading the log's agent states: which channels carry them, and the NaN-tolerant
//! `mfp.AgentStates` JSON record (Python's `json.dumps` writes `NaN`). The one place replay
//! knows the message's shape, so it can be pointed at a shared typed message module later.

use mfp_core::AgentId;
use serde::Deserialize;
use serde_json::Value;

use crate::ros2;

pub const AGENT_SCHEMA: &str = "mfp.AgentStates";

#[derive(Deserialize)]
struct StatesMsg {
    agents: Vec<StateIn>,
}

/// One agent's state as a message holds it; a missing or non-finite coordinate is `None`.
#[derive(Deserialize)]
pub struct StateIn {
    pub id: Value,
    #[serde(default)]
    pub x: Option<f64>,
    #[serde(default)]
    pub y: Option<f64>,
    #[serde(default)]
    pub heading: Option<f64>,
    #[serde(rename = "type", default)]
    pub kind: Option<String>,
}

/// The agents of one `mfp.AgentStates` JSON message, or the skip reason.
pub fn decode_states(data: &[u8]) -> Result<Vec<StateIn>, &'static str> {
    let parsed: Result<StatesMsg, serde_json::Error> = serde_json::from_slice(data);
    let parsed = match parsed {
        Ok(m) => Ok(m),
        Err(e) => match sanitize_non_finite(data) {
            Some(clean) => serde_json::from_slice(&clean).map_err(|_| e),
            None => Err(e),
        },
    };
    match parsed {
        Ok(m) => Ok(m.agents),
        Err(e) => Err(match e.classify() {
            serde_json::error::Category::Data => "message: JSON is not an mfp.AgentStates message",
            _ => "message: invalid JSON",
        }),
    }
}

/// A ROS 2 agent's state in the same form.
pub fn from_ros2(a: ros2::autoware::AgentRecord) -> StateIn {
    StateIn {
        id: Value::String(a.id),
        x: Some(a.x).filter(|x| x.is_finite()),
        y: Some(a.y).filter(|y| y.is_finite()),
        heading: a.heading,
        kind: Some(a.kind.to_string()),
    }
}

/// Replace bare `NaN`, `Infinity`, `-Infinity` tokens (outside strings) by `null`, as Python's
/// `json.dumps` writes them; `None` when there is nothing to replace.
fn sanitize_non_finite(text: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len());
    let (mut in_str, mut esc, mut changed) = (false, false, false);
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        if in_str {
            out.push(c);
            if esc {
                esc = false;
            } else if c == b'\\' {
                esc = true;
            } else if c == b'"' {
                in_str = false;
            }
            i += 1;
            continue;
        }
        let rest = &text[i..];
        let token = [&b"-Infinity"[..], b"Infinity", b"NaN"]
            .into_iter()
            .find(|t| rest.starts_with(t));
        if let Some(t) = token {
            out.extend_from_slice(b"null");
            i += t.len();
            changed = true;
            continue;
        }
        if c == b'"' {
            in_str = true;
        }
        out.push(c);
        i += 1;
    }
    changed.then_some(out)
}

/// An agent id: an integer (or an integral float, as some exporters write them) or a
/// non-empty string.
pub fn agent_id(v: &Value) -> Option<AgentId> {
    match v {
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                Some(AgentId::Int(i))
            } else if let Some(u) = n.as_u64() {
                Some(AgentId::from(u))
            } else {
                // 3.0 → 3 (some exporters write integer ids as floats).
                let f = n.as_f64()?;
                (f.fract() == 0.0 && f.abs() < 9e15).then_some(AgentId::Int(f as i64))
            }
        }
        Value::String(s) if !s.is_empty() => Some(AgentId::Str(s.clone())),
        _ => None,
    }
}

/// Whether `ch` carries agent states: the `--topic` when given, else by schema.
pub fn is_agent_channel(ch: &mcap::Channel<'_>, topic: Option<&str>) -> bool {
    match topic {
        Some(t) => ch.topic == t,
        None => ch
            .schema
            .as_ref()
            .is_some_and(|s| s.name == AGENT_SCHEMA || ros2::is_agent_schema(&s.name)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn non_finite_tokens_become_null_outside_strings() {
        let s = br#"{"agents":[{"id":"NaN","x":NaN,"y":-Infinity}]}"#;
        let clean = sanitize_non_finite(s).unwrap();
        assert_eq!(
            std::str::from_utf8(&clean).unwrap(),
            r#"{"agents":[{"id":"NaN","x":null,"y":null}]}"#
        );
        assert!(sanitize_non_finite(br#"{"a":"NaN"}"#).is_none());
    }

    #[test]
    fn ids_accept_integers_strings_and_integral_floats() {
        assert_eq!(agent_id(&json!(7)), Some(AgentId::Int(7)));
        assert_eq!(agent_id(&json!("ped")), Some(AgentId::from("ped")));
        assert_eq!(agent_id(&json!(3.0)), Some(AgentId::Int(3)));
        assert_eq!(agent_id(&json!(3.5)), None);
        assert_eq!(agent_id(&json!(null)), None);
    }
}
