//! What a caller hands the model: agents' histories (world frame, oldest first), optional
//! headings, and optional neighbour lists. Validation names the agent at fault.

use nalgebra::Vector2;

use crate::config::NeighborPolicy;
use crate::context::ContextImage;
use crate::error::{MfpError, Result};

/// The `all` policy's reach: agents farther apart than this (model units) cannot share a point
/// of view in f32 without losing centimetres, and have no say in each other's future.
pub const MAX_NEIGHBOR_DISTANCE: f64 = 1e5;

/// One agent's observed past.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    /// World-frame positions, oldest first; the last one is "now".
    pub history: Vec<Vector2<f64>>,
    /// Heading in radians (world frame), used by the rotating point of view.
    pub heading: Option<f64>,
}

impl Agent {
    pub fn new(history: &[[f64; 2]]) -> Self {
        Agent {
            history: history.iter().map(|p| Vector2::new(p[0], p[1])).collect(),
            heading: None,
        }
    }
    pub fn with_heading(mut self, heading: f64) -> Self {
        self.heading = Some(heading);
        self
    }
    /// Current (last observed) position.
    pub fn position(&self) -> Vector2<f64> {
        self.history.last().copied().unwrap_or_else(Vector2::zeros)
    }
}

/// A set of agents observed at the same instant.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    pub agents: Vec<Agent>,
    /// `neighbors[n]`: indices of the agents routed into agent n's point of view. `None`: the
    /// model's default policy.
    pub neighbors: Option<Vec<Vec<usize>>>,
    /// `contexts[n]`: agent n's raster-context crop, required by (and only accepted by) models
    /// with `use_context`.
    pub contexts: Option<Vec<ContextImage>>,
}

impl Scene {
    pub fn new(agents: Vec<Agent>) -> Self {
        Scene {
            agents,
            neighbors: None,
            contexts: None,
        }
    }
    /// Attach one context image per agent (agent order).
    pub fn with_contexts(mut self, contexts: Vec<ContextImage>) -> Self {
        self.contexts = Some(contexts);
        self
    }
    pub fn with_neighbors(mut self, neighbors: Vec<Vec<usize>>) -> Self {
        self.neighbors = Some(neighbors);
        self
    }
    pub fn len(&self) -> usize {
        self.agents.len()
    }
    pub fn is_empty(&self) -> bool {
        self.agents.is_empty()
    }

    /// Refuse empty scenes, wrong history lengths and non-finite numbers.
    pub fn validate(&self, hist_steps: usize) -> Result<()> {
        if self.agents.is_empty() {
            return Err(MfpError::EmptyScene);
        }
        for (n, a) in self.agents.iter().enumerate() {
            if a.history.len() != hist_steps {
                return Err(MfpError::agent(
                    n,
                    format!(
                        "history has {} positions, the model needs exactly {hist_steps}",
                        a.history.len()
                    ),
                ));
            }
            if let Some(t) = a
                .history
                .iter()
                .position(|p| !(p.x.is_finite() && p.y.is_finite()))
            {
                return Err(MfpError::agent(
                    n,
                    format!("history position {t} is not finite"),
                ));
            }
            if let Some(h) = a.heading {
                if !h.is_finite() {
                    return Err(MfpError::agent(n, "heading is not finite"));
                }
            }
        }
        Ok(())
    }

    /// Check the context images against a model's crop size (`None`: the model has no context).
    pub fn validate_contexts(&self, crop: Option<(usize, usize)>) -> Result<()> {
        match (crop, &self.contexts) {
            (None, None) => Ok(()),
            (None, Some(_)) => Err(MfpError::argument(
                "context",
                "the model has no raster context (use_context = false); remove the context images",
            )),
            (Some((h, w)), contexts) => {
                let given = contexts.as_deref().unwrap_or(&[]);
                for n in 0..self.agents.len() {
                    let Some(img) = given.get(n) else {
                        return Err(MfpError::agent(
                            n,
                            format!("the model uses raster context (use_context): every agent needs a 3 x {h} x {w} context image, this one has none"),
                        ));
                    };
                    if (img.height, img.width) != (h, w) || img.data.len() != 3 * h * w {
                        return Err(MfpError::agent(
                            n,
                            format!(
                                "context image is {} x {} (height x width), the model needs {h} x {w}",
                                img.height, img.width
                            ),
                        ));
                    }
                    if let Some(i) = img.data.iter().position(|v| !v.is_finite()) {
                        return Err(MfpError::agent(
                            n,
                            format!("context image value {i} is not finite"),
                        ));
                    }
                }
                if given.len() > self.agents.len() {
                    return Err(MfpError::argument(
                        "context",
                        format!(
                            "{} context images for {} agents",
                            given.len(),
                            self.agents.len()
                        ),
                    ));
                }
                Ok(())
            }
        }
    }

