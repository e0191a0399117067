"""Simulated power and sample size of a DOT vs non-DOT study, by Monte Carlo.

For each N per group, ``studies`` independent studies are simulated: N DOT and N non-DOT
sessions with a caregiver model, each participant a distinct session id. Each study is analysed
with the tests of ``babblelab analyze`` (Welch's t and Mann–Whitney U on per-session mean reward,
terminal accuracy and human accuracy; the log-rank test on convergence time, censored sessions
kept). The power of a test at N is the share of studies whose p value is below alpha.

Why vectorised tests: the reference functions in ``babblelab.stats.scalar`` / ``.survival``
take one study at a time and also compute intervals that power does not need; the p values of
thousands of studies come from ``babblelab.stats.vectorised`` in one pass over (studies, N)
arrays. The tests in ``tests/test_power.py`` check that they equal the reference functions (and
SciPy) to 1e-9.

Why every study has its own session ids: the simulator's randomness is counter-based per
session, so distinct ids make participants independent, and a session's outcome does not depend
on which chunk or worker ran it. The power table is therefore identical for any number of local
workers or Dask workers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from babblelab.errors import UserError
from babblelab.session.metrics import OUTCOMES
from babblelab.simulate.parallel import Workers, default_workers  # noqa: F401 (default_workers: bench/power.py)
from babblelab.stats.scalar import MIN_RESAMPLES
from babblelab.stats.vectorised import bootstrap_excludes_zero, logrank_pvalues, mann_whitney_pvalues, welch_pvalues

if TYPE_CHECKING:
    from babblelab.caregivers.population import Population
    from babblelab.study.config import Study

SAMPLE_TESTS = ("welch_t", "mann_whitney")
CONVERGENCE = ("convergence", "logrank")
BOOTSTRAP = "bootstrap_diff"
SESSIONS_PER_BATCH = 4000  # sessions per condition in one chunk: measured fastest per CPU second (bench/power.py)
SCHEMA = "babblelab.power/1"
BOOTSTRAP_OMITTED = (
    "left out of power by default: a BCa bootstrap interval per simulated study (9999 resamples, as "
    "analyze uses) costs more than the simulation itself; pass --bootstrap-resamples B to include it "
    "with B resamples (power = share of studies whose 95 % interval excludes 0)")


# --------------------------------------------------------------------------- what to simulate
@dataclass(frozen=True)
class PowerDesign:
    """Everything a chunk of simulated studies needs; small and picklable (sent to workers)."""

    study: Study
    dot: str
    nondot: str
    caregiver: str
    caregiver_params: dict = field(default_factory=dict)
    perception: str | None = None
    seed: int = 0
    studies: int = 1000
    bootstrap_resamples: int = 0
    population: Population | None = None  # one parameter draw per participant


@dataclass(frozen=True)
class Chunk:
    """Studies ``first .. first + count − 1`` at N per group."""

    n: int
    first: int
    count: int


@dataclass
class ChunkResult:
    n: int
    first: int
    pvalues: dict  # test key -> (count,) p values; NaN where the test is undefined
    totals: dict   # outcome -> {"dot"|"nondot": (sums, counts)}, one entry per study
    cpu_seconds: float = 0.0  # CPU time of the worker on this chunk (wall time on a shared machine says less)

    @property
    def count(self) -> int:
        return len(self.pvalues[CONVERGENCE])


def outcome_tests(bootstrap: bool = False) -> list[tuple[str, str]]:
    """(outcome, test) pairs in report order."""
    keys = [(outcome, test) for outcome in OUTCOMES for test in SAMPLE_TESTS]
    if bootstrap:
        keys += [(outcome, BOOTSTRAP) for outcome in OUTCOMES]
    return keys + [CONVERGENCE]


def condition_pair(study: Study, dot: str | None = None, nondot: str | None = None) -> tuple[str, str]:
    """The DOT and non-DOT conditions to compare: given, or the only pair with the same policy."""
    by_feedback = {kind: [c.name for c in study.conditions if c.feedback == kind] for kind in ("dot", "nondot")}
    for name, kind in ((dot, "dot"), (nondot, "nondot")):
        if name is not None and name not in by_feedback[kind]:
            raise UserError(f"--{kind} {name!r}: not a {kind} condition of study {study.slug!r} "
                            f"({', '.join(by_feedback[kind]) or 'none'})")
    pairs = [(d, nd) for d in ([dot] if dot else by_feedback["dot"]) for nd in ([nondot] if nondot else by_feedback["nondot"])
             if study.policy_for(d) == study.policy_for(nd)]
    if not pairs:
        raise UserError(f"study {study.slug!r} has no DOT and non-DOT conditions with the same policy"
                        + (" (check --dot/--nondot)" if dot or nondot else ""))
    if len(pairs) > 1:
        names = "; ".join(f"{d} vs {nd}" for d, nd in pairs)
        raise UserError(f"study {study.slug!r} has several DOT vs non-DOT pairs ({names}); choose with --dot and --nondot")
    return pairs[0]


def parse_n_values(text: str) -> list[int]:
    """``5:60:5`` (start:stop[:step], stop included), ``10,20,40`` or ``20``; each N ≥ 2."""
    text = text.strip()
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3):
                raise ValueError
            start, stop, step = (*parts, 1) if len(parts) == 2 else parts
            if step < 1:
                raise UserError(f"--n {text!r}: the step must be at least 1")
            if stop < start:
                raise UserError(f"--n {text!r}: the range is empty (stop {stop} < start {start})")
            values = list(range(start, stop + 1, step))
        else:
            values = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise UserError(f"--n {text!r}: expected START:STOP[:STEP] or a comma-separated list of integers") from None
    if not values:
        raise UserError(f"--n {text!r}: no sample sizes given")
    if min(values) < 2:
        raise UserError(f"--n {text!r}: N per group must be at least 2 (Welch's t needs two values per group)")
    if max(values) > 100_000:
        raise UserError(f"--n {text!r}: N per group above 100000 is not supported")
    return sorted(set(values))


def session_ids(studies: int, n: int, first: int, count: int, group: int) -> np.ndarray:
    """Ids of group ``group`` (0 DOT, 1 non-DOT) of studies first..first+count−1 at N = n.

    Within N, study k's group g holds ids (2k + g)·N + j; each N's block starts at
    studies·N·(N − 1), so blocks of consecutive N tile the integers: no id is ever reused, and a
    given N's studies do not depend on which other N values are asked for."""
    k = np.arange(first, first + count, dtype=np.int64)
    return (studies * n * (n - 1) + ((2 * k + group)[:, None] * n + np.arange(n, dtype=np.int64))).ravel()


