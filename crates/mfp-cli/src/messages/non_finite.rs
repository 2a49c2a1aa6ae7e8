//! Python's `json.dumps` writes non-finite floats as bare `NaN`, `Infinity` and `-Infinity`,
//! which are not JSON. Messages are read strictly first; only when that fails are those tokens
//! (outside strings) read as `null`, i.e. "no value", and the message read again.

use serde::de::DeserializeOwned;

/// `data` as `T`, tolerating bare non-finite tokens; the error is the strict reading's.
pub fn from_json<T: DeserializeOwned>(data: &[u8]) -> Result<T, serde_json::Error> {
    match serde_json::from_slice(data) {
        Ok(m) => Ok(m),
        Err(e) => match null_non_finite(data) {
            Some(clean) => serde_json::from_slice(&clean).map_err(|_| e),
            None => Err(e),
        },
    }
}

/// Replace bare `NaN`, `Infinity`, `-Infinity` tokens (outside strings) by `null`; `None` when
/// there is nothing to replace.
pub fn null_non_finite(text: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len());
    let (mut in_str, mut esc, mut changed) = (false, false, false);
    let mut i = 0;
    while let Some(&c) = text.get(i) {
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
        let rest = text.get(i..).unwrap_or_default();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_tokens_become_null_outside_strings() {
        let s = br#"{"agents":[{"id":"NaN","x":NaN,"y":-Infinity,"z":Infinity}]}"#;
        let clean = null_non_finite(s).unwrap();
        assert_eq!(
            std::str::from_utf8(&clean).unwrap(),
            r#"{"agents":[{"id":"NaN","x":null,"y":null,"z":null}]}"#
        );
        assert!(null_non_finite(br#"{"a":"NaN \" Infinity"}"#).is_none());
        assert!(null_non_finite(br#"{"a":1}"#).is_none());
    }

    #[test]
    fn strict_json_is_read_as_is_and_the_strict_error_is_kept() {
        let v: serde_json::Value = from_json(br#"{"x": NaN}"#).unwrap();
        assert_eq!(v["x"], serde_json::Value::Null);
        let e = from_json::<serde_json::Value>(br#"{"x": NaN"#).unwrap_err();
        assert!(e.to_string().contains("expected value"), "{e}");
    }
}
