"""Demonstrations from and to other formats: Minari datasets (the optional extra ``wayex[minari]``).

The format's package is imported only when a function is called, so ``import wayex.datasets``
works without it.
"""

from wayex.datasets.minari import export_minari, import_minari

__all__ = ["export_minari", "import_minari"]
