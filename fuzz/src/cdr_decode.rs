//! The ROS 2 CDR decoder (`mfp_cli::ros2::cdr`) on arbitrary bytes. Byte 0 picks what the rest
//! is (`% 3`): a `TrackedObjects` payload, a `PredictedObjects` payload (each with its
//! encapsulation header), or a schema text for the layout check. Must be `Ok` or an error,
//! never a panic nor an allocation of what a length prefix claims (libFuzzer's malloc limit);
//! a message that decodes re-encodes, in its byte order, to bytes that decode again to the
//! same bytes.

use mfp_cli::ros2::cdr;
use mfp_cli::ros2::msg::{PredictedObjects, TrackedObjects};
use mfp_cli::ros2::{autoware, schema};

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let Some((&sel, payload)) = data.split_first() else {
        return;
    };
    match sel % 3 {
        0 => {
            if let Some(m) = round_trip::<TrackedObjects>(payload) {
                for o in &m.objects {
                    let _ = autoware::tracked(o);
                }
            }
        }
        1 => {
            if let Some(m) = round_trip::<PredictedObjects>(payload) {
                for o in &m.objects {
                    let _ = autoware::predicted(o);
                }
            }
        }
        _ => {
            if let Ok(text) = std::str::from_utf8(payload) {
                let _ = schema::check_layout(schema::TRACKED_OBJECTS, text);
                let _ = schema::check_layout(schema::PREDICTED_OBJECTS, text);
            }
        }
    }
}

fn round_trip<T>(payload: &[u8]) -> Option<T>
where
    T: serde::de::DeserializeOwned + serde::Serialize,
{
    let msg = cdr::decode::<T>(payload).ok()?;
    let (endian, _) = cdr::encapsulation(payload).expect("a decoded payload has a header");
    let again = cdr::encode(&msg, endian).expect("a decoded message encodes");
    let back: T = cdr::decode(&again).expect("a re-encoded message decodes");
    assert_eq!(
        cdr::encode(&back, endian).expect("encodes"),
        again,
        "re-encoding is stable"
    );
    Some(msg)
}
