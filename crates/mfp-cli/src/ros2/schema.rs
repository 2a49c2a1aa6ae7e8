//! The `ros2msg` schema texts of the messages in `msg.rs`, concatenated with every dependency
//! the way rosbag2 stores them (the root definition, then per nested type a line of 80 `=`, a
//! `MSG: pkg/Type` line and its definition), and the check that an input's schema text
//! describes the layout this build decodes: CDR carries no field names, so a log recorded
//! against another version of a message would otherwise decode into nonsense.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::BTreeMap;

pub const TRACKED_OBJECTS: &str = "autoware_perception_msgs/msg/TrackedObjects";
pub const PREDICTED_OBJECTS: &str = "autoware_perception_msgs/msg/PredictedObjects";

/// Every definition, by `pkg/Type` (the `.msg` files' field lines; comments left out).
const DEFS: &[(&str, &str)] = &[
    (
        "autoware_perception_msgs/TrackedObjects",
        "std_msgs/Header header\nTrackedObject[] objects\n",
    ),
    (
        "autoware_perception_msgs/TrackedObject",
        "unique_identifier_msgs/UUID object_id\nfloat32 existence_probability\n\
         ObjectClassification[] classification\nTrackedObjectKinematics kinematics\nShape shape\n",
    ),
    (
        "autoware_perception_msgs/PredictedObjects",
        "std_msgs/Header header\nPredictedObject[] objects\n",
    ),
    (
        "autoware_perception_msgs/PredictedObject",
        "unique_identifier_msgs/UUID object_id\nfloat32 existence_probability\n\
         ObjectClassification[] classification\nPredictedObjectKinematics kinematics\nShape shape\n",
    ),
    (
        "autoware_perception_msgs/PredictedObjectKinematics",
        "geometry_msgs/PoseWithCovariance initial_pose_with_covariance\n\
         geometry_msgs/TwistWithCovariance initial_twist_with_covariance\n\
         geometry_msgs/AccelWithCovariance initial_acceleration_with_covariance\n\
         PredictedPath[] predicted_paths\n",
    ),
    (
        "autoware_perception_msgs/PredictedPath",
        "geometry_msgs/Pose[] path\nbuiltin_interfaces/Duration time_step\nfloat32 confidence\n",
    ),
    (
        "autoware_perception_msgs/ObjectClassification",
        "uint8 UNKNOWN = 0\nuint8 CAR = 1\nuint8 TRUCK = 2\nuint8 BUS = 3\nuint8 TRAILER = 4\n\
         uint8 MOTORCYCLE = 5\nuint8 BICYCLE = 6\nuint8 PEDESTRIAN = 7\nuint8 ANIMAL = 8\n\
         uint8 HAZARD = 9\nuint8 OVER_DRIVABLE = 10\nuint8 UNDER_DRIVABLE = 11\n\
         uint8 label\nfloat32 probability\n",
    ),
    (
        "autoware_perception_msgs/TrackedObjectKinematics",
        "uint8 UNAVAILABLE=0\nuint8 SIGN_UNKNOWN=1\nuint8 AVAILABLE=2\n\
         geometry_msgs/PoseWithCovariance pose_with_covariance\n\
         geometry_msgs/TwistWithCovariance twist_with_covariance\n\
         geometry_msgs/AccelWithCovariance acceleration_with_covariance\n\
         uint8 orientation_availability\nbool is_stationary\n",
    ),
    (
        "autoware_perception_msgs/Shape",
        "uint8 BOUNDING_BOX=0\nuint8 CYLINDER=1\nuint8 POLYGON=2\n\
         uint8 type\ngeometry_msgs/Polygon footprint\ngeometry_msgs/Vector3 dimensions\n",
    ),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
    ("unique_identifier_msgs/UUID", "uint8[16] uuid\n"),
    (
        "geometry_msgs/PoseWithCovariance",
        "Pose pose\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        "Twist twist\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/AccelWithCovariance",
        "Accel accel\nfloat64[36] covariance\n",
    ),
    ("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"),
    ("geometry_msgs/Twist", "Vector3 linear\nVector3 angular\n"),
    ("geometry_msgs/Accel", "Vector3 linear\nVector3 angular\n"),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    ("geometry_msgs/Polygon", "Point32[] points\n"),
    ("geometry_msgs/Point32", "float32 x\nfloat32 y\nfloat32 z\n"),
];

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// `pkg/msg/Type` or `pkg/Type` → `pkg/Type`.
pub fn short_name(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

fn definition(short: &str) -> Option<&'static str> {
    DEFS.iter().find(|(n, _)| *n == short).map(|(_, d)| *d)
}

