"""The benchmark scripts' own logic (their runs are ordinary `wayex train` runs, tested elsewhere)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_a_variant_without_demo_starts_is_without_them_on_a_task_that_has_its_own(tmp_path, monkeypatch):
    single_demo = _load("single_demo")
    commands = []
    monkeypatch.setattr(single_demo.subprocess, "call", lambda cmd, **kwargs: commands.append(cmd) or 0)
    for variant in ("wayex-bound", "wayex-demo-starts"):
        assert single_demo.run_cell(tmp_path, "assembly", variant, 0, 1500, []) == (variant, 0, 0)
    without, with_starts = (cmd[cmd.index("train"):] for cmd in commands)
    assert without[-2:] == ["--demo-starts", "0"]  # assembly's own is 0.5
    assert with_starts.count("--demo-starts") == 1 and with_starts[with_starts.index("--demo-starts") + 1] == "0.5"


def test_the_branch_study_trains_each_seed_to_its_fork_then_branches_it(tmp_path, capsys):
    branches = _load("door_open_branches")
    assert branches.main(["--fork", "1:90000", "--variants", "control", "nofar", "--runs", str(tmp_path), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and not any(tmp_path.iterdir())  # a dry run writes nothing
    base, control, nofar = (line.split() for line in lines)
    assert base[:3] == ["wayex", "train", "door-open"] and base[base.index("--steps") + 1] == "90000"
    assert "--keep-checkpoint" in base and base[base.index("--out") + 1] == str(tmp_path / "s1_to90k")
    for branch in (control, nofar):
        assert branch[branch.index("--resume") + 1] == str(tmp_path / "s1_to90k")
        assert branch[branch.index("--steps") + 1] == "130000"
    assert control[control.index("--branch") + 1] == str(tmp_path / "s1_from90k_control") and "--no-far-bootstrap" in nofar


def test_the_branch_table_compares_every_branch_over_the_steps_all_reached():
    tables = _load("results_tables")
    rows = tables.door_open_branches(((1, "90k"),)).splitlines()[2:]
    assert rows[0].split(" | ")[2] == "none: the run itself, not interrupted"
    assert {row.split(" | ")[1] for row in rows} == {"90k"} and {row.split(" | ")[3] for row in rows} == {"130k"}
    assert any("far_bootstrap True -> False" in row for row in rows)


def test_updating_a_page_rewrites_its_blocks_and_keeps_its_prose():
    tables = _load("results_tables")
    page = "# Title\n\nprose before\n\n<!-- results_tables: a -->\n| old |\n|---|\n\nprose after\n"
    new = tables.update_page(page, {"a": "| new |\n|---|\n| 1 |"})
    assert new == "# Title\n\nprose before\n\n<!-- results_tables: a -->\n| new |\n|---|\n| 1 |\n\nprose after\n"
    assert tables.page_blocks(new) == {"a": "| new |\n|---|\n| 1 |"}
    empty = "<!-- results_tables: a -->\n\ntext\n"  # a marker whose block is not generated yet
    assert tables.update_page(empty, {"a": "| t |"}) == "<!-- results_tables: a -->\n| t |\n\ntext\n"
    try:
        tables.update_page("<!-- results_tables: gone -->\n", {"a": "x"})
    except KeyError as error:
        assert "gone" in str(error)
    else:
        raise AssertionError("a block that is not computed must not pass silently")


def test_the_headline_row_counts_the_seeds_that_reached_the_bar_within_the_budget(tmp_path, monkeypatch):
    tables = _load("results_tables")
    monkeypatch.setattr(tables, "RESULTS", tmp_path)
    columns = "timesteps,success_demo,success_sigma,success_full,mean_return,sigma,wall_time\n"
    runs = {0: ["5000,0.0,0,0.1,-50,0,60", "10000,0.9,0,0.65,-20,0,120", "15000,1.0,0,0.5,-20,0,180"],
            1: ["5000,0.0,0,0.0,-50,0,60", "10000,0.3,0,0.55,-50,0,120"],
            2: ["100000,0.0,0,0.0,-50,0,60", "205000,1.0,0,0.9,-20,0,7000"]}  # its only success past the budget
    for seed, rows in runs.items():
        folder = tmp_path / tables.recipe_folder("rs-lift").format(seed)
        folder.mkdir()
        (folder / "evaluations.csv").write_text(columns + "\n".join(rows) + "\n")
    row = tables.headline_row("rs-lift")
    assert row[:8] == ["rs-lift", "0.6", "0, 1, 2", "1 of 3", "10k / not in 10k / not in 100k",
                       "10k / not in 10k / not in 100k", "0.50 (15k) / 0.55 (10k) / 0.00 (100k)", "2 / - / -"]
    assert tables.headline_row("assembly")[2] == "none yet with the recipe"
    folder = tmp_path / tables.recipe_folder("assembly").format(0)  # assembly's budget is 400k
    folder.mkdir()
    (folder / "evaluations.csv").write_text(columns + "200000,0.0,0,0.0,-50,0,60\n205000,1.0,0,0.5,-20,0,7000\n"
                                            "405000,1.0,0,1.0,-20,0,9000\n")
    assert tables.headline_row("assembly")[3:5] == ["1 of 1", "205k"]
    assert tables.recipe_folder("rs-door") == "rs_door_ds05fc08_advance_s{}" and tables.recipe_folder("door-open") == "door_open_ds05fc08_s{}"
    assert tables.recipe_folder("pick-and-place") == "pick_and_place_ds05fc08_advance_retarget_s{}"  # its own retargeting
    assert tables.recipe_folder("rs-lift") == "rs_lift_ds05fc08_advance_notask_s{}"  # its settings dropped: the runs without them
    assert tables.options_folder("rs-lift") == "rs_lift_ds05fc08_advance_s{}"


def test_retarget_coverage_counts_an_off_demo_episode_only_where_the_demo_is_carried_over_to_it(point_demo_states):
    import numpy as np

    from wayex.reward import WaypointRewardConfig, WaypointRewarder

    coverage = _load("retarget_coverage")
    config = dict(gamma=0.9, max_episode_steps=20, initial_threshold=0.02, threshold_step_multiplier=0.0)
    start = np.array([0.4, 0.3])
    episode = np.linspace(start, [0.0, 0.0], 9)  # straight at the goal from another start
    plain = coverage.episode_coverage(WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(**config)), episode)
    carried = coverage.episode_coverage(
        WaypointRewarder(demo_features=point_demo_states, config=WaypointRewardConfig(**config, retarget=True)), episode
    )
    assert plain["proximal_share"] == 1 / 9 and plain["highest_waypoint"] == 8  # the goal's box only
    assert carried["proximal_share"] == 1.0 and carried["highest_waypoint"] == 8  # the demo carried over: every box


def test_the_headline_row_names_every_control_that_has_runs(tmp_path, monkeypatch):
    tables = _load("results_tables")
    monkeypatch.setattr(tables, "RESULTS", tmp_path)
    columns = "timesteps,success_demo,success_sigma,success_full,mean_return,sigma,wall_time\n"
    for folder, rows in (("door_open_sac_sparse_ds05fc08_s0", ["5000,0,0,0.0,-150,0,60"]),
                         ("door_open_sac_mcac_ds05fc08_s1", ["5000,0,0,0.5,-150,0,60", "10000,1,0,0.9,-80,0,120"])):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "evaluations.csv").write_text(columns + "\n".join(rows) + "\n")
    assert tables.headline_row("door-open")[8] == (
        "SAC (S) + the curricula: seed 0 0.00 / 0.00 (5k); SAC + MCAC (the demo's actions) + the curricula: seed 1 0.90 / 0.90 (10k)"
    )
    assert tables.headline_row("rs-lift")[8] == "not measured"


def test_the_mc_bound_table_pairs_each_recipe_run_with_its_bound_run_over_their_common_span(tmp_path, monkeypatch):
    tables = _load("results_tables")
    monkeypatch.setattr(tables, "RESULTS", tmp_path)
    columns = "timesteps,success_demo,success_sigma,success_full,mean_return,sigma,wall_time\n"
    runs = {"rs_lift_ds05fc08_advance_s0": ["5000,0.0,0,0.1,-50,0,60", "10000,0.9,0,0.3,-20,0,120", "15000,1.0,0,0.9,-20,0,180"],
            "rs_lift_ds05fc08_advance_mc_s0": ["5000,0.8,0,0.6,-50,0,60", "10000,0.3,0,0.2,-50,0,120"],
            "rs_lift_ds05fc08_advance_mc_s1": ["5000,0.8,0,0.6,-50,0,60"]}  # no run without the bound: no pair
    for folder, rows in runs.items():
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "evaluations.csv").write_text(columns + "\n".join(rows) + "\n")
    assert tables.mc_bound_pairs() == [("rs-lift", 0, "rs_lift_ds05fc08_advance_s0", "rs_lift_ds05fc08_advance_mc_s0")]
    row = tables.mc_bound_table().splitlines()[2].split(" | ")
    # the run without the bound reached 0.9 at 15k, past the span the pair shares
    assert row[:7] == ["| rs-lift", "0", "0-10k", "not reached / 5k", "0.30 / 0.60", "0.20 / 0.40", "10k / 5k"]


def test_a_feature_weight_replaces_only_that_features_weight():
    import pytest

    weights = _load("feature_weights")
    assert weights.weighted_scale((1.0, 1.0), ("x", "y"), "y", 2.0) == (1.0, 2.0)
    with pytest.raises(ValueError, match="no feature 'z'; its features: x, y"):
        weights.weighted_scale((1.0, 1.0), ("x", "y"), "z", 2.0)
    with pytest.raises(ValueError, match="must be > 0"):
        weights.weighted_scale((1.0, 1.0), ("x", "y"), "y", 0.0)


def test_the_base_table_sets_each_crossq_run_beside_the_sac_run_of_its_task_and_seed(tmp_path, monkeypatch):
    tables = _load("results_tables")
    monkeypatch.setattr(tables, "RESULTS", tmp_path)
    columns = "timesteps,success_demo,success_sigma,success_full,mean_return,sigma,wall_time\n"
    runs = {"door_open_ds05fc08_s0": ["5000,0.9,0,0.5,-50,0,60", "10000,0.9,0,0.8,-20,0,120"],
            "door_open_crossq_ds05fc08_s0": ["5000,0.2,0,0.1,-50,0,100", "10000,0.8,0,0.4,-50,0,200"],
            "door_open_ds05fc08_s1": ["5000,0.9,0,0.9,-50,0,60"]}  # no CrossQ run of seed 1: no rows
    runs_lift = {"rs_lift_ds05fc08_advance_notask_s2": ["5000,0.9,0,0.6,-50,0,60"],  # its bar is 0.6
                 "rs_lift_crossq_ds05fc08_advance_s2": ["5000,0.9,0,0.5,-50,0,60"]}
    for folder, rows in {**runs, **runs_lift}.items():
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "evaluations.csv").write_text(columns + "\n".join(rows) + "\n")
    sac, crossq, lift_sac, lift_crossq = (line.split(" | ") for line in tables.base_table().splitlines()[2:])
    assert sac[:10] == ["| door-open (0.8)", "0", "SAC", "10k", "10k", "2", "5k", "1", "0.80", "83"]
    assert crossq[:10] == ["| door-open (0.8)", "0", "CrossQ", "10k", "not in 10k", "-", "10k", "3", "0.40", "50"]
    assert lift_sac[:5] == ["| rs-lift (0.6)", "2", "SAC", "5k", "5k"]
    assert lift_crossq[:5] == ["| rs-lift (0.6)", "2", "CrossQ", "5k", "not in 5k"]


def test_the_throughput_benchmark_measures_wayex_on_crossq_at_each_critic_width_asked_for():
    import pytest
    import torch as th

    from wayex.algorithms import WayExCrossQ

    throughput = _load("throughput")
    assert throughput.algorithms(False, crossq_widths=(256, 1024))[-2:] == ("wayex-crossq-256", "wayex-crossq-1024")
    assert throughput.algorithms(False) == throughput.ALGOS
    pytest.importorskip("metaworld")
    model, _, rewarder = throughput.build("wayex-crossq-32", batch=8, buffer_size=64, warmup=10, device="cpu")
    assert isinstance(model, WayExCrossQ) and rewarder is not None
    widths = {layer.out_features for layer in model.critic.modules() if isinstance(layer, th.nn.Linear)}
    assert widths == {32, 1}
    assert 256 in {layer.out_features for layer in model.actor.modules() if isinstance(layer, th.nn.Linear)}
