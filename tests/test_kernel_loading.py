"""The simulator loads (or compiles) its compiled kernels before it flies: after
``Simulator.load_kernels`` the simulation loop compiles nothing more. A plant process that compiled
inside its real-time loop froze simulated time at 0 for the half minute of a first compile while
the flight software and the ground tools ran on (seen in CI: the HIL port never read a datagram)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: In a fresh interpreter (this one may hold every kernel compiled already): the compiled
#: signatures of every kernel in sim/ after load_kernels, then after one simulated second flown
#: the way the simulator process flies (awe-sitl sim: HIL sample, drive state, truth, wind,
#: actuators, torque, log row, integration to the next controller instant).
SCRIPT = """
import importlib, json, pkgutil
import numpy as np
from numba.core.registry import CPUDispatcher
import sim
from awe_core.params import load_params
from links.hil import ActuatorControls
from links.winch import DriveCommand
from sim.simulator import Simulator

def signatures():
    n = 0
    for info in pkgutil.iter_modules(sim.__path__):
        module = importlib.import_module(f"sim.{info.name}")
        n += sum(len(f.signatures) for f in vars(module).values() if isinstance(f, CPUDispatcher))
    return n

params = load_params()
s = Simulator(params)
before = signatures()
x0 = s.x.copy()
s.load_kernels()
loaded = signatures()
untouched = bool(np.array_equal(x0, s.x)) and s.step_count == 0
hover = np.full(4, 500.0)
while s.t < 1.0:
    k = s.step_count
    s.hil_sample(); s.drive_state(); s.truth(); s.anemometer()
    s.apply_actuators(ActuatorControls.encode(s.time_usec, hover, np.zeros(3), True, params))
    s.apply_torque(DriveCommand(s.time_usec, 1.0))
    s.log_row()
    s.advance(s.schedule.next_event(k))
print(json.dumps([before, loaded, signatures(), untouched]))
"""


def test_after_load_kernels_the_simulation_compiles_nothing():
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    before, loaded, flown, untouched = json.loads(proc.stdout)
    assert before == 0  # a fresh interpreter: nothing loaded yet, so the check can fail
    assert loaded > 0
    assert flown == loaded  # the loop found every kernel it called ready
    assert untouched  # the warm-up flew a copy: the simulator still starts from its x0


@pytest.mark.parametrize("component", ["firmware", "supervisor", "winch"])
def test_only_the_simulator_loads_the_plants_kernels(component):
    """The flight software, the supervisor and the winch controller start without importing
    numba (0.3 s of CPU each, while the four processes start on the same cores): the ground
    station reads the simulator's records through sim/state_layout.py only, as it will beside a
    real drive, and `awe-sitl COMPONENT` imports that component's module alone."""
    code = (
        "import sys; from tools.cli import component_body, make_mission; "
        "from awe_core.params import load_params; "
        f"component_body({component!r}); make_mission('pumping', load_params(), True, 900.0); "
        "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith('numba.'))[:3])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_cache_folder_changes_with_every_source_a_kernel_compiles_in(tmp_path):
    """The HIL encoder freezes links/hil.py's constants and projection into its code: an edit
    there must move the kernels to a fresh cache folder, as an edit in sim/ does (numba's own
    index only watches the file that defines each kernel)."""
    from sim import cache_key, kernel_sources

    sources = kernel_sources()
    names = {p.relative_to(p.parent.parent).as_posix() for p in sources}
    assert {"links/hil.py", "awe_core/wind_profile.py", "sim/wind.py", "sim/plant.py"} <= names
    copies = []
    for i, src in enumerate(sources):
        copy = tmp_path / str(i) / src.name
        copy.parent.mkdir()
        copy.write_bytes(src.read_bytes())
        copies.append(copy)
    assert cache_key(copies) == cache_key(sources)
    hil = next(c for c in copies if c.name == "hil.py")
    hil.write_text(hil.read_text().replace("MAG_NED = (0.216,", "MAG_NED = (0.217,"))
    assert cache_key(copies) != cache_key(sources)
    # the wind compiles the profile's law in: an edit there moves the cache too
    hil.write_bytes(next(s for s in sources if s.name == "hil.py").read_bytes())
    assert cache_key(copies) == cache_key(sources)
    profile = next(c for c in copies if c.name == "wind_profile.py")
    profile.write_text(profile.read_text().replace("** shear_exponent", "** (shear_exponent)"))
    assert cache_key(copies) != cache_key(sources)