    /// Neighbour lists in CSR form (offsets, indices), from the scene or the policy.
    pub fn neighbor_lists(&self, policy: &NeighborPolicy) -> Result<Neighbors> {
        let mut out = Neighbors {
            offsets: Vec::new(),
            index: Vec::new(),
        };
        self.neighbor_lists_into(policy, &mut out)?;
        Ok(out)
    }

    /// As [`neighbor_lists`](Self::neighbor_lists), reusing `out`'s buffers.
    pub fn neighbor_lists_into(&self, policy: &NeighborPolicy, out: &mut Neighbors) -> Result<()> {
        let n = self.agents.len();
        let Neighbors { offsets, index } = out;
        offsets.clear();
        index.clear();
        offsets.push(0);
        match &self.neighbors {
            Some(lists) => {
                if lists.len() != n {
                    return Err(MfpError::argument(
                        "neighbors",
                        format!("{} lists for {n} agents", lists.len()),
                    ));
                }
                for (a, list) in lists.iter().enumerate() {
                    for (i, &m) in list.iter().enumerate() {
                        if m >= n {
                            return Err(MfpError::Neighbor {
                                agent: a,
                                reason: format!("index {m} is out of range (scene has {n} agents)"),
                            });
                        }
                        if m == a {
                            return Err(MfpError::Neighbor {
                                agent: a,
                                reason: "an agent cannot be its own neighbour".into(),
                            });
                        }
                        if list[..i].contains(&m) {
                            return Err(MfpError::Neighbor {
                                agent: a,
                                reason: format!("agent {m} is listed twice"),
                            });
                        }
                        index.push(m);
                    }
                    offsets.push(index.len());
                }
            }
            None => {
                for a in 0..n {
                    let pa = self.agents[a].position();
                    for m in 0..n {
                        let keep = m != a
                            && match policy {
                                NeighborPolicy::All => {
                                    (self.agents[m].position() - pa).norm() <= MAX_NEIGHBOR_DISTANCE
                                }
                                NeighborPolicy::None => false,
                                NeighborPolicy::Radius { radius } => {
                                    (self.agents[m].position() - pa).norm() <= *radius
                                }
                            };
                        if keep {
                            index.push(m);
                        }
                    }
                    // Refuse a crowd before its O(N²) edge list exhausts memory (predict would
                    // refuse it anyway, after building the list).
                    if index.len() > crate::model::MAX_EDGES {
                        return Err(MfpError::argument(
                            "neighbors",
                            format!(
                                "more than {} neighbour edges among {n} agents (the first {} \
                                 agents alone have {}); use a radius policy or explicit lists",
                                crate::model::MAX_EDGES,
                                a + 1,
                                index.len()
                            ),
                        ));
                    }
                    offsets.push(index.len());
                }
            }
        }
        Ok(())
    }
}

/// Neighbour lists, compressed: agent n's neighbours are `index[offsets[n]..offsets[n + 1]]`;
/// each position in `index` is one attention edge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Neighbors {
    pub offsets: Vec<usize>,
    pub index: Vec<usize>,
}

impl Neighbors {
    pub fn of(&self, n: usize) -> &[usize] {
        &self.index[self.offsets[n]..self.offsets[n + 1]]
    }
    pub fn edges(&self) -> usize {
        self.index.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene::new(vec![
            Agent::new(&[[0.0, 0.0], [1.0, 0.0]]),
            Agent::new(&[[0.0, 5.0], [1.0, 5.0]]),
            Agent::new(&[[0.0, 50.0], [1.0, 50.0]]),
        ])
    }

    #[test]
    fn policies_pick_the_expected_neighbours() {
        let s = scene();
        let all = s.neighbor_lists(&NeighborPolicy::All).unwrap();
        assert_eq!(all.of(1), &[0, 2]);
        let r = s
            .neighbor_lists(&NeighborPolicy::Radius { radius: 10.0 })
            .unwrap();
        assert_eq!((r.of(0), r.of(2)), (&[1][..], &[][..]));
        assert_eq!(s.neighbor_lists(&NeighborPolicy::None).unwrap().edges(), 0);
    }

    #[test]
    fn bad_lists_name_the_agent() {
        for (lists, want) in [
            (vec![vec![3], vec![], vec![]], "agent 0"),
            (vec![vec![], vec![1], vec![]], "own"),
            (vec![vec![], vec![], vec![0, 0]], "twice"),
        ] {
            let err = scene()
                .with_neighbors(lists)
                .neighbor_lists(&NeighborPolicy::All)
                .unwrap_err();
            assert!(err.to_string().contains(want), "{err}");
        }
        let mut s = scene();
        s.agents[2].history[0].x = f64::NAN;
        assert!(s.validate(2).unwrap_err().to_string().contains("agent 2"));
        assert!(scene()
            .validate(3)
            .unwrap_err()
            .to_string()
            .contains("exactly 3"));
        assert_eq!(Scene::default().validate(2), Err(MfpError::EmptyScene));
    }
}
