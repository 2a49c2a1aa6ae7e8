//! What `replay` writes besides the input's messages: the output profile (`--no-scene`,
//! `--no-covariances`) and the bytes each output topic took, for the summary. The scene is by
//! far the largest part (line strips and ellipses per agent and mode at every tick), so a user
//! who only needs the predictions can leave it out.

use serde_json::{json, Value};

/// Which optional parts of the output are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputProfile {
    /// `/mfp/scene` (Foxglove `SceneUpdate`).
    pub scene: bool,
    /// Per-step covariances `cov` in `/mfp/predictions`.
    pub covariances: bool,
}

impl Default for OutputProfile {
    fn default() -> Self {
        OutputProfile {
            scene: true,
            covariances: true,
        }
    }
}

/// Bytes of message data written per output topic.
#[derive(Debug, Default, Clone)]
pub struct OutputBytes {
    pub predictions: u64,
    pub scene: u64,
}

/// The summary's `output_size`: the file's size and what the `/mfp` topics took.
pub fn size_json(file_bytes: Option<u64>, written: &OutputBytes, profile: OutputProfile) -> Value {
    json!({
        "file_bytes": file_bytes,
        "predictions_bytes": written.predictions,
        "scene_bytes": written.scene,
        "scene": profile.scene,
        "covariances": profile.covariances,
    })
}

/// `1234567` → `1.2 MB` (decimal units, as file managers show them).
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.1} kB", b / 1e3)
    } else {
        format!("{bytes} B")
    }
}

/// The summary line about the output's size, with what to leave out to make it smaller.
pub fn size_line(size: &Value) -> Option<String> {
    let file = size["file_bytes"].as_u64()?;
    let pred = size["predictions_bytes"].as_u64().unwrap_or(0);
    let scene = size["scene_bytes"].as_u64().unwrap_or(0);
    let mut parts = vec![format!("/mfp/predictions {}", human(pred))];
    let scene_on = size["scene"].as_bool() == Some(true);
    let cov_on = size["covariances"].as_bool() == Some(true);
    if scene_on {
        parts.push(format!("/mfp/scene {}", human(scene)));
    }
    let hints = match (scene_on, cov_on) {
        (true, true) => "; --no-scene leaves the scene out, --no-covariances the covariances",
        (true, false) => "; --no-scene leaves the scene out",
        (false, true) => "; --no-covariances leaves the covariances out",
        (false, false) => "",
    };
    Some(format!(
        "output: {} on disk (message data before compression: {}{hints})",
        human(file),
        parts.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(human(999), "999 B");
        assert_eq!(human(36_400), "36.4 kB");
        assert_eq!(human(5_512_000), "5.5 MB");
        let full = size_json(
            Some(5_512_000),
            &OutputBytes {
                predictions: 1_200_000,
                scene: 4_000_000,
            },
            OutputProfile::default(),
        );
        let line = size_line(&full).unwrap();
        assert_eq!(line, "output: 5.5 MB on disk (message data before compression: /mfp/predictions 1.2 MB, /mfp/scene 4.0 MB; --no-scene leaves the scene out, --no-covariances the covariances)");
        let lean = OutputProfile {
            scene: false,
            covariances: false,
        };
        let line = size_line(&size_json(Some(900), &OutputBytes::default(), lean)).unwrap();
        assert_eq!(
            line,
            "output: 900 B on disk (message data before compression: /mfp/predictions 0 B)"
        );
    }
}
