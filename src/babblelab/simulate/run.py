"""A simulated study: every condition, a caregiver model, many sessions; and its summary."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np

from babblelab import kernels
from babblelab.caregivers import load_caregiver
from babblelab.errors import UserError
from babblelab.simulate.parallel import THIS_PROCESS, Workers

if TYPE_CHECKING:
    from babblelab.caregivers.population import Population
    from babblelab.simulate.batch import BatchResult
    from babblelab.study.config import Study

# Sessions per batch at most. Measured on the default study (2 x 50,000 sessions, one core): 5,000
# ran at 3.4 M iterations/s, 10,000 and 20,000 at 3.7 M (fewer steps pay Python's cost per call),
# 50,000 at 2.3 M (the batch's tables no longer fit the caches).
CHUNK = 10_000
# Local workers import these once, before their first chunk.
WORKER_PRELOAD = ("babblelab.simulate.run", "babblelab.simulate.batch", "babblelab.caregivers")


@dataclass
class SimulationRun:
    study: Study
    caregiver: str
    seed: int
    perception: str
    batches: dict = field(default_factory=dict)  # condition name -> list[BatchResult], in session-id order
    started: float = 0.0         # time.perf_counter() when simulate() began
    engine_seconds: float = 0.0  # wall time of the batches alone (workers included), without summaries or output
    backend: str = THIS_PROCESS  # where the batches ran (simulate.parallel) and on how many workers
    workers: int = 1
    population: Population | None = None  # the participants were drawn from it

    @property
    def sessions(self) -> int:
        return sum(len(b.sessions) for chunks in self.batches.values() for b in chunks)

    @property
    def iterations(self) -> int:
        return int(sum(b.iterations.sum() for chunks in self.batches.values() for b in chunks))


def with_feedback_condition(study: Study, condition: str):
    """The study, plus a condition of that feedback when ``condition`` names a feedback kind
    (dot, nondot, common) that none of its conditions has: ``--condition common`` runs the
    common-outcome control on any study."""
    from babblelab.mind.feedback import FEEDBACK_KINDS

    if condition not in FEEDBACK_KINDS or any(c.feedback == condition for c in study.conditions):
        return study
    if any(c.name == condition for c in study.conditions):
        return study
    added = {"name": condition, "feedback": condition, "policy": None}
    return study.with_overrides(conditions=[*(c.model_dump() for c in study.conditions), added])


def resolve_conditions(study: Study, condition: str) -> list[str]:
    """``both``/``all``: every condition; ``dot``/``nondot``/``common``: those with that feedback; else a name."""
    names = [c.name for c in study.conditions]
    if condition in ("both", "all"):
        return names
    if condition in names:
        return [condition]
    matching = [c.name for c in study.conditions if c.feedback == condition]
    if matching:
        return matching
    raise UserError(f"unknown condition {condition!r}; use both, dot, nondot, common or one of {', '.join(names)}")


@dataclass(frozen=True)
class SimulationSpec:
    """What every chunk of a run shares; small and picklable (sent to each worker once)."""

    study: Study
    caregiver: str
    caregiver_params: dict | None
    seed: int
    perception: str
    population: Population | None = None
    record_levels: bool = True  # the need levels and motivation of every trial (for the event log)


@dataclass(frozen=True)
class SessionChunk:
    """Sessions ``first .. stop − 1`` of one condition."""

    condition: str
    first: int
    stop: int


def plan_chunks(conditions: list[str], sessions: int, capacity: int = 1, chunk: int = CHUNK) -> list[SessionChunk]:
    """Condition k owns session ids k·sessions … (k + 1)·sessions − 1 (ids never repeat across
    conditions), cut into equal chunks of at most ``chunk`` sessions, and into enough chunks that
    ``capacity`` workers all get one. Results do not depend on the cut: randomness is per session."""
    pieces = min(sessions, max(math.ceil(sessions / chunk), math.ceil(capacity / len(conditions))))
    bounds = [sessions * i // pieces for i in range(pieces + 1)]
    return [SessionChunk(name, k * sessions + low, k * sessions + high)
            for k, name in enumerate(conditions) for low, high in pairwise(bounds)]


# A worker process takes about a second to start and to load the compiled rules, and every
# batch's trial arrays are pickled back to this process, which for symbolic perception costs
# about as much as simulating them. Measured on 2 cores at load 2.5 with the compiled rules
# (`simulate --sessions 400000 --workers 1|2`, 19.7 M iterations): one worker 10.5 s wall, two
# 15.3 s; 40,000 sessions in all took 0.64 s against 3.18 s. So a symbolic run stays in this process
# unless one core would take many seconds; SIFT, at about 10 ms an iteration, starts workers.
# Rough costs per simulated iteration on one core: symbolic 0.3 µs (compiled rules), SIFT 10 ms.
SECONDS_PER_ITERATION = {"symbolic": 0.3e-6, "sift": 10e-3}
WORTH_STARTING_WORKERS_S = 10.0


def workers_worth_starting(study: Study, conditions: list[str], sessions: int, perception: str) -> int:
    """The default ``--workers``: every core, unless the whole run is short enough for one."""
    from babblelab.simulate.parallel import default_workers

    iterations = len(conditions) * sessions * study.end.max_iterations  # an upper bound
    one_core_s = iterations * SECONDS_PER_ITERATION.get(perception, SECONDS_PER_ITERATION["sift"])
    return default_workers() if one_core_s > WORTH_STARTING_WORKERS_S else 1


def simulate_chunk(spec: SimulationSpec, chunk: SessionChunk):
    """One batch of sessions; runs wherever ``Workers`` sends it, so it loads what it needs itself."""
    from babblelab.simulate.batch import run_batch

    if spec.perception == "sift":
        from babblelab.mind.perception.features import use_one_opencv_thread

        use_one_opencv_thread()
    caregiver = load_caregiver(spec.caregiver, spec.caregiver_params, spec.population)
    return run_batch(spec.study, chunk.condition, caregiver, spec.seed, np.arange(chunk.first, chunk.stop),
                     spec.perception, record_levels=spec.record_levels)


def simulate(study: Study, caregiver: str, conditions: list[str], sessions: int, seed: int,
             perception: str | None = None, caregiver_params: dict | None = None, progress=None,
             workers: int = 1, dask_address=None, population=None, record_levels: bool = True) -> SimulationRun:
    """Run ``sessions`` sessions per condition on ``workers`` local processes or a Dask cluster;
    ``progress(sessions_done)`` is called as each chunk finishes. The result is the same wherever it ran."""
    if sessions < 1:
        raise UserError("--sessions must be at least 1")
    load_caregiver(caregiver, caregiver_params, population)  # fail fast on a bad name or plugin, before any worker starts
    run = SimulationRun(study, caregiver, seed, perception or study.perception.kind, population=population)
    spec = SimulationSpec(study, caregiver, caregiver_params, seed, run.perception, population, record_levels)
    run.started = started = time.perf_counter()
    finished: dict[str, list[BatchResult]] = {name: [] for name in conditions}
    # The chunks run here say how long the run is at most, so a short one keeps from loading the
    # compiled rules (kernels.WORTH_LOADING); a worker process loads them for its chunks.
    row_trials = len(conditions) * sessions * study.end.max_iterations
    with Workers(workers, dask_address, WORKER_PRELOAD) as pool, kernels.expecting(row_trials):
        for result in pool.map(simulate_chunk, spec, plan_chunks(conditions, sessions, pool.capacity)):
            finished[result.condition].append(result)
            if progress is not None:
                progress(len(result.sessions))
    run.engine_seconds = time.perf_counter() - started
    # Chunks finish in any order; a condition's batches are kept in session-id order.
    run.batches = {name: sorted(chunks, key=lambda b: int(b.sessions[0])) for name, chunks in finished.items()}
    run.backend, run.workers = pool.backend, pool.workers
    return run


def _session_metrics(batches) -> dict[str, np.ndarray]:
    """Per-session outcomes of a condition's batches, end to end in session-id order."""
    return {name: np.concatenate([b.metrics[name] for b in batches]) for name in batches[0].metrics}


