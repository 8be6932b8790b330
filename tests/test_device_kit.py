"""The device kit and the one-call GPU benchmark, checked on this CPU: what the kit holds and weighs, that the
slim dm_control wheel (and the kit under Python 3.12 with the GPU image's numpy 2.5) renders walker_walk
pixel for pixel as the project's own install does, and that ``run.sh --cpu-dry`` walks every stage."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEVICE = ROOT / "benchmarks" / "device"
KIT_PACKAGES = {"mujoco", "dm_control", "pyopengl", "glfw", "dm_env", "dm_tree", "gymnasium",
                "farama_notifications", "hydra_core", "omegaconf", "antlr4_python3_runtime"}
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    kit_dir = tmp_path_factory.mktemp("kit") / "whl"
    result = subprocess.run(["bash", str(DEVICE / "kit.sh"), str(kit_dir)], capture_output=True, text=True,
                            timeout=900, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    return kit_dir, result.stdout


def gl_check(python, pythonpath=None):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath)
    result = subprocess.run([str(python), str(DEVICE / "gl_check.py"), "--frames", "10"], capture_output=True,
                            text=True, timeout=300, env=env, cwd="/")
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def install(kit_dir, target, python=sys.executable, wheels=None):
    wheels = wheels or sorted(str(path) for path in kit_dir.glob("*.whl"))
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-index", "--no-deps", "--no-compile",
                    "--target", str(target), *wheels], check=True, capture_output=True, timeout=300)


def test_the_kit_holds_cp312_wheels_of_what_the_gpu_image_lacks_and_fits_the_limit(kit):
    kit_dir, printed = kit
    wheels = {path.name.split("-")[0].lower(): path for path in kit_dir.glob("*.whl")}
    assert set(wheels) == KIT_PACKAGES
    assert "numpy" not in wheels and "torch" not in wheels  # the image's own serve
    for name, path in wheels.items():
        python_tag = path.name.split("-")[-3]
        platform_tag = path.name.split("-")[-1]
        assert python_tag in ("cp312", "py3", "py2.py3"), path.name
        assert platform_tag.startswith(("manylinux", "any")), path.name
    assert wheels["dm_control"].name == "dm_control-1.0.28+slim-py3-none-any.whl"
    slim_names = zipfile.ZipFile(wheels["dm_control"]).namelist()
    assert not any(n.startswith(("dm_control/locomotion/", "dm_control/suite/dog_assets/")) for n in slim_names)
    assert "dm_control/suite/walker.xml" in slim_names and "dm_control/suite/common/skybox.xml" in slim_names
    debs = sorted(path.name.split("_")[0] for path in (kit_dir / "gl").glob("*.deb"))
    assert debs == ["libegl1", "libgl1", "libgles2", "libglvnd0", "libglx0", "libopengl0"]
    kit_mib = sum(path.stat().st_size for path in kit_dir.rglob("*") if path.is_file()) / 2**20
    assert kit_mib < 20  # the slim dm_control is what makes it fit: the full wheel alone is 54 MiB
    assert f"{kit_mib:.1f} MiB;" in printed and "of at most 60" in printed


def test_the_kit_is_refused_in_one_sentence_when_it_would_not_fit(tmp_path):
    result = subprocess.run(["bash", str(DEVICE / "kit.sh"), str(tmp_path / "whl")], capture_output=True,
                            text=True, timeout=900, cwd=ROOT, env={**os.environ, "KIT_LIMIT_MIB": "5"})
    assert result.returncode == 1
    message = [line for line in result.stderr.splitlines() if line.startswith("kit.sh:")]
    assert len(message) == 1 and "over the 5 MiB that may travel to the device" in message[0]
    assert not (tmp_path / "whl").exists()


def test_the_slim_dm_control_installs_apart_and_renders_the_same_pixels(kit, tmp_path):
    kit_dir, _ = kit
    install(kit_dir, tmp_path / "site", wheels=[str(next(kit_dir.glob("dm_control-*.whl")))])
    slim = gl_check(sys.executable, tmp_path / "site")
    full = gl_check(sys.executable)
    assert slim["dm_control"] == "1.0.28+slim" and slim["dm_control_path"] == str(tmp_path / "site" / "dm_control")
    assert full["dm_control"] == "1.0.28"
    assert slim["frames_sha256"] == full["frames_sha256"]
    assert slim["frame_shape"] == [3, 84, 84]


def _python312():
    """A working Python 3.12 (pyenv's shims exist for versions that are not active: each is tried)."""
    candidates = [shutil.which("python3.12"), *map(str, sorted(Path.home().glob(".pyenv/versions/3.12*/bin/python3.12")))]
    for candidate in filter(None, candidates):
        probe = subprocess.run([candidate, "-c", "import sys; print(sys.version_info[:2] == (3, 12))"],
                               capture_output=True, text=True)
        if probe.stdout.strip() == "True":
            return candidate
    return None


@pytest.mark.device_walk  # a venv and a pip install of the image's packages: for the session that is lent a GPU
@pytest.mark.skipif(_python312() is None, reason="needs a Python 3.12 interpreter, as on the GPU image")
def test_the_kit_renders_under_python_3_12_and_numpy_2_5_as_on_the_gpu_image(kit, tmp_path):
    """The GPU image has numpy 2.5.2, which the kit does not replace: the benchmark's environment code must
    give the same pixels there (dm_control's np.in1d, gone since numpy 2.4, is in quadruped only)."""
    kit_dir, _ = kit
    venv = tmp_path / "py312"
    subprocess.run([_python312(), "-m", "venv", str(venv)], check=True, timeout=300)
    # What the GPU image already has, at its numpy.
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "numpy==2.5.2", "scipy", "absl-py",
                    "lxml", "protobuf", "pyyaml", "pyparsing", "etils[epath]", "attrs", "wrapt", "cloudpickle",
                    "typing-extensions", "packaging", "requests"], check=True, capture_output=True, timeout=900)
    install(kit_dir, tmp_path / "site", python=venv / "bin" / "python")
    on_image = gl_check(venv / "bin" / "python", tmp_path / "site")
    here = gl_check(sys.executable)
    assert on_image["python"].startswith("3.12") and on_image["numpy"] == "2.5.2"
    assert on_image["dm_control"] == "1.0.28+slim"
    assert on_image["frames_sha256"] == here["frames_sha256"]


