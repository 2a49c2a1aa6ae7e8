//! What a caller hands the model: agents' histories (world frame, oldest first), optional
//! headings, and optional neighbour lists. Validation names the agent at fault.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::sync::Arc;

use nalgebra::Vector2;

use crate::config::NeighborPolicy;
use crate::crop::ContextImage;
use crate::error::{MfpError, Result};
use crate::scene_flow::{FlowParams, SceneMemory};

use crate::limits::MAX_EDGES;
pub use crate::limits::MAX_NEIGHBOR_DISTANCE;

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
    /// What the place has seen move, read by (and only accepted by) models with the
    /// `scene_flow` prior. Shared: a tracker keeps one memory and lends it to each tick's scene.
    pub memory: Option<Arc<SceneMemory>>,
}

impl Scene {
    pub fn new(agents: Vec<Agent>) -> Self {
        Scene {
            agents,
            neighbors: None,
            contexts: None,
            memory: None,
        }
    }
    /// Attach the place's memory (models with the `scene_flow` prior).
    pub fn with_memory(mut self, memory: Arc<SceneMemory>) -> Self {
        self.memory = Some(memory);
        self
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

    /// Check the memory against a model's scene-flow parameters (`None`: the model has another
    /// prior). A memory built for other parameters would give another prior, so it is refused.
    pub fn validate_memory(&self, flow: Option<&FlowParams>) -> Result<()> {
        match (flow, self.memory.as_deref()) {
            (_, None) => Ok(()),
            (None, Some(_)) => Err(MfpError::argument(
                "memory",
                "the model has no scene_flow prior; remove the scene memory",
            )),
            (Some(model), Some(m)) if m.params() != model => Err(MfpError::argument(
                "memory",
                format!(
                    "the scene memory was built for {:?}, the model's scene_flow is {model:?}",
                    m.params()
                ),
            )),
            _ => Ok(()),
        }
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
                    // Long lists are checked for repeats through a sorted copy (O(L log L));
                    // short ones in place, without allocating.
                    let sorted = (list.len() > 64).then(|| {
                        let mut v = list.clone();
                        v.sort_unstable();
                        v
                    });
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
                        let repeated = match &sorted {
                            Some(v) => v.binary_search(&m).is_ok_and(|j| {
                                v.get(j + 1) == Some(&m) || (j > 0 && v.get(j - 1) == Some(&m))
                            }),
                            None => list.iter().take(i).any(|&earlier| earlier == m),
                        };
                        if repeated {
                            return Err(MfpError::Neighbor {
                                agent: a,
                                reason: format!("agent {m} is listed twice"),
                            });
                        }
                        index.push(m);
                    }
                    check_edge_budget(n, a, index.len())?;
                    offsets.push(index.len());
                }
            }
            None => match policy {
                NeighborPolicy::Radius { radius } if n > GRID_MIN_AGENTS => {
                    if !self.radius_neighbors_by_grid(*radius, offsets, index)? {
                        self.scan_neighbors(policy, offsets, index)?;
                    }
                }
                _ => self.scan_neighbors(policy, offsets, index)?,
            },
        }
        Ok(())
    }

    /// Every agent against every other: O(N²) distance checks, no allocation beyond the lists.
    fn scan_neighbors(
        &self,
        policy: &NeighborPolicy,
        offsets: &mut Vec<usize>,
        index: &mut Vec<usize>,
    ) -> Result<()> {
        for (a, agent) in self.agents.iter().enumerate() {
            let pa = agent.position();
            for (m, other) in self.agents.iter().enumerate() {
                let keep = m != a
                    && match policy {
                        NeighborPolicy::All => {
                            (other.position() - pa).norm() <= MAX_NEIGHBOR_DISTANCE
                        }
                        NeighborPolicy::None => false,
                        NeighborPolicy::Radius { radius } => {
                            (other.position() - pa).norm() <= *radius
                        }
                    };
                if keep {
                    index.push(m);
                }
            }
            check_edge_budget(self.agents.len(), a, index.len())?;
            offsets.push(index.len());
        }
        Ok(())
    }

    /// The radius policy through a grid of cells a little wider than `radius`: only agents in
    /// the 3 × 3 cells around an agent are measured, so a large sparse crowd costs O(N·k)
    /// instead of O(N²) (10⁵ agents: 10¹⁰ checks per tick otherwise). Same lists, same order
    /// as `scan_neighbors`. Returns `false`, doing nothing, when the scene is too wide for
    /// exact cell arithmetic (non-finite positions, more than 10⁹ cells across).
    fn radius_neighbors_by_grid(
        &self,
        radius: f64,
        offsets: &mut Vec<usize>,
        index: &mut Vec<usize>,
    ) -> Result<bool> {
        let positions: Vec<Vector2<f64>> = self.agents.iter().map(Agent::position).collect();
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for p in &positions {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        // The margin keeps |cell(a) − cell(b)| ≤ 1 for |a − b| ≤ radius despite rounding,
        // which stays below 1e-6 cells while coordinates span fewer than 1e9 cells.
        let cell = radius * (1.0 + 1e-6);
        let span = (hi - lo).max() / cell;
        if !(cell > 0.0 && span.is_finite() && span < 1e9) {
            return Ok(false);
        }
        let key = |p: &Vector2<f64>| {
            (
                ((p.x - lo.x) / cell).floor() as i64,
                ((p.y - lo.y) / cell).floor() as i64,
            )
        };
        let mut cells: Vec<((i64, i64), usize)> = positions
            .iter()
            .enumerate()
            .map(|(m, p)| (key(p), m))
            .collect();
        cells.sort_unstable();
        let mut candidates = Vec::new();
        for (a, pa) in positions.iter().enumerate() {
            let (cx, cy) = key(pa);
            candidates.clear();
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let c = (cx + dx, cy + dy);
                    let start = cells.partition_point(|e| e.0 < c);
                    let run = cells.iter().skip(start).take_while(|e| e.0 == c);
                    candidates.extend(run.map(|e| e.1));
                }
            }
            candidates.sort_unstable();
            for &m in &candidates {
                let near = positions
                    .get(m)
                    .is_some_and(|pm| (pm - pa).norm() <= radius);
                if m != a && near {
                    index.push(m);
                }
            }
            check_edge_budget(positions.len(), a, index.len())?;
            offsets.push(index.len());
        }
        Ok(true)
    }
}