def mean_mar_by_iteration(batches) -> dict[str, list]:
    """Mean and SD of MAR at each iteration over the sessions still running, and their number:
    the figures of ``np.nanmean`` and ``np.nanstd(ddof=1)`` (tested equal), from one copy of the
    matrix instead of the four those make."""
    mar = np.concatenate([b.trials["mar"] for b in batches], axis=1)
    ended = np.isnan(mar)
    running = mar.shape[1] - ended.sum(axis=1)
    keep = running > 0
    mar, ended, running = mar[keep], ended[keep], running[keep]
    mar[ended] = 0.0
    mean = mar.sum(axis=1) / running
    mar -= mean[:, None]
    mar[ended] = 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        variance = (mar * mar).sum(axis=1) / (running - 1)
    sd = np.sqrt(np.where(running > 1, variance, np.nan))
    return {"iteration": (np.flatnonzero(keep) + 1).tolist(), "mean": mean.tolist(),
            "sd": [None if np.isnan(v) else float(v) for v in sd], "n_running": running.tolist()}


def _median_time(metrics: dict) -> float | None:
    """Kaplan–Meier median convergence time (censored sessions kept at their last iteration);
    None when fewer than half the sessions converged, so the median is not reached."""
    from babblelab.stats.survival import kaplan_meier

    median = kaplan_meier(metrics["survival_time"], metrics["converged"]).median
    return float(median) if np.isfinite(median) else None


