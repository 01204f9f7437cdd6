"""A long mission's recording grows linearly with its measurements: ``/measured`` sends each
measured instance once, when it is measured (again), with unique (ns, id) in every array."""

import json

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from vegplan.bridges.record import record_mission
from vegplan.generate import generate_scenario
from vegplan.mission import Measured, MissionConfig, iter_mission


@pytest.fixture(scope="module")
def long_mission(tmp_path_factory):
    path = tmp_path_factory.mktemp("long") / "long.mcap"
    scenario = generate_scenario(0, size_m=(200.0, 30.0))  # 200 m of generated field
    events = list(record_mission(iter_mission(MissionConfig(scenario, simulator="kinematic", seed=0)), path))
    arrays, sizes, measurements = [], [], []
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=["/measured", "/measurements"],
                                                                         log_time_order=True):
            if channel.topic == "/measured":
                arrays.append((message.log_time, decoded.markers))
                sizes.append(len(message.data))
            else:
                measurements.append(json.loads(decoded.data))
    return events, arrays, sizes, measurements


def test_every_marker_array_holds_each_ns_and_id_once(long_mission):
    events, arrays, _, _ = long_mission
    measured = [e for e in events if isinstance(e, Measured)]
    assert len(measured) >= 15  # a long mission
    assert len(arrays) == len(measured)
    for (t_ns, markers), e in zip(arrays, measured):
        keys = [(m.ns, m.id) for m in markers]
        assert len(keys) == len(set(keys))
        # the instance just measured, and only it: its outline and its label
        assert sorted(keys) == [("measured", e.measurement.obstacle), ("measured_label", e.measurement.obstacle)]
        assert t_ns == round(e.t_s * 1e9) and all(m.action == 0 for m in markers)  # ADD: replaces that (ns, id)


def test_the_markers_grow_linearly_with_the_measurements(long_mission):
    _, arrays, sizes, measurements = long_mission
    n = len(measurements)
    total = sum(len(markers) for _, markers in arrays)
    assert total == 2 * n  # re-sending every marker at each measurement would be n * (n + 1)
    # no array grows with the mission: the later half is no larger than the earlier half
    # (bytes per array are those of one instance's triangles and label, whatever came before)
    half = n // 2
    assert max(sizes[half:]) <= 2 * max(sizes[:half])
    # a viewer replaying the recording ends with one marker pair per measured instance, showing
    # the instance's last measured slowdown
    shown = {}
    for _, markers in arrays:
        shown.update(((m.ns, m.id), m) for m in markers)
    last = {m["obstacle"]: m for m in measurements}
    assert {i for ns, i in shown if ns == "measured"} == set(last)
    for i, m in last.items():
        assert shown[("measured_label", i)].text == f"{m['type']} {m['measured_slowdown']:.2f}"
