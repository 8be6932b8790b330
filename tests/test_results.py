"""Results from run directories (`srl table`, `srl plot`, `srl stats`). `srl table`: Table 4's cells against a hand computation on synthetic runs,
every format, the method names a directory gives, unfinished runs marked, bad input in one sentence.
`srl plot`: the mean and spread over seeds by hand, the published DrQ-v2 curves behind DMC tasks, the image."""

import csv
import io
import subprocess
import sys

import numpy as np
import pytest
from omegaconf import OmegaConf

from srl.analysis.plot import _panels, line_styles, mean_curve, plot, reference_curve
from srl.analysis.runs import find_runs
from srl.analysis.stats import aggregate, score_matrices
from srl.analysis.table import build, render

from conftest import cli_here  # what a command prints, in this process; its refusals keep the real one


def write_run(root, experiment, task, agent, seed, curve, success=None, frames=None, episodes=10):
    run_dir = root / experiment / task / agent / f"seed{seed}"
    run_dir.mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"task_name": task, "seed": seed, "num_eval_episodes": episodes,
                                     "num_train_frames": frames if frames is not None else curve[-1][0],
                                     "agent": {"name": agent}}), run_dir / "config.yaml")
    with open(run_dir / "eval.csv", "w", newline="") as f:
        columns = ["frame", "step", "episode_reward"] + ([success] if success else [])
        writer = csv.writer(f)
        writer.writerow(columns)
        for i, (frame, reward) in enumerate(curve):
            writer.writerow([frame, frame // 2, reward] + ([0.1 * i] if success else []))
    return run_dir


CURVES = {  # (agent, seed) -> eval curve on metaworld/pick-place
    ("srl", 1): [(0, 10.0), (1000, 4000.0), (2000, 3900.0)],
    ("srl", 2): [(0, 12.0), (1000, 4300.0), (2000, 4500.0)],
    ("srl", 3): [(0, 8.0), (1000, 4100.0), (2000, 4000.0)],
    ("drqv2", 1): [(0, 5.0), (1000, 60.0), (2000, 50.0)],
    ("drqv2", 2): [(0, 6.0), (1000, 70.5), (2000, 90.0)],
}


@pytest.fixture
def runs_dir(tmp_path):
    for (agent, seed), curve in CURVES.items():
        write_run(tmp_path, "table4", "metaworld/pick-place", agent, seed, curve, success="success_rate")
    write_run(tmp_path, "table4", "dmc/walker_walk", "srl", 1, [(0, 1.0), (1000, 900.0)])
    return tmp_path


def test_cells_are_the_best_or_final_per_seed_then_mean_and_std_over_seeds(runs_dir):
    runs = find_runs(runs_dir / "table4")
    assert {(r.method, r.task, r.seed) for r in runs} == {
        *((a, "metaworld/pick-place", s) for a, s in CURVES), ("srl", "dmc/walker_walk", 1)}
    methods, tasks, cells = build(runs, "reward", "best")
    assert methods == ["drqv2", "srl"] and tasks == ["dmc/walker_walk", "metaworld/pick-place"]
    best_srl = [4000.0, 4500.0, 4100.0]
    cell = cells["srl", "metaworld/pick-place"]
    assert (cell.mean, cell.seeds) == (pytest.approx(np.mean(best_srl)), 3)
    assert cell.std == pytest.approx(np.sqrt(np.mean((np.array(best_srl) - np.mean(best_srl)) ** 2)))
    final = build(runs, "reward", "final")[2]["drqv2", "metaworld/pick-place"]
    assert (final.mean, final.std) == (pytest.approx(70.0), pytest.approx(20.0))
    success = build(runs, "success", "final")[2]
    assert success["srl", "metaworld/pick-place"].mean == pytest.approx(0.2)
    assert ("srl", "dmc/walker_walk") not in success  # dm_control defines no success


def test_markdown_latex_and_csv(runs_dir):
    runs = find_runs(runs_dir / "table4")
    markdown = render(runs, "reward", "best", "markdown")
    assert markdown.splitlines()[0].startswith("Best evaluation episode reward: the best over training")
    assert "| method | walker_walk | pick-place |" in markdown
    assert "| srl | **900 ± 0** | **4200 ± 216** |" in markdown  # std of 4000/4500/4100 is 216.02
    assert "| drqv2 | - | 75.0 ± 15.0 |" in markdown  # seeds' bests 60 and 90
    latex = render(runs, "reward", "final", "latex")
    assert r"\textbf{4133 $\pm$ 262}" in latex and latex.startswith("% Final evaluation episode reward")
    rows = list(csv.DictReader(line for line in io.StringIO(render(runs, "reward", "best", "csv"))
                               if not line.startswith("#")))
    assert {(r["method"], r["task"]) for r in rows} == {("drqv2", "metaworld/pick-place"),
                                                       ("srl", "metaworld/pick-place"), ("srl", "dmc/walker_walk")}
    assert float(next(r for r in rows if r["method"] == "drqv2")["mean"]) == pytest.approx(75.0)


def test_methods_name_the_folders_below_the_directory_asked_about(runs_dir):
    write_run(runs_dir, "fig12_nonorm", "gym/sparse_pendulum", "kemertas_sac", 1, [(0, 1.0), (1000, 2.0)])
    methods = {r.method for r in find_runs(runs_dir)}
    assert methods == {"table4/srl", "table4/drqv2", "fig12_nonorm/kemertas_sac"}
    assert {r.method for r in find_runs(runs_dir / "table4" / "metaworld")} == {"srl", "drqv2"}
    assert {r.method for r in find_runs(runs_dir / "table4" / "metaworld" / "pick-place" / "srl")} == {"srl"}


def test_an_unfinished_run_is_marked(tmp_path):
    write_run(tmp_path, "e", "dmc/walker_walk", "srl", 1, [(0, 1.0), (1000, 5.0)], frames=5000)
    write_run(tmp_path, "e", "dmc/walker_walk", "srl", 2, [(0, 1.0), (5000, 7.0)], frames=5000)
    text = render(find_runs(tmp_path / "e"), "reward", "final")
    assert "6.0 ± 1.0†" in text and "† includes a run that has not reached its num_train_frames" in text


def srl(*args):
    return subprocess.run([sys.executable, "-m", "srl.cli", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_the_command_saves_every_table_and_bad_input_gets_one_sentence(runs_dir, tmp_path, capsys):
    done = cli_here(capsys, "table", str(runs_dir / "table4"), "--save")
    assert done.returncode == 0, done.stderr
    assert "| srl |" in done.stdout
    saved = sorted(p.name for p in (runs_dir / "table4" / "tables").iterdir())
    assert saved == sorted(f"{m}_{p}.{x}" for m in ("reward", "success") for p in ("best", "final", "last3")
                           for x in ("md", "tex", "csv"))
    for args, message in (((str(tmp_path / "missing"),), "is not a directory"),
                          ((str(runs_dir / "table4" / "dmc"), "--metric", "success"), "no run under this directory "
                                                                                       "has a success column")):
        failed = srl("table", *args)
        assert failed.returncode == 2 and failed.stderr.count("\n") == 1 and message in failed.stderr


def test_a_curve_is_the_mean_and_std_over_seeds_at_the_frames_all_seeds_reached(tmp_path):
    write_run(tmp_path, "e", "dmc/walker_walk", "srl", 1, [(0, 1.0), (1000, 5.0), (2000, 9.0)])
    write_run(tmp_path, "e", "dmc/walker_walk", "srl", 2, [(0, 3.0), (1000, 7.0)], frames=2000)
    frames, mean, std, seeds = mean_curve(find_runs(tmp_path / "e"), "episode_reward")
    assert frames.tolist() == [0, 1000] and mean.tolist() == [2.0, 6.0] and std.tolist() == [1.0, 1.0]
    assert seeds == 2


def test_evaluations_past_their_schedule_point_join_there(tmp_path):
    """The Gym cartpole's episodes end early, so each seed evaluates at the first boundary past 2000, 4000...:
    at its own frames. Drawn at the schedule point they answer, the seeds share every point; the last is the
    budget's."""
    for seed, curve in ((1, [(0, 1.0), (2004, 3.0), (4100, 5.0), (5000, 7.0)]),
                        (2, [(0, 3.0), (2150, 5.0), (4000, 9.0), (5000, 9.0)])):
        run_dir = write_run(tmp_path, "g", "gym/continuous_cartpole", "srl", seed, curve, frames=5000)
        config = OmegaConf.load(run_dir / "config.yaml")
        config.eval_every_frames = 2000
        OmegaConf.save(config, run_dir / "config.yaml")
    frames, mean, std, seeds = mean_curve(find_runs(tmp_path / "g"), "episode_reward")
    assert frames.tolist() == [0, 2000, 4000, 5000] and mean.tolist() == [2.0, 4.0, 7.0, 8.0]
    assert std.tolist() == [1.0, 1.0, 2.0, 1.0] and seeds == 2


def test_a_method_keeps_its_colour_across_panels_whose_folders_name_the_setting(tmp_path):
    """Each panel's folders share a different prefix (a lone method; two whose names share a word), yet a method
    is one colour and one label throughout."""
    grid = {("cartpole", 1): ("kemertas", "srl_theirs"), ("cartpole", 2): ("srl_theirs", "srl_theirs_ir_id"),
            ("pendulum", 1): ("srl_theirs",), ("pendulum", 2): ("dbc_theirs", "kemertas", "srl_theirs")}
    for (task, n), methods in grid.items():
        for method in methods:
            run_dir = write_run(tmp_path / "fig12", f"{task}_noise_dims{n}_{method}", f"gym/{task}", "agent_sac", 1,
                                [(0, 1.0), (2000, 2.0)])
            config = OmegaConf.load(run_dir / "config.yaml")
            config.noise_dims = n
            OmegaConf.save(config, run_dir / "config.yaml")
    styles = line_styles(_panels(find_runs(tmp_path / "fig12"), "noise_dims"), "noise_dims")
    seen = {}
    for (task, n), lines in styles.items():
        for folder, style in lines.items():
            assert style == seen.setdefault(folder.split(f"noise_dims{n}_", 1)[1], style), (task, n, folder)
    assert seen["srl_theirs/agent_sac"] == ("srl_theirs/agent_sac", "C2")  # sorted: dbc, kemertas, srl, srl_ir_id
    assert len({colour for _, colour in seen.values()}) == 4
    # No split: a line is coloured by its folder (8 here, sorted) and labelled without what its panel shares.
    plain = line_styles(_panels(find_runs(tmp_path / "fig12"), None))
    cartpole = plain[("gym/cartpole", None)]
    assert cartpole["cartpole_noise_dims2_srl_theirs_ir_id/agent_sac"] == ("dims2_srl_theirs_ir_id/agent_sac", "C3")
    assert len({colour for lines in plain.values() for _, colour in lines.values()}) == 8


def test_a_panel_of_more_than_ten_lines_has_no_colour_twice(tmp_path):
    for k in range(19):  # a readings screen
        write_run(tmp_path / "srl_readings", f"reading{k:02d}", "dmc/cartpole_swingup", "srl", 1, [(0, 1.0)])
    (lines,) = line_styles(_panels(find_runs(tmp_path / "srl_readings"), None)).values()
    assert len({colour for _, colour in lines.values()}) == 19


def test_a_run_extended_past_its_budget_keeps_the_evaluation_that_answered_each_point(tmp_path):
    run_dir = write_run(tmp_path, "g", "gym/continuous_cartpole", "srl", 1,
                        [(0, 1.0), (2010, 2.0), (4005, 3.0), (5000, 4.0), (6020, 5.0), (8000, 6.0)], frames=8000)
    config = OmegaConf.load(run_dir / "config.yaml")
    config.eval_every_frames = 2000  # the run first ended at 5000, then its budget was raised to 8000
    OmegaConf.save(config, run_dir / "config.yaml")
    frames, mean, _, _ = mean_curve(find_runs(tmp_path / "g"), "episode_reward")
    assert frames.tolist() == [0, 2000, 4000, 6000, 8000] and mean.tolist() == [1.0, 2.0, 3.0, 5.0, 6.0]


def test_the_published_drqv2_curve_is_the_mean_of_its_ten_seeds():
    frames, mean, std, seeds = reference_curve("dmc/walker_walk")
    assert seeds == 10 and frames[0] == 0 and frames[-1] >= 1_000_000
    import gzip

    from srl.analysis.plot import REFERENCE

    with gzip.open(REFERENCE / "dmc_walker_walk.csv.gz", "rt") as f:
        last = [float(r["episode_reward"]) for r in csv.DictReader(f) if int(r["frame"]) == frames[-1]]
    assert len(last) == 10 and mean[-1] == pytest.approx(np.mean(last)) and std[-1] == pytest.approx(np.std(last))
    assert sum(v > 900 for v in last) == 8  # two of the published seeds never learn walker_walk
    assert reference_curve("metaworld/pick-place") is None and reference_curve("dmc/no_such_task") is None


@pytest.mark.slow
def test_plot_draws_a_panel_per_task_with_the_reference_where_it_exists(runs_dir, tmp_path, capsys):
    import matplotlib.image

    out = tmp_path / "figure" / "curves.png"
    assert plot(find_runs(runs_dir / "table4"), out, columns=2) == ["dmc/walker_walk", "metaworld/pick-place"]
    height, width, _ = matplotlib.image.imread(out).shape
    assert (width, height) == (int(4.2 * 2 * 110), int(3.3 * 110))
    done = cli_here(capsys, "plot", str(runs_dir / "table4"), "--metric", "success")
    assert done.returncode == 0 and (runs_dir / "table4" / "curves_success.png").is_file(), done.stderr
    assert "curves of 1 task:" in done.stdout  # walker_walk has no success column
    failed = srl("plot", str(runs_dir / "table4" / "dmc"), "--metric", "success")
    assert failed.returncode == 2 and "no run under this directory has a success curve" in failed.stderr


def test_per_seed_cells_list_the_seeds_in_order(runs_dir):
    runs = find_runs(runs_dir / "table4")
    text = render(runs, "reward", "final", "markdown", per_seed=True)
    assert "4133 ± 262 (3900 4500 4000)" in text and "70.0 ± 20.0 (50.0 90.0)" in text
    assert "(" not in render(runs, "reward", "final", "markdown").split("\n", 1)[1]
    rows = list(csv.reader(io.StringIO(render(runs, "reward", "final", "csv", per_seed=True).split("\n", 1)[1])))
    assert rows[0][-1] == "values" and rows[1][:2] == ["drqv2", "metaworld/pick-place"]
    assert [float(v) for v in rows[1][-1].split()] == [50.0, 90.0]


@pytest.mark.slow
def test_split_draws_a_panel_per_value_of_a_config_key_and_trims_the_shared_labels(tmp_path):
    from srl.analysis.plot import _line_labels

    for nm in (1, 3):
        for method, agent in (("srl", "srl_sac"), ("kemertas_nonorm", "kemertas_sac")):
            run_dir = write_run(tmp_path / "grid", f"cartpole_noise_dims{nm}_{method}", "gym/continuous_cartpole",
                                agent, 1, [(0, 1.0), (1000, 2.0 * nm)])
            cfg = OmegaConf.load(run_dir / "config.yaml")
            cfg.noise_dims = nm
            OmegaConf.save(cfg, run_dir / "config.yaml")
    runs = find_runs(tmp_path / "grid")
    out = tmp_path / "curves.png"
    assert plot(runs, out, split="noise_dims", seeds=True) == [
        "gym/continuous_cartpole, noise_dims=1", "gym/continuous_cartpole, noise_dims=3"]
    assert plot(runs, out) == ["gym/continuous_cartpole"]
    assert _line_labels(["cartpole_noise_dims1_kemertas_nonorm/kemertas_sac", "cartpole_noise_dims1_srl/srl_sac"]) == {
        "cartpole_noise_dims1_kemertas_nonorm/kemertas_sac": "kemertas_nonorm/kemertas_sac",
        "cartpole_noise_dims1_srl/srl_sac": "srl/srl_sac"}
    assert _line_labels(["srl", "srl_sac"]) == {"srl": "srl", "srl_sac": "srl_sac"}
    failed = srl("plot", str(tmp_path / "grid"), "--split", "no_such_key")
    assert failed.returncode == 2 and "has no config key 'no_such_key'" in failed.stderr
    assert failed.stderr.count("\n") == 1


def test_stats_score_each_suite_on_its_scale_and_aggregate_with_rliable(tmp_path):
    from scipy.stats import trim_mean

    finals = {("srl", 1): (900.0, 150.0), ("srl", 2): (500.0, 30.0), ("srl", 3): (700.0, 200.0),
              ("dbc", 1): (100.0, 20.0), ("dbc", 2): (300.0, 0.0)}
    for (agent, seed), (walker, pendulum) in finals.items():
        write_run(tmp_path, "e", "dmc/walker_walk", agent, seed, [(0, 0.0), (1000, walker)])
        write_run(tmp_path, "e", "gym/sparse_pendulum", agent, seed, [(0, 0.0), (1000, pendulum)])
    write_run(tmp_path, "e", "dmc/cheetah_run", "srl", 1, [(0, 0.0), (1000, 10.0)])  # dbc never ran it
    matrices, tasks, notes = score_matrices(find_runs(tmp_path / "e"))
    assert tasks == ["dmc/walker_walk", "gym/sparse_pendulum"] and any("dmc/cheetah_run" in n for n in notes)
    srl_scores = np.array([[0.9, 0.75], [0.5, 0.15], [0.7, 1.0]])  # dmc / 1000, gym / 200
    assert np.allclose(matrices["srl"], srl_scores) and matrices["dbc"].shape == (2, 2)
    points, intervals = aggregate(matrices, reps=500, seed=3)
    flat = srl_scores.ravel()
    # rliable's median is that of the per-task means; the others pool every run
    assert points["srl"] == pytest.approx([trim_mean(flat, 0.25), np.median(srl_scores.mean(0)), flat.mean(),
                                           np.mean(np.maximum(1.0 - flat, 0.0))])
    low, high = intervals["srl"]
    assert (low <= points["srl"] + 1e-12).all() and (points["srl"] <= high + 1e-12).all()
    again = aggregate(matrices, reps=500, seed=3)[1]
    assert np.array_equal(again["srl"], intervals["srl"])  # seeded: the same intervals


@pytest.mark.slow
def test_the_stats_command_writes_the_profiles(tmp_path, capsys):
    import matplotlib.image

    for seed in (1, 2):
        write_run(tmp_path, "e", "metaworld/pick-place", "srl", seed, [(0, 0.0), (1000, 1.0)], success="success_rate")
    done = cli_here(capsys, "stats", str(tmp_path / "e"), "--reps", "200")
    assert done.returncode == 0, done.stderr
    assert "metaworld success_rate" in done.stdout
    # Both seeds end at a success rate of 0.1 (write_run's 0.1 per evaluation index): every interval is a point.
    point = "0.100 [0.100, 0.100]"
    assert f"| srl | 2 | {point} | {point} | {point} | 0.900 [0.900, 0.900] |" in done.stdout  # gap: 1 - 0.1
    assert matplotlib.image.imread(tmp_path / "e" / "profiles.png").shape[:2] == (4 * 110, 6 * 110)
    assert matplotlib.image.imread(tmp_path / "e" / "profiles_intervals.png").shape[0] > 100
    failed = srl("stats", str(tmp_path / "e"), "--reps", "5")
    assert failed.returncode == 2 and "--reps must be at least 100" in failed.stderr


def write_train(run_dir, rows):
    """train.csv as the trainer writes it: an episode's end a row, the diagnostics blank before the first update."""
    with open(run_dir / "train.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "episode_reward", "revbis_c_next"])
        for frame, value in rows:
            writer.writerow([frame, 0.0, "" if value is None else value])


def test_a_training_diagnostic_is_binned_per_run_then_averaged_over_seeds(tmp_path):
    from srl.analysis.plot import read_train, train_curve, train_width

    # Episodes end at each seed's own frames (a Gym task): only bins of 1000 frames line the seeds up.
    one = write_run(tmp_path, "g", "gym/sparse_pendulum", "revbis_sac", 1, [(0, 0.0), (3000, 1.0)])
    write_train(one, [(200, None), (700, 0.5), (1300, 0.6), (1900, 0.8), (2600, 0.9)])
    two = write_run(tmp_path, "g", "gym/sparse_pendulum", "revbis_sac", 2, [(0, 0.0), (3000, 1.0)])
    write_train(two, [(999, 0.3), (1000, 0.5), (2001, 0.7)])
    runs = find_runs(tmp_path / "g")
    assert train_curve(read_train(runs[0]), "revbis_c_next", 1000) == {1000: 0.5, 2000: pytest.approx(0.7),
                                                                        3000: 0.9}
    assert train_curve(read_train(runs[1]), "revbis_c_next", 1000) == {1000: 0.4, 3000: 0.7}
    assert train_width(runs) == 150 and train_width(runs, 500) == 500  # a twentieth of 3000 frames
    from srl.analysis.plot import _mean_over

    frames, mean, std, seeds = _mean_over([train_curve(read_train(r), "revbis_c_next", 1000) for r in runs])
    assert frames.tolist() == [1000, 3000] and mean.tolist() == pytest.approx([0.45, 0.8]) and seeds == 2
    assert std.tolist() == pytest.approx([0.05, 0.1])


@pytest.mark.slow
def test_plot_train_draws_a_diagnostic_and_names_the_columns_when_one_is_missing(tmp_path, capsys):
    for seed in (1, 2):
        run_dir = write_run(tmp_path, "g", "gym/sparse_pendulum", "revbis_sac", seed, [(0, 0.0), (2000, 1.0)])
        write_train(run_dir, [(500, 0.5 + 0.1 * seed), (1500, 0.7), (2000, 0.8)])
    done = cli_here(capsys, "plot", str(tmp_path / "g"), "--train", "revbis_c_next", "--bin", "1000")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "g" / "curves_revbis_c_next.png").is_file() and "curves of 1 task:" in done.stdout
    failed = srl("plot", str(tmp_path / "g"), "--train", "srl_loss")
    assert failed.returncode == 2 and failed.stderr.count("\n") == 1
    assert "logs 'srl_loss'" in failed.stderr and "(episode_reward, revbis_c_next)" in failed.stderr
    failed = srl("plot", str(tmp_path / "g"), "--bin", "1000")
    assert failed.returncode == 2 and "--bin sets --train's bins" in failed.stderr
