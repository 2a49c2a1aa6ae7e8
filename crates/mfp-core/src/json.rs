//! Numbers and paths out of untyped JSON values (scenes, reference hyper-parameters), with
//! errors that say what was found instead: `what` names the value in the message.

use serde_json::Value;

use crate::futures::Path2;

/// What kind of JSON value `v` is, as a noun phrase.
pub fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A finite number, or an error describing what `v` is instead.
pub fn number(v: &Value, what: &str) -> Result<f64, String> {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(format!("{what} is not a finite number ({n})")),
        },
        Value::String(s) => Err(format!(
            "{what} is a string ({s:?}), expected a finite number"
        )),
        other => Err(format!(
            "{what} is {}, expected a finite number",
            kind(other)
        )),
    }
}

/// An `[x, y]` pair of finite numbers.
pub fn point(v: &Value, what: &str) -> Result<[f64; 2], String> {
    match v.as_array().map(Vec::as_slice) {
        Some([x, y]) => Ok([
            number(x, &format!("{what} x"))?,
            number(y, &format!("{what} y"))?,
        ]),
        Some(a) => Err(format!("{what} has {} numbers, expected [x, y]", a.len())),
        None => Err(format!("{what} is {}, expected [x, y]", kind(v))),
    }
}

/// A list of `[x, y]` pairs; `noun` names one element ("history position").
pub fn path(v: &Value, noun: &str) -> Result<Path2, String> {
    let Some(items) = v.as_array() else {
        return Err(format!("{noun}s: {} instead of a list of [x, y]", kind(v)));
    };
    items
        .iter()
        .enumerate()
        .map(|(i, p)| point(p, &format!("{noun} {i}")))
        .collect()
}
