"""Minari import/export: an exact round trip, foreign datasets through the task's features, errors."""

from __future__ import annotations

import json
import re
import sys

import gymnasium as gym
import numpy as np
import pytest

minari = pytest.importorskip("minari")

from minari.data_collector import EpisodeBuffer  # noqa: E402

from wayex.datasets import export_minari, import_minari  # noqa: E402
from wayex.datasets.minari import METADATA_KEY  # noqa: E402
from wayex.demo import Demonstration  # noqa: E402
from wayex.errors import DemoError, WayexError  # noqa: E402
from wayex.experts import record_demos  # noqa: E402
from wayex.tasks.metaworld import door_open_features  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.filterwarnings("ignore::UserWarning")]

FIELDS = ("states", "observations", "actions", "placement", "simulator_states")


@pytest.fixture(autouse=True)
def datasets_path(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


@pytest.fixture(scope="module")
def demos() -> list[Demonstration]:
    return record_demos("door-open", episodes=2, seed=0)


def assert_same(a: Demonstration, b: Demonstration) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), name
    assert (a.task_id, a.feature_names, a.seed, a.source, a.success) == (b.task_id, b.feature_names, b.seed, b.source, b.success)


def test_round_trip_is_exact(demos, datasets_path):
    path = export_minari(demos, "wayex/door-open-v0")
    assert path == datasets_path / "wayex" / "door-open-v0"
    assert "wayex/door-open-v0" in minari.list_local_datasets()
    assert not [p.name for p in datasets_path.iterdir() if p.name.startswith(".")]  # no staging folder left
    back = import_minari("wayex/door-open-v0")
    assert len(back) == 2
    for a, b in zip(demos, back, strict=True):
        assert_same(a, b)
    # Minari's own view: wayex's reward convention and the metadata the round trip rests on
    dataset = minari.load_dataset("wayex/door-open-v0")
    episode = dataset[0]
    assert episode.rewards[-1] == 0.0 and np.all(episode.rewards[:-1] == -1.0)
    assert episode.terminations[-1] and not episode.truncations.any()
    meta = json.loads((path / "data" / "metadata.json").read_text())[METADATA_KEY]
    assert meta["task_id"] == "door-open" and meta["episodes"][1]["seed"] == 1


def test_failed_export_leaves_nothing(demos, datasets_path, monkeypatch):
    original = minari.create_dataset_from_buffers

    def half_then_fail(*args, **kwargs):
        original(*args, **kwargs)
        raise OSError("disk full")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        export_minari(demos, "broken-v0")
    assert not (datasets_path / "broken-v0").exists()
    assert not [p.name for p in datasets_path.iterdir() if p.name.startswith(".")]
    with pytest.raises(DemoError, match="no local Minari dataset 'broken-v0'"):
        import_minari("broken-v0")


def test_only_successful_episodes_unless_told(demos):
    failed = Demonstration(**{**demos[1].__dict__, "success": False})
    export_minari([failed, demos[0]], "mixed-v0")
    kept = import_minari("mixed-v0")
    assert len(kept) == 1
    assert_same(kept[0], demos[0])
    both = import_minari("mixed-v0", successful_only=False)
    assert [d.success for d in both] == [False, True]
    assert_same(both[0], failed)
    assert len(import_minari("mixed-v0", successful_only=False, episodes=1)) == 1
    with pytest.raises(DemoError, match="1 successful episode\\(s\\), asked for 2"):
        import_minari("mixed-v0", episodes=2)
    with pytest.raises(DemoError, match="of 'door-open', not 'rs-lift'"):
        import_minari("mixed-v0", task="rs-lift")


def _foreign(dataset_id: str, buffers: list[EpisodeBuffer], width: int) -> None:
    """A dataset made with Minari's own API, as another project would: no wayex metadata."""
    minari.create_dataset_from_buffers(
        dataset_id=dataset_id,
        buffer=buffers,
        observation_space=gym.spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32),
        algorithm_name="someone-else",
        author="someone",
        author_email="someone@example.org",
        code_permalink="https://example.org",
        description="not from wayex",
    )


