"""Learning metrics (paper §3.3).

MAR_n is the mean of R_1..R_n for n < m and the mean of R_{n−m+1}..R_n otherwise (m = 5).
Convergence time is the first n ≥ m with MAR_n ≥ c (c = 0.9); a session that never gets
there is censored: it is kept, and never counted as converged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

# The per-session outcomes that studies compare between conditions (analysis, power).
OUTCOMES = ("mean_reward", "terminal_accuracy", "human_accuracy")


def mar_series(rewards: ArrayLike, window: int = 5) -> np.ndarray:
    """MAR_1..MAR_N of one session's rewards."""
    r = np.asarray(rewards, dtype=float)
    cumulative = np.concatenate([[0.0], np.cumsum(r)])
    n = np.arange(1, len(r) + 1)
    start = np.maximum(n - window, 0)
    return (cumulative[n] - cumulative[start]) / (n - start)


def mar_at(cumulative: np.ndarray, rows: np.ndarray, n: np.ndarray, window: int) -> np.ndarray:
    """MAR_n per row from running sums ``cumulative`` (T + 1, sessions); ``n`` is 1-based."""
    start = np.maximum(n - window, 0)
    flat, width = cumulative.reshape(-1), cumulative.shape[1]
    return (flat[n * width + rows] - flat[start * width + rows]) / (n - start)


def convergence_time(mar: ArrayLike, window: int = 5, criterion: float = 0.9) -> int | None:
    """First n ≥ m with MAR_n ≥ c, or None when the session is censored."""
    mar = np.asarray(mar, dtype=float)
    reached = np.flatnonzero(mar[window - 1:] >= criterion)
    return int(reached[0] + window) if len(reached) else None


def terminal_accuracy(rewards: ArrayLike, window: int = 5) -> float:
    """Share of the last m trials that were rewarded (an accuracy is a proportion)."""
    r = np.asarray(rewards, dtype=float)[-window:]
    return float(np.mean(r > 0)) if len(r) else float("nan")


def mar_auc(mar: ArrayLike) -> float:
    """Area under the MAR curve per iteration (mean height), comparable across lengths.

    Summed in trial order (not NumPy's pairwise sum), so that ``session_metrics`` summing a
    whole batch's columns gets the same bits and both exports write the same digits."""
    mar = np.asarray(mar, dtype=float)
    return float(np.cumsum(mar)[-1] / len(mar)) if len(mar) else float("nan")


def word_paid_off(words: ArrayLike, rewards: ArrayLike) -> np.ndarray:
    """Per trial, whether its word had been followed by a positive outcome earlier in the session:
    what a caregiver can know of a word (not which need it stood for; the robot's table knows that).

    ``words`` and ``rewards`` are (T,) for one session or (T, S) for S sessions in columns; a
    reward of 0 (a session that has ended) pays off nothing.
    """
    words, rewards = np.asarray(words), np.asarray(rewards)
    single = words.ndim == 1
    if single:
        words, rewards = words[:, None], rewards[:, None]
    paid = np.zeros(words.shape, dtype=bool)
    if not words.size:
        return paid[:, 0] if single else paid
    if np.issubdtype(words.dtype, np.integer):  # word indices of a batch, −1 after a session ended
        codes = words.astype(np.intp) - int(words.min())
    else:  # words as exported text
        codes = np.unique(words, return_inverse=True)[1].reshape(words.shape)
    width = int(codes.max()) + 1
    seen = np.zeros(words.shape[1] * width, dtype=bool)  # flat (session, word) table: one index per step
    base = np.arange(words.shape[1]) * width
    for t in range(len(words)):
        index = base + codes[t]
        paid[t] = seen[index]
        seen[index] |= rewards[t] > 0
    return paid[:, 0] if single else paid


def human_accuracy(rewards: ArrayLike, paid_off: ArrayLike) -> float:
    """Share of rewarded trials among those whose word had paid off before (``word_paid_off``).

    Why only those: a caregiver who never saw a word pay off cannot know its meaning, so a
    miss there says nothing about what the caregiver has learned.
    """
    r = np.asarray(rewards, dtype=float)
    known = np.asarray(paid_off, dtype=bool)
    return float(np.mean(r[known] > 0)) if known.any() else float("nan")


