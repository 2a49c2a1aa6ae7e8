//! Autoware perception objects ↔ what replay works with: a tracked (or predicted) object
//! becomes an agent state (id, x, y, heading, type), and a predicted agent becomes a
//! `PredictedObject` with one `PredictedPath` per mode.

use mfp_core::Prediction;

use super::msg::{
    label, AccelWithCovariance, Duration, ObjectClassification, Pose, PoseWithCovariance,
    PredictedObject, PredictedObjectKinematics, PredictedPath, Quaternion, Shape, Time,
    TwistWithCovariance, Uuid, ORIENTATION_AVAILABLE,
};

/// The 16 bytes of a UUID as 32 lowercase hex digits: the agent's id.
pub fn uuid_hex(id: &Uuid) -> String {
    id.uuid.iter().map(|b| format!("{b:02x}")).collect()
}

/// The agent type of the most probable classification: CAR, TRUCK, BUS, TRAILER → vehicle;
/// MOTORCYCLE, BICYCLE → cyclist; PEDESTRIAN → pedestrian; UNKNOWN, labels added after
/// these (ANIMAL, HAZARD, …) and an empty list → vehicle. Ties go to the first listed.
pub fn agent_type(classification: &[ObjectClassification]) -> &'static str {
    let mut best: Option<&ObjectClassification> = None;
    for c in classification {
        if c.probability.is_finite() && best.is_none_or(|b| c.probability > b.probability) {
            best = Some(c);
        }
    }
    match best.map_or(label::UNKNOWN, |c| c.label) {
        label::MOTORCYCLE | label::BICYCLE => "cyclist",
        label::PEDESTRIAN => "pedestrian",
        _ => "vehicle",
    }
}

/// The label written for an agent type of another source (convert): the inverse of
/// [`agent_type`] for its three outcomes, and the usual dataset names.
pub fn label_of(kind: Option<&str>) -> u8 {
    match kind.map(str::to_ascii_lowercase).as_deref() {
        Some("car" | "vehicle") => label::CAR,
        Some("truck") => label::TRUCK,
        Some("bus") => label::BUS,
        Some("trailer") => label::TRAILER,
        Some("motorcycle" | "motorcyclist") => label::MOTORCYCLE,
        Some("bicycle" | "cyclist") => label::BICYCLE,
        Some("pedestrian" | "ped") => label::PEDESTRIAN,
        _ => label::UNKNOWN,
    }
}

/// A header stamp in nanoseconds; `None` for the zero stamp (not set) and for a negative one.
pub fn stamp_ns(t: &Time) -> Option<u64> {
    if t.sec < 0 || (t.sec == 0 && t.nanosec == 0) {
        return None;
    }
    Some(t.sec as u64 * 1_000_000_000 + u64::from(t.nanosec))
}

