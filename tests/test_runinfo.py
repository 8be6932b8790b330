"""run_info.json keeps every sitting of a run: a resume on another machine adds one, it does not overwrite the first."""

import json

import torch

from srl.training.runinfo import write_run_info


def test_a_resume_adds_a_sitting_and_a_fresh_run_starts_the_list(tmp_path):
    write_run_info(tmp_path, {"device": "cpu"})
    write_run_info(tmp_path, {"device": "cpu"}, from_frame=5000)
    info = json.loads((tmp_path / "run_info.json").read_text())
    assert [s["from_frame"] for s in info["sittings"]] == [0, 5000]
    assert info["machine"] == info["sittings"][-1]["machine"]
    assert info["machine"]["isa"] == torch.backends.cpu.get_cpu_capability()
    assert info["machine"]["torch_threads"] == torch.get_num_threads()
    write_run_info(tmp_path, {"device": "cpu"})  # no checkpoint: a new run, whose logs start again too
    assert [s["from_frame"] for s in json.loads((tmp_path / "run_info.json").read_text())["sittings"]] == [0]
    assert not list(tmp_path.glob("*.tmp"))


def test_a_record_from_before_sittings_stands_for_one_whose_machine_is_unknown(tmp_path):
    (tmp_path / "run_info.json").write_text(json.dumps({"git_revision": "abc", "resumed_from_frame": 5000}))
    write_run_info(tmp_path, {}, from_frame=10000)
    sittings = json.loads((tmp_path / "run_info.json").read_text())["sittings"]
    assert [(s["from_frame"], s["git_revision"], s["machine"]) for s in sittings[:1]] == [(5000, "abc", None)]
    assert sittings[1]["from_frame"] == 10000 and sittings[1]["machine"]["cpu"]
