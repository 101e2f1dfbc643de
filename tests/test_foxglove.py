"""Foxglove-native recordings of the test-bed: /tf and /scene decoded with the SDK's schemas.

The messages are read with mcap's reader and decoded by Google's protobuf runtime from the
``FileDescriptorSet`` that the Foxglove SDK ships for each well-known type, so neither the
writer nor the decoder is ours. The layout file is checked against the topics it names.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from etpc.cli import main

pytest.importorskip("mujoco")
protobuf = pytest.importorskip("google.protobuf")
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _sdk_class(name):
    """The SDK's schema of ``foxglove.<name>`` and a protobuf class built from it."""
    import foxglove.messages as fm
    schema = getattr(fm, name).get_schema()
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return schema, message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("fox") / "r.mcap"
    # a set-point step early on, so that roll and set-point both move in 1.5 s
    assert main(["testbed", "experiment1", "--set", "controller.kind=proposed", "--set",
                 "run.duration=1.5", "--set", "reference.kind=steps", "--set",
                 "reference.steps=[[0, 0], [0.2, 5]]", "--mcap", str(path), "--out",
                 str(path.parent / "o")]) == 0
    out = {}
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            out.setdefault(channel.topic, []).append((schema, channel, message))
    return out


@pytest.mark.parametrize("topic, name", [("/tf", "FrameTransforms"), ("/scene", "SceneUpdate")])
def test_well_known_messages_decode_with_the_sdk_schema(recording, topic, name):
    schema, cls = _sdk_class(name)
    assert recording[topic]
    for file_schema, channel, message in recording[topic]:
        assert channel.message_encoding == "protobuf"
        assert (file_schema.name, file_schema.encoding, file_schema.data) == \
            (schema.name, schema.encoding, schema.data)
        msg = cls.FromString(message.data)
        assert msg.SerializeToString() == message.data   # nothing outside the schema


def test_tf_places_the_chain_from_the_joint_angles(recording):
    _, cls = _sdk_class("FrameTransforms")
    joints = {m.log_time: json.loads(m.data)["positions"] for _, _, m in
              recording["/testbed/joints"]}
    ref = {m.log_time: json.loads(m.data)["r"][0] for _, _, m in recording["/reference"]}
    assert len(recording["/tf"]) == len(joints)
    moved = 0
    for _, _, m in recording["/tf"]:
        tfs = {t.child_frame_id: t for t in cls.FromString(m.data).transforms}
        assert {c: t.parent_frame_id for c, t in tfs.items()} == {
            "yaw": "base", "pitch": "yaw", "roll": "pitch", "setpoint": "pitch"}
        stamp = tfs["roll"].timestamp
        assert stamp.seconds * 10**9 + stamp.nanos == m.log_time
        assert tfs["yaw"].translation.z == pytest.approx(0.4)     # the pivot, above the base
        yaw, pitch, roll = joints[m.log_time]
        # hinge axes of models/hover3dof.xml: yaw +z, pitch -y, roll -x
        for child, axis, angle in (("yaw", (0, 0, 1), yaw), ("pitch", (0, -1, 0), pitch),
                                   ("roll", (-1, 0, 0), roll),
                                   ("setpoint", (-1, 0, 0), ref[m.log_time])):
            q = tfs[child].rotation
            s = math.sin(angle / 2)
            assert (q.x, q.y, q.z, q.w) == pytest.approx(
                (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2)), abs=1e-12)
        moved += abs(roll) > 1e-3
    assert moved > 10                                   # the frame really rolled


def test_scene_has_the_hover_in_its_colours(recording):
    _, cls = _sdk_class("SceneUpdate")
    (_, _, m), = recording["/scene"]
    assert m.log_time == 0
    ents = {e.frame_id: e for e in cls.FromString(m.data).entities}
    assert set(ents) == {"base", "yaw", "roll", "setpoint"}
    roll = ents["roll"]
    assert roll.frame_locked
    geoms = {kv.key: kv.value for kv in roll.metadata}["geoms"].split()
    assert sum(g.startswith("prop_") for g in geoms) == 4
    assert sum(g.startswith("shield_") for g in geoms) == 4
    props = [c for c in roll.cylinders if c.size.x == pytest.approx(0.2)]   # 8 in propellers
    assert len(props) == 4 and all(c.size.z < 0.01 for c in props)
    shields = list(roll.triangles)                                           # ring meshes
    assert len(shields) == 4 and all(len(t.points) % 3 == 0 and len(t.points) > 100
                                     for t in shields)
    for t in shields:                      # a ring around its propeller: radius 0.11-0.12 m
        q = t.pose.orientation             # MuJoCo turns a mesh to its principal axes
        radii = [math.hypot(*_rotate((q.x, q.y, q.z, q.w), (p.x, p.y, p.z))[:2])
                 for p in t.points]
        assert 0.11 < min(radii) and max(radii) < 0.12
        assert t.color.b > t.color.r                                         # blue
    front = [c for c in roll.cylinders if c.pose.position.x > 0.19 and c.size.x < 0.05]
    assert front and front[0].color.r > 0.7 and front[0].color.g < 0.3      # red front motor
    ghost = [*ents["setpoint"].cubes, *ents["setpoint"].cylinders]
    assert ghost and all(0 < p.color.a < 0.5 for p in ghost)                 # translucent


def _rotate(q, v):
    """v turned by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return r @ np.asarray(v)


def test_layout_names_recorded_topics(recording):
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    kinds = {pid.split("!")[0] for pid in panels}
    assert {"3D", "Plot", "StateTransitions"} <= kinds
    paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
    for value in paths:
        assert value.split(".")[0] in recording, value
    assert any("/plant/output.y_s" in p for p in paths)
    assert any("/reference.r" in p for p in paths)
    three_d = next(cfg for pid, cfg in panels.items() if pid.startswith("3D"))
    assert three_d["followTf"] == "base"

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(
            node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(panels)
