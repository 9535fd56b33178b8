"""Benchmark on robosuite Door (Panda, no latch): WayEx against SAC on the sparse reward alone (SAC (S)).

Same seeds, same budget, one demo per seed (recorded with wayex's scripted robosuite controller
from placement seed = run seed). The machinery is ``benchmarks/single_demo.py``; each cell is a
``wayex train rs-door`` run folder.

    python benchmarks/rs_door.py --steps 40000 --seeds 0 1 --workers 2      # issue 3: WayEx vs SAC (S)
    python benchmarks/rs_door.py --steps 1500 --seeds 0 --name rs_door_smoke  # does it run

Extra ``wayex train`` options go after ``--``; they reach every cell, so give only options that
every variant takes.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from single_demo import main  # noqa: E402  (a sibling script, not a package)

if __name__ == "__main__":
    main(task="rs-door", default_steps=40_000, default_variants=["wayex-bound", "sac-sparse"],
         default_name="rs_door", description=__doc__)
