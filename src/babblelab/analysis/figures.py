"""The paper's figures, drawn from exactly the numbers written to stats.json.

Each figure is saved as PNG and SVG (``<stem>.png``, ``<stem>.svg``). Simulated data says
"SIMULATED" in every title. SVGs are written without a date and with a fixed hash salt, so the
same data give the same file.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

plt.rcParams["svg.hashsalt"] = "babblelab"
_COLOURS = ("#0b6e99", "#c2410c", "#15803d", "#7e22ce", "#a16207", "#be123c")


def _title(text: str, simulated: bool) -> str:
    return f"SIMULATED: {text}" if simulated else text


def save(figure, stem: Path) -> list[Path]:
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    figure.savefig(paths[0], dpi=130, bbox_inches="tight", metadata={"Software": None})
    figure.savefig(paths[1], bbox_inches="tight", metadata={"Date": None, "Creator": None})
    plt.close(figure)
    return paths


def _values(values) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in values], dtype=float)


def plot_mar_curves(curves: dict, simulated: bool, stem: Path) -> list[Path]:
    """Fig. 3: mean MAR ±1 SD per condition, with the sessions still running below."""
    figure, (top, bottom) = plt.subplots(
        2, 1, figsize=(7.5, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    for colour, (condition, curve) in zip(_COLOURS * 4, curves.items()):
        x, mean, sd = np.array(curve["iteration"]), _values(curve["mean"]), np.nan_to_num(_values(curve["sd"]))
        top.plot(x, mean, color=colour, marker="o", markersize=3, label=condition)
        top.fill_between(x, mean - sd, mean + sd, color=colour, alpha=0.2, linewidth=0)
        bottom.step(x, curve["n_running"], where="mid", color=colour, label=condition)
    top.axhline(0.9, color="grey", linestyle=":", linewidth=1, label="convergence (0.9)")
    top.set_ylabel("MAR (m = 5), mean ± 1 SD")
    top.set_ylim(-1.05, 1.05)
    top.legend(loc="lower right", fontsize=8)
    top.set_title(_title("Fig. 3: moving average of rewards per condition", simulated))
    bottom.set_ylabel("sessions\nrunning")
    bottom.set_xlabel("iteration")
    bottom.set_ylim(bottom=0)
    return save(figure, stem)


def plot_sam(sam: dict, dimensions: tuple[str, ...], simulated: bool, stem: Path) -> list[Path]:
    """Fig. 4: SAM mean ± SE per dimension, one bar per condition plus the pooled bar."""
    figure, axes = plt.subplots(figsize=(7, 4))
    groups = list(sam)
    width = 0.8 / max(len(groups), 1)
    for index, (colour, group) in enumerate(zip(_COLOURS * 4, groups)):
        means = _values([sam[group][d]["mean"] for d in dimensions])
        errors = np.nan_to_num(_values([sam[group][d]["se"] for d in dimensions]))
        positions = np.arange(len(dimensions)) + (index - (len(groups) - 1) / 2) * width
        colour = "#555555" if group == "pooled" else colour
        axes.bar(positions, np.nan_to_num(means), width, yerr=errors, capsize=3, color=colour, label=group)
    if all(sam[group][d]["n"] == 0 for group in groups for d in dimensions):
        axes.text(0.5, 0.5, "no questionnaire answers", transform=axes.transAxes, ha="center", va="center")
    axes.set_xticks(np.arange(len(dimensions)), dimensions)
    axes.set_ylim(0, 5.5)
    axes.set_ylabel("rating (1–5), mean ± SE")
    axes.legend(fontsize=8)
    axes.set_title(_title("Fig. 4: Self-Assessment Manikin", simulated))
    return save(figure, stem)


def plot_survival(curves: dict, simulated: bool, stem: Path) -> list[Path]:
    """Kaplan–Meier curves of time to MAR ≥ 0.9 with 95 % bands; + marks censored sessions."""
    figure, axes = plt.subplots(figsize=(7, 4))
    for colour, (condition, km) in zip(_COLOURS * 4, curves.items()):
        time, survival = np.array(km["time"]), _values(km["survival"])
        axes.step(time, survival, where="post", color=colour, label=f"{condition} (n = {km['n']})")
        axes.fill_between(time, _values(km["ci_lower"]), _values(km["ci_upper"]), step="post",
                          color=colour, alpha=0.15, linewidth=0)
        censored = np.array(km["censored"]) > 0
        axes.plot(time[censored], survival[censored], "+", color=colour, markersize=9)
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel("iteration")
    axes.set_ylabel("proportion not yet converged")
    axes.legend(fontsize=8)
    axes.set_title(_title("Time to convergence (MAR ≥ 0.9), Kaplan–Meier", simulated))
    return save(figure, stem)
