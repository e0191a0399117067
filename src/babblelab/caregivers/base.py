"""The caregiver protocol, the batch model base class, and the adapter for per-session plugins.

A caregiver written by a user implements three methods, one session at a time:

    reset(rng, study)                              # a fresh participant
    choose(word, view) -> object id                 # which object to hand over
    observe(word, object, reward, expression)       # what happened

and may offer ``probabilities(word, view)`` (one probability per object of ``view.objects``).

Built-in caregivers are written for a whole batch at once (``BatchCaregiver``) and run
vectorised. Each one is a probability model: ``probabilities`` gives the chance of every
object given what the model has observed, ``observe`` is its learning rule, and the base class
draws the choice from those probabilities. The simulator samples from the same code a fitter
scores, so the two can never drift apart. ``PerSessionCaregivers`` runs a user's class once
per session, so a plugin gives the same results alone as inside a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from babblelab import kernels
from babblelab.errors import UserError
from babblelab.mind import rng
from babblelab.mind.feedback import EXPRESSIONS
from babblelab.mind.rowwise import WIDE, row_sum

if TYPE_CHECKING:
    from babblelab.caregivers.population import Population
    from babblelab.study.config import Study


@dataclass(frozen=True)
class View:
    """What a caregiver sees when the robot babbles.

    ``need`` is the ground truth, for upper-bound models such as ``oracle``; a model of a
    human must not read it (a human cannot see inside the robot).
    """

    iteration: int
    objects: tuple[str, ...]
    need: str


@runtime_checkable
class Caregiver(Protocol):
    def reset(self, rng: np.random.Generator, study: Study) -> None: ...

    def choose(self, word: str, view: View) -> str: ...

    def observe(self, word: str, object: str, reward: int, expression: str) -> None: ...


@dataclass(frozen=True)
class Parameter:
    """A free parameter of a caregiver model: its name, bounds and default, as data.

    A fitter optimises on the unbounded scale (``to_unbounded``), a population draws there too
    (``caregivers.population``): a logit of the position between the bounds, so every value it
    maps back to lies strictly inside them.
    """

    name: str
    low: float
    high: float
    default: float
    description: str = ""

    def to_unbounded(self, value):
        position = (np.asarray(value, dtype=float) - self.low) / (self.high - self.low)
        position = np.clip(position, 1e-12, 1 - 1e-12)
        return np.log(position) - np.log1p(-position)

    def from_unbounded(self, z):
        return self.low + (self.high - self.low) / (1.0 + np.exp(-np.asarray(z, dtype=float)))

    def check(self, value) -> None:
        values = np.asarray(value, dtype=float)
        if values.ndim > 1 or not np.all(np.isfinite(values)):
            raise ValueError(f"{self.name} must be a finite number or a 1-D array of one per session")
        if np.any(values < self.low) or np.any(values > self.high):
            raise ValueError(f"{self.name} must lie in [{self.low:g}, {self.high:g}], got {value}")


# Options of every model (docs/caregivers.md, "Perseveration and lapse"):
#   p = (1 − ε) · [(1 − ρ) · p_model + ρ · 1(o = previous object)] + ε / K
PERSEVERATION = Parameter("perseveration", 0.0, 1.0, 0.0,
                          "ρ: chance of handing over the previous trial's object again, whatever the word")
LAPSE = Parameter("lapse", 0.0, 1.0, 0.0, "ε: chance of a uniformly random object (inattention)")
OPTIONS = (PERSEVERATION, LAPSE)
# The counter of the draws that decide what a discrete memory keeps between sessions: beyond any
# trial's iteration, so they never coincide with a choice's draw.
FORGET_COUNTER = 2**40


def per_row(retained, ndim: int):
    """``forget``'s share as it broadcasts over a table with the participants on its first axis:
    a float as it is, one share per participant as a column of ``ndim`` axes."""
    return retained if np.ndim(retained) == 0 else np.asarray(retained, dtype=float).reshape((-1,) + (1,) * (ndim - 1))


class BatchCaregiver:
    """A caregiver model for a whole batch; rows index the batch's sessions.

    A model declares ``parameters`` (its free parameters, as ``Parameter`` data), and takes each
    of them, and each of ``OPTIONS``, in its constructor as a float or as an array with one value
    per session of the batch. It implements ``model_weights`` (its probabilities up to a factor;
    pure: no random numbers, no state change) and ``learn`` (its one learning rule). Callers use ``probabilities``,
    ``observe`` and ``choose``: the base class adds perseveration and lapse, and draws the choice
    with the session's counter-based uniform, so it is the same alone or in any batch.
    """

    name = "batch"
    batched = True
    parameters: tuple[Parameter, ...] = ()

    def __init__(self, **values):
        known = {p.name: p for p in (*self.parameters, *OPTIONS)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise TypeError(f"{type(self).__name__} got unexpected parameters {', '.join(unknown)}; "
                            f"it takes {', '.join(known)}")
        self.settings: dict[str, Any] = {}
        self.given = frozenset(values)  # set by the caller; a population draws only the others
        self.population: Population | None = None
        for name, parameter in known.items():
            value = values.get(name, parameter.default)
            parameter.check(value)
            self.settings[name] = float(value) if np.ndim(value) == 0 else np.asarray(value, dtype=float)

    @classmethod
    def all_parameters(cls) -> tuple[Parameter, ...]:
        """The model's free parameters, then the options every model has."""
        return (*cls.parameters, *OPTIONS)

    def reset(self, study: Study, seed: int, sessions: np.ndarray, vocabularies) -> None:
        self.study = study
        self.seed = int(seed)
        self.sessions = np.asarray(sessions, dtype=np.int64)
        self.n_objects = len(study.objects)
        self.n_words = len(vocabularies[0])
        self.streams = rng.Streams(self.seed, self.sessions)
        if not hasattr(self, "settings"):  # a user's batch class that does not call our __init__
            BatchCaregiver.__init__(self)
        if getattr(self, "population", None) is not None:
            assert self.population is not None
            drawn = self.population.draw(self.seed, self.sessions)
            self.settings.update({name: values for name, values in drawn.items() if name not in self.given})
        for name, value in self.settings.items():
            if np.ndim(value) and len(value) != len(self.sessions):
                raise ValueError(f"caregiver {self.name}: {name} has {len(value)} values for {len(self.sessions)} sessions")
        self.previous = np.full(len(self.sessions), -1, dtype=np.int64)

    def next_session(self, sessions: np.ndarray) -> None:
        """The same participants (parameters and memory kept) come back for their next session of a
        programme, whose ids ``sessions`` key the new session's random draws."""
        if len(sessions) != len(self.sessions):
            raise ValueError(f"caregiver {self.name}: {len(sessions)} next sessions for {len(self.sessions)} participants")
        self.sessions = np.asarray(sessions, dtype=np.int64)
        self.streams = rng.Streams(self.seed, self.sessions)
        self.previous = np.full(len(self.sessions), -1, dtype=np.int64)  # no perseveration across days

    def forget(self, retained: float) -> None:
        """Between two sessions of a programme, everything learned decays towards what the model
        knew before its first trial, keeping the share ``retained`` (1: nothing forgotten, 0: all):
        one share for every participant, or an array of one per participant (their days since their
        last session differ when some came late or missed one). A model without learned values has
        nothing to forget; a learning one must say how it forgets."""
        if type(self).learn is not BatchCaregiver.learn:
            raise UserError(f"caregiver {self.name} cannot be simulated over a programme: it does not say how it "
                            "forgets between sessions (BatchCaregiver.forget; docs/model.md)")

    def _keep_with_chance(self, retained: float, shape: tuple[int, ...]) -> np.ndarray:
        """A seeded draw per session and entry: True with chance ``retained`` (discrete memories forget this way)."""
        size = int(np.prod(shape[1:]))
        u = self.streams.uniform("caregiver", np.arange(len(self.sessions)), FORGET_COUNTER, np.arange(size))
        return (u < per_row(retained, 2)).reshape(shape)

    def _select(self, rows):
        """``rows`` for plain gathers, or a slice while every session is in the step (no copy)."""
        return slice(None) if len(rows) == len(self.sessions) else rows

    def value(self, name: str, at):
        """Parameter ``name`` for the rows ``at``: the float itself, or that rows' values."""
        value = self.settings[name]
        return value if np.ndim(value) == 0 else value[at]

    def column(self, name: str, at):
        """As ``value``, shaped to broadcast over the objects (or any last axis)."""
        value = self.settings[name]
        return value if np.ndim(value) == 0 else value[at, None]

    def _uniform(self, rows, iteration, lane=0) -> np.ndarray:
        return self.streams.uniform("caregiver", rows, iteration, lane)

    # The model's own rule -----------------------------------------------------------------
    def model_weights(self, rows, iteration, word, need) -> np.ndarray:
        """(len(rows), objects), non-negative, proportional to the model's own probabilities.

        Unnormalised so that the simulator's draw, which needs no normalising, skips it."""
        raise NotImplementedError(f"caregiver {self.name} gives no probabilities")

    def learn(self, rows, iteration, word, objects, reward, expression) -> None:
        """Default: a caregiver that does not learn."""

    # What callers use ---------------------------------------------------------------------
    def _mixes(self) -> bool:
        return _any_nonzero(self.settings["perseveration"]) or _any_nonzero(self.settings["lapse"])

    def probabilities(self, rows, iteration, word, need) -> np.ndarray:
        """(len(rows), objects): the chance of each object, given what each session has observed."""
        weights = self.model_weights(rows, iteration, word, need)
        p = weights / row_sum(weights)[:, None]
        if not self._mixes():
            return p
        at = self._select(rows)
        previous = self.previous[at]
        if np.any(self.settings["perseveration"]):
            repeat = (previous[:, None] == np.arange(self.n_objects)) & (previous >= 0)[:, None]
            rho = np.where(previous >= 0, self.value("perseveration", at), 0.0)[:, None]
            p = (1.0 - rho) * p + rho * repeat
        if np.any(self.settings["lapse"]):
            epsilon = self.column("lapse", at)
            p = (1.0 - epsilon) * p + epsilon / self.n_objects
        return p

    def observe(self, rows, iteration, word, objects, reward, expression) -> None:
        self.learn(rows, iteration, word, objects, reward, expression)
        self.previous[self._select(rows)] = objects

    def draw(self, rows, iteration, word, need) -> tuple[np.ndarray, np.ndarray]:
        """The objects chosen and the probability each had (NaN when the model gives none)."""
        if type(self).choose is not BatchCaregiver.choose:  # a batch plugin with its own choice
            objects = np.asarray(self.choose(rows, iteration, word, need), dtype=np.int64)
            return objects, np.full(len(objects), np.nan)
        # Without perseveration or lapse the model's weights are drawn from as they are: the
        # same draw as from ``probabilities``, without normalising every row.
        weights = self.probabilities(rows, iteration, word, need) if self._mixes() else \
            self.model_weights(rows, iteration, word, need)
        if kernels.on(len(rows)) and weights.shape[1] <= WIDE and np.ndim(iteration) == 1:
            from babblelab.mind.kernels import categorical_with_chance

            return categorical_with_chance(weights, self.streams.keys("caregiver"), rows, iteration)
        objects = rng.categorical(weights, self._uniform(rows, iteration))
        chosen = weights.reshape(-1)[np.arange(len(objects)) * self.n_objects + objects]
        return objects, chosen / row_sum(weights)

    def choose(self, rows, iteration, word, need) -> np.ndarray:
        return self.draw(rows, iteration, word, need)[0]


