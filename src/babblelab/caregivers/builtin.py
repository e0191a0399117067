"""Built-in caregiver models, vectorised over a batch of sessions.

Every model but ``oracle`` sees only what a participant sees: the word, the objects, the
reward and the robot's expression. None of them reads the condition, so any DOT benefit
must come from the expressions they observe (see docs/caregivers.md and docs/model.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from babblelab import kernels
from babblelab.caregivers.base import LAPSE, BatchCaregiver, Parameter, per_row
from babblelab.memory import BlockPool, zeroed_tables
from babblelab.mind.feedback import POSITIVE
from babblelab.mind.rowwise import row_any, row_max, row_sum

if TYPE_CHECKING:
    from babblelab.study.config import Study


# The atp caregiver's traces of a big batch, kept for the next batch (``memory``).
_TRACE_MEMORY = BlockPool()


def softmax_weights(values: np.ndarray, beta) -> np.ndarray:
    """exp(β · values), shifted by each row's maximum (β a float or a column of one per row)."""
    z = beta * values
    return np.exp(z - row_max(z)[:, None])


def among(mask: np.ndarray) -> np.ndarray:
    """Equal weight on the True entries of each row (rows with none: on every entry)."""
    return np.where(row_any(mask)[:, None], mask, True).astype(float)


class RandomCaregiver(BatchCaregiver):
    """Uniform choices: the chance baseline.

    Lapse cannot change a uniform choice, so ``random`` has no free parameter of its own;
    with perseveration it becomes a caregiver who tends to repeat the last object.
    """

    name = "random"

    def model_weights(self, rows, iteration, word, need):
        return np.ones((len(rows), self.n_objects))


