"""mfp-cli's ROS 2 path checked by third-party ROS 2 implementations (no ROS installation):
bags written by rosbags' rosbag2 writer and by mcap-ros2-support's writer replay end to end,
and the `/mfp/predicted_objects` output is read back by both packages' CDR decoders.

Skips with the reason when a package, the mfp-cli binary (target/debug/mfp-cli or $MFP_CLI) or
the default model is missing.
"""

import json
import math
import os
import pathlib
import subprocess
import sys

import pytest

rosbags = pytest.importorskip("rosbags", reason="rosbags is not installed (pip install rosbags)")
mcap_ros2 = pytest.importorskip(
    "mcap_ros2.reader", reason="mcap-ros2-support is not installed (pip install mcap-ros2-support)"
)
import numpy as np  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from mcap_ros2.reader import read_ros2_messages  # noqa: E402
from mcap_ros2.writer import Writer as McapRos2Writer  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from autoware_msgs import PREDICTED, TRACKED, typestore  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
CLI = pathlib.Path(os.environ.get("MFP_CLI", REPO / "target/debug/mfp-cli"))
MODEL = REPO / "weights/default.safetensors"
TOPIC = "/perception/object_recognition/tracking/objects"
T0 = 1_700_000_000  # seconds
# (uuid seed, label, speed m/s, y, heading): CAR, TRUCK, PEDESTRIAN, BICYCLE.
AGENTS = [(1, 1, 12.0, 0.0), (2, 2, 9.0, 3.7), (3, 7, 1.3, 8.0), (4, 6, 4.5, -4.0)]
WANT_TYPE = {1: "vehicle", 2: "vehicle", 7: "pedestrian", 6: "cyclist"}


@pytest.fixture(scope="module")
def cli():
    if not CLI.is_file():
        pytest.skip(f"{CLI} is not built (cargo build -p mfp-cli)")
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} is missing")
    return CLI


@pytest.fixture(scope="module")
def store():
    return typestore()


def uuid_bytes(seed):
    return np.array([(seed * 17 + i) % 256 for i in range(16)], dtype=np.uint8)


def uuid_hex(seed):
    return bytes(uuid_bytes(seed)).hex()


