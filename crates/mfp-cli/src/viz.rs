//! What replay publishes per tick: `mfp.Predictions` (the numbers) and `foxglove.SceneUpdate`
//! (the picture: current positions, histories, one line strip per mode with alpha by its
//! probability, 2-sigma ellipses at a few horizons).

use mfp_core::{AgentId, Model, Prediction, Scene};
use serde::Serialize;

use crate::messages::{Message, Mode, ModelRef, PredictedAgent, Predictions};
pub use crate::messages::{AGENT_STATES_SCHEMA, PREDICTIONS_SCHEMA, SCENE_UPDATE_SCHEMA};

/// Mode colours (tab10), RGB in 0..1.
pub const PALETTE: [[f64; 3]; 8] = [
    [0.122, 0.467, 0.706],
    [1.000, 0.498, 0.055],
    [0.173, 0.627, 0.173],
    [0.839, 0.153, 0.157],
    [0.580, 0.404, 0.741],
    [0.549, 0.337, 0.294],
    [0.890, 0.467, 0.761],
    [0.090, 0.745, 0.812],
];

/// Round to 1e-6 so the JSON stays compact.
fn r(v: f64) -> f64 {
    if v.is_finite() {
        (v * 1e6).round() / 1e6
    } else {
        0.0
    }
}

/// How a tick's scene update removes the previous tick's entities.
pub enum Deletions<'a> {
    /// Everything on the topic (one model publishes it).
    All,
    /// These entity ids (several models share the topic, each deletes its own).
    Ids(&'a [String]),
}

pub struct TickView<'a> {
    pub time_ns: u64,
    pub tick: u64,
    pub model: &'a Model,
    /// The agent classes this model predicts in this run.
    pub model_classes: &'a [&'a str],
    pub rollout: &'a str,
    pub frame_id: &'a str,
    /// Every agent the model saw (neighbours included), `ids[n]` is agent n of `scene`/`pred`.
    pub scene: &'a Scene,
    pub ids: &'a [AgentId],
    /// The agents published, as rows of `scene`/`pred`; `types` and `classes` follow `rows`.
    pub rows: &'a [usize],
    /// The `type` label of the input.
    pub types: &'a [Option<String>],
    /// The class it maps to (which model predicted it).
    pub classes: &'a [&'a str],
    pub pred: &'a Prediction,
    /// Steps (0-based) at which ellipses are drawn.
    pub ellipse_steps: &'a [usize],
    /// Entity lifetime (ns).
    pub lifetime_ns: u64,
    /// Prepended to entity ids (`vehicle/` when several models share the scene topic).
    pub entity_prefix: &'a str,
    pub delete: Deletions<'a>,
}

/// The scene entity id of an agent.
pub fn entity_id(prefix: &str, id: &AgentId) -> String {
    format!("{prefix}agent/{id}")
}

/// `[sxx, sxy, syy]` of agent n, mode k, step t (world frame).
pub fn cov3(pred: &Prediction, n: usize, k: usize, t: usize) -> [f64; 3] {
    let c = pred.cov(n, k, t);
    [c[(0, 0)], c[(0, 1)], c[(1, 1)]]
}

/// The `mfp.Predictions` message of one tick.
pub fn predictions_json(v: &TickView<'_>) -> String {
    predictions_json_with(v, true)
}

/// [`predictions_json`], with the per-step covariances only when `covariances`.
pub fn predictions_json_with(v: &TickView<'_>, covariances: bool) -> String {
    let cov_steps = if covariances { v.pred.fut_steps() } else { 0 };
    let (k_n, t_n) = (v.pred.modes(), v.pred.fut_steps());
    let agents = v
        .rows
        .iter()
        .enumerate()
        .map(|(i, &n)| PredictedAgent {
            id: Some(v.ids[n].clone()),
            kind: v.types[i].clone(),
            class: v.classes[i].to_string(),
            history: v.scene.agents[n]
                .history
                .iter()
                .map(|p| [r(p.x), r(p.y)])
                .collect(),
            mode_probs: (0..k_n).map(|k| r(v.pred.mode_prob(n, k))).collect(),
            modes: (0..k_n)
                .map(|k| Mode {
                    mean: (0..t_n)
                        .map(|t| {
                            let m = v.pred.mean(n, k, t);
                            [r(m.x), r(m.y)]
                        })
                        .collect(),
                    cov: (0..cov_steps)
                        .map(|t| cov3(v.pred, n, k, t).map(r))
                        .collect(),
                })
                .collect(),
        })
        .collect();
    let doc = Predictions {
        time_ns: v.time_ns,
        tick: v.tick,
        model: ModelRef {
            name: v.model.name().to_string(),
            hash: v.model.hash().to_string(),
            types: v.model_classes.iter().map(|c| c.to_string()).collect(),
        },
        rollout: v.rollout.to_string(),
        dt: v.model.config().dt,
        frame_id: v.frame_id.to_string(),
        agents,
    };
    doc.to_json()
}

