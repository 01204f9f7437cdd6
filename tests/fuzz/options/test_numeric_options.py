"""Every part's numeric options are refused alike when they are not a finite real number in range:
a bool (``--sim-option max_speed_mps=true``), a string, NaN, infinity, an int beyond a float, a
negative; the message names the option. Switches are true or false; OMPL refuses shared options
it cannot use and says what stopped its solve.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from vegplan._checks import check_numbers
from vegplan.mission.follow import PurePursuit
from vegplan.learners import ExploreLearner
from vegplan.mission.loop import MissionConfig
from vegplan.mission.proprioception import SlowdownMeter
from vegplan.sim.kinematic import KinematicSimulator


BAD = [True, "fast", None, math.nan, math.inf, -math.inf, 10**400, -1.0, [1.0]]


@pytest.mark.parametrize("value", BAD, ids=repr)
@pytest.mark.parametrize("make, option", [
    (KinematicSimulator, "max_speed_mps"), (KinematicSimulator, "odometry_noise_mps"),
    (SlowdownMeter, "window_s"), (SlowdownMeter, "settle_s"), (PurePursuit, "lookahead_m"),
    (ExploreLearner, "optimism"), (ExploreLearner, "prior_weight"), (ExploreLearner, "voi_optimism"),
    (lambda **k: MissionConfig("field", **k), "time_limit_s"),
])
def test_a_bad_number_is_refused_naming_the_option(make, option, value):
    with pytest.raises(ValueError, match=rf"{option} must be a finite number (>|>=) 0, got "):
        make(**{option: value})


def test_the_pybullet_simulator_checks_its_options_the_same_way():
    bullet = pytest.importorskip("vegplan.sim.bullet")
    for option in ("physics_hz", "solid_inset_m", "drag_servo_s"):
        with pytest.raises(ValueError, match=rf"{option} must be a finite number"):
            bullet.BulletSimulator(**{option: True})


def test_good_numbers_pass_and_the_limits_hold():
    check_numbers([("a", 0), ("b", 0.0), ("c", np.float32(2.5)), ("d", np.int64(3))])
    check_numbers([("a", 1e-300)], strict=True)
    with pytest.raises(ValueError, match="a must be a finite number > 0, got 0"):
        check_numbers([("a", 0)], strict=True)
    with pytest.raises(ValueError, match=r"mission x must be a finite number >= 2, got 1.5"):
        check_numbers([("x", 1.5)], lo=2.0, prefix="mission ")


def test_the_cli_names_a_bool_simulator_option_and_writes_nothing(tmp_path):
    r = subprocess.run([sys.executable, "-m", "vegplan", "run", "--sim", "kinematic", "--sim-option",
                        "max_speed_mps=true", "--no-plot"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert "max_speed_mps must be a finite number > 0, got True" in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option", ["bounds", "instance_bounds", "gate_prior", "reattribute"])
def test_the_learners_switches_are_true_or_false(option):
    with pytest.raises(ValueError, match=rf"{option} must be true or false, got 'yes'"):
        ExploreLearner(**{option: "yes"})
    ExploreLearner(**{option: False})


def test_ompl_says_what_stopped_it_and_refuses_unusable_shared_options():
    import numpy as np

    from vegplan import GridCostField, PlannerOptionError, make_planner

    f = GridCostField(np.zeros((10, 10)), 0.5)
    p = make_planner("ompl_rrtstar", iterations=200, seed=3, space="r2")
    try:
        r = p.plan(f, (0.5, 0.5), (4.5, 4.5))
    finally:
        p.close()
    assert r.extras["stopped_by"] == "iterations"
    for bad in ({"seed": -1}, {"seed": 2**64}, {"time_limit": 1e300}, {"simplify": "maybe"}):
        with pytest.raises(PlannerOptionError):
            make_planner("ompl_rrtstar", **bad)
    assert make_planner("ompl_rrtstar", simplify="no").simplify is False
