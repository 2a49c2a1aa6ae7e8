"""Write the CDR fixtures of crates/mfp-cli/tests/data/ros2 with rosbags' serializer (not
mfp's): one TrackedObjects and one PredictedObjects message whose every field holds its own
value, each in little- and big-endian CDR, plus the messages as JSON (field names as in the
.msg files) for the Rust test to compare field by field.

    python tests/ros2/make_cdr_fixtures.py   # needs `pip install rosbags numpy`
"""

import itertools
import json
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from autoware_msgs import PREDICTED, TRACKED, typestore  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/mfp-cli/tests/data/ros2"
T = typestore().types
store = typestore()
# Distinct values, exact in float32: 0.5, 1.0, 1.5, ...
counter = itertools.count(1)


def num():
    return next(counter) * 0.5


def vec3():
    return T["geometry_msgs/msg/Vector3"](x=num(), y=num(), z=num())


def cov():
    return np.array([num() for _ in range(36)], dtype=np.float64)


def pose():
    p = T["geometry_msgs/msg/Point"](x=num(), y=num(), z=num())
    q = T["geometry_msgs/msg/Quaternion"](x=num(), y=num(), z=num(), w=num())
    return T["geometry_msgs/msg/Pose"](position=p, orientation=q)


def pose_cov():
    return T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(), covariance=cov())


def twist_cov():
    tw = T["geometry_msgs/msg/Twist"](linear=vec3(), angular=vec3())
    return T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov())


def accel_cov():
    ac = T["geometry_msgs/msg/Accel"](linear=vec3(), angular=vec3())
    return T["geometry_msgs/msg/AccelWithCovariance"](accel=ac, covariance=cov())


def header(frame):
    stamp = T["builtin_interfaces/msg/Time"](sec=1_700_000_123, nanosec=456_789_000)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def uuid(seed):
    return T["unique_identifier_msgs/msg/UUID"](uuid=np.arange(seed, seed + 16, dtype=np.uint8))


def classes(labels):
    C = T["autoware_perception_msgs/msg/ObjectClassification"]
    return [C(label=lab, probability=num() / 1024) for lab in labels]


def shape(kind, points):
    P = T["geometry_msgs/msg/Point32"]
    poly = T["geometry_msgs/msg/Polygon"](points=[P(x=num(), y=num(), z=num()) for _ in range(points)])
    return T["autoware_perception_msgs/msg/Shape"](type=kind, footprint=poly, dimensions=vec3())


def tracked():
    O = T["autoware_perception_msgs/msg/TrackedObject"]
    K = T["autoware_perception_msgs/msg/TrackedObjectKinematics"]
    objs = []
    for i, (labels, avail, stationary, kind, points) in enumerate(
        [([1, 7], 2, False, 0, 0), ([6], 1, True, 2, 3), ([], 0, False, 1, 1)]
    ):
        kin = K(
            pose_with_covariance=pose_cov(),
            twist_with_covariance=twist_cov(),
            acceleration_with_covariance=accel_cov(),
            orientation_availability=avail,
            is_stationary=stationary,
        )
        objs.append(O(object_id=uuid(16 * i + 1), existence_probability=num() / 1024,
                      classification=classes(labels), kinematics=kin, shape=shape(kind, points)))
    return T[TRACKED](header=header("odd"), objects=objs)


def predicted():
    O = T["autoware_perception_msgs/msg/PredictedObject"]
    K = T["autoware_perception_msgs/msg/PredictedObjectKinematics"]
    PP = T["autoware_perception_msgs/msg/PredictedPath"]
    D = T["builtin_interfaces/msg/Duration"]
    objs = []
    for i, (paths, steps) in enumerate([(2, 3), (0, 0), (1, 1)]):
        pp = [PP(path=[pose() for _ in range(steps)], time_step=D(sec=i, nanosec=100_000_000 + j),
                 confidence=num() / 1024) for j in range(paths)]
        kin = K(initial_pose_with_covariance=pose_cov(), initial_twist_with_covariance=twist_cov(),
                initial_acceleration_with_covariance=accel_cov(), predicted_paths=pp)
        objs.append(O(object_id=uuid(100 + i), existence_probability=num() / 1024,
                      classification=classes([i, 5]), kinematics=kin, shape=shape(i, i)))
    return T[PREDICTED](header=header("base_link"), objects=objs)


def plain(v):
    """A rosbags message as JSON: dataclass fields by name, arrays as lists."""
    if isinstance(v, np.ndarray):
        return [plain(x) for x in v.tolist()]
    if isinstance(v, list):
        return [plain(x) for x in v]
    if hasattr(v, "__dataclass_fields__"):
        # Fields only: rosbags also lists the constants (upper case) and the type name.
        return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__ if k != "__msgtype__" and not k.isupper()}
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    return v


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for stem, name, msg in [("tracked_objects", TRACKED, tracked()), ("predicted_objects", PREDICTED, predicted())]:
        for tag, le in [("le", True), ("be", False)]:
            data = bytes(store.serialize_cdr(msg, name, little_endian=le))
            assert plain(store.deserialize_cdr(data, name)) == plain(msg)
            (OUT / f"{stem}.{tag}.cdr").write_bytes(data)
        (OUT / f"{stem}.json").write_text(json.dumps(plain(msg), indent=1) + "\n")
        print(f"{stem}: {len(data)} bytes")


if __name__ == "__main__":
    main()