/// Above this many agents the radius policy uses the grid (which allocates); at or below it
/// the direct scan is cheap and keeps the hot path allocation-free.
const GRID_MIN_AGENTS: usize = 512;

/// Refuse a crowd before its O(N²) edge list exhausts memory (predict would refuse it anyway,
/// after building the list). `a` is the agent whose list was just completed.
fn check_edge_budget(n: usize, a: usize, edges: usize) -> Result<()> {
    if edges > MAX_EDGES {
        return Err(MfpError::argument(
            "neighbors",
            format!(
                "more than {} neighbour edges among {n} agents (the first {} agents alone \
                 have {edges}); use a radius policy or explicit lists",
                MAX_EDGES,
                a + 1,
            ),
        ));
    }
    Ok(())
}

/// Neighbour lists, compressed: agent n's neighbours are `index[offsets[n]..offsets[n + 1]]`;
/// each position in `index` is one attention edge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Neighbors {
    pub offsets: Vec<usize>,
    pub index: Vec<usize>,
}

impl Neighbors {
    /// Agent `n`'s neighbours; empty for an `n` (or hand-made offsets) outside the lists.
    pub fn of(&self, n: usize) -> &[usize] {
        let (Some(&start), Some(&end)) = (self.offsets.get(n), self.offsets.get(n + 1)) else {
            return &[];
        };
        self.index.get(start..end).unwrap_or(&[])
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

    /// Positions from a small deterministic generator (no rand dependency in this module).
    fn crowd(n: usize, spread: f64, offset: f64, seed: u64) -> Scene {
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let agents = (0..n)
            .map(|i| {
                // Every seventh agent sits exactly on another's spot (shared cell edges).
                let (x, y) = if i % 7 == 3 {
                    (offset, offset)
                } else {
                    (offset + spread * next(), offset + spread * next())
                };
                Agent::new(&[[x - 0.5, y], [x, y]])
            })
            .collect();
        Scene::new(agents)
    }

    #[test]
    fn the_radius_grid_gives_the_scans_lists_in_the_same_order() {
        for (n, spread, offset, radius) in [
            (300, 50.0, 0.0, 2.0),
            (300, 5.0, 0.0, 2.0),
            (500, 1e4, 6e5, 3.0),
            (200, 20.0, -4e6, 20.0),
            (100, 1.0, 0.0, 0.25),
            (64, 1.0, 0.0, 0.0),
        ] {
            for seed in 0..3 {
                let s = crowd(n, spread, offset, seed);
                let policy = NeighborPolicy::Radius { radius };
                let mut scan = Neighbors {
                    offsets: vec![0],
                    index: vec![],
                };
                s.scan_neighbors(&policy, &mut scan.offsets, &mut scan.index)
                    .unwrap();
                let mut grid = Neighbors {
                    offsets: vec![0],
                    index: vec![],
                };
                let used = s
                    .radius_neighbors_by_grid(radius, &mut grid.offsets, &mut grid.index)
                    .unwrap();
                assert_eq!(used, radius > 0.0, "{n} {spread} {radius}");
                if used {
                    assert_eq!(
                        grid, scan,
                        "n {n} spread {spread} radius {radius} seed {seed}"
                    );
                }
            }
        }
        // Pairs exactly `radius` apart along an axis and a diagonal, and a pair straddling a
        // cell boundary by less than a micrometre, are kept by both.
        let s = Scene::new(vec![
            Agent::new(&[[0.0, 0.0]]),
            Agent::new(&[[3.0, 0.0]]),
            Agent::new(&[[3.0 + 3.0 / 2f64.sqrt(), 3.0 / 2f64.sqrt()]]),
            Agent::new(&[[2.999_996_9, 9.0]]),
            Agent::new(&[[5.999_996_9, 9.0]]),
        ]);
        let mut grid = Neighbors {
            offsets: vec![0],
            index: vec![],
        };
        assert!(s
            .radius_neighbors_by_grid(3.0, &mut grid.offsets, &mut grid.index)
            .unwrap());
        let mut scan = Neighbors {
            offsets: vec![0],
            index: vec![],
        };
        s.scan_neighbors(
            &NeighborPolicy::Radius { radius: 3.0 },
            &mut scan.offsets,
            &mut scan.index,
        )
        .unwrap();
        assert_eq!(grid, scan);
    }

    #[test]
    fn a_large_sparse_crowd_goes_through_the_grid() {
        // Above GRID_MIN_AGENTS: the public entry point picks the grid; lists match the scan.
        let s = crowd(GRID_MIN_AGENTS + 500, 2000.0, 1e5, 9);
        let policy = NeighborPolicy::Radius { radius: 10.0 };
        let lists = s.neighbor_lists(&policy).unwrap();
        let mut scan = Neighbors {
            offsets: vec![0],
            index: vec![],
        };
        s.scan_neighbors(&policy, &mut scan.offsets, &mut scan.index)
            .unwrap();
        assert_eq!(lists, scan);
        assert!(lists.edges() > 0);
        // Non-finite positions make the grid decline; the scan still answers.
        let mut wide = crowd(50, 10.0, 0.0, 1);
        wide.agents[4].history[1].x = f64::INFINITY;
        let mut grid = Neighbors {
            offsets: vec![0],
            index: vec![],
        };
        assert!(!wide
            .radius_neighbors_by_grid(1.0, &mut grid.offsets, &mut grid.index)
            .unwrap());
    }

    #[test]
    fn long_explicit_lists_are_checked_for_repeats() {
        let s = crowd(200, 10.0, 0.0, 2);
        let mut lists = vec![Vec::new(); 200];
        lists[0] = (1..150).collect();
        assert!(s
            .clone()
            .with_neighbors(lists.clone())
            .neighbor_lists(&NeighborPolicy::All)
            .is_ok());
        lists[0].push(77);
        let err = s
            .with_neighbors(lists)
            .neighbor_lists(&NeighborPolicy::All)
            .unwrap_err();
        assert!(
            err.to_string().contains("agent 77 is listed twice"),
            "{err}"
        );
    }
}