class PerSessionCaregivers(BatchCaregiver):
    """Runs one instance of a per-session caregiver class for every session of the batch.

    The plugin's own ``choose`` picks the object, with its own generator. A plugin that also
    offers ``probabilities(word, view)`` (one per object of ``view.objects``, in that order) can
    be scored like a built-in model, and the simulator records the probability of its choice.
    """

    def __init__(self, factory, label: str):
        super().__init__()
        self.factory = factory
        self.name = label

    def reset(self, study: Study, seed, sessions, vocabularies) -> None:
        super().reset(study, seed, sessions, vocabularies)
        self.vocabularies = vocabularies
        self.object_ids = tuple(o.id for o in study.objects)
        self.instances = []
        for session in self.sessions:
            with plugin_code(self.name, "constructor"):
                instance = self.factory()
            with plugin_code(self.name, "reset"):
                instance.reset(rng.generator(self.seed, int(session)), study)
            self.instances.append(instance)
        self.scored = callable(getattr(self.instances[0], "probabilities", None)) if self.instances else False

    def _views(self, rows, iteration, word, need):
        for i, row in enumerate(rows):
            view = View(int(iteration[i]), self.object_ids, self.study.needs[int(need[i])])
            yield i, self.instances[row], self.vocabularies[row][int(word[i])], view

    def model_weights(self, rows, iteration, word, need) -> np.ndarray:
        if not self.scored:
            raise NotImplementedError(f"caregiver {self.name} offers no probabilities(word, view)")
        p = np.empty((len(rows), self.n_objects))
        for i, instance, spoken, view in self._views(rows, iteration, word, need):
            p[i] = self._probabilities(instance, spoken, view)
        return p

    def _probabilities(self, instance, spoken: str, view: View) -> np.ndarray:
        with plugin_code(self.name, "probabilities"):
            values = instance.probabilities(spoken, view)
        return _checked_probabilities(values, self.n_objects, self.name)

    def draw(self, rows, iteration, word, need):
        chosen = np.empty(len(rows), dtype=np.int64)
        chance = np.full(len(rows), np.nan)
        for i, instance, spoken, view in self._views(rows, iteration, word, need):
            if self.scored:  # asked before choose, from the same state the choice is made in
                p = self._probabilities(instance, spoken, view)
            with plugin_code(self.name, "choose"):
                answer = instance.choose(spoken, view)
            if not isinstance(answer, str) or answer not in self.object_ids:
                raise UserError(f"caregiver {self.name} chose {answer!r}, not one of {', '.join(self.object_ids)}")
            chosen[i] = self.object_ids.index(answer)
            if self.scored:
                chance[i] = p[chosen[i]]
        return chosen, chance

    def learn(self, rows, iteration, word, objects, reward, expression) -> None:
        for i, row in enumerate(rows):
            with plugin_code(self.name, "observe"):
                self.instances[row].observe(self.vocabularies[row][int(word[i])], self.object_ids[int(objects[i])],
                                            int(reward[i]), EXPRESSIONS[int(expression[i])])


