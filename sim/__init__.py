"""The plant: drone rigid body, propellers, aerodynamics, tether, winch drum, wind, ground contact.

Pure code only (state, inputs, parameters, dt -> state); no sockets, no clock, no files except the
packaged coefficient table. The compiled kernels are cached on disk; the cache folder is keyed by a
hash of this package's sources, because numba's own cache does not notice edits to a called function
that lives in another module.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def _set_numba_cache_dir() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    here = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for src in sorted(here.glob("*.py")):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "awe-sitl" / f"numba-{digest.hexdigest()[:16]}")
    if "numba" in sys.modules:  # numba read its configuration already: make it read it again
        from numba.core import config

        config.reload_config()


_set_numba_cache_dir()