/// One field: its type made comparable (qualified, sequence bounds dropped) and its name.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Field {
    ty: String,
    base: String,
    name: String,
}

/// The fields of one definition (constants and comments left out), types qualified with
/// `package` where relative.
fn fields(package: &str, text: &str) -> Vec<Field> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut tokens = line.split_whitespace();
        let (Some(ty), Some(rest)) = (tokens.next(), tokens.next()) else {
            continue;
        };
        // A constant: `TYPE NAME=VALUE` (the `=` may stand apart).
        if rest.contains('=') || tokens.next().is_some_and(|t| t.starts_with('=')) {
            continue;
        }
        let (base, array) = match ty.find('[') {
            Some(i) => (ty.get(..i).unwrap_or(ty), ty.get(i..).unwrap_or("")),
            None => (ty, ""),
        };
        // Bounded sequences and strings are laid out as unbounded ones.
        let array = if array.starts_with("[<=") {
            "[]"
        } else {
            array
        };
        let base = base.split("<=").next().unwrap_or(base);
        let base = if PRIMITIVES.contains(&base) {
            base.to_string()
        } else if base == "Header" {
            "std_msgs/Header".to_string()
        } else if base.contains('/') {
            short_name(base)
        } else {
            format!("{package}/{base}")
        };
        out.push(Field {
            ty: format!("{base}{array}"),
            base,
            name: rest.to_string(),
        });
    }
    out
}

fn package_of(short: &str) -> &str {
    short.split('/').next().unwrap_or("")
}

