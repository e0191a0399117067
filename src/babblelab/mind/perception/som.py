"""A Kohonen self-organising map used as the robot's visual codebook.

The map is a grid of units, each a prototype SIFT descriptor. An image's visual feature vector
VF is the normalised histogram of the units that best match its descriptors, plus a constant
bias term (the paper's "modified" SOM: the map is a codebook, the histogram is what the
perceptron sees).

The map is written here rather than taken from MiniSom because the engine needs things a
general library does not give together: the codebook is a plain array (so one copy per session
can be stacked, hashed for replay and serialised), every step is vectorised over a mini-batch
of descriptors, all randomness comes from a passed-in generator, and the online learning rate
and radius decay with the robot's own count of observations, which the caller controls.
``tests/test_perception_som.py`` checks the quantisation error against MiniSom's on the same data.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from babblelab.mind.perception.ranges import Range, check_ranges


@dataclass(frozen=True)
class SomParams:
    """Codebook shape and learning schedules (every value is an assumption; see docs/perception.md)."""

    rows: int = 8
    cols: int = 8
    pretrain_views: int = 72
    """Views in the robot's visual development (see ``development``)."""
    development: str = "varied"
    """``varied``: development views are in turn generic scenes, rendered study objects and
    cluttered views of them (sharp busy backgrounds, other things about); ``rendered``: the
    first two only (the earlier default)."""
    pretrain_epochs: int = 6
    batch_size: int = 16
    lr_start: float = 0.5
    lr_end: float = 0.05
    sigma_start: float = 1.5
    sigma_end: float = 0.1
    """The radius ends far below one unit, so the finished map quantises like k-means (low
    error, distinct prototypes) while its start still orders the grid topologically."""
    online_lr: float = 0.05
    """Online adaptation rate at the first observation of a session; it halves every
    ``online_half_life`` observations, as does the online radius."""
    online_sigma: float = 1.0
    online_half_life: float = 10.0
    power: float = 0.5
    """Histogram entries are (count / descriptors) ** power: the square root stops a few very
    common units (background texture) from dominating the feature vector."""
    bias: float = 0.3
    """The constant last entry of VF; its weight learns how often each need is met at all."""
    layout: str = "centre"
    """Spatial layout of the histogram: ``global`` (one histogram over the frame, the earlier
    default), ``centre`` (that one, then one of the keypoints near the frame's centre, where a
    handed object is held up to the robot's eye), ``nested`` (those two, then one of the keypoints
    within half the centre's radius), ``centre_only``, or ``pyramid`` (the global one, then one
    per quadrant)."""
    centre_radius: float = 0.3
    """The ``centre`` cell: keypoints within this fraction of the frame's size from its centre."""
    habituation_rate: float = 0.0
    """0: the habitual histogram is fixed at development. Above 0: each session's habitual
    histogram moves this fraction toward every view it sees, so the robot habituates to the
    room it is in."""

    def __post_init__(self) -> None:
        if self.layout not in LAYOUT_CELLS:
            raise ValueError(f"som.layout must be one of {', '.join(LAYOUT_CELLS)}, got {self.layout!r}")
        if self.development not in ("rendered", "varied"):
            raise ValueError(f"som.development must be rendered or varied, got {self.development!r}")
        check_ranges(self, "som.", SOM_RANGES)

    @property
    def units(self) -> int:
        return self.rows * self.cols

    @property
    def histogram_size(self) -> int:
        """Entries of the (layout's concatenated) histogram: VF has one more, the bias."""
        return self.units * LAYOUT_CELLS[self.layout]


SOM_RANGES = {
    "rows": Range(1, 64),
    "cols": Range(1, 64),
    "pretrain_views": Range(1, 10_000),
    "pretrain_epochs": Range(1, 1000),
    "batch_size": Range(1, 100_000),
    "lr_start": Range(0, 1, low_open=True),
    "lr_end": Range(0, 1, low_open=True),
    "sigma_start": Range(0, 100, low_open=True),
    "sigma_end": Range(0, 100, low_open=True),
    "online_lr": Range(0, 1),
    "online_sigma": Range(0, 100, low_open=True),
    "online_half_life": Range(0, 1e6, low_open=True),
    "power": Range(0, 2, low_open=True),
    "bias": Range(0, 10),
    "centre_radius": Range(0, 1, low_open=True),
    "habituation_rate": Range(0, 1),
}

