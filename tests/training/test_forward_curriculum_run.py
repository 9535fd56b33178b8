"""``--forward-share`` in a real run: the pool's episodes on Meta-World, its state file, resume."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from wayex.errors import ConfigError
from wayex.forward_curriculum import PlacementPool
from wayex.tasks import get_task
from wayex.training import resolve_config, resume_run, train
from wayex.training.curricula import FORWARD_FILE

pytestmark = pytest.mark.integration

TINY = dict(learning_starts=160, waypoint_warmup_steps=50, eval_freq=200, eval_episodes=1, eval_full_episodes=1, batch_size=32,
            net_arch=(32, 32), progress=False, buffer_size=2000, torch_threads=1)


def test_meta_world_places_an_episode_at_a_pool_placement():
    env = get_task("door-open").make_env(seed=0)
    try:
        env.set_placement("demo", env.placement_low)
        pool = env.full_placements(3, seed=5)
        assert np.all(pool >= env.placement_low) and np.all(pool <= env.placement_high)
        env.place_next(pool[1])
        env.reset(seed=0)
        assert np.allclose(env.current_placement, pool[1])
        env.reset()
        assert np.allclose(env.current_placement, env.placement_low)  # one reset only
    finally:
        env.close()


def test_pool_episodes_train_are_left_out_of_expansion_saved_and_resumed(tmp_path, monkeypatch):
    # as if the demo were solved from the first episode: every episode is the pool's
    monkeypatch.setattr(PlacementPool, "share", property(lambda self: self.config.share))
    out = tmp_path / "run"
    config = resolve_config(out=str(out), steps=400, seed=1, forward_share=1.0, forward_pool=4, keep_checkpoint=True, **TINY)
    assert config.run_name.endswith("-fc1__s1")
    train(config)
    state = json.loads((out / FORWARD_FILE).read_text())
    placements = get_task("door-open").make_env(seed=0).full_placements(4, seed=1 + 3)
    assert np.allclose(state["pool"]["placements"], placements)  # the run's seed gives the pool
    assert state["pool"]["episodes"] >= 1 and state["pool"]["window"] == []
    assert json.loads((out / "curriculum_state.json").read_text())["episodes"] == 0  # Eq. 4 counted none
    rows = list(csv.DictReader(open(out / "evaluations.csv")))
    assert {float(row["forward_share"]) for row in rows} == {1.0}  # the share as patched
    assert all(0.0 <= float(row["forward_solved"]) <= 1.0 for row in rows)
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["forward"] == {"share": 1.0, "pool": 4, "window_episodes": 10}
    resumed = resume_run(out, steps=700)
    assert resumed.resumed_from_step == 400
    assert json.loads((out / FORWARD_FILE).read_text())["pool"]["episodes"] > state["pool"]["episodes"]


def test_the_forward_curriculum_is_refused_beside_a_fixed_full_share_and_the_wayex_presets_for_wayex_alone():
    assert resolve_config().forward.share == 0.8
    assert resolve_config(preset="paper").forward is None and resolve_config(method="sac-sparse").forward is None
    assert resolve_config(expansion_full_share=0.5).forward is None  # the preset's gives way to the share given
    with pytest.raises(ConfigError, match="give one"):
        resolve_config(forward_share=0.5, expansion_full_share=0.5)
    with pytest.raises(ConfigError, match="turn it on with --forward-share"):
        resolve_config(forward_share=0, forward_pool=20)
