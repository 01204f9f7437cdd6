"""Print a digest of a fixed set of deterministic missions, to compare two versions of vegplan.

Run it with each version's interpreter and compare the outputs; a refactoring that keeps the
missions "the same to the digit" prints the same JSON::

    old/.venv/bin/python scripts/mission_digest.py > old.json
    .venv/bin/python scripts/mission_digest.py > new.json
    cmp old.json new.json

Each mission's full report (``to_dict(trajectory=True)``) is kept, minus the wall-clock timings.
RRT* under a time limit is left out: it is not deterministic by design.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from vegplan.generate import generate_scenario
from vegplan.mission import MissionConfig, run_mission


def _without_timings(report: dict[str, Any]) -> dict[str, Any]:
    report = dict(report)
    report.pop("wall_s", None)
    planning = report.get("planning")
    if isinstance(planning, dict):
        report["planning"] = {k: v for k, v in planning.items()
                              if k not in ("times_s", "total_s", "replan_median_s", "replan_max_s")}
    return report


def cases() -> list[tuple[str, MissionConfig]]:
    out = [(f"field-{s}-{lr}", MissionConfig("field", simulator="kinematic", seed=s, learner=lr))
           for s in range(6) for lr in ("explore", "paper")]
    for g in (11, 42):
        sc = generate_scenario(g, size_m=(60.0, 40.0), priors="swapped")
        out += [(f"gen{g}-{pl}", MissionConfig(sc, simulator="kinematic", seed=g, planner=pl))
                for pl in ("dstar_lite", "astar")]
    out.append(("field-pybullet", MissionConfig("field", simulator="pybullet", seed=0)))
    return out


def main() -> None:
    digest = {name: _without_timings(run_mission(cfg).to_dict(trajectory=True)) for name, cfg in cases()}
    json.dump(digest, sys.stdout, sort_keys=True, default=str)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