def run_sh(out, *stages):
    return subprocess.run(["bash", str(DEVICE / "run.sh"), "--cpu-dry", "--out", str(out), *stages],
                          capture_output=True, text=True, timeout=1500, cwd=ROOT,
                          env={**os.environ, "PYTHON": sys.executable})


# Plain pytest walks the two stages that hold the plan's machinery, DrQ-v2's: the update timed eager and compiled
# (the first compile, which warms Inductor's cache for the rest) and frames per hour with two environments in
# workers, each stage in its process under its box. DrQ-v2's, not SRL's, because its cold compile on 2 cores is
# 40 s shorter (82 s against 121 s for the walk) and the stages take the agent as an argument. The host-sync check,
# one environment in process and SRL's stages run the same functions with other arguments, so
# `pytest -m device_walk` walks all seven, as run.sh does on the GPU (their parts are tested on their own: SRL's
# compiled update in test_compile.py, one environment in process against workers in test_parallel_envs.py).
DEFAULT_STAGES = ("fph drqv2 2", "updates drqv2")  # in the plan's order the other way round


def check_walk(out, agents, fph, syncs=True):
    report = json.loads((out / "gpu_benchmark.json").read_text())
    assert report["failures"] == []
    assert set(report["updates"]) == set(agents)
    for agent in agents:
        assert report["updates"][agent]["eager_ms"] > 0 and report["updates"][agent]["compiled_ms"] > 0
    assert set(report["host_syncs"]) == ({"srl compile=false", "srl compile=true"} if syncs else set())
    assert set(report["frames_per_hour"]) == fph
    for run in report["frames_per_hour"].values():
        # Learning-phase rounds only, whole rounds of whole episodes, their time accounted for.
        assert run["frames"] > 0 and run["frames"] % (run["num_envs"] * run["episode_frames"]) == 0
        assert run["compiled"] and run["frames_per_hour"] > 0
        assert run["env_s"] + run["act_s"] + run["update_s"] <= run["seconds"] * 1.0001
        assert 0 < run["render_s"] <= run["env_s"]
    gl = json.loads((out / "gl.json").read_text())
    assert gl["frame_shape"] == [3, 84, 84]
    log = (out / "log.txt").read_text()
    assert "== the stages took" in log and "== done in" in log and "FAILED" not in log
    return log


