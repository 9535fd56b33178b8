"""Benchmark on Meta-World door-open: WayEx (each target reading) against the paper's baselines.

Same seeds, same budget, one demo per seed (recorded with the scripted policy from placement seed
= run seed; the baselines that read demo transitions get that same demo). The machinery is
``benchmarks/single_demo.py``; each cell is a ``wayex train door-open`` run folder.

    python benchmarks/door_open.py --steps 60000 --seeds 0 1 2 --workers 2          # issue 2: readings vs SAC (S)
    python benchmarks/door_open.py --name door_open_baselines --steps 20000 --seeds 0 \
        --variants wayex-bound sac-sparse sac-dense her sac-rb sac-mcac awac awac-mcac   # every method

Runs take ~30 env-steps/s each with two in parallel on a 2-core CPU (one torch thread each).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from single_demo import main  # noqa: E402  (a sibling script, not a package)

if __name__ == "__main__":
    main(task="door-open", default_steps=60_000, default_variants=["wayex-bound", "wayex-paper", "sac-sparse"],
         default_name="door_open", description=__doc__)
