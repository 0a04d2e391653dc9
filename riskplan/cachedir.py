"""riskplan's cache directory: the user's cache directory for riskplan, or
``RISKPLAN_CACHE_DIR``. The compile cache keeps its entries at the top, the Monte Carlo's
compiled kernels in ``native/``."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    override = os.environ.get("RISKPLAN_CACHE_DIR")
    if override:
        return Path(override)
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("riskplan"))