// foxglove.SceneUpdate, the fields replay fills.
#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u64,
    nsec: u64,
}
#[derive(Serialize, Clone, Copy)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}
#[derive(Serialize, Clone, Copy)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}
#[derive(Serialize, Clone, Copy)]
struct Pose {
    position: Xyz,
    orientation: Quat,
}
#[derive(Serialize, Clone, Copy)]
struct Rgba {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}
#[derive(Serialize)]
struct LinePrim {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Xyz>,
    color: Rgba,
    colors: [Rgba; 0],
    indices: [u32; 0],
}
#[derive(Serialize)]
struct SpherePrim {
    pose: Pose,
    size: Xyz,
    color: Rgba,
}
#[derive(Serialize)]
struct TextPrim {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Rgba,
    text: String,
}
#[derive(Serialize)]
struct KeyValue {
    key: &'static str,
    value: String,
}
#[derive(Serialize)]
struct Entity<'a> {
    timestamp: Time,
    frame_id: &'a str,
    id: String,
    lifetime: Time,
    frame_locked: bool,
    metadata: Vec<KeyValue>,
    arrows: [u8; 0],
    cubes: [u8; 0],
    spheres: Vec<SpherePrim>,
    cylinders: [u8; 0],
    lines: Vec<LinePrim>,
    triangles: [u8; 0],
    texts: Vec<TextPrim>,
    models: [u8; 0],
}
#[derive(Serialize)]
struct Deletion {
    timestamp: Time,
    #[serde(rename = "type")]
    kind: u8,
    id: String,
}
#[derive(Serialize)]
struct SceneUpdateOut<'a> {
    deletions: Vec<Deletion>,
    entities: Vec<Entity<'a>>,
}

