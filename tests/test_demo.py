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


def test_load_refuses_feature_columns_under_other_names(tmp_path):
    path = tmp_path / "d.npz"
    save_demos(path, [demo()])
    with pytest.raises(DemoError, match="feature column 1 is named 'b' where task 'toy' has 'x' \\(its features, in order: a, x, c\\)"):
        load_demos(path, feature_names=("a", "x", "c"))
    with pytest.raises(DemoError, match="feature column 0 is named 'a' where task 'toy' has 'c'"):
        demo().check_task("toy", ("c", "b", "a"))  # the same names in another order are other columns


def test_training_refuses_a_demo_with_renamed_columns_before_the_run_folder_exists(tmp_path):
    from wayex.training import resolve_config, train

    spec_names = Demonstration.from_states(np.zeros((2, 7)), task="door-open").feature_names
    renamed = tuple(f"my_{name}" for name in spec_names)
    path = tmp_path / "renamed.npz"
    states = np.linspace(0.0, 0.1, 35).reshape(5, 7)
    save_demos(path, [Demonstration(states=states, feature_names=renamed, task_id="door-open", placement=np.array([0.0, 0.9, 0.15]))])
    out = tmp_path / "run"
    # a budget of seconds: before the check, such a demo trained (and the run then could not be evaluated)
    config = resolve_config(demo=str(path), out=str(out), steps=200, learning_starts=100, eval_freq=200, eval_episodes=1,
                         eval_full_episodes=1, batch_size=32, net_arch=(32, 32), buffer_size=1000, progress=False)
    with pytest.raises(DemoError, match="feature column 0 is named 'my_hand_minus_handle_x' where task 'door-open' has 'hand_minus_handle_x'"):
        train(config)
    assert not out.exists()


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"states": np.array([["0.0", "1", "2"]] * 4)}, "states must hold numbers, but the file stores them as <U3"),
        ({"lengths": np.array([4.0])}, "lengths must hold whole numbers \\(states per demonstration\\), but the file stores them as float64"),
        ({"seeds": np.array([0.5])}, "seeds must hold whole numbers"),
        ({"successes": np.array(["yes"])}, "successes must hold true/false flags"),
        ({"successes": np.array([2])}, "successes must be true/false flags \\(0 or 1\\), got \\[2\\]"),
        ({"placements": np.array(["a", "b"])}, "placements must hold numbers"),
        ({"placements": np.zeros(2)}, "per-demonstration arrays do not all have 1 rows"),
        ({"states": np.array([[0.0, 1.0, 2.0], [0, 0, 1e200], [0, 0, 0], [0, 0, 0]])}, "states hold 1e\\+200 \\(first at row 1\\), beyond the \\+-1e\\+06"),
        ({"states": np.full((4, 3), -2e6)}, "states hold -2e\\+06 \\(first at row 0\\)"),
        ({"placements": np.array([[0.0, 1e300]])}, "placements hold 1e\\+300"),
        ({"placements": np.array([[0.0, np.inf]])}, "placements contain NaN or inf"),
        ({"actions": np.full((3, 2), 1e7)}, "actions hold 1e\\+07"),
        ({"observations": np.array([[np.nan]] * 4)}, "observations contain NaN or inf"),
        ({"simulator_states": np.full((4, 5), 1e9)}, "simulator_states hold 1e\\+09"),
        ({"meta": np.array("[1, 2]")}, "unreadable metadata \\(a JSON list, not an object\\)"),
        ({"meta": np.array('{"task_id": "toy", "feature_names": [1, 2, 3]}')}, "feature_names must be a list of strings"),
        ({"meta": np.array('{"task_id": "toy", "feature_names": ["a", "b"]}')}, "3 feature columns but 2 feature names"),
    ],
    ids=["string-states", "float-lengths", "float-seeds", "string-successes", "int-successes", "string-placements",
         "placements-1d", "huge-state", "huge-negative", "huge-placement", "inf-placement", "huge-action", "nan-observation",
         "huge-simulator-state", "meta-list", "meta-names", "meta-count"],
)
def test_load_refuses_malformed_arrays_naming_them(tmp_path, overrides, message):
    path = tmp_path / "bad.npz"
    _write_raw(path, **overrides)
    with pytest.raises(DemoError, match=message):
        load_demos(path)


def test_demonstrations_refuse_absurd_magnitudes():
    with pytest.raises(DemoError, match="states hold 1e\\+200 \\(first at row 2\\)"):
        demo(np.array([[0.0, 0, 0], [0, 0, 0], [0, 1e200, 0]]))
    with pytest.raises(DemoError, match="placement hold 5e\\+06"):
        Demonstration.from_states(np.zeros((3, 7)), task="door-open", placement=[0.0, 5e6, 0.0])
    with pytest.raises(DemoError, match="states must be a numeric array"):
        Demonstration(states=[["a", "b"], ["c", "d"]], feature_names=("x", "y"), task_id="toy")
    assert demo(np.full((4, 3), 1e6)).states.max() == 1e6  # the limit itself is a value


def _write_npy(path):
    with open(path, "wb") as handle:  # np.save given a name would add .npy to it
        np.save(handle, np.zeros(3))


def _write_object_npz(path):
    with open(path, "wb") as handle:
        np.savez(handle, states=np.array([{"a": 1}], dtype=object))


@pytest.mark.parametrize(
    "write, message",
    [
        (lambda p: p.write_text("hello"), "is not a wayex demonstration file \\(.npz\\) \\(it is not a NumPy .npz archive\\): make one with `wayex demo record TASK --out FILE`"),
        (_write_npy, "it holds a single NumPy array, as a .npy file does"),
        (_write_object_npz, "its array 'states' holds Python objects"),
    ],
    ids=["text", "npy", "objects"],
)
def test_a_file_that_is_no_demo_says_how_to_make_one(tmp_path, write, message):
    path = tmp_path / "file.npz"
    write(path)
    with pytest.raises(DemoError, match=message) as error:
        load_demos(path)
    assert "allow_pickle" not in str(error.value) and "Demonstration.from_states" in str(error.value)


def test_a_truncated_demo_file_is_called_damaged(tmp_path):
    path = tmp_path / "d.npz"
    save_demos(path, [demo()])
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(DemoError, match="is damaged \\(an .npz archive cut short or overwritten\\); record it again"):
        load_demos(path)


def test_save_refuses_a_folder_as_the_file(tmp_path):
    with pytest.raises(DemoError, match="is a folder, not a file: give the demonstration file's own path \\(--out\\), such as"):
        save_demos(tmp_path, [demo()])
    (tmp_path / "file").write_text("")
    with pytest.raises(DemoError, match="is a file, not a folder"):
        save_demos(tmp_path / "file" / "d.npz", [demo()])
