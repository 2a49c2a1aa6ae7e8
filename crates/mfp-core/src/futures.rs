//! The futures a rollout is asked for or given: the [`Rollout`] kinds, world-frame paths, and
//! the checks and point-of-view feeds of given futures and plans (teacher forcing and
//! hypothetical rollouts).

use nalgebra::Vector2;

use crate::config::Prior;
use crate::error::{MfpError, Result};
use crate::limits::MAX_LOCAL_OFFSET;
use crate::pov::Frame;

/// A world-frame path, one `[x, y]` per future step.
pub type Path2 = Vec<[f64; 2]>;

/// How the decoders roll the future out.
#[derive(Debug, Clone, Copy)]
pub enum Rollout<'a> {
    /// No interaction in the future: `[enc; 0]` at every step (the reference's pre-training mode).
    Independent,
    /// Each step re-encodes the other agents' predicted positions (paper Sec. 3).
    Interactive,
    /// Reference teacher forcing: every agent's given future at the step being predicted.
    Teacher(&'a [Path2]),
    /// Reference classmates forcing: others' given futures, the agent's own predictions.
    Classmates(&'a [Path2]),
    /// Causal teacher forcing: the given futures one step late, so the per-step Gaussians
    /// factorise the joint density; this is what [`Model::log_likelihood`](crate::Model::log_likelihood) evaluates under.
    Causal(&'a [Path2]),
    /// Hypothetical (paper Sec. 3.2): the listed agents follow their plans, fed back one step
    /// late like predictions; everyone else reacts.
    Hypothetical(&'a [(usize, Path2)]),
}

/// `futures` of the `rows` agents, agent n currently at `origin(n)` (called for n < rows).
pub(crate) fn check_futures(
    fut_steps: usize,
    what: &str,
    futures: &[Path2],
    rows: usize,
    origin: impl Fn(usize) -> Vector2<f64>,
) -> Result<()> {
    if futures.len() != rows {
        return Err(MfpError::argument(
            what,
            format!("{} futures for {rows} agents", futures.len()),
        ));
    }
    for (n, f) in futures.iter().enumerate() {
        check_path(fut_steps, what, n, f, origin(n))?;
    }
    Ok(())
}

/// A future path of agent n (currently at `origin`): fut_steps finite positions, each
/// within [`MAX_LOCAL_OFFSET`] of `origin` like its history. Farther positions would be fed
/// to the network as f32 infinities, and their log-densities overflow f64 to -inf.
pub(crate) fn check_path(
    fut_steps: usize,
    what: &str,
    n: usize,
    path: &[[f64; 2]],
    origin: Vector2<f64>,
) -> Result<()> {
    let t = fut_steps;
    if path.len() != t {
        return Err(MfpError::agent_argument(
            what,
            n,
            format!("{} future positions, the model predicts {t}", path.len()),
        ));
    }
    if let Some(i) = path
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(MfpError::agent_argument(
            what,
            n,
            format!("future position {i} is not finite"),
        ));
    }
    let far = path
        .iter()
        .map(|p| (p[0] - origin.x).hypot(p[1] - origin.y))
        .enumerate()
        .find(|(_, d)| d.is_nan() || *d > MAX_LOCAL_OFFSET);
    if let Some((i, d)) = far {
        return Err(MfpError::agent_argument(
            what,
            n,
            format!(
                "future position {i} lies {d:.3e} from the agent's current \
                 position (more than {MAX_LOCAL_OFFSET:e}: not a future the network can \
                 follow)"
            ),
        ));
    }
    Ok(())
}

/// What forcing feeds at step t for a world path: path step `t - lag` in the agent's point
/// of view (zeros before the path starts), minus `y_mean` without a prior (the reference
/// feeds that residual as if it were a position), as it is with one.
pub(crate) fn feed(
    prior: Prior,
    y_mean: &[[f32; 2]],
    frame: &Frame,
    path: &[[f64; 2]],
    t: usize,
    lag: usize,
) -> [f32; 2] {
    if t < lag {
        return [0.0, 0.0];
    }
    let s = t - lag;
    let l = frame.to_local(Vector2::new(path[s][0], path[s][1]));
    match prior {
        Prior::None => {
            let ym = y_mean[s];
            [(l.x - ym[0] as f64) as f32, (l.y - ym[1] as f64) as f32]
        }
        Prior::ConstantVelocity | Prior::ConstantTurnRate | Prior::SceneFlow => {
            [l.x as f32, l.y as f32]
        }
    }
}
