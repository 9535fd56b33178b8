"""Benchmark on Fetch pick-and-place: WayEx against SAC on the sparse reward alone (SAC (S)).

Same seeds, same budget, one demo per seed (recorded with wayex's scripted Fetch controller from
placement seed = run seed). The machinery is ``benchmarks/single_demo.py``; each cell is a
``wayex train pick-and-place`` run folder.

    python benchmarks/pick_and_place.py --steps 40000 --seeds 0 1 2 --workers 2     # issue 3: WayEx vs SAC (S)
    python benchmarks/pick_and_place.py --steps 3000 --seeds 0 --name pick_and_place_smoke   # does it run

The paper's epoch is 40,000 steps. Extra ``wayex train`` options go after ``--`` (for example
``-- --target reward``).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from single_demo import main  # noqa: E402  (a sibling script, not a package)

if __name__ == "__main__":
    main(task="pick-and-place", default_steps=40_000, default_variants=["wayex-bound", "sac-sparse"],
         default_name="pick_and_place", description=__doc__)
