"""The plant: drone rigid body, propellers, aerodynamics, tether, winch drum, wind, ground contact.

Pure code only (state, inputs, parameters, dt -> state); no sockets, no clock, no files except the
packaged coefficient table. The compiled kernels are cached on disk; the cache folder is keyed by a
hash of this package's sources (and of the one outside it that a kernel compiles in), because
numba's own cache does not notice edits to a called function or a constant that lives in another
module.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

#: Sources outside this package that a kernel compiles in: the HIL encoder
#: (sim/hil_encoding.py) freezes links/hil.py's projection and field constants into its code,
#: and the wind (sim/wind.py) compiles awe_core/wind_profile.py's law.
COMPILED_FROM = ("links/hil.py", "awe_core/wind_profile.py")


def kernel_sources() -> list[Path]:
    """The files whose content the compiled kernels depend on."""
    here = Path(__file__).resolve().parent
    return sorted(here.glob("*.py")) + [here.parent / name for name in COMPILED_FROM]


def cache_key(sources: list[Path]) -> str:
    """A digest of the files' names and contents (the cache folder's name)."""
    digest = hashlib.sha1()
    for src in sources:
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    return digest.hexdigest()[:16]


def _set_numba_cache_dir() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "awe-sitl" / f"numba-{cache_key(kernel_sources())}")
    if "numba" in sys.modules:  # numba read its configuration already: make it read it again
        from numba.core import config

        config.reload_config()


_set_numba_cache_dir()