def tracked_objects(store, k, stamp):
    """Frame k (10 Hz) of AGENTS driving along x; header stamp `stamp` (sec, nanosec)."""
    Ty = store.types
    objs = []
    for seed, label, speed, y in AGENTS:
        x = speed * 0.1 * k
        pose = Ty["geometry_msgs/msg/Pose"](
            position=Ty["geometry_msgs/msg/Point"](x=x, y=y, z=0.5),
            orientation=Ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        cov = np.zeros(36)
        cov[0] = cov[7] = 0.04 * seed
        v3 = lambda a=0.0: Ty["geometry_msgs/msg/Vector3"](x=a, y=0.0, z=0.0)  # noqa: E731
        kin = Ty["autoware_perception_msgs/msg/TrackedObjectKinematics"](
            pose_with_covariance=Ty["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
            twist_with_covariance=Ty["geometry_msgs/msg/TwistWithCovariance"](
                twist=Ty["geometry_msgs/msg/Twist"](linear=v3(speed), angular=v3()), covariance=np.zeros(36)
            ),
            acceleration_with_covariance=Ty["geometry_msgs/msg/AccelWithCovariance"](
                accel=Ty["geometry_msgs/msg/Accel"](linear=v3(), angular=v3()), covariance=np.zeros(36)
            ),
            orientation_availability=2,
            is_stationary=False,
        )
        C = Ty["autoware_perception_msgs/msg/ObjectClassification"]
        # The label of the agent most probable, UNKNOWN second.
        classes = [C(label=0, probability=0.25), C(label=label, probability=0.75)]
        shape = Ty["autoware_perception_msgs/msg/Shape"](
            type=0,
            footprint=Ty["geometry_msgs/msg/Polygon"](points=[]),
            dimensions=v3(1.0 + seed),
        )
        objs.append(
            Ty["autoware_perception_msgs/msg/TrackedObject"](
                object_id=Ty["unique_identifier_msgs/msg/UUID"](uuid=uuid_bytes(seed)),
                existence_probability=0.875,
                classification=classes,
                kinematics=kin,
                shape=shape,
            )
        )
    header = Ty["std_msgs/msg/Header"](
        stamp=Ty["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1]), frame_id="map"
    )
    return Ty[TRACKED](header=header, objects=objs)


def replay(cli, bag, out):
    metrics = out.with_suffix(".metrics.json")
    r = subprocess.run(
        [str(cli), "replay", str(bag), "--model", str(MODEL), "--out", str(out), "--metrics-json", str(metrics)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "ROS 2 input" in r.stdout, r.stdout
    return json.loads(metrics.read_text())


def check_predicted_objects(store, out, summary, n_agents):
    """Our output, read by mcap-ros2-support and by rosbags, against our JSON companion."""
    preds = {}

    with open(out, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["/mfp/predictions"]):
            preds[message.log_time] = json.loads(message.data)
    dt, fut = summary["dt"], summary["fut_steps"]
    n_msgs = 0
    f = open(out, "rb")
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, _, raw, msg in reader.iter_decoded_messages(topics=["/mfp/predicted_objects"]):
        n_msgs += 1
        assert schema.name == PREDICTED and schema.encoding == "ros2msg"
        # A second, independent decoder of the same bytes.
        other = store.deserialize_cdr(raw.data, PREDICTED)
        assert len(other.objects) == len(msg.objects)
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert stamp == raw.log_time
        assert msg.header.frame_id == "map"
        tick = {a["id"]: a for a in preds[raw.log_time]["agents"]}
        assert len(msg.objects) == len(tick) and 0 < len(msg.objects) <= n_agents
        for o, o2 in zip(msg.objects, other.objects):
            hexid = bytes(o.object_id.uuid).hex()
            assert hexid == bytes(o2.object_id.uuid).hex()
            seed = next(s for s, *_ in AGENTS if uuid_hex(s) == hexid)
            label = next(lab for s, lab, *_ in AGENTS if s == seed)
            a = tick[hexid]
            assert a["type"] == WANT_TYPE[label]
            assert [(c.label, c.probability) for c in o.classification] == [(0, 0.25), (label, 0.75)]
            assert o.existence_probability == 0.875
            assert o.shape.dimensions.x == 1.0 + seed and o2.shape.dimensions.x == 1.0 + seed
            k = o.kinematics
            init = k.initial_pose_with_covariance
            assert math.isclose(init.pose.position.x, a["history"][-1][0], abs_tol=1e-5)
            assert math.isclose(init.pose.position.y, a["history"][-1][1], abs_tol=1e-5)
            assert init.pose.position.z == 0.5
            assert init.covariance[0] == pytest.approx(0.04 * seed)
            assert k.initial_twist_with_covariance.twist.linear.x == pytest.approx(
                next(sp for s, _, sp, _ in AGENTS if s == seed)
            )
            conf = [p.confidence for p in k.predicted_paths]
            assert len(conf) == len(a["mode_probs"])
            assert sum(conf) == pytest.approx(1.0, abs=1e-5)
            assert conf == pytest.approx(a["mode_probs"], abs=1e-6)
            assert [p.confidence for p in o2.kinematics.predicted_paths] == conf
            for p, mode in zip(k.predicted_paths, a["modes"]):
                assert p.time_step.sec + p.time_step.nanosec * 1e-9 == pytest.approx(dt)
                assert len(p.path) == fut + 1
                assert (p.path[0].position.x, p.path[0].position.y) == (init.pose.position.x, init.pose.position.y)
                for t, pose in enumerate(p.path[1:]):
                    assert pose.position.x == pytest.approx(mode["mean"][t][0], abs=1e-5)
                    assert pose.position.y == pytest.approx(mode["mean"][t][1], abs=1e-5)
                    prev = p.path[t].position
                    dx, dy = pose.position.x - prev.x, pose.position.y - prev.y
                    if math.hypot(dx, dy) > 1e-3:
                        q = pose.orientation
                        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2))
                        d = (yaw - math.atan2(dy, dx) + math.pi) % (2 * math.pi) - math.pi
                        assert abs(d) < 1e-6
    f.close()
    assert n_msgs == summary["predicted_ticks"] > 0
    assert summary["ros2"]["output"]["messages"] == n_msgs


def test_rosbags_bag_replays_end_to_end(cli, store, tmp_path):
    bag = tmp_path / "bag"
    frames = 100
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(TOPIC, TRACKED, typestore=store)
        for k in range(frames):
            stamp_ns = T0 * 1_000_000_000 + k * 100_000_000
            msg = tracked_objects(store, k, (stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000))
            # Half the messages big-endian; logged 30 ms after their stamp.
            data = store.serialize_cdr(msg, TRACKED, little_endian=k % 2 == 0)
            w.write(conn, stamp_ns + 30_000_000, data)
    mcaps = list(bag.glob("*.mcap"))
    assert len(mcaps) == 1
    out = tmp_path / "out.mcap"
    summary = replay(cli, mcaps[0], out)
    ch = summary["ros2"]["recognised_channels"][TOPIC]
    assert ch["schema"] == TRACKED and ch["messages"] == frames and ch["undecodable"] == 0
    assert summary["agents"] == len(AGENTS)
    assert summary["agents_predicted"] == len(AGENTS)
    assert summary["skipped"] == {}
    check_predicted_objects(store, out, summary, len(AGENTS))


def test_mcap_ros2_writer_predicted_objects_replay(cli, store, tmp_path):
    """PredictedObjects as input, written by mcap-ros2-support's own CDR encoder from a
    message definition rosbags generates; stamps zero, so log times are used."""
    text, _ = store.generate_msgdef(PREDICTED, ros_version=2)
    path = tmp_path / "predicted_in.mcap"
    with open(path, "wb") as f:
        w = McapRos2Writer(f)
        schema = w.register_msgdef(PREDICTED, text)
        for k in range(100):
            tr = tracked_objects(store, k, (0, 0))
            objs = []
            for o in tr.objects:
                kin = o.kinematics
                objs.append(
                    {
                        "object_id": {"uuid": list(bytes(o.object_id.uuid))},
                        "existence_probability": o.existence_probability,
                        "classification": [{"label": c.label, "probability": c.probability} for c in o.classification],
                        "kinematics": {
                            "initial_pose_with_covariance": {
                                "pose": {
                                    "position": {"x": kin.pose_with_covariance.pose.position.x,
                                                 "y": kin.pose_with_covariance.pose.position.y, "z": 0.5},
                                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                                },
                                "covariance": list(kin.pose_with_covariance.covariance),
                            },
                            # The rest of the kinematics left out: the writer's defaults.
                            "initial_twist_with_covariance": {
                                "twist": {"linear": {"x": kin.twist_with_covariance.twist.linear.x}}
                            },
                            "predicted_paths": [],
                        },
                        "shape": {"type": 0, "footprint": {"points": []},
                                  "dimensions": {"x": o.shape.dimensions.x, "y": 0.0, "z": 0.0}},
                    }
                )
            w.write_message(
                "/perception/object_recognition/objects",
                schema,
                {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "map"}, "objects": objs},
                log_time=T0 * 1_000_000_000 + k * 100_000_000,
                publish_time=T0 * 1_000_000_000 + k * 100_000_000,
            )
        w.finish()
    out = tmp_path / "out.mcap"
    summary = replay(cli, path, out)
    ch = summary["ros2"]["recognised_channels"]["/perception/object_recognition/objects"]
    assert ch["schema"] == PREDICTED and ch["messages"] == 100 and ch["undecodable"] == 0
    assert summary["agents"] == len(AGENTS)
    check_predicted_objects(store, out, summary, len(AGENTS))


def test_converted_sample_reads_with_third_party_decoders(store):
    """`convert --to ros2` output (our encoder) decodes field by field with both packages."""
    sample = REPO / "samples/highway_sample.mcap"
    ours = REPO / "samples/highway_sample_ros2.mcap"
    with open(sample, "rb") as f:
        want = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/agents"])]
    with open(ours, "rb") as f:
        raws = [m.data for _, _, m in make_reader(f).iter_messages(topics=["/agents"])]
    got = list(read_ros2_messages(str(ours), topics=["/agents"]))
    assert len(got) == len(want) == len(raws) > 0
    for m, raw, w in zip(got, raws, want):
        assert m.schema.name == TRACKED
        again = store.deserialize_cdr(raw, TRACKED)
        assert len(m.ros_msg.objects) == len(w["agents"]) == len(again.objects)
        for o, o2, a in zip(m.ros_msg.objects, again.objects, w["agents"]):
            p = o.kinematics.pose_with_covariance.pose.position
            assert (p.x, p.y) == (a["x"], a["y"])
            p2 = o2.kinematics.pose_with_covariance.pose.position
            assert (p2.x, p2.y) == (a["x"], a["y"])
            if a.get("heading") is not None:
                assert o.kinematics.orientation_availability == 2
                q = o.kinematics.pose_with_covariance.pose.orientation
                assert math.atan2(2 * q.w * q.z, 1 - 2 * q.z**2) == pytest.approx(a["heading"], abs=1e-12)
            if isinstance(a["id"], int):
                assert int.from_bytes(bytes(o.object_id.uuid)[8:], "big") == a["id"]
