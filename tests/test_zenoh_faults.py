"""Zenoh loss in a lockstep run of the four processes (faults.zenoh_loss, docs/links.md): the
run goes on through the losses, every record a publisher dropped arrives at its receiver as a
LOST marker (held over, never a stall), and about the fraction asked is lost."""

from __future__ import annotations

import math
import re

from tests.conftest import make_params
from tools.run_folder import create_run_folder
from tools.stack.stack_run import run_stack
from tools.stack.testing import assert_stopped_cleanly, free_instance

LOSS = 0.05
MAX_TIME = 10.0  # s simulated: take-off under way; about 2 700 records on the six keys


def test_a_lockstep_run_goes_through_zenoh_loss(tmp_path):
    params = make_params(f"faults.zenoh_loss={LOSS}", "faults.seed=3")
    out = create_run_folder(tmp_path, "pumping", params)
    mission = ["--mission", "pumping", "--max-time", str(MAX_TIME)]
    summary, result = run_stack(out, mission, free_instance(), progress=False)
    assert result.ok, result.reason
    assert summary["duration_s"] >= MAX_TIME - 0.1
    assert_stopped_cleanly(out)  # each wrote its counts on its way out
    logs = "".join((out / "logs" / f"{n}.log").read_text() for n in ("sim", "winch", "supervisor"))
    dropped = {k: int(n) for k, n in re.findall(r"zenoh: (\S+) (\d+) dropped by the loss", logs)}
    held = {
        k: (int(r), int(n))
        for k, r, n in re.findall(r"zenoh: (\S+) (\d+) rejected (\d+) lost", logs)
    }
    # every key, the winch parameters' too (no tool tunes them here: no record, none lost)
    assert sorted(dropped) == sorted(held) and len(held) == 7
    assert held["winch/controller/params"] == (0, 0)
    for key, (rejected, lost) in held.items():
        assert rejected == 0 and lost == dropped[key], key
    # the records of the run: drive state and torque at 125 Hz, the other four at 25 Hz, and
    # the anemometer's minute before the run
    sent = MAX_TIME * (2 * 125 + 4 * 25) + params.supervisor.gust_window * 25
    total = sum(dropped.values())
    assert abs(total - LOSS * sent) < 4 * math.sqrt(sent * LOSS * (1 - LOSS)), total