LAYOUT_CELLS = {"global": 1, "centre": 2, "nested": 3, "centre_only": 1, "pyramid": 5}


@functools.lru_cache(maxsize=8)
def grid_distances(rows: int, cols: int) -> np.ndarray:
    """Squared distances between units on the map grid, shape (units, units)."""
    r, c = np.divmod(np.arange(rows * cols), cols)
    coords = np.stack([r, c], axis=1).astype(np.float64)
    diff = coords[:, None, :] - coords[None, :, :]
    distances = (diff**2).sum(axis=2)
    distances.setflags(write=False)
    return distances


@functools.lru_cache(maxsize=256)
def neighbourhood(rows: int, cols: int, sigma: float) -> np.ndarray:
    """Gaussian neighbourhood h[k, c] of unit k around best-matching unit c (float32, like the
    descriptors: a float64 factor makes einsum cast every product, 8× slower).

    Weights below float32's smallest normal number are set to 0: far units' weights are
    otherwise subnormal, and every product with a subnormal takes the processor's slow path
    (the online step of an 8×8 map took 0.3 ms instead of 0.2, of a 12×12 map 1.2 instead of
    0.45). Adding them changed nothing anyway: they are far below a float32 step of the sums.
    Cached because the online radius depends only on a session's count of views."""
    weights = np.exp(-grid_distances(rows, cols) / (2.0 * sigma * sigma)).astype(np.float32)
    weights[weights < np.finfo(np.float32).tiny] = 0.0
    weights.setflags(write=False)
    return weights


def best_matching_units(codebook: np.ndarray, descriptors: np.ndarray) -> np.ndarray:
    """Index of the nearest unit (Euclidean) for every descriptor row."""
    # ||x − m||² = ||x||² − 2x·m + ||m||²; ||x||² does not change the argmin.
    # einsum, not @: these products are small, and BLAS would spread them over threads (slow on
    # a busy machine) with results that can depend on the thread count (bad for replay).
    scores = np.einsum("nd,kd->nk", descriptors, codebook) * -2.0 + np.einsum("kd,kd->k", codebook, codebook)
    return np.argmin(scores, axis=1)


def quantisation_error(codebook: np.ndarray, descriptors: np.ndarray) -> float:
    """Mean Euclidean distance from each descriptor to its best-matching unit."""
    nearest = codebook[best_matching_units(codebook, descriptors)]
    return float(np.linalg.norm(descriptors - nearest, axis=1).mean())


def som_step(codebook: np.ndarray, descriptors: np.ndarray, learning_rate: float, sigma: float,
             rows: int, cols: int, units: np.ndarray | None = None) -> np.ndarray:
    """One mini-batch Kohonen step: every unit moves toward the descriptors, weighted by
    how close (on the grid) it is to each descriptor's best-matching unit.

    This is the average of the classic one-sample updates m_k += η·h(k, c(x))·(x − m_k),
    taken at a fixed codebook, so it is the same rule applied to a batch at once.
    ``units``: the descriptors' best-matching units on ``codebook``, when the caller has them.
    """
    if len(descriptors) == 0:
        return codebook
    if units is None:
        units = best_matching_units(codebook, descriptors)
    h = neighbourhood(rows, cols, sigma)[:, units]
    pull = np.einsum("kn,nd->kd", h, descriptors.astype(np.float32)) - h.sum(axis=1, keepdims=True) * codebook
    return (codebook + np.float32(learning_rate / len(descriptors)) * pull).astype(codebook.dtype)


def decayed(start: float, end: float, progress: float) -> float:
    """Exponential decay from ``start`` (progress 0) to ``end`` (progress 1)."""
    return start * (end / start) ** progress


