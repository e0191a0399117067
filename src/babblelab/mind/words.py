"""Word learning: one multi-armed bandit per need over the vocabulary.

Q[h, w] ← Q[h, w] + α(r − Q[h, w]), r = ``success`` (default +1) if the need was satisfied,
``failure`` (default −1) otherwise, from Q = ``initial_q`` (default 0). The coding of r, the
tie-break of the greedy choice and the initial Q are settings because together they decide
whether pure exploitation beats exploration (docs/model.md, "Reward coding and ties").
Every policy returns the probability of each word, so the probability of the chosen word
is logged at every trial and the logs support off-policy evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from babblelab import kernels
from babblelab.mind import rng
from babblelab.mind.rowwise import WIDE, row_max, row_sum

_THOMPSON_GRID = np.linspace(0.0, 1.0, 513)


@dataclass(frozen=True)
class Policy:
    name: str = "epsilon_greedy"
    alpha: float = 0.3
    epsilon: float = 0.1
    temperature: float = 0.2
    ucb_c: float = 1.0
    ties: str = "uniform"  # "uniform" or "first" (argmax: always the first best word)
    initial_q: float = 0.0
    success: float = 1.0
    failure: float = -1.0


@dataclass
class WordValues:
    """Bandit state for a batch: arrays of shape (sessions, needs, words)."""

    q: np.ndarray
    pulls: np.ndarray
    wins: np.ndarray

    def flat_index(self, rows: np.ndarray, need: np.ndarray, word: np.ndarray) -> np.ndarray:
        """Positions of (row, need, word) in the flattened tables."""
        _, needs, words = self.q.shape
        return (rows * needs + need) * words + word

    def of_need(self, table: np.ndarray, rows: np.ndarray, need: np.ndarray) -> np.ndarray:
        """``table[rows, need]`` (rows, words), through a 2-D view: cheaper than a 3-D fancy index."""
        return table.reshape(-1, table.shape[2])[rows * table.shape[1] + need]

    @classmethod
    def zeros(cls, sessions: int, needs: int, words: int, initial_q: float = 0.0) -> WordValues:
        shape = (sessions, needs, words)
        return cls(np.full(shape, float(initial_q)), np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64))


TIES = ("uniform", "first")


def _best(scores: np.ndarray, ties: str = "uniform") -> np.ndarray:
    """Probability of each word under "take the best": shared uniformly among tied words, or all
    on the first of them (what ``argmax`` does)."""
    if ties == "first":
        best = np.zeros(scores.shape)
        best[np.arange(len(scores)), np.argmax(scores, axis=1)] = 1.0
        return best
    tied = scores >= row_max(scores)[:, None]
    return tied / row_sum(tied)[:, None]


def greedy_probabilities(q: np.ndarray, ties: str = "uniform") -> np.ndarray:
    """Pure exploitation; ties are broken uniformly or towards the first word."""
    return _best(q, ties)


def epsilon_greedy_probabilities(q: np.ndarray, epsilon: float, ties: str = "uniform") -> np.ndarray:
    return epsilon / q.shape[1] + (1.0 - epsilon) * _best(q, ties)


def softmax_probabilities(q: np.ndarray, temperature: float) -> np.ndarray:
    z = q / temperature
    z = np.exp(z - row_max(z)[:, None])
    return z / row_sum(z)[:, None]


def ucb1_scores(q: np.ndarray, pulls: np.ndarray, c: float) -> np.ndarray:
    """Q + c·sqrt(2 ln N / n); an untried word scores +inf so every word is tried once.

    Why Q and not the sample mean: the same recency-weighted Q drives every policy, so
    policies differ only in how they explore.
    """
    total = pulls.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        bonus = c * np.sqrt(2.0 * np.log(np.maximum(total, 1)) / pulls)
    return np.where(pulls == 0, np.inf, q + bonus)


def thompson_probabilities(wins: np.ndarray, pulls: np.ndarray) -> np.ndarray:
    """P(word w has the largest Beta(1 + wins, 1 + losses) draw), by quadrature on a grid."""
    from scipy import special  # only Thompson sampling needs it, and importing it costs a process 0.2 s

    a = 1.0 + wins[..., None]
    b = 1.0 + (pulls - wins)[..., None]
    x = _THOMPSON_GRID[None, None, :]
    cdf = special.betainc(a, b, x)
    with np.errstate(divide="ignore"):
        log_pdf = special.xlogy(a - 1, x) + special.xlog1py(b - 1, -x) - special.betaln(a, b)
    pdf = np.exp(log_pdf)
    # Product of the other words' CDFs, from prefix and suffix products (no division by 0).
    ones = np.ones_like(cdf[:, :1])
    prefix = np.cumprod(np.concatenate([ones, cdf[:, :-1]], axis=1), axis=1)
    suffix = np.cumprod(np.concatenate([ones, cdf[:, :0:-1]], axis=1), axis=1)[:, ::-1]
    others = prefix * suffix
    density = pdf * others
    probabilities = np.trapezoid(density, _THOMPSON_GRID, axis=2)
    return probabilities / probabilities.sum(axis=1, keepdims=True)


def probabilities(policy: Policy, values: WordValues, rows: np.ndarray, need: np.ndarray) -> np.ndarray:
    """π(w | h) for each row's expressed need; shape (rows, words)."""
    q = values.of_need(values.q, rows, need)
    if policy.name == "greedy":
        return greedy_probabilities(q, policy.ties)
    if policy.name == "epsilon_greedy":
        return epsilon_greedy_probabilities(q, policy.epsilon, policy.ties)
    if policy.name == "softmax":
        return softmax_probabilities(q, policy.temperature)
    if policy.name == "ucb1":
        return _best(ucb1_scores(q, values.of_need(values.pulls, rows, need), policy.ucb_c), policy.ties)
    if policy.name == "thompson":
        return thompson_probabilities(values.of_need(values.wins, rows, need), values.of_need(values.pulls, rows, need))
    raise ValueError(f"unknown policy {policy.name!r}")


