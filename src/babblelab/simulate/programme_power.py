"""Power of a DOT vs non-DOT programme, session by session, and its files (``power --out``).

For N participants per group, ``studies`` simulated studies each run both groups through the whole
programme (``simulate.programme``); in every session k, Welch's t compares the participants'
outcomes of that session. A clinic reads off after how many sessions, and with how many people, a
difference would show. Everything here is SIMULATED, and its files say so.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from babblelab.simulate.programme import (
    Attendance,
    Forgetting,
    programme_inputs,
    run_programme_batch,
    session_outcomes,
)

POWER_OUTCOMES = ("early_accuracy", "human_accuracy", "terminal_accuracy", "retention_accuracy")
OUTCOME_TITLES = {"early_accuracy": "first trials", "human_accuracy": "human accuracy",
                  "terminal_accuracy": "terminal accuracy", "retention_accuracy": "retention probes"}


def programme_power(design, n_values: list[int], alpha: float, forgetting: Forgetting,
                    attendance: Attendance = Attendance(), target: float = 0.8) -> dict:
    """Power of the DOT vs non-DOT difference in each session k of the programme (Welch's t on each
    participant's outcome of that session, over those who did it), for N participants per group, and
    per session and outcome the smallest N whose power reaches ``target``. ``design`` is a
    ``simulate.power.PowerDesign``."""
    from babblelab.caregivers import load_caregiver
    from babblelab.simulate.power import power_cell, session_ids
    from babblelab.stats.vectorised import welch_pvalues

    table = []
    for n in n_values:
        groups = []
        for group, condition in enumerate((design.dot, design.nondot)):
            ids = session_ids(design.studies, n, 0, design.studies, group)
            model = load_caregiver(design.caregiver, design.caregiver_params, design.population)
            batch = run_programme_batch(design.study, condition, model, design.seed, ids, forgetting, design.perception,
                                        attendance=attendance)
            groups.append([session_outcomes(batch, k) for k in range(1, design.study.programme.sessions + 1)])
        for k, (dot, nondot) in enumerate(zip(*groups), start=1):
            row: dict = {"n": n, "session": k}
            for outcome in POWER_OUTCOMES:
                if np.isnan(dot[outcome]).all():
                    continue  # no probes in this session
                x, y = dot[outcome].reshape(design.studies, n), nondot[outcome].reshape(design.studies, n)
                row[outcome] = {**power_cell(welch_pvalues(x, y), alpha), "mean_dot": float(np.nanmean(x)),
                                "mean_nondot": float(np.nanmean(y))}
            table.append(row)
    return {"simulated": True, "study": design.study.slug, "caregiver": design.caregiver, "dot": design.dot,
            "nondot": design.nondot, "studies": design.studies, "alpha": alpha, "seed": design.seed,
            "test": "welch_t", "target_power": target,
            "programme": programme_inputs(design.study, forgetting, attendance), "table": table,
            "smallest_n": smallest_n_by_session(table, target)}


def smallest_n_by_session(table: list[dict], target: float) -> dict[str, dict[str, int | None]]:
    """Per session (its number as text, as JSON keys are) and outcome, the smallest N whose power
    reaches ``target``; None where no N of the table does."""
    found: dict[str, dict[str, int | None]] = {}
    for row in sorted(table, key=lambda r: r["n"]):
        slot = found.setdefault(str(row["session"]), {})
        for outcome in POWER_OUTCOMES:
            if outcome in row and slot.get(outcome) is None:
                slot[outcome] = row["n"] if row[outcome]["power"] >= target else None
    return found


# --------------------------------------------------------------------------- files
CSV_COLUMNS = ("n", "session", "outcome", "test", "power", "mcse", "rejections", "undefined", "studies",
               "mean_dot", "mean_nondot", "alpha", "simulated")


def write_programme_power(result: dict, out_dir) -> list[Path]:
    """power.json (what --json prints), power.csv (a row per N, session and outcome) and
    power.png/.svg (power against N, a panel per outcome, a line per session) in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "power.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    _write_csv(result, out / "power.csv")
    return [out / "power.json", out / "power.csv", *plot_programme_power(result, out / "power")]


def _write_csv(result: dict, path: Path) -> None:
    from babblelab.csvcells import SafeWriter

    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = SafeWriter(handle)
        writer.writerow(CSV_COLUMNS)
        for row in result["table"]:
            for outcome in POWER_OUTCOMES:
                if outcome not in row:
                    continue
                cell = row[outcome]
                writer.writerow([row["n"], row["session"], outcome, result["test"], repr(cell["power"]),
                                 repr(cell["mcse"]), cell["rejections"], cell["undefined"], cell["studies"],
                                 repr(cell["mean_dot"]), repr(cell["mean_nondot"]), result["alpha"], "true"])


def plot_programme_power(result: dict, stem: Path) -> list[Path]:
    """Power against N per programme session, ±1.96 Monte Carlo standard errors, one panel per
    outcome, with the target and alpha lines; marked SIMULATED."""
    from babblelab.figures import COLOURS, mark_simulated, plt, save

    outcomes = [o for o in POWER_OUTCOMES if any(o in row for row in result["table"])]
    columns = 2 if len(outcomes) > 1 else 1
    rows = -(-len(outcomes) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 3.6 * rows), sharey=True, squeeze=False)
    sessions = sorted({row["session"] for row in result["table"]})
    for axis, outcome in zip(axes.flat, outcomes):
        for colour, session in zip(COLOURS * 4, sessions):
            cells = [(row["n"], row[outcome]) for row in result["table"] if row["session"] == session and outcome in row]
            if not cells:
                continue
            n = [c[0] for c in cells]
            power = np.array([c[1]["power"] for c in cells])
            error = 1.96 * np.array([c[1]["mcse"] for c in cells])
            axis.errorbar(n, power, yerr=error, color=colour, marker="o", markersize=4, capsize=2, linewidth=1.2,
                          label=f"session {session}")
        axis.axhline(result["target_power"], color="grey", linestyle=":", linewidth=1,
                     label=f"target power {result['target_power']:g}")
        axis.axhline(result["alpha"], color="grey", linewidth=0.6, alpha=0.6, label=f"alpha {result['alpha']:g}")
        axis.set_title(OUTCOME_TITLES[outcome], fontsize=10)
        axis.set_ylim(0, 1.02)
        axis.set_xlabel("N per group (bars: ±1.96 Monte Carlo SE)")
        axis.set_ylabel("power (Welch's t, p < alpha)")
    for axis in list(axes.flat)[len(outcomes):]:
        axis.set_visible(False)
    axes.flat[0].legend(fontsize=7, loc="lower right")
    figure.suptitle(f"Power of DOT vs non-DOT by programme session: caregiver {result['caregiver']}, "
                    f"{result['studies']} studies per N", fontsize=10)
    mark_simulated(figure, True)
    figure.tight_layout()
    return save(figure, stem)