def _curve_fields(curve: dict) -> dict:
    return {"mean_mar_by_iteration": curve["mean"], "running_by_iteration": curve["n_running"]}


def condition_summary(study: Study, batches, metrics: dict | None = None) -> dict:
    """One condition's outcomes; ``metrics`` are its ``_session_metrics`` when already at hand."""
    metrics = _session_metrics(batches) if metrics is None else metrics
    first = batches[0]
    return {
        "sessions": int(sum(len(b.sessions) for b in batches)),
        "feedback": first.feedback,
        "policy": first.policy,
        "mean_reward": float(metrics["mean_reward"].mean()),
        # The mean is over the sessions still running at each iteration; their count says how many.
        **_curve_fields(mean_mar_by_iteration(batches)),
        "converged_fraction": float(metrics["converged"].mean()),
        "median_convergence_time": _median_time(metrics),
        "terminal_accuracy": float(metrics["terminal_accuracy"].mean()),
        "human_accuracy": float(np.nanmean(metrics["human_accuracy"])) if np.isfinite(metrics["human_accuracy"]).any() else None,
    }


def _effect(study: Study, metrics: dict) -> dict | None:
    from babblelab.stats.scalar import hedges_g

    pairs = []
    for dot in study.conditions:
        if dot.feedback != "dot" or dot.name not in metrics:
            continue
        for nondot in study.conditions:
            same_policy = study.policy_for(dot.name) == study.policy_for(nondot.name)
            if nondot.feedback == "nondot" and nondot.name in metrics and same_policy:
                pairs.append((dot.name, nondot.name))
    effects = []
    for dot_name, nondot_name in pairs:
        g, ci, warnings = hedges_g(metrics[dot_name]["mean_reward"], metrics[nondot_name]["mean_reward"],
                                   labels=(dot_name, nondot_name))
        effects.append({"outcome": "mean_reward", "dot": dot_name, "nondot": nondot_name, "hedges_g": float(g),
                        "ci95": [float(ci[0]), float(ci[1])], "warnings": list(warnings)})
    if not effects:
        return None
    top = dict(effects[0])
    if len(effects) > 1:
        top["by_policy"] = effects
    return top


def summary(run: SimulationRun, started: float | None = None) -> dict:
    """The run's outcomes; its ``seconds`` are all the work since ``started`` (default: since
    simulate() began), this summary included, and ``engine_seconds`` the batches alone."""
    metrics = {name: _session_metrics(chunks) for name, chunks in run.batches.items()}
    result = {
        "simulated": True,
        "study": run.study.slug,
        "caregiver": run.caregiver,
        "perception": run.perception,
        "seed": run.seed,
        "sessions": run.sessions,
        "iterations": run.iterations,
        "seconds": None,  # filled in last, by with_seconds
        "iterations_per_second": None,
        "engine_seconds": round(run.engine_seconds, 4),
        "engine_iterations_per_second": _rate(run.iterations, run.engine_seconds),
        "backend": run.backend,
        "workers": run.workers,
        "conditions": {name: condition_summary(run.study, chunks, metrics[name]) for name, chunks in run.batches.items()},
    }
    if run.population is not None:
        result["caregiver_population"] = run.population.describe()
    effect = _effect(run.study, metrics)
    if effect:
        result["effect"] = effect
    return with_seconds(result, run.started if started is None else started)


def with_seconds(report: dict, started: float) -> dict:
    """``report`` with ``seconds``, the wall time of all the work since ``started``
    (a time.perf_counter()), and ``iterations_per_second`` over that."""
    seconds = time.perf_counter() - started
    return {**report, "seconds": round(seconds, 4), "iterations_per_second": _rate(report["iterations"], seconds)}


def _rate(iterations: int, seconds: float) -> float | None:
    return iterations / seconds if seconds > 0 else None


def session_pseudonym(seed: int, session: int) -> str:
    return f"sim-{seed}-{session}"


def participant_pseudonym(seed: int, session: int) -> str:
    return f"model-{seed}-{session}"


def records(run: SimulationRun):
    """Export records of every simulated session (pseudonymous ids derived from the seed)."""
    from babblelab.export import SessionRecord

    end = run.study.end
    for chunks in run.batches.values():
        for batch in chunks:
            for i, session in enumerate(batch.sessions.tolist()):
                yield SessionRecord(study=run.study.slug, session=session_pseudonym(run.seed, session),
                                    participant=participant_pseudonym(run.seed, session), events=batch.events(i),
                                    simulated=True, caregiver=run.caregiver, window=end.window,
                                    criterion=end.criterion)


def plot_mar(run: SimulationRun, stem) -> list:
    from babblelab.figures import plot_mar_curves

    curves = {name: mean_mar_by_iteration(chunks) for name, chunks in run.batches.items()}
    return plot_mar_curves(curves, simulated=True, stem=stem)