def choose(policy: Policy, values: WordValues, rows: np.ndarray, need: np.ndarray,
           streams: rng.Streams, iteration: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Draw a word per row; returns (word index, probability of that word)."""
    exploring = policy.name in ("epsilon_greedy", "greedy")
    if kernels.on(len(rows)) and exploring and policy.ties == "uniform" and values.q.shape[2] <= WIDE:
        from babblelab.mind.kernels import epsilon_greedy_choice

        epsilon = policy.epsilon if policy.name == "epsilon_greedy" else 0.0
        return epsilon_greedy_choice(values.q, rows, need, epsilon, streams.uniform("policy", rows, iteration))
    p = probabilities(policy, values, rows, need)
    if policy.name == "thompson":
        word = _thompson_draw(values, rows, need, streams, iteration)
    else:
        word = rng.categorical(p, streams.uniform("policy", rows, iteration))
    return word, p[np.arange(len(rows)), word]


def _thompson_draw(values: WordValues, rows: np.ndarray, need: np.ndarray, streams: rng.Streams,
                   iteration: np.ndarray) -> np.ndarray:
    from scipy import special

    wins = values.of_need(values.wins, rows, need)
    losses = values.of_need(values.pulls, rows, need) - wins
    u = streams.uniform("policy", rows, iteration, np.arange(wins.shape[1]))
    theta = special.betaincinv(1.0 + wins, 1.0 + losses, u)
    return np.argmax(theta, axis=1)


def update(policy: Policy, values: WordValues, rows: np.ndarray, need: np.ndarray, word: np.ndarray,
           satisfied: np.ndarray) -> None:
    """Q[h, w] ← Q[h, w] + α(r − Q[h, w]) with r coded from ``satisfied``, plus the counts
    UCB1 and Thompson use (a win is a satisfied need, whatever r it is coded as)."""
    if kernels.on(len(rows)):
        from babblelab.mind.kernels import update_values

        update_values(values.q, values.pulls, values.wins, rows, need, word, satisfied, float(policy.alpha),
                      float(policy.success), float(policy.failure))
        return
    # One flat index serves all three tables (cheaper than three 3-D fancy indexings).
    flat = values.flat_index(rows, need, word)
    q_flat, pulls_flat, wins_flat = values.q.reshape(-1), values.pulls.reshape(-1), values.wins.reshape(-1)
    q = q_flat[flat]
    r = np.where(satisfied, policy.success, policy.failure)
    q_flat[flat] = q + policy.alpha * (r - q)
    pulls_flat[flat] += 1
    wins_flat[flat] += satisfied
