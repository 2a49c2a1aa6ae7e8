//! What every model of a replay shares: the output, the agents seen, the scores per class,
//! and the counts of what was skipped.

use std::collections::{BTreeMap, HashMap, HashSet};

use mfp_core::{AgentId, HdrSampler};

use super::args::ReplayArgs;
use super::writer::Output;
use crate::agent_type::AgentType;
use crate::replay_output::{OutputBytes, OutputProfile};
use crate::ros2::Ros2;
use crate::score::Metrics;

/// Counts of what was skipped, by kind.
#[derive(Default)]
pub struct Skips(BTreeMap<&'static str, u64>);

impl Skips {
    pub fn add(&mut self, kind: &'static str) {
        *self.0.entry(kind).or_insert(0) += 1;
    }
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.0
    }
}

/// What every slot shares: the output, the counts, the scores per class.
pub struct Shared<'a> {
    pub args: &'a ReplayArgs<'a>,
    pub out: Output,
    pub pred_ch: u16,
    /// `None` with `--no-scene`.
    pub scene_ch: Option<u16>,
    /// What optional output is written, and the bytes written per topic (replay_output.rs).
    pub profile: OutputProfile,
    pub written: OutputBytes,
    /// Several models: scene entities are named per model and deleted by id.
    pub multi: bool,
    /// Latest `type` label per agent.
    pub labels: HashMap<AgentId, String>,
    pub metrics: [Option<Metrics>; 3],
    pub hdr: HdrSampler,
    pub skips: Skips,
    pub seen: HashSet<AgentId>,
    pub predicted: HashSet<AgentId>,
    /// ROS 2 input channels and the Autoware output (inactive for JSON logs).
    pub ros2: Ros2,
}

impl Shared<'_> {
    pub fn class_of(&self, id: &AgentId) -> AgentType {
        AgentType::from_label(self.labels.get(id).map(String::as_str))
    }
}
