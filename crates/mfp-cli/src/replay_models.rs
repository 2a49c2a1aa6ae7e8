//! Which model predicts which agent class in a replay: the user's choices over the bundled
//! defaults. Shared by `mfp-cli replay --model` and `mfp.replay(models=…)` (Python), so both
//! pick, load and label the models the same way.

use mfp_core::Model;

use crate::agent_type::AgentType;
use crate::error::CliResult;
use crate::replay::ReplayModel;

/// Per class (in [`AgentType::ALL`] order) where its model comes from: the class's own choice
/// (`typed`), else the choice for every class (`every`), else the bundled defaults: the
/// vehicle model for every class, the pedestrian one for pedestrians when it is bundled.
/// `None` when the vehicle class has neither a choice nor a bundled model.
pub fn assign<S: Clone>(
    every: Option<S>,
    typed: &[(AgentType, S)],
    vehicle_default: Option<S>,
    pedestrian_default: Option<S>,
) -> Option<[S; 3]> {
    let chosen = |class: AgentType| {
        typed
            .iter()
            .find(|(c, _)| *c == class)
            .map(|(_, s)| s.clone())
            .or_else(|| every.clone())
    };
    let vehicle = chosen(AgentType::Vehicle).or(vehicle_default)?;
    Some(AgentType::ALL.map(|class| {
        match (class, chosen(class)) {
            (_, Some(s)) => s,
            (AgentType::Pedestrian, None) => pedestrian_default
                .clone()
                .unwrap_or_else(|| vehicle.clone()),
            (_, None) => vehicle.clone(),
        }
    }))
}

/// Load every distinct source once (`load`) into the replay's models; classes whose models
/// have the same hash share one. `label` names a source in the summary.
pub fn load<S: PartialEq>(
    sources: [S; 3],
    mut load: impl FnMut(&S) -> CliResult<Model>,
    label: impl Fn(&S) -> String,
) -> CliResult<Vec<ReplayModel>> {
    let mut out: Vec<ReplayModel> = Vec::new();
    let mut loaded: Vec<(S, usize)> = Vec::new();
    for (class, source) in AgentType::ALL.into_iter().zip(sources) {
        if let Some(&(_, i)) = loaded.iter().find(|(s, _)| *s == source) {
            out[i].classes.push(class);
            continue;
        }
        let model = load(&source)?;
        if let Some(i) = out.iter().position(|m| m.model.hash() == model.hash()) {
            out[i].classes.push(class);
            loaded.push((source, i));
            continue;
        }
        let source_label = label(&source);
        loaded.push((source, out.len()));
        out.push(ReplayModel {
            model,
            classes: vec![class],
            source: source_label,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_fall_back_to_every_then_to_the_defaults() {
        use AgentType::*;
        let none: Option<&str> = None;
        assert_eq!(assign(none, &[], None, Some("ped")), None);
        assert_eq!(
            assign(none, &[], Some("veh"), Some("ped")),
            Some(["veh", "ped", "veh"])
        );
        assert_eq!(
            assign(none, &[], Some("veh"), None),
            Some(["veh", "veh", "veh"])
        );
        assert_eq!(
            assign(Some("all"), &[(Cyclist, "cyc")], Some("veh"), Some("ped")),
            Some(["all", "all", "cyc"])
        );
        assert_eq!(assign(none, &[(Pedestrian, "p2")], None, Some("ped")), None);
        assert_eq!(
            assign(none, &[(Vehicle, "v2")], None, Some("ped")),
            Some(["v2", "ped", "v2"])
        );
    }
}