def plan_chunks(n_values: Iterable[int], studies: int, sessions_per_batch: int = SESSIONS_PER_BATCH) -> list[Chunk]:
    """Chunks of whole studies, about ``sessions_per_batch`` sessions per condition each."""
    chunks = []
    for n in n_values:
        step = max(1, sessions_per_batch // n)
        chunks += [Chunk(n, first, min(step, studies - first)) for first in range(0, studies, step)]
    return chunks


def study_pvalues(dot: dict, nondot: dict, bootstrap_resamples: int = 0, bootstrap_seeds=None) -> dict:
    """p values of every test for each study; ``dot``/``nondot`` map metric -> (studies, N)."""
    pvalues = {}
    for outcome in OUTCOMES:
        x, y = dot[outcome], nondot[outcome]
        pvalues[(outcome, "welch_t")] = welch_pvalues(x, y)
        pvalues[(outcome, "mann_whitney")] = mann_whitney_pvalues(x, y)
        if bootstrap_resamples:
            pvalues[(outcome, BOOTSTRAP)] = bootstrap_excludes_zero(x, y, bootstrap_resamples, bootstrap_seeds)
    pvalues[CONVERGENCE] = logrank_pvalues(dot["survival_time"], dot["converged"], nondot["survival_time"],
                                           nondot["converged"])
    return pvalues


# --------------------------------------------------------------------------- one chunk (runs on a worker)
def run_chunk(design: PowerDesign, chunk: Chunk) -> ChunkResult:
    """Simulate ``chunk.count`` studies of 2 × N sessions and test each one."""
    from babblelab.caregivers import load_caregiver
    from babblelab.simulate.batch import run_batch

    cpu_started = time.process_time()
    groups = {}
    for group, condition in enumerate((design.dot, design.nondot)):
        ids = session_ids(design.studies, chunk.n, chunk.first, chunk.count, group)
        result = run_batch(design.study, condition, load_caregiver(design.caregiver, design.caregiver_params, design.population),
                           design.seed, ids, design.perception)
        metrics = result.metrics
        groups[group] = {name: values.reshape(chunk.count, chunk.n) for name, values in metrics.items()}
    seeds = bootstrap_seeds(design.seed, chunk) if design.bootstrap_resamples else None
    pvalues = study_pvalues(groups[0], groups[1], design.bootstrap_resamples, seeds)
    return ChunkResult(chunk.n, chunk.first, pvalues, _totals(groups), time.process_time() - cpu_started)


def bootstrap_seeds(seed: int, chunk: Chunk) -> np.ndarray:
    """One bootstrap seed per study, from (seed, N, study): independent of chunking."""
    return np.array([int(np.random.SeedSequence([seed, chunk.n, k]).generate_state(1)[0])
                     for k in range(chunk.first, chunk.first + chunk.count)])


def _totals(groups: dict) -> dict:
    """Per study and group, the sum and count of each outcome (per-study arrays, so that the
    totals are summed in study order later whatever order the chunks finish in)."""
    totals: dict[str, Any] = {}
    for outcome in (*OUTCOMES, "converged"):
        totals[outcome] = {}
        for group, label in ((0, "dot"), (1, "nondot")):
            values = groups[group][outcome].astype(float)
            totals[outcome][label] = (np.nansum(values, axis=1), np.isfinite(values).sum(axis=1))
    return totals


# --------------------------------------------------------------------------- running the chunks
# Workers import these once, before their first chunk (SciPy is the slow part).
WORKER_PRELOAD = ("babblelab.simulate.power", "babblelab.simulate.batch")


# --------------------------------------------------------------------------- the power table
@dataclass
class PowerRun:
    design: PowerDesign
    n_values: list[int]
    alpha: float
    pvalues: dict  # n -> {test key -> (studies,) p values}
    totals: dict   # n -> outcome -> group -> (sums, counts), arrays over studies
    seconds: float
    backend: str
    workers: int
    cpu_seconds: float = 0.0  # summed over chunks and workers


def simulate_power(design: PowerDesign, n_values: list[int], alpha: float = 0.05, workers: int = 1,
                   dask_address=None, on_progress: Callable[[int], None] | None = None,
                   sessions_per_batch: int = SESSIONS_PER_BATCH) -> PowerRun:
    """Simulate ``design.studies`` studies at every N and collect every test's p values."""
    validate(design, n_values, alpha)
    from babblelab.caregivers import load_caregiver

    load_caregiver(design.caregiver, design.caregiver_params, design.population)  # a bad name fails here, in one line
    keys = outcome_tests(design.bootstrap_resamples > 0)
    pvalues = {n: {key: np.full(design.studies, np.nan) for key in keys} for n in n_values}
    totals = {n: {outcome: {label: (np.zeros(design.studies), np.zeros(design.studies, dtype=np.int64))
                            for label in ("dot", "nondot")} for outcome in (*OUTCOMES, "converged")} for n in n_values}
    chunks = plan_chunks(n_values, design.studies, sessions_per_batch)
    started, cpu = time.perf_counter(), 0.0
    # Chunks finish in any order; each is placed by (n, first), so the table does not depend on it.
    with Workers(workers, dask_address, WORKER_PRELOAD) as pool:
        for result in pool.map(run_chunk, design, chunks):
            cpu += result.cpu_seconds
            for key, values in result.pvalues.items():
                pvalues[result.n][key][result.first:result.first + len(values)] = values
            _place_totals(totals[result.n], result.totals, result.first)
            if on_progress is not None:
                on_progress(result.count)
    return PowerRun(design, list(n_values), alpha, pvalues, totals, time.perf_counter() - started, pool.backend,
                    pool.workers, cpu)


def validate(design: PowerDesign, n_values, alpha: float) -> None:
    if design.studies < 1:
        raise UserError("--studies must be at least 1")
    if not 0 < alpha < 1:
        raise UserError(f"--alpha {alpha}: must be between 0 and 1")
    if design.bootstrap_resamples < 0 or 0 < design.bootstrap_resamples < MIN_RESAMPLES:
        raise UserError(f"--bootstrap-resamples must be 0 (off) or at least {MIN_RESAMPLES}, "
                        f"got {design.bootstrap_resamples}")
    if not n_values:
        raise UserError("--n: no sample sizes given")


def _place_totals(into: dict, chunk_totals: dict, first: int) -> None:
    for outcome, groups in chunk_totals.items():
        for label, (sums, counts) in groups.items():
            into[outcome][label][0][first:first + len(sums)] = sums
            into[outcome][label][1][first:first + len(counts)] = counts


def power_cell(pvalues: np.ndarray, alpha: float) -> dict:
    """Power = share of studies with p < alpha (an undefined test cannot reject), and its
    Monte Carlo standard error √(p(1 − p)/studies)."""
    studies = len(pvalues)
    rejections = int(np.count_nonzero(pvalues < alpha))
    power = rejections / studies
    return {"power": power, "mcse": math.sqrt(power * (1 - power) / studies), "rejections": rejections,
            "undefined": int(np.count_nonzero(np.isnan(pvalues))), "studies": studies}


def power_table(run: PowerRun) -> list[dict]:
    rows = []
    for n in run.n_values:
        tests: dict = {}
        for (outcome, test), values in run.pvalues[n].items():
            tests.setdefault(outcome, {})[test] = power_cell(values, run.alpha)
        rows.append({"n": n, "tests": tests, "means": _means(run.totals[n])})
    return rows


def _means(totals: dict) -> dict:
    """Mean of each outcome per group over all simulated sessions at this N (context for the effect)."""
    means = {}
    for outcome, groups in totals.items():
        name = "converged_fraction" if outcome == "converged" else outcome
        means[name] = {label: (float(sums.sum() / counts.sum()) if counts.sum() else None)
                       for label, (sums, counts) in groups.items()}
    return means


def smallest_n(table: list[dict], target: float) -> dict:
    """Per test, the smallest N whose simulated power reaches ``target`` (None if none does)."""
    found: dict = {}
    for row in table:
        for outcome, tests in row["tests"].items():
            for test, cell in tests.items():
                slot = found.setdefault(outcome, {})
                if slot.get(test) is None:
                    slot[test] = row["n"] if cell["power"] >= target else None
    return found


def report(run: PowerRun, target: float = 0.8, inputs: dict | None = None) -> dict:
    """The JSON object of ``babblelab power --json`` (strict JSON: no NaN)."""
    design = run.design
    table = power_table(run)
    return {
        "schema": SCHEMA,
        "simulated": True,
        "inputs": {**_inputs(run, target), **(inputs or {})},
        "tests": [f"{outcome}.{test}" for outcome, test in outcome_tests(design.bootstrap_resamples > 0)],
        "studies": design.studies * len(run.n_values),
        "sessions": 2 * design.studies * sum(run.n_values),
        "seconds": round(run.seconds, 3),
        "cpu_seconds": round(run.cpu_seconds, 3),
        "backend": run.backend,
        "workers": run.workers,
        "smallest_n": smallest_n(table, target),
        "table": table,
        "omitted": {} if design.bootstrap_resamples else {BOOTSTRAP: BOOTSTRAP_OMITTED},
        "notes": _notes(design),
    }


def _inputs(run: PowerRun, target: float) -> dict:
    design, study = run.design, run.design.study
    population = {} if design.population is None else {"caregiver_population": design.population.describe()}
    return {**population,
        "study": study.slug, "dot": design.dot, "nondot": design.nondot,
        "policy": study.policy_for(design.dot).name, "caregiver": design.caregiver,
        "caregiver_params": dict(design.caregiver_params),
        "perception": design.perception or study.perception.kind,
        "end_rule": study.end.rule, "max_iterations": study.end.max_iterations,
        "window": study.end.window, "criterion": study.end.criterion,
        "n": list(run.n_values), "studies": design.studies, "alpha": run.alpha, "target_power": target,
        "seed": design.seed, "bootstrap_resamples": design.bootstrap_resamples,
    }


def _notes(design: PowerDesign) -> list[str]:
    notes = ["SIMULATED: power of each two-sided test at alpha over Monte Carlo studies; "
             "mcse = sqrt(power(1-power)/studies)"]
    if design.bootstrap_resamples:
        notes.append(f"bootstrap_diff: share of studies whose BCa 95 % interval ({design.bootstrap_resamples} "
                     "resamples) excludes 0, whatever alpha")
    return notes + [
        "an undefined test (e.g. zero variance in both groups, no converged session) counts as not rejecting; "
        "'undefined' counts those studies",
        "convergence.logrank compares time to MAR >= criterion, non-converged sessions censored at their last iteration",
        "human_accuracy leaves out, per study, sessions in which no word was known yet (NaN), as analyze does",
    ]


# --------------------------------------------------------------------------- files
def write_outputs(result: dict, out_dir) -> list:
    """power.json, power.csv and power.png/.svg in ``out_dir``."""
    import json
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "power.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    _write_csv(result, out / "power.csv")
    return [out / "power.json", out / "power.csv", *plot_power(result, out / "power")]


def _write_csv(result: dict, path) -> None:
    from babblelab.csvcells import SafeWriter

    columns = ("n", "outcome", "test", "power", "mcse", "rejections", "undefined", "studies", "alpha", "simulated")
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = SafeWriter(handle)
        writer.writerow(columns)
        for row in result["table"]:
            for outcome, tests in row["tests"].items():
                for test, cell in tests.items():
                    writer.writerow([row["n"], outcome, test, repr(cell["power"]), repr(cell["mcse"]), cell["rejections"],
                                     cell["undefined"], cell["studies"], result["inputs"]["alpha"], "true"])


def plot_power(result: dict, stem) -> list:
    """Power vs N per test with ±1.96 MCSE bars and the target line; marked SIMULATED in its corner."""
    from babblelab.figures import mark_simulated, plt, save

    inputs = result["inputs"]
    figure, axes = plt.subplots(figsize=(8, 5))
    styles = {"mean_reward": "-", "terminal_accuracy": "--", "human_accuracy": "-.", "convergence": ":"}
    markers = {"welch_t": "o", "mann_whitney": "s", BOOTSTRAP: "^", "logrank": "D"}
    n = [row["n"] for row in result["table"]]
    for key in result["tests"]:
        outcome, test = key.split(".")
        power = np.array([row["tests"][outcome][test]["power"] for row in result["table"]])
        error = 1.96 * np.array([row["tests"][outcome][test]["mcse"] for row in result["table"]])
        axes.errorbar(n, power, yerr=error, linestyle=styles[outcome], marker=markers[test], markersize=4,
                      capsize=2, linewidth=1.2, label=f"{outcome}: {test}")
    axes.axhline(inputs["target_power"], color="grey", linestyle=":", linewidth=1,
                 label=f"target power {inputs['target_power']:g}")
    axes.axhline(inputs["alpha"], color="grey", linestyle="-", linewidth=0.6, alpha=0.6, label=f"alpha {inputs['alpha']:g}")
    axes.set_ylim(0, 1.02)
    axes.set_xlabel("N per group (bars: ±1.96 Monte Carlo standard errors)")
    axes.set_ylabel("power (share of studies with p < alpha)")
    axes.set_title(f"Power of DOT vs non-DOT tests\ncaregiver {inputs['caregiver']}, policy {inputs['policy']}, "
                   f"{inputs['studies']} studies per N, alpha {inputs['alpha']:g}", fontsize=10)
    axes.legend(fontsize=7, loc="lower right", ncol=2)
    axes.grid(alpha=0.3)
    mark_simulated(figure, True)
    return save(figure, stem)
