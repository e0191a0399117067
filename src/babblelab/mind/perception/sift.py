"""The robot's visual system: SIFT → self-organising codebook → Widrow–Hoff perceptron.

``SiftPerceiver`` keeps one independent visual system per session (a row per session id):
its own copy of the codebook, which keeps adapting online, and its own perceptron weights.
Every session of one study (its seed) and parameter set starts from the same pre-trained codebook (the
robot's "visual development"), computed once per process.

Everything here is a pure function of the seed and the observations: replaying the same
observations in the same order rebuilds bit-identical weights (see ``state_digest``).
"""

from __future__ import annotations

import functools
import hashlib
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from babblelab.errors import UserError
from babblelab.images.render import OBJECT_IDS, cluttered_view, generic_view, rendered_view
from babblelab.mind.perception.features import SiftParams, colour_histogram, mirrored, sift_features
from babblelab.mind.perception.perceptron import initial_weights, internal_state_prediction, widrow_hoff
from babblelab.mind.perception.ranges import Range, check_ranges
from babblelab.mind.perception.som import (
    SomParams,
    adapt_online,
    best_matching_units,
    layout_histogram,
    train_som,
    visual_features,
)


class _Named(Protocol):
    @property
    def id(self) -> str: ...


class PerceivedStudy(Protocol):
    """What a perceiver reads of a study (a Study, or evaluate's study of image classes)."""

    @property
    def needs(self) -> Sequence[str]: ...
    @property
    def objects(self) -> Sequence[_Named]: ...

# Stream tags keep the random numbers of different purposes independent of each other.
_DEVELOPMENT, _WEIGHTS, _TABLE = 0xDE7E10, 0x3E16475, 0x7AB1E


class ParameterError(UserError, ValueError):
    """A perception parameter (e.g. in a study's [perception.params]) that does not exist or has the wrong type."""


@dataclass(frozen=True)
class PerceptionParams:
    """All the knobs of the visual system (every value is an assumption; see docs/perception.md)."""

    sift: SiftParams = field(default_factory=SiftParams)
    som: SomParams = field(default_factory=SomParams)
    learning_rate: float = 0.3
    """Widrow–Hoff ε. |VF|² ≈ 1.09, so one step removes about a third of the error on the view
    just seen: fast enough that s_i grows within a few trials, slow enough that the latest view
    does not overwrite what earlier ones taught."""
    weight_init_scale: float = 0.01
    colour_bins: int = 0
    """0: the paper's grey SIFT only. Above 0 (an option beyond the paper): VF also holds a hue
    histogram of this many bins, plus a colourless bin, of the frame's centre disc."""
    mirror_learning: bool = False
    """An option beyond the paper: after each view it learns from, the perceptron takes a second
    Widrow–Hoff step on the view's mirror image (its descriptors permuted, no second SIFT), as
    if the object had been shown turned the other way."""

    def __post_init__(self) -> None:
        check_ranges(self, "", PERCEPTION_RANGES)

    @property
    def feature_count(self) -> int:
        """Length of VF: the codebook histogram, the colour histogram if any, the bias."""
        return self.som.histogram_size + (self.colour_bins + 1 if self.colour_bins else 0) + 1

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> PerceptionParams:
        """Parameters from a flat mapping such as a study's ``[perception.params]`` table.

        Keys are ``learning_rate``, ``weight_init_scale``, ``sift.<field>`` and ``som.<field>``;
        an unknown key or a value of the wrong type is a ParameterError that names the key.
        """
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {"sift": {}, "som": {}}
        for key, value in values.items():
            group, _, name = key.rpartition(".")
            target: Any = cls if not group else {"sift": SiftParams, "som": SomParams}.get(group)
            known = {f.name: f for f in fields(target)} if target else {}
            if name not in known or (not group and name in nested):
                raise ParameterError(f"unknown perception parameter {key!r}")
            expected = type(getattr(target(), name))
            if isinstance(value, bool) != (expected is bool) or not isinstance(value, (expected, int)):
                raise ParameterError(f"perception parameter {key!r} must be {expected.__name__}, got {value!r}")
            (nested[group] if group else top)[name] = expected(value)
        try:
            return cls(sift=SiftParams(**nested["sift"]), som=SomParams(**nested["som"]), **top)
        except ValueError as error:  # a value out of its range, named by the parameter's own check
            raise ParameterError(f"perception parameter {error}") from None


