from __future__ import annotations

import numpy as np
import pytest

from wayex.demo import Demonstration, load_demos, save_demos
from wayex.errors import DemoError


def demo(states: np.ndarray | None = None, **kw) -> Demonstration:
    states = np.arange(12, dtype=float).reshape(4, 3) if states is None else states
    return Demonstration(states=states, feature_names=("a", "b", "c"), task_id="toy", placement=np.zeros(2), **kw)


def test_round_trip_several_demos(tmp_path):
    first = demo(actions=np.ones((3, 2)), seed=3, source="x")
    second = demo(np.zeros((6, 3)), actions=np.zeros((5, 2)), seed=4, source="y")
    path = tmp_path / "d.npz"
    save_demos(path, [first, second])
    loaded = load_demos(path, task_id="toy", feature_names=("a", "b", "c"))
    assert [d.num_states for d in loaded] == [4, 6]
    np.testing.assert_array_equal(loaded[0].states, first.states)
    np.testing.assert_array_equal(loaded[1].actions, second.actions)
    assert loaded[0].seed == 3 and loaded[1].source == "y" and loaded[0].feature_names == ("a", "b", "c")


def test_from_states_checks_a_registered_task():
    with pytest.raises(DemoError, match="door-open.*7 features"):
        Demonstration.from_states(np.zeros((5, 3)), task="door-open")
    ok = Demonstration.from_states(np.zeros((5, 7)), task="door-open")
    assert ok.feature_names[0] == "hand_minus_handle_x"


@pytest.mark.parametrize(
    "states, message",
    [
        (np.zeros(5), "rank 1"),
        (np.zeros((1, 3)), "at least 2 states"),
        (np.array([[0.0, 1.0, np.nan], [0, 0, 0]]), "NaN or inf"),
        (np.array([[0.0, 1.0, np.inf], [0, 0, 0]]), "NaN or inf"),
    ],
)
def test_constructor_rejects_bad_states(states, message):
    with pytest.raises(DemoError, match=message):
        demo(states)


def test_simulator_states_round_trip_and_are_validated(tmp_path):
    first = demo(simulator_states=np.arange(20, dtype=float).reshape(4, 5))
    second = demo(np.zeros((6, 3)), simulator_states=np.ones((6, 5)))
    save_demos(tmp_path / "d.npz", [first, second])
    loaded = load_demos(tmp_path / "d.npz")
    np.testing.assert_array_equal(loaded[0].simulator_states, first.simulator_states)
    np.testing.assert_array_equal(loaded[1].simulator_states, second.simulator_states)
    save_demos(tmp_path / "mixed.npz", [first, demo()])  # one demo without: the file keeps none
    assert all(d.simulator_states is None for d in load_demos(tmp_path / "mixed.npz"))
    with pytest.raises(DemoError, match="simulator_states must have shape"):
        demo(simulator_states=np.zeros((3, 5)))
    with pytest.raises(DemoError, match="NaN"):
        demo(simulator_states=np.full((4, 5), np.nan))


def test_actions_must_have_one_row_per_transition():
    with pytest.raises(DemoError, match="actions must have shape"):
        demo(actions=np.zeros((4, 2)))


def test_load_missing_file(tmp_path):
    with pytest.raises(DemoError, match="does not exist.*wayex demo record"):
        load_demos(tmp_path / "nope.npz")


def test_load_not_an_npz(tmp_path):
    path = tmp_path / "bad.npz"
    path.write_text("hello")
    with pytest.raises(DemoError, match="not a wayex demonstration file"):
        load_demos(path)


def test_load_missing_keys(tmp_path):
    path = tmp_path / "partial.npz"
    np.savez(path, states=np.zeros((3, 3)))
    with pytest.raises(DemoError, match="lacks the keys lengths"):
        load_demos(path)


def _write_raw(path, **overrides):
    save_demos(path, [demo()])
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(overrides)
    np.savez(path, **arrays)


def test_load_wrong_rank(tmp_path):
    path = tmp_path / "rank.npz"
    _write_raw(path, states=np.zeros(4))
    with pytest.raises(DemoError, match="rank 1"):
        load_demos(path)


def test_load_too_few_states(tmp_path):
    path = tmp_path / "short.npz"
    _write_raw(path, states=np.zeros((1, 3)), lengths=np.array([1]))
    with pytest.raises(DemoError, match="at least 2 states"):
        load_demos(path)


