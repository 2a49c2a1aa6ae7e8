//! The agent classes replay keeps a model for, and the one mapping from the free-form `type`
//! label of `mfp.AgentStates` onto them.

use std::fmt;

/// What a model is trained for. Every agent belongs to exactly one class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AgentType {
    Vehicle,
    Pedestrian,
    Cyclist,
}

impl AgentType {
    pub const ALL: [AgentType; 3] = [
        AgentType::Vehicle,
        AgentType::Pedestrian,
        AgentType::Cyclist,
    ];

    pub fn name(self) -> &'static str {
        match self {
            AgentType::Vehicle => "vehicle",
            AgentType::Pedestrian => "pedestrian",
            AgentType::Cyclist => "cyclist",
        }
    }

    /// The class named exactly (any case) by `--model TYPE=PATH`.
    pub fn parse_class(s: &str) -> Option<AgentType> {
        AgentType::ALL
            .into_iter()
            .find(|t| t.name().eq_ignore_ascii_case(s.trim()))
    }

    /// The class of an agent labelled `label` (case-insensitive): car, truck, bus, van, trailer,
    /// vehicle → vehicle; pedestrian, person, walker → pedestrian; bicycle, bike, cyclist,
    /// motorcycle, motorbike, … → cyclist. Dotted taxonomies (`vehicle.bicycle`,
    /// `human.pedestrian.adult`) are read from the most specific known segment. Anything else,
    /// or no label, is a vehicle.
    pub fn from_label(label: Option<&str>) -> AgentType {
        let Some(label) = label else {
            return AgentType::Vehicle;
        };
        let lower = label.trim().to_ascii_lowercase();
        lower
            .rsplit(['.', '/'])
            .find_map(word_class)
            .unwrap_or(AgentType::Vehicle)
    }
}

fn word_class(word: &str) -> Option<AgentType> {
    Some(match word.trim() {
        "car" | "truck" | "bus" | "van" | "trailer" | "vehicle" => AgentType::Vehicle,
        "pedestrian" | "person" | "walker" | "adult" | "child" => AgentType::Pedestrian,
        "bicycle" | "bike" | "cyclist" | "bicyclist" | "motorcycle" | "motorbike"
        | "motorcyclist" => AgentType::Cyclist,
        _ => return None,
    })
}

impl fmt::Display for AgentType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::AgentType::{self, *};

    #[test]
    fn labels_map_onto_classes_case_insensitively() {
        for (label, want) in [
            ("car", Vehicle),
            ("Truck", Vehicle),
            ("BUS", Vehicle),
            ("trailer", Vehicle),
            ("vehicle", Vehicle),
            ("pedestrian", Pedestrian),
            ("Person", Pedestrian),
            (" PEDESTRIAN ", Pedestrian),
            ("bicycle", Cyclist),
            ("Bike", Cyclist),
            ("cyclist", Cyclist),
            ("motorcycle", Cyclist),
            ("vehicle.bicycle", Cyclist),
            ("vehicle.car", Vehicle),
            ("human.pedestrian.adult", Pedestrian),
            ("unicorn", Vehicle),
            ("", Vehicle),
        ] {
            assert_eq!(AgentType::from_label(Some(label)), want, "{label:?}");
        }
        assert_eq!(AgentType::from_label(None), Vehicle);
    }

    #[test]
    fn model_classes_are_the_three_names() {
        assert_eq!(AgentType::parse_class("Pedestrian"), Some(Pedestrian));
        assert_eq!(AgentType::parse_class("cyclist"), Some(Cyclist));
        assert_eq!(AgentType::parse_class("car"), None);
        for t in AgentType::ALL {
            assert_eq!(AgentType::parse_class(t.name()), Some(t));
        }
    }
}
