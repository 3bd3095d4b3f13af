"""One run of a sweep, as a Dask task runs it on a worker: the mission in-process (the function
behind ``awe-sitl run --in-process``) into its own run folder, scored, and its table row returned.

The row is the task's result: only the client writes the table, keyed by run id, so a task that a
dead worker's scheduler re-runs elsewhere replaces nothing and adds nothing. The run folder is
written again by the re-run (same files, same content: the flight is deterministic).
"""

from __future__ import annotations

import traceback
from pathlib import Path
from typing import Any

from awe_core.params import Params
from tools.sweep import RunSpec, apply_overrides, table_row


def fly_one(
    spec: RunSpec,
    base: Params,
    sweep_dir: str,
    mission: str,
    max_time: float,
    plots: bool = False,
) -> dict[str, Any]:
    """Fly ``spec`` (``base`` with its overrides) into ``sweep_dir/runs/<run_id>``; returns its
    table row. A run whose flight raises gives a row marked not completed with the error."""
    from tools.cli import make_mission
    from tools.closed_loop import run_in_process
    from tools.run_folder import create_run_folder, write_json
    from tools.run_report import finish_run

    params = apply_overrides(base, spec.overrides)
    relative = f"runs/{spec.run_id}"
    out = create_run_folder(Path(sweep_dir) / relative, mission, params)
    try:
        summary = run_in_process(params, make_mission(mission, params, False, max_time), out)
        finish_run(out, summary, params, plots=plots)
    except Exception as exc:  # one bad run must not end the sweep: its row says what happened
        summary = {"completed": False, "failure": f"{type(exc).__name__}: {exc}"}
        (out / "error.txt").write_text(traceback.format_exc())
    write_json(out / "summary.json", summary)
    return table_row(spec, params, summary, relative)
