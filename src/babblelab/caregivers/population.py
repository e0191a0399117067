"""A caregiver population: a group distribution of a model's parameters, one draw per participant.

The file ``babblelab fit`` writes (``population_MODEL.json``) and ``babblelab simulate
--caregiver-population FILE`` reads:

    {"schema": "babblelab.caregiver-population/1",
     "model": "atp",
     "parameters": {"alpha": {"scale": "logit", "mean": 0.1, "sd": 0.8}, ...},
     "correlation": [[1.0, 0.2, ...], ...]}        # optional; identity when absent

Each parameter is normal on its unbounded scale (``Parameter.to_unbounded``, a logit of its
position between the model's bounds), so every draw maps back inside the bounds. ``"sd": 0``
fixes a parameter at ``from_unbounded(mean)``; ``{"value": x}`` fixes it at x. Parameters the
file leaves out keep the model's defaults. Other keys (``source``, ``estimates``, …) are kept
for the record and ignored.

A participant's draw is a pure function of (seed, session id): the same simulated person
whichever batch, chunk or worker runs the session.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from babblelab.errors import UserError
from babblelab.mind import rng

SCHEMA = "babblelab.caregiver-population/1"


@dataclass(frozen=True)
class Population:
    model: str
    names: tuple[str, ...]          # the parameters drawn, in the order of ``mean``
    mean: np.ndarray                # on the unbounded scale
    factor: np.ndarray              # F with F Fᵀ = the covariance on the unbounded scale
    fixed: tuple[tuple[str, float], ...] = ()
    source: str = ""

    def draw(self, seed: int, sessions) -> dict:
        """Parameter name -> one value per session (arrays), for the model's constructor."""
        from babblelab.caregivers.builtin import BUILTIN

        sessions = np.asarray(sessions, dtype=np.int64)
        lanes = np.arange(len(self.names), dtype=np.uint64)
        normal = rng.normal(seed, sessions[:, None], 0, "caregiver_population", lanes[None, :])
        z = self.mean + normal @ self.factor.T
        by_name = {p.name: p for p in BUILTIN[self.model].all_parameters()}
        values = {name: by_name[name].from_unbounded(z[:, j]) for j, name in enumerate(self.names)}
        values.update({name: np.full(len(sessions), value) for name, value in self.fixed})
        return values

    def describe(self) -> dict:
        return {"model": self.model, "source": self.source, "drawn": list(self.names),
                "fixed": dict(self.fixed)}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise UserError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def parse_population(document, label: str = "population") -> Population:
    """Check a population document (a dict) and build its sampler; every problem names its field."""
    from babblelab.caregivers.builtin import BUILTIN

    if not isinstance(document, dict):
        raise UserError(f"{label}: expected a JSON object")
    if document.get("schema", SCHEMA) != SCHEMA:
        raise UserError(f"{label}: schema {document.get('schema')!r} is not {SCHEMA!r}")
    model = document.get("model")
    cls = BUILTIN.get(model) if isinstance(model, str) else None
    if cls is None or not cls.all_parameters():
        raise UserError(f"{label}: model must be a built-in caregiver model ({', '.join(BUILTIN)}), got {model!r}")
    known = {p.name: p for p in cls.all_parameters()}
    parameters = document.get("parameters")
    if not isinstance(parameters, dict) or not parameters:
        raise UserError(f"{label}: parameters must be an object of parameter name -> distribution")
    names, means, sds, fixed = [], [], [], []
    for name, spec in parameters.items():
        where = f"{label}: parameters.{name}"
        if name not in known:
            raise UserError(f"{where}: {model} has no such parameter; it has {', '.join(known)}")
        if not isinstance(spec, dict):
            raise UserError(f"{where} must be an object")
        if "value" in spec:
            value = _number(spec["value"], f"{where}.value")
            try:
                known[name].check(value)
            except ValueError as error:
                raise UserError(f"{where}.value: {error}") from None
            fixed.append((name, value))
            continue
        if spec.get("scale", "logit") != "logit":
            raise UserError(f"{where}.scale must be \"logit\" (normal on the logit of the position between the bounds)")
        for bound in ("low", "high"):
            if bound in spec and not np.isclose(_number(spec[bound], f"{where}.{bound}"), getattr(known[name], bound)):
                raise UserError(f"{where}.{bound} is {spec[bound]}, but {model}'s {name} has {bound} "
                                f"{getattr(known[name], bound):g}: the file was fitted with other bounds")
        sd = _number(spec.get("sd"), f"{where}.sd")
        if sd < 0:
            raise UserError(f"{where}.sd must not be negative")
        names.append(name)
        means.append(_number(spec.get("mean"), f"{where}.mean"))
        sds.append(sd)
    correlation = _correlation(document.get("correlation"), len(parameters), label)
    drawn = [i for i, spec in enumerate(parameters.values()) if "value" not in spec]
    with np.errstate(over="ignore"):  # an overflow is refused by name below
        covariance = np.outer(sds, sds) * correlation[np.ix_(drawn, drawn)]
    if not np.all(np.isfinite(covariance)):
        too_large = [name for name, sd in zip(names, sds) if not np.isfinite(sd * sd)]
        raise UserError(f"{label}: parameters.{too_large[0]}.sd is too large (its square is not a finite number)")
    return Population(str(model), tuple(names), np.asarray(means), _factor(covariance, label),
                      tuple(fixed), str(document.get("source", "")))


def _factor(covariance: np.ndarray, label: str) -> np.ndarray:
    """F with F Fᵀ = covariance, for a positive semi-definite one (an SD of 0 or a correlation
    of ±1 is allowed, which Cholesky would refuse)."""
    eigenvalues, vectors = np.linalg.eigh(covariance)
    if np.any(eigenvalues < -1e-9 * max(1.0, float(np.abs(eigenvalues).max(initial=0.0)))):
        raise UserError(f"{label}: correlation is not a valid correlation matrix (not positive semi-definite)")
    return vectors * np.sqrt(np.clip(eigenvalues, 0.0, None))


def _correlation(value, k: int, label: str) -> np.ndarray:
    if value is None:
        return np.eye(k)
    try:
        matrix = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UserError(f"{label}: correlation must be a square matrix of numbers") from None
    if matrix.shape != (k, k) or not np.all(np.isfinite(matrix)):
        raise UserError(f"{label}: correlation must be a {k}×{k} matrix of finite numbers (one row per parameter)")
    if not np.allclose(matrix, matrix.T) or not np.allclose(np.diag(matrix), 1.0) or np.any(np.abs(matrix) > 1 + 1e-9):
        raise UserError(f"{label}: correlation must be symmetric with ones on the diagonal and entries in [-1, 1]")
    return matrix


def load_population(path) -> Population:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"--caregiver-population: no such file {path}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"--caregiver-population: cannot read {path}: {error}") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise UserError(f"--caregiver-population {path}: not valid JSON (line {error.lineno}: {error.msg})") from None
    return parse_population(document, f"--caregiver-population {path}")