@dataclass(frozen=True)
class SessionSummary:
    iterations: int
    mean_reward: float
    terminal_accuracy: float
    human_accuracy: float
    converged: bool
    convergence_time: int | None
    mar_auc: float

    @property
    def censored(self) -> bool:
        return not self.converged


def summarize(rewards: ArrayLike, words: ArrayLike, window: int = 5, criterion: float = 0.9,
              paid_off: ArrayLike | None = None) -> SessionSummary:
    """One session's outcomes from its rewards (±1) and babbled words, in trial order;
    ``paid_off`` is ``word_paid_off(words, rewards)`` when the caller has it already."""
    rewards = np.asarray(rewards, dtype=float)
    paid_off = word_paid_off(words, rewards) if paid_off is None else paid_off
    mar = mar_series(rewards, window)
    time = convergence_time(mar, window, criterion)
    return SessionSummary(
        iterations=len(rewards),
        mean_reward=float(rewards.mean()) if len(rewards) else float("nan"),
        terminal_accuracy=terminal_accuracy(rewards, window),
        human_accuracy=human_accuracy(rewards, paid_off),
        converged=time is not None,
        convergence_time=time,
        mar_auc=mar_auc(mar),
    )


def session_metrics(rewards: ArrayLike, paid_off: ArrayLike, window: int = 5, criterion: float = 0.9,
                    mar: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Every session's outcomes at once: the columns of ``rewards`` (T, S) are sessions, ±1
    while a session runs and 0 after it ended; ``paid_off`` (T, S) is ``word_paid_off``;
    ``mar`` is ``mar_matrix(rewards, window)`` (only where a session runs) when the caller has it.

    The same definitions as ``summarize`` (tested equal), as arrays over sessions:
    ``iterations``, ``mean_reward``, ``terminal_accuracy``, ``human_accuracy`` (NaN when no word had
    paid off), ``mar_auc``, ``converged``, ``convergence_time`` (NaN when censored) and
    ``survival_time``: the convergence time, or the last iteration of a censored session, which is
    what a survival analysis needs."""
    rewards = np.asarray(rewards)
    steps = rewards.shape[0]
    iterations = (rewards != 0).sum(axis=0)
    t = np.arange(steps)[:, None]
    running = t < iterations
    rewarded = rewards > 0
    last = running & (t >= iterations - window)
    known = running & np.asarray(paid_off, dtype=bool)
    mar = mar_matrix(rewards, window) if mar is None else mar
    reached = (mar >= criterion) & running & (t >= window - 1)
    converged = reached.any(axis=0)
    first = np.argmax(reached, axis=0) + 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "iterations": iterations,
            "mean_reward": rewards.sum(axis=0) / iterations,
            "terminal_accuracy": (rewarded & last).sum(axis=0) / last.sum(axis=0),
            "human_accuracy": np.where(known.any(axis=0), (rewarded & known).sum(axis=0) / known.sum(axis=0), np.nan),
            # cumsum adds in trial order whatever the batch's shape (a one-column sum would be pairwise)
            "mar_auc": np.cumsum(np.where(running, mar, 0.0), axis=0)[-1] / iterations,
            "converged": converged,
            "convergence_time": np.where(converged, first, np.nan),
            "survival_time": np.where(converged, first, iterations.astype(float)),
        }


def mar_matrix(rewards: ArrayLike, window: int = 5) -> np.ndarray:
    """MAR_n of every session (column) of ``rewards`` (T, S) at every n (row), as ``mar_series``;
    rows after a session ended hold the MAR of a window that runs past its end, so mask them."""
    rewards = np.asarray(rewards, dtype=float)
    cumulative = np.vstack([np.zeros((1, rewards.shape[1])), np.cumsum(rewards, axis=0)])
    n = np.arange(1, rewards.shape[0] + 1)
    start = np.maximum(n - window, 0)
    return (cumulative[n] - cumulative[start]) / (n - start)[:, None]