def train_som(descriptors: np.ndarray, params: SomParams, rng: np.random.Generator) -> np.ndarray:
    """A codebook trained from scratch on ``descriptors`` with decaying rate and radius."""
    if len(descriptors) < params.units:
        raise ValueError(f"need at least {params.units} descriptors to train a {params.rows}×{params.cols} map, "
                         f"got {len(descriptors)}")
    data = descriptors.astype(np.float32)
    codebook = data[rng.choice(len(data), params.units, replace=False)].copy()
    batches_per_epoch = max(1, len(data) // params.batch_size)
    total = params.pretrain_epochs * batches_per_epoch
    step = 0
    for _ in range(params.pretrain_epochs):
        order = rng.permutation(len(data))
        for b in range(batches_per_epoch):
            batch = data[order[b * params.batch_size:(b + 1) * params.batch_size]]
            progress = step / max(1, total - 1)
            codebook = som_step(codebook, batch, decayed(params.lr_start, params.lr_end, progress),
                                decayed(params.sigma_start, params.sigma_end, progress), params.rows, params.cols)
            step += 1
    return codebook


def adapt_online(codebook: np.ndarray, descriptors: np.ndarray, observations: int, params: SomParams,
                 units: np.ndarray | None = None) -> np.ndarray:
    """The codebook after seeing one more image, ``observations`` images into the session."""
    fade = 0.5 ** (observations / params.online_half_life)
    return som_step(codebook, descriptors, params.online_lr * fade, max(params.online_sigma * fade, 0.05),
                    params.rows, params.cols, units)


def layout_cells(positions: np.ndarray, layout: str, centre_radius: float) -> np.ndarray:
    """cells[c, n]: whether descriptor n (at ``positions``, fractions of the frame) counts in cell c."""
    whole = np.ones((1, len(positions)), bool)
    if layout == "global":
        return whole
    squared = ((positions - 0.5) ** 2).sum(axis=1)
    near_centre = (squared < centre_radius**2)[None]
    if layout == "centre_only":
        return near_centre
    if layout == "centre":
        return np.vstack([whole, near_centre])
    if layout == "nested":
        return np.vstack([whole, near_centre, squared < (centre_radius / 2) ** 2])
    quadrant = (positions[:, 1] >= 0.5) * 2 + (positions[:, 0] >= 0.5)
    return np.vstack([whole, quadrant[None] == np.arange(4)[:, None]])


def layout_histogram(units: np.ndarray, n_units: int, positions: np.ndarray, layout: str,
                     power: float, centre_radius: float = 0.3) -> np.ndarray:
    """Per spatial cell: (count of descriptors per best-matching unit / the cell's descriptors)
    ** power, the cells' histograms concatenated (an empty cell is all zeros)."""
    cells = layout_cells(positions, layout, centre_radius)
    cell_index, descriptor = np.nonzero(cells)
    counts = np.bincount(cell_index * n_units + units[descriptor], minlength=len(cells) * n_units)
    totals = np.maximum(cells.sum(axis=1), 1).repeat(n_units)
    return (counts / totals) ** power


def unit_histogram(codebook: np.ndarray, descriptors: np.ndarray, power: float) -> np.ndarray:
    """(count of descriptors per best-matching unit / descriptors) ** power."""
    counts = np.bincount(best_matching_units(codebook, descriptors), minlength=len(codebook))
    return (counts / max(1, counts.sum())) ** power


def visual_features(histogram: np.ndarray, baseline: np.ndarray, bias: float) -> np.ndarray:
    """VF: the normalised best-matching-unit histogram, then a constant bias term.

    "Normalised" means: power-scaled (see ``SomParams.power``), taken relative to ``baseline``
    (the habitual histogram: at first the mean of the robot's visual development, i.e. what it
    habitually sees), and scaled to unit length. Without the baseline every histogram shares one
    large common component (the background, the usual edges), and Widrow–Hoff on such collinear
    inputs learns the last label seen instead of the object (see docs/perception.md).
    """
    vf = np.zeros(len(histogram) + 1)
    vf[-1] = bias
    relative = histogram - baseline
    length = np.linalg.norm(relative)
    if length > 0:
        vf[:-1] = relative / length
    return vf
