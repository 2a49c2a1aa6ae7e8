"""The Autoware perception message definitions (autoware_msgs, autoware_perception_msgs/msg/*.msg,
comments shortened) registered in a rosbags typestore: the third-party CDR implementation the
tests check mfp's against. ROS 2 Humble's store provides std_msgs, geometry_msgs,
builtin_interfaces and unique_identifier_msgs."""

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

MSGS = {
    "autoware_perception_msgs/msg/TrackedObjects": """
std_msgs/Header header
TrackedObject[] objects
""",
    "autoware_perception_msgs/msg/TrackedObject": """
unique_identifier_msgs/UUID object_id
float32 existence_probability
ObjectClassification[] classification
TrackedObjectKinematics kinematics
Shape shape
""",
    "autoware_perception_msgs/msg/ObjectClassification": """
uint8 UNKNOWN = 0
uint8 CAR = 1
uint8 TRUCK = 2
uint8 BUS = 3
uint8 TRAILER = 4
uint8 MOTORCYCLE = 5
uint8 BICYCLE = 6
uint8 PEDESTRIAN = 7
uint8 ANIMAL = 8
uint8 HAZARD = 9 # can cause danger to autonomous driving
uint8 OVER_DRIVABLE = 10
uint8 UNDER_DRIVABLE = 11

# Object classification label (use constants above)
uint8 label
# Classification probability. Range: 0.0 to 1.0
float32 probability
""",
    "autoware_perception_msgs/msg/TrackedObjectKinematics": """
# Only position is available, orientation is empty.
uint8 UNAVAILABLE=0
# The orientation is determined only up to a sign flip.
uint8 SIGN_UNKNOWN=1
# The full orientation is available.
uint8 AVAILABLE=2

geometry_msgs/PoseWithCovariance pose_with_covariance
geometry_msgs/TwistWithCovariance twist_with_covariance
geometry_msgs/AccelWithCovariance acceleration_with_covariance

uint8 orientation_availability
bool is_stationary
""",
    "autoware_perception_msgs/msg/Shape": """
# Shape type constants
uint8 BOUNDING_BOX=0  # Use dimensions (x=length, y=width, z=height)
uint8 CYLINDER=1      # Use dimensions (x=diameter, y=diameter, z=height)
uint8 POLYGON=2       # Use footprint as the base polygon with dimensions.z for height

uint8 type
# Footprint polygon (used when type=POLYGON)
geometry_msgs/Polygon footprint
# Dimensions [m] (x, y, z interpretation depends on type)
geometry_msgs/Vector3 dimensions
""",
    "autoware_perception_msgs/msg/PredictedObjects": """
std_msgs/Header header
PredictedObject[] objects
""",
    "autoware_perception_msgs/msg/PredictedObject": """
unique_identifier_msgs/UUID object_id
float32 existence_probability
ObjectClassification[] classification
PredictedObjectKinematics kinematics
Shape shape
""",
    "autoware_perception_msgs/msg/PredictedObjectKinematics": """
geometry_msgs/PoseWithCovariance initial_pose_with_covariance
geometry_msgs/TwistWithCovariance initial_twist_with_covariance
geometry_msgs/AccelWithCovariance initial_acceleration_with_covariance
PredictedPath[] predicted_paths
""",
    "autoware_perception_msgs/msg/PredictedPath": """
geometry_msgs/Pose[] path
builtin_interfaces/Duration time_step
# Range: 0.0 to 1.0
float32 confidence
""",
}

TRACKED = "autoware_perception_msgs/msg/TrackedObjects"
PREDICTED = "autoware_perception_msgs/msg/PredictedObjects"


def typestore():
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in MSGS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store
