//! The CLI's scene JSON parser (`SceneFile::from_value`) on arbitrary text, then `predict` on
//! whatever it accepts, with a tiny random model: a message or a prediction, never a panic.

use std::sync::OnceLock;

use mfp_cli::scene_json::{parse_json, SceneFile};
use mfp_core::{Model, Rollout};

fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| Model::random(&crate::tiny::config(2, 3, 2), 1).expect("tiny model"))
}

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(v) = parse_json("scene.json", text) else {
        return;
    };
    let m = model();
    let Ok(sf) = SceneFile::from_value("scene.json", &v, m.hist_steps()) else {
        return;
    };
    if sf.len() > 64 {
        return;
    }
    let _ = sf.id_names();
    if let Ok(p) = m.predict(&sf.scene, Rollout::Interactive) {
        let _ = p.mean(0, 0, 0);
    }
    let _ = m.predict(&sf.scene, Rollout::Independent);
}
