"""The robot model, the frame tree and the clock of a recording, read back with rosbags
(``AnyReader``, every message decoded with rosbags' own ROS 2 Humble type store): a URDF that
needs no file, ``/tf`` and ``/tf_static`` that form one tree agreeing with the URDF's joints, and a
``/clock`` that ``ros2 bag play`` replays for nodes running on ``use_sim_time``."""

import itertools
import math
import re
import xml.etree.ElementTree as ET
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from vegplan.bridges.record import CLOCK, husky_urdf, record_mission
from vegplan.mission import MissionConfig, iter_mission

HUMBLE = get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture(scope="module", params=["run.mcap", "run/"])
def bag(request, tmp_path_factory):
    """A recorded boxed_in mission: {topic: [(t_ns, decoded)]} and the mission report."""
    target = str(tmp_path_factory.mktemp("model") / request.param.rstrip("/")) + ("/" if request.param.endswith("/")
                                                                                   else "")
    for ev in record_mission(iter_mission(MissionConfig("boxed_in", simulator="kinematic", seed=1)), target):
        pass
    out = {}
    with AnyReader([Path(target)], default_typestore=HUMBLE) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, HUMBLE.deserialize_cdr(raw, conn.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
    return out, types, ev.report


def _urdf(topics):
    (_, msg), = topics["/robot_description"]
    return ET.fromstring(msg.data)


def _joints(urdf):
    """{(parent, child): (xyz, rpy)} of the URDF's joints."""
    out = {}
    for j in urdf.findall("joint"):  # top level (a transmission names joints too)
        o = j.find("origin")
        xyz = [float(v) for v in o.get("xyz", "0 0 0").split()] if o is not None else [0.0] * 3
        rpy = [float(v) for v in o.get("rpy", "0 0 0").split()] if o is not None else [0.0] * 3
        edge = (j.find("parent").get("link"), j.find("child").get("link"))
        assert edge not in out
        out[edge] = (xyz, rpy)
    return out


def test_the_robot_model_names_no_file_at_all(bag):
    topics, _, _ = bag
    (_, msg), = topics["/robot_description"]
    assert "://" not in msg.data and "package:" not in msg.data and "file:" not in msg.data
    urdf = _urdf(topics)
    assert urdf.tag == "robot"
    for el in urdf.iter():
        assert el.tag not in ("mesh", "texture"), el.tag
        assert "filename" not in el.attrib
        assert all("://" not in v for v in el.attrib.values())
    # built of primitives: a box chassis and four cylinder wheels, each with a visual
    shapes = {link.get("name"): [g[0].tag for g in link.iter("geometry")] for link in urdf.iter("link")}
    assert shapes["base_link"] == ["box", "box"]  # visual and collision
    wheels = [n for n in shapes if n.endswith("_wheel_link")]
    assert len(wheels) == 4 and all(shapes[w] == ["cylinder", "cylinder"] for w in wheels)
    # every material referred to is defined, with its colour (no texture file)
    defined = {m.get("name") for m in urdf.findall("material") if m.find("color") is not None}
    used = {m.get("name") for link in urdf.iter("link") for m in link.iter("material")}
    assert used and used <= defined


def test_the_urdf_is_a_tree_rooted_where_tf_static_hangs_it(bag):
    topics, _, _ = bag
    urdf = _urdf(topics)
    links = {link.get("name") for link in urdf.iter("link")}
    joints = _joints(urdf)
    children = [c for _, c in joints]
    assert len(children) == len(set(children))  # one parent per link
    assert {p for p, _ in joints} | set(children) <= links
    roots = links - set(children)
    assert roots == {"base_link"}
    for link in links:  # every link reaches the root (no cycle, nothing detached)
        parent_of = {c: p for p, c in joints}
        seen = set()
        while link in parent_of:
            assert link not in seen
            seen.add(link)
            link = parent_of[link]
        assert link == "base_link"
    static = [f for _, m in topics["/tf_static"] for f in m.transforms]
    static_children = {f.child_frame_id for f in static}
    assert {f.header.frame_id for f in static} - static_children == roots
    # the frame the dynamic /tf moves is that root
    assert {f.child_frame_id for _, m in topics["/tf"] for f in m.transforms} == {"odom", "base_link"}


def test_tf_and_tf_static_form_one_tree_that_agrees_with_the_urdf(bag):
    topics, _, _ = bag
    static = [f for _, m in topics["/tf_static"] for f in m.transforms]
    dynamic = {(f.header.frame_id, f.child_frame_id) for _, m in topics["/tf"] for f in m.transforms}
    edges = {(f.header.frame_id, f.child_frame_id) for f in static} | dynamic
    parent = {}
    for p, c in edges:
        assert parent.setdefault(c, p) == p, f"{c} has two parents: {parent[c]} and {p}"
    frames = set(parent) | set(parent.values())
    assert frames - set(parent) == {"map"}  # one root
    for f in frames:
        seen = set()
        while f in parent:
            assert f not in seen, f"a cycle through {f}"
            seen.add(f)
            f = parent[f]
    # every static transform is a URDF joint, parent -> child as the joint says, at its origin
    joints = _joints(_urdf(topics))
    assert {(f.header.frame_id, f.child_frame_id) for f in static} == set(joints)
    assert len(static) == len(joints)
    for f in static:
        xyz, rpy = joints[(f.header.frame_id, f.child_frame_id)]
        tr, q = f.transform.translation, f.transform.rotation
        np.testing.assert_allclose([tr.x, tr.y, tr.z], xyz, atol=1e-12)
        want = Rotation.from_euler("xyz", rpy).as_quat()  # URDF rpy: fixed axes x, y, z
        got = np.array([q.x, q.y, q.z, q.w])
        assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-9
    # base_footprint is on the ground: the pose's height at the chassis minus the joint's drop
    (_, first), = topics["/tf"][:1]
    base_z = {f.child_frame_id: f.transform.translation.z for f in first.transforms}["base_link"]
    assert math.isclose(base_z + joints[("base_link", "base_footprint")][0][2], 0.0, abs_tol=1e-12)


@pytest.mark.skipif(find_spec("pybullet_data") is None, reason="pybullet_data is not installed")
def test_the_primitives_are_the_simulated_huskys_collision_shapes():
    import pybullet_data

    text = (Path(pybullet_data.getDataPath()) / "husky" / "husky.urdf").read_text()
    sim = ET.fromstring(re.sub(r"\$\(optenv\s+\S+\s+([^)]*)\)", r"\1", text))  # xacro leftovers: defaults
    ours = ET.fromstring(husky_urdf()[0])

    def collision(root, link):
        (c,) = [lk.find("collision") for lk in root.iter("link") if lk.get("name") == link]
        g = c.find("geometry")[0]
        return g.tag, dict(g.attrib), c.find("origin").attrib

    for link in ("base_link", "front_left_wheel_link", "front_right_wheel_link", "rear_left_wheel_link",
                 "rear_right_wheel_link"):
        (tag, attrs, origin), (s_tag, s_attrs, s_origin) = collision(ours, link), collision(sim, link)
        assert tag == s_tag
        for k, v in s_attrs.items():
            np.testing.assert_allclose([float(x) for x in attrs[k].split()], [float(x) for x in v.split()])
        for k in ("xyz", "rpy"):
            np.testing.assert_allclose([float(x) for x in origin[k].split()], [float(x) for x in s_origin[k].split()])
    sim_joints, our_joints = _joints(sim), _joints(ours)
    for edge, (xyz, _) in our_joints.items():
        if edge == ("base_link", "base_footprint"):  # the pybullet file hangs it the other way
            np.testing.assert_allclose(xyz, -np.array(sim_joints[("base_footprint", "base_link")][0]))
        elif edge in sim_joints:
            np.testing.assert_allclose(xyz, sim_joints[edge][0])
    assert {c for _, c in our_joints} >= {c for _, c in sim_joints if "wheel" in c}


def test_the_clock_decodes_and_covers_the_recording(bag):
    topics, types, report = bag
    assert CLOCK == ("/clock", "rosgraph_msgs/msg/Clock") and types["/clock"] == CLOCK[1]
    clock = topics["/clock"]
    stamps = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in clock]
    assert stamps == [t for t, _ in clock]  # each at its own time
    assert stamps[0] == 0 and all(b > a for a, b in itertools.pairwise(stamps))
    assert set(stamps) >= {t for t, _ in topics["/tf"]}  # every control step
    assert stamps[-1] == max(t for msgs in topics.values() for t, _ in msgs)  # nothing after the last tick
    assert stamps[-1] == round(report.trajectory[-1, 0] * 1e9)