/// The nested types of `root`, depth first, each once.
fn dependencies(root: &str) -> Vec<&'static str> {
    fn walk(name: &str, out: &mut Vec<&'static str>) {
        let Some(text) = definition(name) else {
            return;
        };
        for f in fields(package_of(name), text) {
            if let Some((dep, _)) = DEFS.iter().find(|(n, _)| *n == f.base) {
                if !out.contains(dep) {
                    out.push(dep);
                    walk(dep, out);
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(&short_name(root), &mut out);
    out
}

/// The full `ros2msg` schema text of `name` (`pkg/msg/Type`), as rosbag2 writes it.
pub fn concatenated(name: &str) -> String {
    let mut text = definition(&short_name(name)).unwrap_or("").to_string();
    for dep in dependencies(name) {
        text.push_str(&"=".repeat(80));
        text.push_str("\nMSG: ");
        text.push_str(dep);
        text.push('\n');
        text.push_str(definition(dep).unwrap_or(""));
    }
    text
}

/// Definitions of a concatenated schema text by `pkg/Type`; the root is `root`'s.
fn sections(root: &str, text: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let (mut name, mut body) = (short_name(root), String::new());
    for line in text.lines() {
        let t = line.trim();
        if t.len() >= 3 && t.chars().all(|c| c == '=') {
            out.entry(std::mem::take(&mut name))
                .or_insert_with(|| std::mem::take(&mut body));
            body.clear();
            continue;
        }
        if let Some(n) = t.strip_prefix("MSG:") {
            name = short_name(n.trim());
            continue;
        }
        body.push_str(line);
        body.push('\n');
    }
    out.entry(name).or_insert(body);
    out
}

/// Why a schema text does not describe the layout decoded here.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum LayoutError {
    #[error("schema text has no fields for {0}")]
    Empty(String),
    #[error("{ty}: field {index} is `{theirs}` in the schema text, `{ours}` in the layout this build decodes")]
    Field {
        ty: String,
        index: usize,
        theirs: String,
        ours: String,
    },
}

/// Whether `text` (the schema record's data for `name`) describes the layout of `msg.rs`:
/// every definition it holds of a type known here has the same field types in the same
/// order (names, comments, constants and sequence bounds aside). Definitions it leaves out
/// are taken to be the standard ones.
pub fn check_layout(name: &str, text: &str) -> Result<(), LayoutError> {
    let root = short_name(name);
    let given = sections(&root, text);
    let root_fields = given
        .get(&root)
        .map(|t| fields(package_of(&root), t))
        .unwrap_or_default();
    if root_fields.is_empty() {
        return Err(LayoutError::Empty(root));
    }
    for (ty, body) in &given {
        let Some(ours) = definition(ty) else {
            continue;
        };
        let theirs = fields(package_of(ty), body);
        let ours = fields(package_of(ty), ours);
        let shown = |f: Option<&Field>| {
            f.map(|f| format!("{} {}", f.ty, f.name))
                .unwrap_or_else(|| "(none)".into())
        };
        for index in 0..theirs.len().max(ours.len()) {
            let (a, b) = (theirs.get(index), ours.get(index));
            if a.map(|f| &f.ty) != b.map(|f| &f.ty) {
                return Err(LayoutError::Field {
                    ty: ty.clone(),
                    index,
                    theirs: shown(a),
                    ours: shown(b),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concatenated_text_holds_every_dependency_once() {
        let text = concatenated(TRACKED_OBJECTS);
        assert!(text.starts_with("std_msgs/Header header\nTrackedObject[] objects\n"));
        for dep in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "autoware_perception_msgs/TrackedObject",
            "unique_identifier_msgs/UUID",
            "autoware_perception_msgs/ObjectClassification",
            "autoware_perception_msgs/TrackedObjectKinematics",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
            "geometry_msgs/AccelWithCovariance",
            "geometry_msgs/Accel",
            "autoware_perception_msgs/Shape",
            "geometry_msgs/Polygon",
            "geometry_msgs/Point32",
        ] {
            let line = format!("\n{}\nMSG: {dep}\n", "=".repeat(80));
            assert_eq!(text.matches(&line).count(), 1, "{dep}");
        }
        assert!(!text.contains("PredictedPath"));
        let text = concatenated(PREDICTED_OBJECTS);
        assert!(text.contains("MSG: autoware_perception_msgs/PredictedPath\n"));
        assert!(text.contains("MSG: builtin_interfaces/Duration\n"));
        assert_eq!(
            check_layout(TRACKED_OBJECTS, &concatenated(TRACKED_OBJECTS)),
            Ok(())
        );
        assert_eq!(
            check_layout(PREDICTED_OBJECTS, &concatenated(PREDICTED_OBJECTS)),
            Ok(())
        );
    }

    #[test]
    fn layouts_compare_types_not_spelling() {
        // Comments, qualified names, `/msg/` and bounded sequences do not change the layout.
        let text = "# tracked\nstd_msgs/msg/Header header # h\nautoware_perception_msgs/TrackedObject[<=100] objects\n\
                    ====\nMSG: autoware_perception_msgs/msg/PredictedPath\ngeometry_msgs/Pose[<=100] path\n\
                    builtin_interfaces/Duration time_step\nfloat32 confidence\n";
        assert_eq!(check_layout(TRACKED_OBJECTS, text), Ok(()));
        // An older TrackedObjectKinematics without `is_stationary`.
        let old = format!(
            "{}\nMSG: autoware_perception_msgs/TrackedObjectKinematics\n\
             geometry_msgs/PoseWithCovariance pose_with_covariance\n\
             geometry_msgs/TwistWithCovariance twist_with_covariance\n\
             geometry_msgs/AccelWithCovariance acceleration_with_covariance\nuint8 orientation_availability\n",
            "std_msgs/Header header\nTrackedObject[] objects\n".to_string() + &"=".repeat(80)
        );
        let e = check_layout(TRACKED_OBJECTS, &old).unwrap_err();
        assert_eq!(
            e.to_string(),
            "autoware_perception_msgs/TrackedObjectKinematics: field 4 is `(none)` in the schema text, \
             `bool is_stationary` in the layout this build decodes"
        );
        assert!(matches!(
            check_layout(TRACKED_OBJECTS, "# nothing\n"),
            Err(LayoutError::Empty(_))
        ));
        assert!(check_layout(TRACKED_OBJECTS, "int32 x\n").is_err());
    }
}
