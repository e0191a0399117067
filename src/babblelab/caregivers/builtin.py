"""Built-in caregiver models, vectorised over a batch of sessions.

Every model but ``oracle`` sees only what a participant sees: the word, the objects, the
reward and the robot's expression. None of them reads the condition, so any DOT benefit
must come from the expressions they observe (see docs/caregivers.md and docs/model.md).
"""

from __future__ import annotations

import numpy as np

from babblelab.caregivers.base import BatchCaregiver
from babblelab.mind import rng
from babblelab.mind.feedback import POSITIVE
from babblelab.mind.rowwise import row_any, row_max


def _softmax_choice(values: np.ndarray, beta: float, u: np.ndarray) -> np.ndarray:
    z = beta * values
    z = np.exp(z - row_max(z)[:, None])
    return rng.categorical(z, u)


def _uniform_among(mask: np.ndarray, u: np.ndarray) -> np.ndarray:
    """A uniform pick among the True entries of each row (rows with none pick from all)."""
    mask = np.where(row_any(mask)[:, None], mask, True)
    return rng.categorical(mask.astype(float), u)


class RandomCaregiver(BatchCaregiver):
    """Uniform choices: the chance baseline."""

    name = "random"

    def choose(self, rows, iteration, word, need):
        return self.streams.integers(self.n_objects, "caregiver", rows, iteration)