def _episode(observations: np.ndarray, actions: np.ndarray, *, terminated: bool, infos: dict | None = None) -> EpisodeBuffer:
    steps = len(actions)
    end = np.arange(steps) == steps - 1
    return EpisodeBuffer(
        observations=observations.astype(np.float32),
        actions=actions.astype(np.float32),
        rewards=np.zeros(steps).tolist(),
        terminations=(end & terminated).tolist(),
        truncations=(end & (not terminated)).tolist(),
        infos=infos,
    )


def test_foreign_dataset_gets_the_tasks_features(demos):
    first, second = demos
    # Meta-World style: the episode runs on past success and says so in info["success"], one per state
    extra = 5
    observations = np.concatenate([second.observations, np.repeat(second.observations[-1:], extra, axis=0)])
    actions = np.concatenate([second.actions, np.zeros((extra, 4))])
    success = np.zeros(len(observations), dtype=np.float64)
    success[second.num_states - 1 :] = 1.0
    buffers = [
        _episode(first.observations, first.actions, terminated=True),  # success by termination, no infos
        _episode(observations, actions, terminated=False, infos={"success": success}),
        _episode(first.observations[:21], first.actions[:20], terminated=False),  # a time-out: not a success
    ]
    _foreign("other/door-open-v0", buffers, width=39)
    with pytest.raises(DemoError, match="not written by wayex: name the task"):
        import_minari("other/door-open-v0")
    got = import_minari("other/door-open-v0", task="door-open")
    assert [d.num_states for d in got] == [first.num_states, second.num_states]  # the second cut at its first success
    for demo, recorded in zip(got, demos, strict=True):
        assert demo.task_id == "door-open" and demo.feature_names == recorded.feature_names
        assert demo.placement is None and demo.source == "minari:other/door-open-v0" and demo.success
        expected = np.stack([door_open_features(obs) for obs in demo.observations])
        np.testing.assert_array_equal(demo.states, expected)
        # the recording computed its features before the float32 observations were stored
        np.testing.assert_allclose(demo.states, recorded.states, atol=1e-6)
        np.testing.assert_allclose(demo.actions, recorded.actions, atol=1e-7)
    everything = import_minari("other/door-open-v0", task="door-open", successful_only=False)
    assert [d.success for d in everything] == [True, True, False] and everything[2].num_states == 21


def test_foreign_observation_width_must_match_the_task(demos):
    first = demos[0]
    _foreign("narrow-v0", [_episode(first.observations[:, :10], first.actions, terminated=True)], width=10)
    with pytest.raises(DemoError, match="width 10, task 'door-open' has 39"):
        import_minari("narrow-v0", task="door-open")


def test_missing_dataset_names_the_variable(datasets_path):
    with pytest.raises(DemoError, match=f"no local Minari dataset .nowhere-v0.*MINARI_DATASETS_PATH is {re.escape(str(datasets_path))}"):
        import_minari("nowhere-v0", task="door-open")


def test_export_refuses_demos_without_actions_and_bad_targets(demos):
    states_only = Demonstration.from_states(np.zeros((3, 7)), task="door-open")
    with pytest.raises(DemoError, match="demonstration 1 of 'door-open' has no observations or actions"):
        export_minari([demos[0], states_only], "wayex/states-v0")
    with pytest.raises(DemoError, match="nothing to export"):
        export_minari([], "wayex/empty-v0")
    with pytest.raises(DemoError, match="not a Minari dataset id"):
        export_minari(demos, "no spaces allowed")
    export_minari(demos[:1], "twice-v0")
    with pytest.raises(DemoError, match="'twice-v0' already exists"):
        export_minari(demos[:1], "twice-v0")


def test_without_minari_says_how_to_install(monkeypatch, demos):
    monkeypatch.setitem(sys.modules, "minari", None)  # what an install without the extra looks like
    with pytest.raises(WayexError, match="pip install wayex\\[minari\\]"):
        import_minari("any-v0")
    with pytest.raises(WayexError, match="pip install wayex\\[minari\\]"):
        export_minari(demos, "any-v0")