def test_the_cpu_dry_walk_runs_every_stage_of_one_agent_and_writes_its_figures(tmp_path):
    result = run_sh(tmp_path, *DEFAULT_STAGES)
    assert result.returncode == 0, result.stdout[-4000:]
    log = check_walk(tmp_path, ["drqv2"], {"drqv2 N=2"}, syncs=False)
    # The plan's order, not the command line's, and only the stages named.
    assert log.index("== updates drqv2") < log.index("== fph drqv2 2")
    assert "== updates srl" not in log and "== fph srl" not in log and "== syncs" not in log
    assert "== fph drqv2 1" not in log


@pytest.mark.device_walk
def test_the_cpu_dry_walk_runs_every_stage_and_writes_every_figure(tmp_path):
    result = run_sh(tmp_path)
    assert result.returncode == 0, result.stdout[-4000:]
    log = check_walk(tmp_path, ["srl", "drqv2"], {"srl N=2", "drqv2 N=1", "drqv2 N=2", "srl N=1"})
    assert log.index("== updates srl") < log.index("== fph srl 2") < log.index("== fph drqv2 1")


def test_a_stage_gets_its_box_less_the_later_minimums_but_earlier_stages_come_first():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from gpu import BUDGET, PLAN, stage_box

    plan = [("a", 100, 40), ("b", 60, 30), ("c", 50, 20)]
    assert stage_box(plan, 0, 500) == 100  # plenty: its own box
    assert stage_box(plan, 0, 120) == 70  # 120 less the 50 that b and c need at least
    assert stage_box(plan, 0, 60) == 40  # too little for all: the first keeps its minimum ...
    assert stage_box(plan, 1, 35) == 30  # ... and a later one what is left, down to its own
    assert stage_box(plan, 2, 19) is None  # under its minimum: skipped
    # The real plan, every stage at its box, ends within the budget that keeps the call under 7 minutes.
    assert sum(box for _, box, _ in PLAN) > BUDGET >= sum(minimum for _, _, minimum in PLAN)
    assert BUDGET + 30 <= 7 * 60


def test_stages_past_the_budget_are_skipped_and_reported(tmp_path):
    out = tmp_path / "result.json"
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "gpu.py"), "--out", str(out), "--small",
                             "all", "--budget", "25"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert result.returncode == 1
    report = json.loads(out.read_text())
    assert report["updates"] == {} and report["frames_per_hour"] == {}
    assert len(report["failures"]) == 7
    assert all("skipped: the budget was spent" in failure for failure in report["failures"])


def test_an_unknown_stage_is_refused_in_one_sentence(tmp_path):
    result = subprocess.run(["bash", str(DEVICE / "run.sh"), "--cpu-dry", "--out", str(tmp_path), "fph srl 3"],
                            capture_output=True, text=True, timeout=300, cwd=ROOT,
                            env={**os.environ, "PYTHON": sys.executable})
    assert result.returncode != 0
    assert "no stage 'fph srl 3' in the plan: choose among updates srl, fph srl 2" in result.stdout