class OracleCaregiver(BatchCaregiver):
    """Knows the robot's need (privileged): an upper bound on any caregiver."""

    name = "oracle"

    def reset(self, study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        affordance = np.asarray(study.affordances())
        self.satisfies = affordance[None, :] == np.arange(len(study.needs))[:, None]  # (needs, objects)

    def choose(self, rows, iteration, word, need):
        return _uniform_among(self.satisfies[need], self._uniform(rows, iteration))


class ExclusionCaregiver(BatchCaregiver):
    """Repeats the last success for a word and avoids objects that failed for it.

    A strategy participants of the pilot reported. Only the latest outcome of each
    word→object pair is kept, so a word whose meaning changes is relearned.
    """

    name = "exclusion"

    def reset(self, study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        self.last = np.zeros((len(self.sessions), self.n_words, self.n_objects), dtype=np.int8)

    def choose(self, rows, iteration, word, need):
        memory = self.last[rows, word]
        successes = memory > 0
        candidates = np.where(row_any(successes)[:, None], successes, memory == 0)
        return _uniform_among(candidates, self._uniform(rows, iteration))

    def observe(self, rows, iteration, word, objects, reward, expression):
        self.last[rows, word, objects] = np.sign(reward)


class AssociativeCaregiver(BatchCaregiver):
    """Rescorla–Wagner values V[word, object] with a softmax choice; ignores expressions."""

    name = "associative"

    def __init__(self, alpha: float = 0.5, beta: float = 3.0):
        self.alpha, self.beta = float(alpha), float(beta)

    def reset(self, study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        self.values = np.zeros((len(self.sessions), self.n_words, self.n_objects))

    def choose(self, rows, iteration, word, need):
        return _softmax_choice(self.values[rows, word], self.beta, self._uniform(rows, iteration))

    def observe(self, rows, iteration, word, objects, reward, expression):
        v = self.values[rows, word, objects]
        self.values[rows, word, objects] = v + self.alpha * (reward - v)


class ATPCaregiver(BatchCaregiver):
    """Associative Two-Process theory (Trapold 1970; Overmier; Lowe et al. 2016, 2017).

    Two routes add up to each object's value for a word:
    - retrospective, word → object: R[w, o], Rescorla–Wagner on the reward;
    - prospective, word → expected outcome → object: E[w, e] is the expectation of positive
      expression e after word w, X[e, o] the object that outcome e has followed.
    Value(o | w) = R[w, o] + κ · Σ_e E[w, e] · X[e, o]; choice is softmax(β · value).
    All traces decay each trial by their forgetting rate (memory impairment raises it).
    Under DOT an expression names a need, so the prospective route is a second, shared and
    often rehearsed memory of what each word wants. Under non-DOT the expressions are random:
    E[w, ·] carries nothing about w and X[e, ·] tracks whichever objects were recently
    rewarded, so the route adds recency noise that interferes with the retrospective memory.
    The sad expression follows every failure alike and is not an outcome of the route.
    """

    name = "atp"

    def __init__(self, alpha: float = 0.7, alpha_expectancy: float = 0.7, alpha_outcome: float = 0.7,
                 kappa: float = 2.0, beta: float = 5.0, forgetting: float = 0.1,
                 prospective_forgetting: float = 0.05):
        self.alpha, self.alpha_e, self.alpha_x = float(alpha), float(alpha_expectancy), float(alpha_outcome)
        self.kappa, self.beta = float(kappa), float(beta)
        self.keep_r, self.keep_p = 1.0 - float(forgetting), 1.0 - float(prospective_forgetting)

    def reset(self, study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        n, k = len(self.sessions), len(POSITIVE)
        # Traces are stored divided by a per-session decay factor, so forgetting, which
        # touches every trace every trial, costs one multiply per session instead.
        self.retrospective = np.zeros((n, self.n_words, self.n_objects))
        self.expectancy = np.zeros((n, self.n_words, k))
        self.outcome_object = np.zeros((n, k, self.n_objects))
        self.scale_r = np.ones(n)
        self.scale_p = np.ones(n)

    # Tables are read through 2-D views whose rows are (session, word) or (session, outcome)
    # pairs: one flat row index replaces a 3-D fancy index, several times cheaper.
    def _word_rows(self, rows, word):
        return rows * self.n_words + word

    def values(self, rows, word) -> np.ndarray:
        at = self._select(rows)
        pairs = self._word_rows(rows, word)
        # κ and both stored scales fold into the expectation row before the sum over outcomes.
        weight = self.kappa * self.scale_p[at] ** 2
        expected = self.expectancy.reshape(-1, len(POSITIVE))[pairs] * weight[:, None]
        outcome_object = self.outcome_object[at]
        value = self.retrospective.reshape(-1, self.n_objects)[pairs] * self.scale_r[at, None]
        return value + np.einsum("re,reo->ro", expected, outcome_object)

    def choose(self, rows, iteration, word, need):
        return _softmax_choice(self.values(rows, word), self.beta, self._uniform(rows, iteration))

    def observe(self, rows, iteration, word, objects, reward, expression):
        self._forget(rows)
        scale = self.scale_r[self._select(rows)]
        flat = self._word_rows(rows, word) * self.n_objects + objects
        table = self.retrospective.reshape(-1)
        r = table[flat] * scale
        table[flat] = (r + self.alpha * (reward - r)) / scale
        won = reward > 0
        if won.any():
            self._learn_outcome(rows[won], word[won], objects[won], expression[won] - 1)

    def _forget(self, rows):
        at = self._select(rows)
        self.scale_r[at] *= self.keep_r
        self.scale_p[at] *= self.keep_p
        for scale, tables in ((self.scale_r, (self.retrospective,)), (self.scale_p, (self.expectancy, self.outcome_object))):
            if scale[at].min() < 1e-100:  # fold the factor back in before it underflows
                tiny = rows[scale[rows] < 1e-100]
                for table in tables:
                    table[tiny] *= scale[tiny, None, None]
                scale[tiny] = 1.0

    def _learn_outcome(self, rows, word, objects, outcome):
        # v ← v + α(onehot − v) = (1 − α)v + α·onehot: shrink the row, then add at one entry
        # (α divided by the stored scale, since tables hold true values / scale).
        k = len(POSITIVE)
        boost_e, boost_x = self.alpha_e / self.scale_p[rows], self.alpha_x / self.scale_p[rows]
        pairs = self._word_rows(rows, word)
        self.expectancy.reshape(-1, k)[pairs] *= 1.0 - self.alpha_e
        self.expectancy.reshape(-1)[pairs * k + outcome] += boost_e
        outcome_rows = rows * k + outcome
        self.outcome_object.reshape(-1, self.n_objects)[outcome_rows] *= 1.0 - self.alpha_x
        self.outcome_object.reshape(-1)[outcome_rows * self.n_objects + objects] += boost_x


BUILTIN = {
    "random": RandomCaregiver,
    "oracle": OracleCaregiver,
    "exclusion": ExclusionCaregiver,
    "associative": AssociativeCaregiver,
    "atp": ATPCaregiver,
}