class OracleCaregiver(BatchCaregiver):
    """Knows the robot's need (privileged): an upper bound on any caregiver."""

    name = "oracle"

    def reset(self, study: Study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        affordance = np.asarray(study.affordances())
        self.satisfies = affordance[None, :] == np.arange(len(study.needs))[:, None]  # (needs, objects)

    def model_weights(self, rows, iteration, word, need):
        return among(self.satisfies[need])


class WinStayLoseShiftCaregiver(BatchCaregiver):
    """Win-stay, lose-shift, per word: after a success with a word, give the same object the
    next time the word is heard; after a failure, one of the other objects, uniformly; a word
    not heard yet gets a uniform choice. Only the word's last trial counts."""

    name = "wsls"
    parameters = (LAPSE,)

    def reset(self, study: Study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        shape = (len(self.sessions), self.n_words)
        self.last_object = np.full(shape, -1, dtype=np.int64)
        self.last_reward = np.zeros(shape, dtype=np.int8)

    def model_weights(self, rows, iteration, word, need):
        pairs = rows * self.n_words + word
        last = self.last_object.reshape(-1)[pairs]
        reward = self.last_reward.reshape(-1)[pairs][:, None]
        same = last[:, None] == np.arange(self.n_objects)
        return np.where(reward > 0, same, np.where(reward < 0, ~same, True)).astype(float)

    def learn(self, rows, iteration, word, objects, reward, expression):
        pairs = rows * self.n_words + word
        self.last_object.reshape(-1)[pairs] = objects
        self.last_reward.reshape(-1)[pairs] = np.sign(reward)

    def forget(self, retained):
        """Each word's last trial is remembered with chance ``retained``, else the word is as if never heard."""
        lost = ~self._keep_with_chance(retained, self.last_object.shape)
        self.last_object[lost] = -1
        self.last_reward[lost] = 0


class ExclusionCaregiver(BatchCaregiver):
    """Repeats the last success for a word and avoids objects that failed for it.

    A strategy participants of the pilot reported. Only the latest outcome of each
    word→object pair is kept, so a word whose meaning changes is relearned.
    """

    name = "exclusion"
    parameters = (LAPSE,)

    def reset(self, study: Study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        self.last = np.zeros((len(self.sessions), self.n_words, self.n_objects), dtype=np.int8)

    def model_weights(self, rows, iteration, word, need):
        memory = self.last[rows, word]
        successes = memory > 0
        return among(np.where(row_any(successes)[:, None], successes, memory == 0))

    def learn(self, rows, iteration, word, objects, reward, expression):
        self.last[rows, word, objects] = np.sign(reward)

    def forget(self, retained):
        """Each word→object outcome is remembered with chance ``retained``, else it is as if never tried."""
        self.last[~self._keep_with_chance(retained, self.last.shape)] = 0


class AssociativeCaregiver(BatchCaregiver):
    """Rescorla–Wagner values V[word, object] with a softmax choice; ignores expressions.

    V ← V + α (r − V) for the pair just tried; P(o | w) = softmax(β · V[w, ·]).
    """

    name = "associative"
    parameters = (Parameter("alpha", 0.0, 1.0, 0.5, "α: learning rate of V[word, object]"),
                  Parameter("beta", 0.0, 20.0, 3.0, "β: inverse temperature of the choice"))

    def reset(self, study: Study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        self.values = np.zeros((len(self.sessions), self.n_words, self.n_objects))

    def model_weights(self, rows, iteration, word, need):
        return softmax_weights(self.values[rows, word], self.column("beta", self._select(rows)))

    def learn(self, rows, iteration, word, objects, reward, expression):
        v = self.values[rows, word, objects]
        self.values[rows, word, objects] = v + self.value("alpha", self._select(rows)) * (reward - v)

    def forget(self, retained):
        """V decays towards its starting 0, keeping the share ``retained``."""
        self.values *= per_row(retained, self.values.ndim)


class ATPCaregiver(BatchCaregiver):
    """Associative Two-Process theory: a retrospective and a prospective route to each object.

    With w the word heard, o an object, e a positive outcome (expression), r = ±1 (the equations
    and their sources are in docs/caregivers.md):
    - retrospective route, stimulus → response: R[w, o] ← R[w, o] + α (r − R[w, o]) for the
      object given;
    - outcome expectancy, stimulus → outcome: after a success, E[w, e] ← E[w, e] + α (1(e shown)
      − E[w, e]) for every positive e. A failure shows the sad expression, the same after every
      word, and teaches no positive expectancy;
    - the cue at choice: the expectancy the word evokes, less what every word evokes,
      c = E[w] − |E[w]| · Ī, with |E[w]| = Σ_e E[w, e] and Ī the mean outcome identity
      E[w']/|E[w']| over the words w' that evoke any. A common outcome gives c = 0 exactly,
      random outcomes give c = 0 on average;
    - prospective route, expectancy → response: after a success, with the cue from before the
      outcome, M[·, o'] ← M[·, o'] + α c (1(o' = o) − c · M[·, o']) / |c|² for every object o'
      (normalised Widrow–Hoff: the prediction c · M moves a share α towards the object reinforced);
    - choice: P(o | w) = softmax over o of β (R[w, o] + κ c · M[·, o]);
    - forgetting: every trial R decays by φ_R, E and M by φ_P.
    Under DOT each word's expectancy names its need, so c tells words apart and M is a second
    memory of what each need wants, shared by every word of that need and rehearsed at each of
    its successes. Under non-DOT the random draws leave c noisy, and the noise interferes with
    the choice; under common outcomes the route is silent.
    """

    name = "atp"
    parameters = (
        Parameter("alpha", 0.0, 1.0, 0.5, "α: learning rate of every association"),
        Parameter("kappa", 0.0, 10.0, 4.0, "κ: weight of the prospective route"),
        Parameter("beta", 0.0, 20.0, 5.0, "β: inverse temperature of the choice"),
        Parameter("forgetting", 0.0, 0.99, 0.1, "φ_R: decay of the retrospective route per trial"),
        Parameter("prospective_forgetting", 0.0, 0.99, 0.05,
                  "φ_P: decay of the expectancies and the prospective route per trial"),
    )

    def reset(self, study: Study, seed, sessions, vocabularies):
        super().reset(study, seed, sessions, vocabularies)
        n, k = len(self.sessions), len(POSITIVE)
        # Traces are stored divided by a per-session decay factor, so forgetting, which
        # touches every trace every trial, costs one multiply per session instead. The
        # prospective tables keep the session axis last: each (outcome, object) entry is one
        # contiguous array over sessions, so the small sums over outcomes run column by column.
        # E keeps a (session, word) pair's outcomes together: a trial reads one cache line of it per row.
        real = np.dtype(np.float64)
        traces = zeroed_tables(_TRACE_MEMORY, {
            "retrospective": ((n, self.n_words, self.n_objects), real),
            "expectancy": ((n * self.n_words, k), real),  # E[w, e] at (session, word) pairs
            "mediation": ((k, self.n_objects, n), real),  # M[e, o] per session
            "scale_r": ((n,), real), "scale_p": ((n,), real),
            # Σ over words of each word's outcome identity E[w]/|E[w]| (scale-free), and how many
            # words evoke an expectancy: the common identity Ī, kept up to date at each change of E.
            "identity_sum": ((k, n), real), "expecting": ((n,), real)})
        self.retrospective, self.expectancy, self.mediation = (traces["retrospective"], traces["expectancy"],
                                                               traces["mediation"])
        self.scale_r, self.scale_p = traces["scale_r"], traces["scale_p"]
        self.scale_r[:] = self.scale_p[:] = 1.0
        self.identity_sum, self.expecting = traces["identity_sum"], traces["expecting"]
        self._every_row = np.arange(n)
        self._session_values: dict[str, np.ndarray] = {}

    def _indices(self, at) -> np.ndarray:
        return self._every_row if isinstance(at, slice) else at

    def _per_session(self, name: str) -> np.ndarray:
        """Parameter ``name`` as one value per session, for the compiled rules (made once)."""
        if name not in self._session_values:
            value = self.settings[name]
            self._session_values[name] = np.full(len(self.sessions), value) if np.ndim(value) == 0 else value
        return self._session_values[name]

    def _pairs(self, rows, word) -> np.ndarray:
        """The (session, word) positions of ``rows`` hearing ``word``: session·words + word."""
        return rows * self.n_words + word

    def _cue(self, at, pairs) -> np.ndarray:
        """c in stored units (true c = stored × scale_p), (outcomes, rows): E[w] − |E[w]| · Ī."""
        expectancy = np.take(self.expectancy, pairs, axis=0).T  # (outcomes, rows)
        per_word = row_sum(expectancy.T) / np.maximum(self.expecting[at], 1.0)
        return expectancy - per_word * self.identity_sum[:, at]

    def values(self, rows, word) -> np.ndarray:
        at = self._select(rows)
        pairs = self._pairs(rows, word)
        value = self.retrospective.reshape(-1, self.n_objects)[pairs] * self.scale_r[at, None]
        # κ and both stored scales (cue and M) fold into the cue before the sum over outcomes.
        cue = self._cue(at, pairs) * (self.value("kappa", at) * self.scale_p[at] ** 2)
        return value + np.einsum("er,eor->ro", cue, self.mediation[:, :, at])

    def model_weights(self, rows, iteration, word, need):
        if kernels.on(len(rows)):
            exponents = self._shifted_choice_values(rows, word)
            return np.exp(exponents, out=exponents)  # a fresh array of the kernel's: no second one
        return softmax_weights(self.values(rows, word), self.column("beta", self._select(rows)))

    def _shifted_choice_values(self, rows, word) -> np.ndarray:
        """What ``softmax_weights(self.values(...), β)`` takes the exponential of, compiled."""
        from babblelab.caregivers.kernels import shifted_choice_values

        return shifted_choice_values(self.retrospective.reshape(-1, self.n_objects), self.scale_r, self.scale_p,
                                     self.mediation, self.expectancy, self.expecting, self.identity_sum,
                                     self._per_session("kappa"), self._per_session("beta"), rows, word)

    def learn(self, rows, iteration, word, objects, reward, expression):
        if kernels.on(len(rows)):
            self._learn_compiled(rows, word, objects, reward, expression)
            return
        at = self._select(rows)
        pairs = self._pairs(rows, word)
        cue = self._cue(at, pairs)  # the cue at choice: the expectancies as they were before this trial's forgetting
        folded = self._forget(rows)
        if folded is not None:  # a tiny scale folded back into E changed E's stored units: the cue follows them
            cue = cue * folded
        alpha = self.value("alpha", at)
        self._learn_retrospective(at, pairs, objects, reward, alpha)
        # Successes teach the prospective side; a zero step leaves the other rows as they are
        # (cheaper than gathering the winners).
        won_alpha = np.where(reward > 0, alpha, 0.0)
        self._learn_prospective(at, cue, objects, won_alpha)
        self._learn_expectancy(at, pairs, expression, won_alpha)

    def _learn_compiled(self, rows, word, objects, reward, expression):
        from babblelab.caregivers.kernels import learn

        learn(self.retrospective.reshape(-1, self.n_objects), self.expectancy, self.mediation, self.identity_sum,
              self.expecting, self.scale_r, self.scale_p, self._per_session("alpha"), self._per_session("forgetting"),
              self._per_session("prospective_forgetting"), rows, word, objects, reward, expression)

    def _learn_retrospective(self, at, pairs, objects, reward, alpha):
        scale = self.scale_r[at]
        flat = pairs * self.n_objects + objects
        table = self.retrospective.reshape(-1)
        r = table[flat] * scale
        table[flat] = (r + alpha * (reward - r)) / scale

    def _learn_prospective(self, at, cue, objects, alpha):
        # Normalised Widrow–Hoff from the cue at choice to the object reinforced:
        # M[·, o] += α c (1(o given) − c · M[·, o]) / |c|², in true values (stored × scale_p).
        scale = self.scale_p[at]
        cue = cue * scale
        power = row_sum(cue.T * cue.T)
        step = np.where(power > 1e-12, alpha / (scale * np.maximum(power, 1e-12)), 0.0)
        mediation = self.mediation[:, :, at]  # a view while every session is in the step
        predicted = np.einsum("er,eor->or", cue, mediation) * scale
        error = step * ((objects == np.arange(self.n_objects)[:, None]) - predicted)
        mediation += cue[:, None, :] * error[None, :, :]
        if not isinstance(at, slice):
            self.mediation[:, :, at] = mediation

    def _learn_expectancy(self, at, pairs, expression, alpha):
        # E[w, e] += α (1(e shown) − E[w, e]) on a success; the common identity follows.
        before = np.take(self.expectancy, pairs, axis=0).T  # (outcomes, rows)
        unit = 1.0 / self.scale_p[at]  # a target of 1 in stored units
        target = np.where(expression == np.arange(1, len(POSITIVE) + 1)[:, None], unit, 0.0)
        after = before + alpha * (target - before)
        self.expectancy[pairs] = after.T
        old, was = _identity(before)
        new, now = _identity(after)
        self.identity_sum[:, at] += new - old
        self.expecting[at] += now.astype(float) - was

    def forget(self, retained):
        """Between sessions every trace (R, E and M) decays towards its starting 0, keeping the share
        ``retained``: the per-trial forgetting's own mechanism, the stored scales, applied once."""
        kept = np.broadcast_to(np.asarray(retained, dtype=float), self.scale_r.shape)
        lost = kept < 1e-100  # all but nothing kept: start afresh (the identities of E would not follow a 0)
        if lost.any():
            self._start_afresh(np.flatnonzero(lost))
        self.scale_r[~lost] *= kept[~lost]
        self.scale_p[~lost] *= kept[~lost]
        self._fold_tiny_scales(self._every_row)

    def _start_afresh(self, rows: np.ndarray) -> None:
        """Rows ``rows`` know nothing: every trace 0 and both scales 1, as after ``reset``."""
        self.retrospective[rows] = 0.0
        self.expectancy.reshape(len(self.sessions), self.n_words, len(POSITIVE))[rows] = 0.0
        self.mediation[:, :, rows] = 0.0
        self.identity_sum[:, rows] = 0.0
        self.expecting[rows] = 0.0
        self.scale_r[rows], self.scale_p[rows] = 1.0, 1.0

    def _forget(self, rows) -> np.ndarray | None:
        at = self._select(rows)
        self.scale_r[at] *= 1.0 - self.value("forgetting", at)
        self.scale_p[at] *= 1.0 - self.value("prospective_forgetting", at)
        return self._fold_tiny_scales(rows)

    def _fold_tiny_scales(self, rows) -> np.ndarray | None:
        """Fold a scale near underflow back into its traces. Returns, per row, the factor its E was
        folded by (1 where it was not), or None when no E was."""
        at = self._select(rows)
        factor = None
        if self.scale_r[at].min() < 1e-100:  # fold the factor back in before it underflows
            tiny = rows[self.scale_r[rows] < 1e-100]
            self.retrospective[tiny] *= self.scale_r[tiny, None, None]
            self.scale_r[tiny] = 1.0
        if self.scale_p[at].min() < 1e-100:
            folds = self.scale_p[rows] < 1e-100
            factor = np.where(folds, self.scale_p[rows], 1.0)
            tiny = rows[folds]
            by_session = self.expectancy.reshape(len(self.sessions), self.n_words, len(POSITIVE))
            by_session[tiny] *= self.scale_p[tiny, None, None]
            self.mediation[:, :, tiny] *= self.scale_p[tiny]
            self.scale_p[tiny] = 1.0
        return factor


def _identity(expectancy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(outcomes, rows): each row's outcome identity E/|E| (0 where it expects nothing), and whether it expects."""
    strength = row_sum(expectancy.T)
    some = strength > 0
    return expectancy / np.where(some, strength, 1.0), some


BUILTIN = {
    "random": RandomCaregiver,
    "oracle": OracleCaregiver,
    "wsls": WinStayLoseShiftCaregiver,
    "exclusion": ExclusionCaregiver,
    "associative": AssociativeCaregiver,
    "atp": ATPCaregiver,
}
