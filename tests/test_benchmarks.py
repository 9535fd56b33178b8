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
