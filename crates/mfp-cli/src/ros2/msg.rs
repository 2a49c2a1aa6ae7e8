//! Typed ROS 2 messages, field for field in declaration order (CDR has no field names: the
//! order and the types are the layout). Exactly the Autoware perception messages replay reads
//! and writes, and the `std_msgs` / `geometry_msgs` / `builtin_interfaces` /
//! `unique_identifier_msgs` types they nest. `schema.rs` holds the same layouts as `.msg` text.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// `builtin_interfaces/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `unique_identifier_msgs/UUID`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Uuid {
    pub uuid: [u8; 16],
}

/// `geometry_msgs/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Point32`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point32 {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

/// `geometry_msgs/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity, as the `.msg` defaults (`w 1`).
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl Quaternion {
    /// A rotation by `yaw` about +z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The heading of the rotated +x axis in the x-y plane (ZYX yaw); `None` for a quaternion
    /// that is zero or not finite.
    pub fn yaw(&self) -> Option<f64> {
        let Quaternion { x, y, z, w } = *self;
        let n2 = x * x + y * y + z * z + w * w;
        if !(n2.is_finite() && n2 > 1e-12) {
            return None;
        }
        // Unnormalised form: both arguments scale with |q|², the angle does not.
        let yaw = (2.0 * (w * z + x * y)).atan2(n2 - 2.0 * (y * y + z * z));
        yaw.is_finite().then_some(yaw)
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// The 6×6 row-major covariance of the `*WithCovariance` messages (`float64[36]`, a fixed array:
/// no length prefix). serde's own arrays stop at 32 elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cov36(pub [f64; 36]);

impl Default for Cov36 {
    fn default() -> Self {
        Cov36([0.0; 36])
    }
}

impl Serialize for Cov36 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Cov36 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Cov36;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Cov36, A::Error> {
                let mut out = [0.0; 36];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Cov36(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Cov36,
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Cov36,
}

/// `geometry_msgs/Accel`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Accel {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/AccelWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AccelWithCovariance {
    pub accel: Accel,
    pub covariance: Cov36,
}

/// `geometry_msgs/Polygon`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    pub points: Vec<Point32>,
}

/// `autoware_perception_msgs/ObjectClassification` (`label`: the constants below).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectClassification {
    pub label: u8,
    pub probability: f32,
}

/// `ObjectClassification` label constants.
pub mod label {
    pub const UNKNOWN: u8 = 0;
    pub const CAR: u8 = 1;
    pub const TRUCK: u8 = 2;
    pub const BUS: u8 = 3;
    pub const TRAILER: u8 = 4;
    pub const MOTORCYCLE: u8 = 5;
    pub const BICYCLE: u8 = 6;
    pub const PEDESTRIAN: u8 = 7;
}

/// `autoware_perception_msgs/Shape` (`shape_type` is the `.msg`'s `type`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    #[serde(rename = "type")]
    pub shape_type: u8,
    pub footprint: Polygon,
    pub dimensions: Vector3,
}

/// `TrackedObjectKinematics.orientation_availability` when the full orientation is known.
pub const ORIENTATION_AVAILABLE: u8 = 2;
/// `TrackedObjectKinematics.orientation_availability` when it is not.
pub const ORIENTATION_UNAVAILABLE: u8 = 0;

/// `autoware_perception_msgs/TrackedObjectKinematics`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackedObjectKinematics {
    pub pose_with_covariance: PoseWithCovariance,
    pub twist_with_covariance: TwistWithCovariance,
    pub acceleration_with_covariance: AccelWithCovariance,
    pub orientation_availability: u8,
    pub is_stationary: bool,
}

/// `autoware_perception_msgs/TrackedObject`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackedObject {
    pub object_id: Uuid,
    pub existence_probability: f32,
    pub classification: Vec<ObjectClassification>,
    pub kinematics: TrackedObjectKinematics,
    pub shape: Shape,
}

/// `autoware_perception_msgs/TrackedObjects`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackedObjects {
    pub header: Header,
    pub objects: Vec<TrackedObject>,
}

/// `autoware_perception_msgs/PredictedPath`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PredictedPath {
    pub path: Vec<Pose>,
    pub time_step: Duration,
    pub confidence: f32,
}

/// `autoware_perception_msgs/PredictedObjectKinematics`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PredictedObjectKinematics {
    pub initial_pose_with_covariance: PoseWithCovariance,
    pub initial_twist_with_covariance: TwistWithCovariance,
    pub initial_acceleration_with_covariance: AccelWithCovariance,
    pub predicted_paths: Vec<PredictedPath>,
}

/// `autoware_perception_msgs/PredictedObject`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PredictedObject {
    pub object_id: Uuid,
    pub existence_probability: f32,
    pub classification: Vec<ObjectClassification>,
    pub kinematics: PredictedObjectKinematics,
    pub shape: Shape,
}

/// `autoware_perception_msgs/PredictedObjects`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PredictedObjects {
    pub header: Header,
    pub objects: Vec<PredictedObject>,
}
