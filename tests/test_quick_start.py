"""The README's quick start: the committed run it cites is what ``wayex train door-open`` runs today."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import yaml

from wayex.training import TrainConfig, resolve_config
from wayex.training.settings import flatten

REPO = Path(__file__).resolve().parents[1]
RUN_ONLY = ("steps", "out", "progress")
"""How long the cited run trained, where it wrote and whether it drew a bar: not how it learned."""


def quick_start() -> str:
    text = (REPO / "README.md").read_text()
    return text.split("## Quick start", 1)[1].split("\n## ", 1)[0]


def test_the_quick_start_trains_door_open_with_every_default():
    assert "bash scripts/setup.sh && .venv/bin/wayex train door-open\n" in quick_start()


def test_the_run_the_quick_start_cites_has_today_s_settings_and_reaches_the_bar_within_the_default_budget():
    folder = REPO / re.search(r"\]\((docs/results/[^)]+?)/?\)", quick_start()).group(1)
    ran = flatten(TrainConfig.from_dict(yaml.safe_load((folder / "config.yaml").read_text())))
    today = flatten(resolve_config(task="door-open"))
    assert {name: ran[name] for name in ran if name not in RUN_ONLY} == {name: today[name] for name in today if name not in RUN_ONLY}
    rows = list(csv.DictReader(open(folder / "evaluations.csv")))
    reached = [int(row["timesteps"]) for row in rows if float(row["success_full"]) >= 0.8]
    assert reached and reached[0] <= today["steps"]
    assert f"reached 0.8 on the task's full start/goal distribution at {reached[0] // 1000}k steps" in " ".join(quick_start().split())
