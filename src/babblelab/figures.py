"""The paper's figures, drawn from exactly the numbers of the report's stats.json or a simulation summary.

Shared by the analysis, the simulator and the fit, which all stand on it.

Each figure is saved as a 300 dpi PNG and an SVG whose text is real text (``svg.fonttype``
"none": selectable, editable, searchable). Titles carry no data labels: simulated data get a
"SIMULATED" mark in the figure's corner and say so in the report's caption, so a figure can be
published with its own caption. SVGs are written without a date and with a fixed hash salt, so
the same data give the same file.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the backend must be chosen before pyplot loads
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

plt.rcParams["svg.hashsalt"] = "babblelab"
plt.rcParams["svg.fonttype"] = "none"
DPI = 300
COLOURS = ("#0b6e99", "#c2410c", "#15803d", "#7e22ce", "#a16207", "#be123c")
_DASHES = ("-", "--", "-.", ":")  # equal counts of two conditions stay visible on top of each other


def mark_simulated(figure, simulated: bool) -> None:
    """The corner mark of a figure drawn from simulated data (the caption says it too)."""
    if simulated:
        figure.text(0.995, 0.995, "SIMULATED", ha="right", va="top", fontsize=8, fontweight="bold",
                    color="#7c2d12", bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "edgecolor": "#7c2d12"})


def save(figure, stem: Path) -> list[Path]:
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    figure.savefig(paths[0], dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    figure.savefig(paths[1], bbox_inches="tight", metadata={"Date": None, "Creator": None})
    plt.close(figure)
    return paths


def _values(values) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in values], dtype=float)


def _band(curve: dict, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 95 % interval of the mean: stored limits, else t interval from SD and n (simulator curves)."""
    if "ci95_low" in curve:
        return _values(curve["ci95_low"]), _values(curve["ci95_high"])
    # Student's t quantile straight from scipy.special (what scipy.stats.t.ppf computes, to the
    # bit): importing scipy.stats would take most of a simulation's plotting time.
    from scipy.special import stdtrit

    n, sd = np.asarray(curve["n_running"], float), _values(curve["sd"])
    with np.errstate(invalid="ignore", divide="ignore"):
        half = stdtrit(np.maximum(n - 1, 1), 0.975) * sd / np.sqrt(n)
    return mean - half, mean + half


def plot_mar_curves(curves: dict, simulated: bool, stem: Path, window: int = 5, criterion: float = 0.9) -> list[Path]:
    """Fig. 3: mean MAR per condition with its 95 % interval, over the sessions still running
    (left, with their count below) and with each ended session's last MAR carried forward
    (right, when the curves carry it), so sessions that stop early do not bias the average."""
    carried = all("carried" in c for c in curves.values()) and bool(curves)
    columns = 2 if carried else 1
    figure, axes = plt.subplots(2, columns, figsize=(6.5 * columns, 5.2), sharex=True, squeeze=False,
                                gridspec_kw={"height_ratios": [3, 1]})
    panels = [(axes[0, 0], axes[1, 0], lambda c: c, "sessions still running")]
    if carried:
        panels.append((axes[0, 1], axes[1, 1], lambda c: c["carried"], "ended sessions carried forward"))
    for top, bottom, pick, heading in panels:
        for index, (colour, (condition, curve)) in enumerate(zip(COLOURS * 4, curves.items())):
            data = pick(curve)
            x, mean = np.array(data["iteration"]), _values(data["mean"])
            low, high = _band(data, mean)
            label = curve.get("label", condition)
            top.plot(x, mean, color=colour, marker="o", markersize=2.5, linewidth=1.4, label=label)
            top.fill_between(x, np.clip(low, -1, 1), np.clip(high, -1, 1), color=colour, alpha=0.18, linewidth=0)
            counts = data["n_running"] if "n_running" in data else data["n_ended"]
            bottom.step(x, counts, where="mid", color=colour, linewidth=1.4, linestyle=_DASHES[index % 4])
        top.axhline(criterion, color="grey", linestyle=":", linewidth=1,
                    label=f"convergence criterion ({criterion:g})" if top is axes[0, 0] else None)
        top.set_ylim(-1.05, 1.05)
        top.set_title(heading, fontsize=10)
        top.set_ylabel(f"MAR (m = {window}), mean and 95 % CI")
        bottom.set_xlabel("iteration")
        bottom.set_ylim(bottom=0)
        bottom.yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1, 0].set_ylabel("sessions\nrunning")
    if carried:
        axes[1, 1].set_ylabel("sessions\nended")
    axes[0, 0].legend(loc="lower right", fontsize=8, frameon=False)
    mark_simulated(figure, simulated)
    figure.tight_layout()
    return save(figure, stem)


def plot_sam(sam: dict, dimensions: tuple[str, ...], simulated: bool, stem: Path) -> list[Path]:
    """Fig. 4: SAM mean ± SE per dimension, one bar per condition plus the pooled bar."""
    figure, axes = plt.subplots(figsize=(7, 4))
    groups = list(sam)
    width = 0.8 / max(len(groups), 1)
    for index, (colour, group) in enumerate(zip(COLOURS * 4, groups)):
        means = _values([sam[group][d]["mean"] for d in dimensions])
        errors = np.nan_to_num(_values([sam[group][d]["se"] for d in dimensions]))
        positions = np.arange(len(dimensions)) + (index - (len(groups) - 1) / 2) * width
        bar_colour = "#555555" if group == "pooled" else colour
        axes.bar(positions, np.nan_to_num(means), width, yerr=errors, capsize=3, color=bar_colour, label=group)
    if all(sam[group][d]["n"] == 0 for group in groups for d in dimensions):
        axes.text(0.5, 0.5, "no questionnaire answers", transform=axes.transAxes, ha="center", va="center")
    axes.set_xticks(np.arange(len(dimensions)), dimensions)
    axes.set_ylim(0, 5.5)
    axes.set_ylabel("rating (1–5), mean ± SE")
    axes.legend(fontsize=8, frameon=False)
    axes.set_title("Self-Assessment Manikin", fontsize=10)
    mark_simulated(figure, simulated)
    return save(figure, stem)


def plot_survival(curves: dict, simulated: bool, stem: Path, criterion: float = 0.9) -> list[Path]:
    """Kaplan–Meier curves of time to MAR ≥ 0.9 with 95 % bands; + marks censored sessions."""
    figure, axes = plt.subplots(figsize=(7, 4))
    for colour, (condition, km) in zip(COLOURS * 4, curves.items()):
        time, survival = np.array(km["time"]), _values(km["survival"])
        axes.step(time, survival, where="post", color=colour, label=f"{km.get('label', condition)} (n = {km['n']})")
        axes.fill_between(time, _values(km["ci_lower"]), _values(km["ci_upper"]), step="post",
                          color=colour, alpha=0.15, linewidth=0)
        censored = np.array(km["censored"]) > 0
        axes.plot(time[censored], survival[censored], "+", color=colour, markersize=9)
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel("iteration")
    axes.set_ylabel("proportion not yet converged")
    axes.legend(fontsize=8, frameon=False)
    axes.set_title(f"Time to convergence (MAR ≥ {criterion:g}), Kaplan–Meier", fontsize=10)
    mark_simulated(figure, simulated)
    return save(figure, stem)
