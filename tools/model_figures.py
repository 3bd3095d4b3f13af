"""Figures of the plant model for docs/model.md (``python -m tools.model_figures`` redraws them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from awe_core.params import Params
from sim.tether import tether_tension

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"


def plot_tether_law(params: Params, path: Path) -> Path:
    """Tether force against absolute elongation (several lengths) and relative elongation
    (the smooth law beside the piecewise-linear one), as the paper's figure F:Tether_e_k."""
    t = params.tether
    k = t.breaking_force / t.max_elongation

    def law(eps: np.ndarray) -> np.ndarray:
        return np.array(
            [
                tether_tension(
                    e, 0.0, t.breaking_force, t.max_elongation, t.smoothing_elongation, 0.0
                )
                for e in eps
            ]
        )

    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    for length in (5.0, 100.0, 500.0):
        dl = np.linspace(-0.3 * t.max_elongation * length, t.max_elongation * length, 400)
        ax1.plot(dl, law(dl / length), label=f"L = {length:.0f} m")
    ax1.set_xlabel("absolute elongation d - L [m]")
    ax1.set_ylabel("tether force [N]")
    ax1.set_title("(a) force vs absolute elongation")
    eps0 = t.smoothing_elongation
    eps = np.linspace(-6 * eps0, 6 * eps0, 400)
    ax2.plot(eps * 100, law(eps), label="smooth law (eq. stiffness2)")
    ax2.plot(eps * 100, np.maximum(0.0, k * eps), "k--", lw=1, label="max(0, k eps) (eq. tether)")
    ax2.axvline(eps0 * 100, color="grey", ls=":", lw=1, label=f"eps_0 = {eps0:g}")
    ax2.set_xlabel("relative elongation eps [%]")
    ax2.set_ylabel("tether force [N]")
    ax2.set_title("(b) near zero elongation")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"Tether force law: F_max = {t.breaking_force:.0f} N at eps_max = {t.max_elongation:g}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def main() -> None:
    FIGURES.mkdir(parents=True, exist_ok=True)
    print(plot_tether_law(Params(), FIGURES / "tether_force_law.png"))


if __name__ == "__main__":
    main()