PERCEPTION_RANGES = {
    # |VF|² ≈ 1.09, so ε above 1 overshoots the view just seen, and beyond ≈ 1.8 Widrow–Hoff diverges
    "learning_rate": Range(0, 1, low_open=True),
    "weight_init_scale": Range(0, 1),
    "colour_bins": Range(0, 64),  # 0: off
}


def derive_seed(*parts: int) -> int:
    """A 63-bit seed determined by ``parts``; different parts give unrelated seeds."""
    state = np.random.SeedSequence([int(p) % 2**63 for p in parts]).generate_state(2, np.uint64)
    return int(state[0] >> np.uint64(1))


def table_view_seed(seed: int, session_id: int, object_index: int) -> int:
    """Seed of the view of object ``object_index`` lying on the table in front of a session's robot."""
    return derive_seed(seed, _TABLE, session_id, object_index)


def _development_views(seed: int, count: int, development: str = "rendered") -> list[np.ndarray]:
    """What the robot saw while growing up: generic scenes and, unlabelled, the study objects;
    ``varied`` adds cluttered views of them (sharp busy backgrounds, other things about)."""
    kinds = 2 if development == "rendered" else 3
    views = []
    for k in range(count):
        view_seed = derive_seed(seed, _DEVELOPMENT, k)
        kind, object_id = k % kinds, OBJECT_IDS[(k // kinds) % len(OBJECT_IDS)]
        if kind == 0:
            views.append(generic_view(view_seed))
        elif kind == 1:
            views.append(rendered_view(object_id, view_seed))
        else:
            views.append(cluttered_view(object_id, view_seed))
    return views


@dataclass(frozen=True)
class VisualDevelopment:
    """What every robot of one seed starts with: a trained codebook and its habitual histogram."""

    codebook: np.ndarray
    baseline: np.ndarray


def visual_development(seed: int, params: PerceptionParams = PerceptionParams()) -> VisualDevelopment:
    """Codebook pre-training; identical for every session of ``seed`` and ``params``, computed once."""
    # One computation even when many sessions start at once (a live study's first minute):
    # without the lock each concurrent caller would pre-train its own copy, 20 joins taking ~20 s.
    with _development_lock:  # keyed by what development depends on: other knobs share the codebook
        return _visual_development(seed, PerceptionParams(sift=params.sift, som=params.som,
                                                          colour_bins=params.colour_bins))


_development_lock = threading.Lock()


@functools.lru_cache(maxsize=4)
def _visual_development(seed: int, params: PerceptionParams) -> VisualDevelopment:
    views = _development_views(seed, params.som.pretrain_views, params.som.development)
    per_view = [_describe(view, params) for view in views]
    codebook = train_som(np.vstack([seen.descriptors for seen in per_view]), params.som,
                         np.random.default_rng(derive_seed(seed, _DEVELOPMENT)))
    baseline = np.mean([_histogram(codebook, seen, params.som) for seen in per_view if len(seen.descriptors)],
                       axis=0)
    for array in (codebook, baseline):
        array.setflags(write=False)  # shared by every caller: copy before adapting
    return VisualDevelopment(codebook, baseline)


@dataclass(frozen=True)
class _Described:
    """What the eye takes from a frame before the codebook: SIFT descriptors, their positions,
    and the optional colour histogram (empty when ``colour_bins`` is 0)."""

    descriptors: np.ndarray
    positions: np.ndarray
    colour: np.ndarray


def _describe(view: np.ndarray, params: PerceptionParams) -> _Described:
    descriptors, positions = sift_features(view, params.sift)
    colour = (colour_histogram(view, params.colour_bins, params.som.centre_radius) if params.colour_bins
              else np.zeros(0))
    return _Described(descriptors, positions, colour)


def _histogram(codebook: np.ndarray, seen: _Described, som: SomParams, units: np.ndarray | None = None) -> np.ndarray:
    if units is None:
        units = best_matching_units(codebook, seen.descriptors)
    layout = layout_histogram(units, som.units, seen.positions, som.layout, som.power, som.centre_radius)
    return np.concatenate([layout, seen.colour]) if len(seen.colour) else layout


def pretrained_codebook(seed: int, params: PerceptionParams = PerceptionParams()) -> np.ndarray:
    """The codebook after visual development (read-only; shared)."""
    return visual_development(seed, params).codebook


class SiftPerceiver:
    """One SIFT visual system per session; rows are positions in ``session_ids``."""

    name = "sift"
    needs_views = True

    def __init__(self, study: PerceivedStudy, session_ids: np.ndarray, seed: int, params: PerceptionParams | None = None):
        if params is None:  # a study may tune perception in its [perception.params] table
            perception = getattr(study, "perception", None)
            params = PerceptionParams.from_mapping(getattr(perception, "params", None) or {})
        self.params = params
        self.seed = int(seed)
        self.needs = list(study.needs)
        self.object_ids = [obj.id for obj in study.objects]
        self.session_ids = np.asarray(session_ids, dtype=np.int64).reshape(-1)
        rows = len(self.session_ids)
        features = params.feature_count
        # Visual development belongs to the study's robot, not to one session: every session
        # of a study starts from the same codebook, trained once per process (a live server
        # would otherwise pre-train a codebook at every join).
        development = visual_development(int(getattr(study, "seed", 0)), params)
        self._baselines = np.repeat(development.baseline[None], rows, axis=0)
        self._codebooks = np.repeat(development.codebook[None], rows, axis=0)
        self._weights = np.zeros((rows, features, len(self.needs)))
        for row, sid in enumerate(self.session_ids):  # each session's own seeded start
            rng = np.random.default_rng(derive_seed(self.seed, _WEIGHTS, int(sid)))
            self._weights[row] = initial_weights(rng, features, len(self.needs), params.weight_init_scale)
        self._observations = np.zeros(rows, np.int64)
        # The table's views are rendered lazily (first stimulus()); their VFs are recomputed
        # only for rows whose codebook has adapted since.
        self._table_features: list[list[_Described]] | None = None
        self._table_vf = np.zeros((rows, len(self.object_ids), features))
        self._table_seen = np.zeros((rows, len(self.object_ids)), bool)
        self._table_stale = np.ones(rows, bool)

    # ------------------------------------------------------------------ outputs

    def stimulus(self) -> np.ndarray:
        """s[row, i] = max over the objects on the table of clip(ISP_i, 0, 1)  (eq. 1's s_i)."""
        self._refresh_table()
        isp = np.einsum("rof,rfn->ron", self._table_vf, self._weights)
        intensity = np.where(self._table_seen[..., None], np.clip(isp, 0.0, 1.0), 0.0)
        if intensity.shape[1] == 0:
            return np.zeros((len(self.session_ids), len(self.needs)))
        return intensity.max(axis=1)

    def observe(self, rows: np.ndarray, objects: np.ndarray, views: Sequence[np.ndarray | None] | None,
                ris: np.ndarray | None) -> np.ndarray:
        """See each given view, predict the need it satisfies, then learn from the observed RIS.

        Returns the predicted need index per given row (before learning), or -1 when the view
        is missing or has no keypoints; such a row learns nothing.
        """
        if views is None or ris is None:
            raise ValueError("a perceiver that looks needs the views and the RIS")
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        ris = np.asarray(ris, dtype=float).reshape(len(rows), len(self.needs))
        if len(views) != len(rows) or len(np.asarray(objects).reshape(-1)) != len(rows):
            raise ValueError("observe needs one object, one view and one RIS row per given row")
        predicted = np.full(len(rows), -1, np.int64)
        for i, (row, view) in enumerate(zip(rows, views)):
            predicted[i] = self._see_and_learn(int(row), view, ris[i])
        return predicted

    def classify(self, rows: np.ndarray, views: Sequence[np.ndarray | None]) -> np.ndarray:
        """The predicted need per given row, without learning anything (-1 when not informed)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        predicted = np.full(len(rows), -1, np.int64)
        for i, (row, view) in enumerate(zip(rows, views)):
            seen = self._look(int(row), view)
            if seen is not None:
                predicted[i] = int(np.argmax(internal_state_prediction(self._weights[row], seen.vf)))
        return predicted

    def state_digest(self) -> str:
        """sha256 over every learnt quantity (codebooks, weights, observation counts)."""
        digest = hashlib.sha256()
        for array in (self._codebooks, self._weights, self._observations, self._baselines):
            digest.update(str(array.shape).encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        return digest.hexdigest()

    def state(self) -> dict[str, np.ndarray]:
        """Copies of the learnt arrays, for saving a snapshot."""
        return {"codebooks": self._codebooks.copy(), "weights": self._weights.copy(),
                "observations": self._observations.copy(), "baselines": self._baselines.copy()}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a snapshot taken by ``state()`` from a perceiver built with the same arguments."""
        keys = ("codebooks", "weights", "observations") + (("baselines",) if "baselines" in state else ())
        for key in keys:  # a snapshot from before habituation has no baselines: they stay developmental
            current = getattr(self, f"_{key}")
            if np.shape(state[key]) != current.shape:
                raise ValueError(f"snapshot {key} has shape {np.shape(state[key])}, expected {current.shape}")
        self._codebooks = np.array(state["codebooks"], dtype=self._codebooks.dtype)
        self._weights = np.array(state["weights"], dtype=float)
        self._observations = np.array(state["observations"], dtype=np.int64)
        if "baselines" in state:
            self._baselines = np.array(state["baselines"], dtype=float)
        self._table_stale[:] = True

    # ------------------------------------------------------------------ internals

    def _look(self, row: int, view: np.ndarray | None) -> _Seen | None:
        """What one row's robot makes of a view, or None when the view informs nothing."""
        if view is None:
            return None
        described = _describe(view, self.params)
        if len(described.descriptors) == 0:
            return None
        units = best_matching_units(self._codebooks[row], described.descriptors)
        histogram = _histogram(self._codebooks[row], described, self.params.som, units)
        return _Seen(described, units, histogram, visual_features(histogram, self._baselines[row], self.params.som.bias))

    def _see_and_learn(self, row: int, view: np.ndarray | None, ris: np.ndarray) -> int:
        seen = self._look(row, view)
        if seen is None:
            return -1
        predicted = int(np.argmax(internal_state_prediction(self._weights[row], seen.vf)))
        weights = widrow_hoff(self._weights[row], seen.vf, ris, self.params.learning_rate)
        if self.params.mirror_learning:
            weights = widrow_hoff(weights, self._mirror_image_vf(row, seen.described), ris, self.params.learning_rate)
        self._weights[row] = weights
        som = self.params.som
        self._codebooks[row] = adapt_online(self._codebooks[row], seen.described.descriptors,
                                            int(self._observations[row]), som, seen.units)
        self._baselines[row] += som.habituation_rate * (seen.histogram - self._baselines[row])
        self._observations[row] += 1
        self._table_stale[row] = True
        return predicted

    def _mirror_image_vf(self, row: int, described: _Described) -> np.ndarray:
        descriptors, positions = mirrored(described.descriptors, described.positions)
        histogram = _histogram(self._codebooks[row], _Described(descriptors, positions, described.colour), self.params.som)
        return visual_features(histogram, self._baselines[row], self.params.som.bias)

    def _refresh_table(self) -> None:
        if self._table_features is None:
            self._table_features = [
                [_describe(rendered_view(obj, table_view_seed(self.seed, int(sid), k)), self.params)
                 for k, obj in enumerate(self.object_ids)]
                for sid in self.session_ids
            ]
            self._table_seen = np.array([[len(seen.descriptors) > 0 for seen in row] for row in self._table_features],
                                        bool).reshape(len(self.session_ids), len(self.object_ids))
        som = self.params.som
        for row in np.flatnonzero(self._table_stale):
            for k, seen in enumerate(self._table_features[row]):
                if len(seen.descriptors):  # an object the robot cannot see keeps VF 0 and s_i 0
                    histogram = _histogram(self._codebooks[row], seen, som)
                    self._table_vf[row, k] = visual_features(histogram, self._baselines[row], som.bias)
        self._table_stale[:] = False


@dataclass(frozen=True)
class _Seen:
    """A view as one robot saw it: what the eye took from it, the descriptors' best-matching
    units, the histogram and VF."""

    described: _Described
    units: np.ndarray
    histogram: np.ndarray
    vf: np.ndarray
