"""Benchmark on Meta-World assembly: WayEx with and without episodes from later demo states
(`--demo-starts 0.5`, a backward curriculum not in the paper), and SAC on the sparse reward
alone with the same demo starts, the control that says what the waypoint reward adds.

Same seeds, same budget, one demo per seed (recorded with the task's scripted expert from
placement seed = run seed). The machinery is ``benchmarks/single_demo.py``; each cell is a
``wayex train assembly`` run folder.

    python benchmarks/assembly.py --steps 150000 --seeds 0 --workers 2
    python benchmarks/assembly.py --steps 1500 --seeds 0 --name assembly_smoke   # does it run

Extra ``wayex train`` options go after ``--``; they reach every cell, so give only options that
every variant takes.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from single_demo import main  # noqa: E402  (a sibling script, not a package)

if __name__ == "__main__":
    main(task="assembly", default_steps=150_000, default_variants=["wayex-demo-starts", "sac-sparse-demo-starts", "wayex-bound"],
         default_name="assembly", description=__doc__)
