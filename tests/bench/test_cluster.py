"""Scale out: the same sweep on local worker processes and on a Dask LocalCluster (2 workers)
gives the same records."""

import json

import pytest

from bench_helpers import run_cmd
from vegplan.bench import ResultStore
from vegplan.bench.cli import main

distributed = pytest.importorskip("distributed")

SWEEP = ["boxed_in", "field", "--planners", "astar,rrt=ompl_rrtstar", "-o", "rrt.iterations=300", "--seeds", "2",
         "-q", "--no-plot"]


def _outcomes(folder):
    with ResultStore(folder) as st:
        return {r.key: (r.status, r.cost, r.expansions, r.length_m) for r in st.records()}


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as c:
        yield c


def test_a_local_cluster_runs_the_sweep_as_local_processes_do(tmp_path, cluster, capsys):
    assert main(["bench", *SWEEP, "--out", str(tmp_path / "dask"), "--cluster", cluster.scheduler_address,
                 "--json"]) == 0
    info = json.loads(capsys.readouterr().out)["sweep"]
    assert info["executor"].startswith("dask tcp://") and info["executed"] == 8 and info["failed"] == 0
    local = run_cmd("bench", *SWEEP, "--out", str(tmp_path / "local"), "--jobs", "2")
    assert local.returncode == 0, local.stderr
    a, b = _outcomes(tmp_path / "dask"), _outcomes(tmp_path / "local")
    assert a == b  # seeded RRT* with iterations and the grid planners are deterministic
    assert {k.label for k in a} == {"astar", "rrt"} and all(v[0] == "ok" for v in a.values())
    # the cluster's workers ran the runs (their forked children report their own pids)
    with ResultStore(tmp_path / "dask") as st:
        assert len({r.pid for r in st.records()}) == 8


def test_an_unreachable_scheduler_is_a_user_error(tmp_path):
    out = run_cmd("bench", "boxed_in", "--out", str(tmp_path / "x"), "--cluster", "tcp://127.0.0.1:9",
                  "--cluster-timeout", "2")
    assert out.returncode == 2 and "cannot reach the scheduler" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_the_bench_package_imports_dask_only_to_connect_to_a_cluster():
    """Only vegplan.bench.executors imports distributed, inside connect_cluster (the --cluster
    branch); the command line never does; importing the package loads no Dask."""
    import ast
    import re
    import subprocess
    import sys
    from pathlib import Path

    import vegplan.bench
    import vegplan.cli

    pattern = re.compile(r"^\s*(import|from)\s+(dask|distributed)\b", re.M)
    folder = Path(vegplan.bench.__file__).parent
    files = list(folder.glob("*.py")) + list(Path(vegplan.cli.__file__).parent.glob("*.py"))
    offenders = [p.name for p in files if p.name != "executors.py" and pattern.search(p.read_text())]
    assert not offenders
    source = (folder / "executors.py").read_text()
    assert [m.group(0).strip() for m in pattern.finditer(source)] == ["from distributed"]
    inside = [f.name for f in ast.walk(ast.parse(source)) if isinstance(f, ast.FunctionDef)
              and any(isinstance(n, ast.ImportFrom) and n.module == "distributed" for n in ast.walk(f))]
    assert inside == ["connect_cluster"]
    code = "import sys, vegplan.bench, vegplan.cli; print(sorted(m for m in ('dask', 'distributed') if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "[]"
