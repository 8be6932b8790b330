"""The prepared GPU benchmark runs as is on the CPU with its small budget (what CI runs), and reports its figures."""

import json
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_gpu_benchmark_runs_on_the_cpu_with_a_small_budget(tmp_path):
    out = tmp_path / "gpu.json"
    result = subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu.sh"), "--small", "--out", str(out)],
                            capture_output=True, text=True, timeout=1200, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(out.read_text())
    for agent in ("drqv2", "srl"):
        times = report["updates"][agent]
        assert times["eager_ms"] > 0 and times["compiled_ms"] > 0
        assert f"update {agent}" in result.stdout
    assert [run["num_envs"] for run in report["runs"]] == [1, 2]
    for run in report["runs"]:
        # Learning-phase rounds only (the seed phase excluded), with their time accounted for.
        assert run["frames"] > 0 and run["frames_per_hour"] > 0
        assert run["env_s"] + run["act_s"] + run["update_s"] <= run["seconds"] * 1.0001
        assert 0 < run["render_s"] <= run["env_s"]
