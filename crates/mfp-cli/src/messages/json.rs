//! The JSON of every message: read tolerating bare non-finite tokens, written compact.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// A message type's JSON reading and writing.
pub trait Message: Serialize + DeserializeOwned {
    /// Read a message, tolerating bare non-finite tokens ([`super::non_finite`]).
    fn from_json(data: &[u8]) -> Result<Self, serde_json::Error> {
        super::non_finite::from_json(data)
    }

    /// The message as compact JSON.
    fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}