fn time(ns: u64) -> Time {
    Time {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}
/// Millimetres are plenty for a picture.
fn mm(v: f64) -> f64 {
    if v.is_finite() {
        (v * 1e3).round() / 1e3
    } else {
        0.0
    }
}
fn xyz(x: f64, y: f64) -> Xyz {
    Xyz {
        x: mm(x),
        y: mm(y),
        z: 0.0,
    }
}
fn pose(x: f64, y: f64) -> Pose {
    Pose {
        position: xyz(x, y),
        orientation: Quat {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    }
}
fn rgba(c: [f64; 3], a: f64) -> Rgba {
    Rgba {
        r: c[0],
        g: c[1],
        b: c[2],
        a: mm(a),
    }
}
fn line(kind: u8, points: Vec<Xyz>, thickness: f64, color: Rgba) -> LinePrim {
    LinePrim {
        kind,
        pose: pose(0.0, 0.0),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: [],
        indices: [],
    }
}

/// Points of the 2-sigma ellipse of a 2×2 covariance around `(cx, cy)`.
pub fn ellipse(cx: f64, cy: f64, c: [f64; 3], segments: usize) -> Vec<[f64; 2]> {
    let [a, b, d] = c;
    let tr = 0.5 * (a + d);
    let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = ((tr + disc).max(0.0), (tr - disc).max(0.0));
    let theta = 0.5 * (2.0 * b).atan2(a - d);
    let (s1, s2) = (2.0 * l1.sqrt(), 2.0 * l2.sqrt());
    let (ct, st) = (theta.cos(), theta.sin());
    (0..segments)
        .map(|i| {
            let u = std::f64::consts::TAU * i as f64 / segments as f64;
            let (ex, ey) = (s1 * u.cos(), s2 * u.sin());
            [cx + ct * ex - st * ey, cy + st * ex + ct * ey]
        })
        .collect()
}

/// The `foxglove.SceneUpdate` of one tick: per agent its position (sphere), label, history,
/// one line strip per mode (alpha by probability) and 2σ ellipses (line loops) of the likely
/// modes (p ≥ 0.2, and the most likely) at `ellipse_steps`. Deletes the previous tick's.
pub fn scene_update_json(v: &TickView<'_>) -> String {
    let (k_n, t_n) = (v.pred.modes(), v.pred.fut_steps());
    let entities = v
        .rows
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let agent = &v.scene.agents[n];
            let now = agent.position();
            let mut lines = vec![line(
                0,
                agent.history.iter().map(|p| xyz(p.x, p.y)).collect(),
                0.06,
                rgba([0.35, 0.35, 0.35], 0.9),
            )];
            let best = (0..k_n)
                .max_by(|&a, &b| v.pred.mode_prob(n, a).total_cmp(&v.pred.mode_prob(n, b)))
                .unwrap_or(0);
            for k in 0..k_n {
                let p = v.pred.mode_prob(n, k);
                let c = PALETTE[k % PALETTE.len()];
                let alpha = 0.15 + 0.85 * p;
                let mut pts = Vec::with_capacity(t_n + 1);
                pts.push(xyz(now.x, now.y));
                pts.extend((0..t_n).map(|t| {
                    let m = v.pred.mean(n, k, t);
                    xyz(m.x, m.y)
                }));
                lines.push(line(0, pts, 0.08, rgba(c, alpha)));
                if p >= 0.2 || k == best {
                    for &t in v.ellipse_steps.iter().filter(|&&t| t < t_n) {
                        let m = v.pred.mean(n, k, t);
                        let e = ellipse(m.x, m.y, cov3(v.pred, n, k, t), 16);
                        let pts = e.iter().map(|q| xyz(q[0], q[1])).collect();
                        lines.push(line(1, pts, 0.03, rgba(c, 0.6 * alpha)));
                    }
                }
            }
            let text = match &v.types[i] {
                Some(t) => format!("{} ({t})", v.ids[n]),
                None => v.ids[n].to_string(),
            };
            let probs: Vec<String> = (0..k_n)
                .map(|k| format!("{:.3}", v.pred.mode_prob(n, k)))
                .collect();
            Entity {
                timestamp: time(v.time_ns),
                frame_id: v.frame_id,
                id: entity_id(v.entity_prefix, &v.ids[n]),
                lifetime: time(v.lifetime_ns),
                frame_locked: false,
                metadata: vec![KeyValue {
                    key: "mode_probs",
                    value: probs.join(","),
                }],
                arrows: [],
                cubes: [],
                spheres: vec![SpherePrim {
                    pose: pose(now.x, now.y),
                    size: Xyz {
                        x: 0.5,
                        y: 0.5,
                        z: 0.5,
                    },
                    color: rgba([0.1, 0.1, 0.1], 1.0),
                }],
                cylinders: [],
                lines,
                triangles: [],
                texts: vec![TextPrim {
                    pose: pose(now.x, now.y + 0.6),
                    billboard: true,
                    font_size: 12.0,
                    scale_invariant: true,
                    color: rgba([1.0, 1.0, 1.0], 1.0),
                    text,
                }],
                models: [],
            }
        })
        .collect();
    let deletions = match v.delete {
        Deletions::All => vec![Deletion {
            timestamp: time(v.time_ns),
            kind: 1,
            id: String::new(),
        }],
        Deletions::Ids(ids) => ids
            .iter()
            .map(|id| Deletion {
                timestamp: time(v.time_ns),
                kind: 0,
                id: id.clone(),
            })
            .collect(),
    };
    let doc = SceneUpdateOut {
        deletions,
        entities,
    };
    serde_json::to_string(&doc).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::ellipse;

    #[test]
    fn ellipse_radii_are_two_sigma_along_the_axes() {
        // Variances 4 (x) and 1 (y), no correlation: radii 4 and 2.
        let e = ellipse(1.0, 2.0, [4.0, 0.0, 1.0], 4);
        let want = [[5.0, 2.0], [1.0, 4.0], [-3.0, 2.0], [1.0, 0.0]];
        for (p, w) in e.iter().zip(want) {
            assert!(
                (p[0] - w[0]).abs() < 1e-9 && (p[1] - w[1]).abs() < 1e-9,
                "{p:?}"
            );
        }
        // Rotated by 45°: points stay on the ellipse x'ᵀ Σ⁻¹ x' = 4.
        let c = [2.5, 1.5, 2.5];
        let det = c[0] * c[2] - c[1] * c[1];
        for p in ellipse(0.0, 0.0, c, 16) {
            let q = (c[2] * p[0] * p[0] - 2.0 * c[1] * p[0] * p[1] + c[0] * p[1] * p[1]) / det;
            assert!((q - 4.0).abs() < 1e-9);
        }
    }
}