def test_load_nan(tmp_path):
    path = tmp_path / "nan.npz"
    states = np.zeros((4, 3))
    states[2, 1] = np.nan
    _write_raw(path, states=states)
    with pytest.raises(DemoError, match="NaN or inf \\(first at row 2\\)"):
        load_demos(path)


def test_load_feature_count_mismatch(tmp_path):
    path = tmp_path / "d.npz"
    save_demos(path, [demo()])
    with pytest.raises(DemoError, match="has 7 features.*have 3"):
        load_demos(path, feature_names=tuple("abcdefg"))


def test_load_wrong_task(tmp_path):
    path = tmp_path / "d.npz"
    save_demos(path, [demo()])
    with pytest.raises(DemoError, match="'toy', not 'door-open'"):
        load_demos(path, task_id="door-open")


def test_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "d.npz"
    save_demos(path, [demo()])
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        save_demos(path, [demo(np.zeros((5, 3)))])
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]


def test_from_states_builds_a_demo_that_survives_a_file(tmp_path):
    states = np.linspace(0.0, 1.0, 35).reshape(5, 7)
    made = Demonstration.from_states(states, task="door-open", placement=[0.0, 0.9, 0.15], actions=np.ones((4, 4)), seed=7)
    assert made.task_id == "door-open" and made.source == "user" and made.seed == 7 and made.success
    assert made.feature_names[-1] == "gripper_opening" and made.states.dtype == np.float64
    save_demos(tmp_path / "mine.npz", [made])
    (loaded,) = load_demos(tmp_path / "mine.npz", task_id="door-open", feature_names=made.feature_names)
    np.testing.assert_array_equal(loaded.states, states)
    np.testing.assert_array_equal(loaded.placement, [0.0, 0.9, 0.15])
    assert loaded.actions.shape == (4, 4) and loaded.seed == 7 and loaded.source == "user"


def test_from_states_of_an_unregistered_task_takes_names_as_given():
    assert Demonstration.from_states([[0.0, 1.0], [1.0, 2.0]], task="my-env").feature_names == ("f0", "f1")
    named = Demonstration.from_states(np.zeros((2, 2)), task="my-env", feature_names=("dx", "dy"), source="lab")
    assert named.feature_names == ("dx", "dy") and named.source == "lab"
    with pytest.raises(DemoError, match="2 feature columns but 3 feature names"):
        Demonstration.from_states(np.zeros((2, 2)), task="my-env", feature_names=("a", "b", "c"))


@pytest.mark.parametrize(
    "states, kwargs, message",
    [
        (np.zeros(7), {}, "rank 1"),
        (np.zeros((2, 3, 7)), {}, "rank 3"),
        (np.zeros((1, 7)), {}, "at least 2 states"),
        ([[0.0] * 7, [0.0] * 6], {}, "numeric array of shape"),
        ([["a"] * 7, ["b"] * 7], {}, "numeric array of shape"),
        (np.array([[0.0] * 6 + [np.nan], [0.0] * 7]), {}, "NaN or inf \\(first at row 0\\)"),
        (np.array([[0.0] * 7, [0.0] * 6 + [np.inf]]), {}, "NaN or inf \\(first at row 1\\)"),
        (np.zeros((3, 6)), {}, "'door-open' has 7 features \\(hand_minus_handle_x.*the states have 6 columns"),
        (np.zeros((3, 7)), {"feature_names": tuple("abcdefg")}, "names its features hand_minus_handle_x"),
        (np.zeros((3, 7)), {"placement": np.zeros(2)}, "placement of 3 entries \\(door_x, door_y, door_z\\), got 2"),
        (np.zeros((3, 7)), {"placement": [0.0, np.nan, 0.0]}, "placement contain NaN"),
        (np.zeros((3, 7)), {"actions": np.zeros((3, 4))}, "actions must have shape \\(T=2, A\\)"),
        (np.zeros((3, 7)), {"seed": -1}, "seed must be an int >= 0"),
        (np.zeros((3, 7)), {"seed": 1.5}, "seed must be an int >= 0"),
    ],
)
def test_from_states_rejects_bad_input(states, kwargs, message):
    with pytest.raises(DemoError, match=message):
        Demonstration.from_states(states, task="door-open", **kwargs)
