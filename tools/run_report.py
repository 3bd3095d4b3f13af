"""What a finished run leaves besides its logs: scores.json (tools.scoring), the scores in
summary.json (and for a pumping run how many of the paper's calibration targets it met,
tools.calibration), and the figures (tools.run_figures). The same for ``awe-sitl run`` and for each run of
a sweep."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from awe_core.params import Params
from tools.calibration import check_run, tally
from tools.run_folder import write_json
from tools.run_log import RUN_LOG, read_run_log
from tools.scoring import Score, score_run, scores_summary


def score_folder(folder: Path, summary: dict[str, Any], params: Params) -> list[Score]:
    """Score the run in ``folder`` (from its log.parquet), write scores.json and add the scores'
    summary to ``summary`` (in place). No run log (the run died early): no scores."""
    if not (folder / RUN_LOG).exists():
        return []
    log = read_run_log(folder)
    scores = score_run(log, summary, params)
    write_json(folder / "scores.json", {"scores": [s.as_dict() for s in scores]})
    summary.update(scores_summary(scores))
    if summary.get("job") == "pumping":  # the paper's targets, as `awe-sitl calibration` has them
        met, applicable, missed = tally(check_run(log, summary, params))
        summary["calibration_targets_met"] = f"{met} of {applicable}"
        summary["calibration_targets_missed"] = missed
    return scores


def finish_run(
    folder: Path, summary: dict[str, Any], params: Params, plots: bool = True
) -> list[Score]:
    """Scores (scores.json, summary) and, with ``plots``, every figure of the run."""
    scores = score_folder(folder, summary, params)
    if plots and (folder / RUN_LOG).exists():
        from tools.run_figures import plot_run

        plot_run(folder)
    return scores