class plugin_code:  # lower case: used as a context manager, like contextlib's
    """Inside it, an exception of a user's caregiver class is the plugin's problem, not ours: a
    UserError naming the plugin and the method that raised, rather than "internal error". A class,
    not a generator-based context manager: it wraps every choose and observe of a per-session
    plugin, where contextlib's cost made a trivial plugin's simulation a fifth slower."""

    __slots__ = ("label", "method")

    def __init__(self, label: str, method: str):
        self.label, self.method = label, method

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, error, _traceback) -> None:
        if error is None or isinstance(error, UserError) or not isinstance(error, Exception):
            return  # nothing raised, ours to pass on, or KeyboardInterrupt and the like
        raise UserError(f"caregiver {self.label}: its {self.method} raised {kind.__name__}: {error}") from None


def _any_nonzero(value) -> bool:
    """``np.any(value)`` for a parameter: a float is compared as it is (np.any of a float costs
    microseconds, and the simulator asks every trial)."""
    return value != 0.0 if isinstance(value, float) else bool(np.any(value))


def _checked_probabilities(values, n_objects: int, label: str) -> np.ndarray:
    try:
        p = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        p = np.full(0, np.nan)  # not numbers: refused below, with what it returned
    if p.shape != (n_objects,) or not np.all(p >= 0) or not np.isclose(p.sum(), 1.0):
        raise UserError(f"caregiver {label}: probabilities must be {n_objects} non-negative numbers summing to 1, "
                         f"got {values!r}")
    return p