/// Nanoseconds as a ROS time (seconds saturate at `i32::MAX`, January 2038).
pub fn ros_time(ns: u64) -> Time {
    let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
    Time {
        sec,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// Seconds as a ROS duration (the model's dt).
pub fn ros_duration(secs: f64) -> Duration {
    let ns = (secs * 1e9).round().clamp(0.0, i32::MAX as f64 * 1e9) as u64;
    Duration {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// One object as replay's agent-state record.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentRecord {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub heading: Option<f64>,
    pub kind: &'static str,
}

/// What an input object leaves for its predicted object: copied as they came.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Kept {
    pub object_id: Uuid,
    pub existence_probability: f32,
    pub classification: Vec<ObjectClassification>,
    pub shape: Shape,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
    pub accel: AccelWithCovariance,
}

/// A tracked object: its pose, and the heading only when its orientation is AVAILABLE.
pub fn tracked(o: &super::msg::TrackedObject) -> (AgentRecord, Kept) {
    let k = &o.kinematics;
    let pose = &k.pose_with_covariance.pose;
    let heading = if k.orientation_availability == ORIENTATION_AVAILABLE {
        pose.orientation.yaw()
    } else {
        None
    };
    record(
        o.object_id,
        heading,
        Kept {
            object_id: o.object_id,
            existence_probability: o.existence_probability,
            classification: o.classification.clone(),
            shape: o.shape.clone(),
            pose: k.pose_with_covariance,
            twist: k.twist_with_covariance,
            accel: k.acceleration_with_covariance,
        },
    )
}

/// A predicted object, at its initial kinematics (which carry no orientation availability:
/// the heading is the orientation's yaw).
pub fn predicted(o: &PredictedObject) -> (AgentRecord, Kept) {
    let k = &o.kinematics;
    record(
        o.object_id,
        k.initial_pose_with_covariance.pose.orientation.yaw(),
        Kept {
            object_id: o.object_id,
            existence_probability: o.existence_probability,
            classification: o.classification.clone(),
            shape: o.shape.clone(),
            pose: k.initial_pose_with_covariance,
            twist: k.initial_twist_with_covariance,
            accel: k.initial_acceleration_with_covariance,
        },
    )
}

fn record(id: Uuid, heading: Option<f64>, kept: Kept) -> (AgentRecord, Kept) {
    let p = kept.pose.pose.position;
    let rec = AgentRecord {
        id: uuid_hex(&id),
        x: p.x,
        y: p.y,
        heading,
        kind: agent_type(&kept.classification),
    };
    (rec, kept)
}

/// A UUID for a dataset's agent id: an unsigned integer id in its last 8 bytes (big-endian,
/// so `7` shows as `…0007`), any other id hashed (two 64-bit FNV-1a of its text).
pub fn uuid_for(id: &str) -> Uuid {
    let mut uuid = [0u8; 16];
    if let Ok(n) = id.parse::<u64>() {
        uuid[8..].copy_from_slice(&n.to_be_bytes());
        return Uuid { uuid };
    }
    let fnv = |seed: u64| {
        id.bytes().fold(seed, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    uuid[..8].copy_from_slice(&fnv(0xcbf2_9ce4_8422_2325).to_be_bytes());
    uuid[8..].copy_from_slice(&fnv(0x8422_2325_cbf2_9ce4).to_be_bytes());
    Uuid { uuid }
}

/// A dataset's agent state as a `TrackedObject`: the id as [`uuid_for`], its type as one
/// classification of probability 1, the heading (when there is one) as an AVAILABLE
/// orientation, and a bounding box of the class's usual size.
pub fn tracked_object(
    id: &str,
    x: f64,
    y: f64,
    heading: Option<f64>,
    kind: Option<&str>,
) -> super::msg::TrackedObject {
    use super::msg::{TrackedObject, TrackedObjectKinematics, Vector3, ORIENTATION_UNAVAILABLE};
    let label = label_of(kind);
    let mut k = TrackedObjectKinematics::default();
    k.pose_with_covariance.pose.position.x = x;
    k.pose_with_covariance.pose.position.y = y;
    k.orientation_availability = ORIENTATION_UNAVAILABLE;
    if let Some(h) = heading.filter(|h| h.is_finite()) {
        k.pose_with_covariance.pose.orientation = Quaternion::from_yaw(h);
        k.orientation_availability = ORIENTATION_AVAILABLE;
    }
    let (l, w, h) = match label {
        label::PEDESTRIAN => (0.6, 0.6, 1.7),
        label::BICYCLE | label::MOTORCYCLE => (1.8, 0.7, 1.6),
        label::TRUCK | label::BUS | label::TRAILER => (10.0, 2.5, 3.5),
        _ => (4.5, 1.8, 1.5),
    };
    TrackedObject {
        object_id: uuid_for(id),
        existence_probability: 1.0,
        classification: vec![ObjectClassification {
            label,
            probability: 1.0,
        }],
        kinematics: k,
        shape: Shape {
            shape_type: 0,
            footprint: Default::default(),
            dimensions: Vector3 { x: l, y: w, z: h },
        },
    }
}

/// Displacements shorter than this keep the previous yaw (a standing agent has no direction).
const MIN_STEP_M: f64 = 1e-6;

/// Agent `n` of `pred` as a `PredictedObject`: id, classification and shape copied from the
/// input object, the initial pose its current (resampled) position at the input's height and
/// orientation, and per mode a path of `1 + fut_steps` poses — the current pose, then the mode
/// means with yaw along the direction of travel — with the mode probability as confidence.
pub fn predicted_object(
    kept: &Kept,
    current: [f64; 2],
    pred: &Prediction,
    n: usize,
    dt: f64,
) -> PredictedObject {
    let mut initial = kept.pose;
    initial.pose.position.x = current[0];
    initial.pose.position.y = current[1];
    let z = initial.pose.position.z;
    let start_yaw = initial.pose.orientation.yaw().unwrap_or(0.0);
    let total: f64 = (0..pred.modes()).map(|k| pred.mode_prob(n, k)).sum();
    let paths = (0..pred.modes())
        .map(|k| {
            let mut path = Vec::with_capacity(pred.fut_steps() + 1);
            path.push(initial.pose);
            let (mut prev, mut yaw) = (current, start_yaw);
            for t in 0..pred.fut_steps() {
                let m = pred.mean(n, k, t);
                let (dx, dy) = (m.x - prev[0], m.y - prev[1]);
                if dx.hypot(dy) > MIN_STEP_M {
                    yaw = dy.atan2(dx);
                }
                prev = [m.x, m.y];
                let mut pose = Pose::default();
                pose.position.x = m.x;
                pose.position.y = m.y;
                pose.position.z = z;
                pose.orientation = Quaternion::from_yaw(yaw);
                path.push(pose);
            }
            let p = pred.mode_prob(n, k);
            PredictedPath {
                path,
                time_step: ros_duration(dt),
                confidence: if total > 0.0 {
                    (p / total) as f32
                } else {
                    p as f32
                },
            }
        })
        .collect();
    PredictedObject {
        object_id: kept.object_id,
        existence_probability: kept.existence_probability,
        classification: kept.classification.clone(),
        kinematics: PredictedObjectKinematics {
            initial_pose_with_covariance: initial,
            initial_twist_with_covariance: kept.twist,
            initial_acceleration_with_covariance: kept.accel,
            predicted_paths: paths,
        },
        shape: kept.shape.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(label: u8, probability: f32) -> ObjectClassification {
        ObjectClassification { label, probability }
    }

    #[test]
    fn the_most_probable_label_decides_the_type() {
        assert_eq!(agent_type(&[]), "vehicle");
        assert_eq!(agent_type(&[class(label::PEDESTRIAN, 0.9)]), "pedestrian");
        assert_eq!(
            agent_type(&[class(label::CAR, 0.2), class(label::BICYCLE, 0.7)]),
            "cyclist"
        );
        assert_eq!(
            agent_type(&[class(label::MOTORCYCLE, f32::NAN), class(label::BUS, 0.1)]),
            "vehicle"
        );
        for l in [
            label::CAR,
            label::TRUCK,
            label::BUS,
            label::TRAILER,
            label::UNKNOWN,
            8,
            200,
        ] {
            assert_eq!(agent_type(&[class(l, 1.0)]), "vehicle", "label {l}");
        }
        assert_eq!(agent_type(&[class(label::MOTORCYCLE, 1.0)]), "cyclist");
    }

    #[test]
    fn yaw_round_trips_and_ids_are_hex() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let got = Quaternion::from_yaw(yaw).yaw().unwrap();
            assert!((got - yaw).abs() < 1e-12, "{yaw} → {got}");
        }
        // A quaternion scaled by 2 describes the same rotation.
        let mut q = Quaternion::from_yaw(0.7);
        (q.z, q.w) = (2.0 * q.z, 2.0 * q.w);
        assert!((q.yaw().unwrap() - 0.7).abs() < 1e-12);
        assert_eq!(
            Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 0.0
            }
            .yaw(),
            None
        );
        let mut id = Uuid::default();
        id.uuid[0] = 0xab;
        id.uuid[15] = 0x07;
        assert_eq!(uuid_hex(&id), "ab000000000000000000000000000007");
    }

    #[test]
    fn dataset_ids_become_uuids() {
        assert_eq!(uuid_hex(&uuid_for("7")), "00000000000000000000000000000007");
        assert_ne!(uuid_for("ped-3"), uuid_for("ped-4"));
        assert_eq!(uuid_for("ped-3"), uuid_for("ped-3"));
        let o = tracked_object("A1", 1.0, 2.0, Some(0.5), Some("pedestrian"));
        let (rec, _) = tracked(&o);
        assert_eq!(rec.kind, "pedestrian");
        assert_eq!((rec.x, rec.y), (1.0, 2.0));
        assert!((rec.heading.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(
            tracked(&tracked_object("1", 0.0, 0.0, None, None))
                .0
                .heading,
            None
        );
    }

    #[test]
    fn stamps_and_durations() {
        assert_eq!(stamp_ns(&Time { sec: 0, nanosec: 0 }), None);
        assert_eq!(
            stamp_ns(&Time {
                sec: -1,
                nanosec: 5
            }),
            None
        );
        assert_eq!(stamp_ns(&Time { sec: 2, nanosec: 5 }), Some(2_000_000_005));
        assert_eq!(ros_time(2_000_000_005), Time { sec: 2, nanosec: 5 });
        assert_eq!(
            ros_duration(0.1),
            Duration {
                sec: 0,
                nanosec: 100_000_000
            }
        );
        assert_eq!(
            ros_duration(1.5),
            Duration {
                sec: 1,
                nanosec: 500_000_000
            }
        );
    }
}
