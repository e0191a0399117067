"""How well the visual system learns what objects are: train online on K views per class,
test on the rest. Pure: the caller supplies the images (rendered or read from a folder).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from babblelab.images.render import OBJECT_IDS, generated_view
from babblelab.mind.perception.sift import PerceptionParams, SiftPerceiver, derive_seed

_EVAL_VIEWS = 0xE7A1


@dataclass(frozen=True)
class _Object:
    id: str
    satisfies: str


@dataclass(frozen=True)
class _ClassStudy:
    """A study whose needs are the image classes: the perceptron learns one output per class."""

    needs: list[str]
    objects: list[_Object]
    seed: int
    """Seeds the robot's visual development too: each evaluation seed is a robot grown up on its
    own views, so the spread over seeds includes the codebook's (about ±0.04 on the shaded folder)."""


def rendered_dataset(classes: Sequence[str], views_per_class: int, seed: int,
                     generator: str = "rendered") -> dict[str, list[np.ndarray]]:
    """Fresh views per class from one of the project's generators, from a seed stream no
    pre-training view uses."""
    return {
        name: [generated_view(generator, name, derive_seed(seed, _EVAL_VIEWS, c, k)) for k in range(views_per_class)]
        for c, name in enumerate(classes)
    }


def split_train_test(images: Mapping[str, Sequence[np.ndarray]], train_per_class: int,
                     seed: int) -> tuple[dict[str, list[np.ndarray]], dict[str, list[np.ndarray]]]:
    """A seeded shuffle per class, then the first K views train and the rest test."""
    if train_per_class < 0:
        raise ValueError("train_per_class must be 0 or more")
    rng = np.random.default_rng(derive_seed(seed, _EVAL_VIEWS))
    train, test = {}, {}
    for name, views in images.items():
        if len(views) <= train_per_class:
            raise ValueError(f"class {name!r} has {len(views)} images; it needs more than "
                             f"--train-per-class {train_per_class} so some are left to test on")
        order = rng.permutation(len(views))
        train[name] = [views[i] for i in order[:train_per_class]]
        test[name] = [views[i] for i in order[train_per_class:]]
    return train, test


def evaluate(images: Mapping[str, Sequence[np.ndarray]], train_per_class: int, seed: int,
             params: PerceptionParams = PerceptionParams()) -> dict[str, Any]:
    """Train one robot online (classes interleaved) on K views per class, test on the rest."""
    classes = sorted(images)
    if len(classes) < 2:
        raise ValueError(f"need images of at least 2 object classes, got {len(classes)}")
    train, test = split_train_test(images, train_per_class, seed)
    study = _ClassStudy(needs=list(classes), objects=[_Object(c, c) for c in classes], seed=seed)
    robot = SiftPerceiver(study, np.array([0]), seed, params)
    timings: list[tuple[float, float]] = []  # (wall, CPU of this thread) seconds per image
    for k in range(train_per_class):
        for c, name in enumerate(classes):
            ris = np.eye(len(classes))[c][None]
            start = (time.perf_counter(), time.thread_time())
            robot.observe(np.array([0]), np.array([c]), [train[name][k]], ris)
            timings.append((time.perf_counter() - start[0], time.thread_time() - start[1]))
    confusion = np.zeros((len(classes), len(classes) + 1), np.int64)  # last column: not informed
    for c, name in enumerate(classes):
        for view in test[name]:
            start = (time.perf_counter(), time.thread_time())
            predicted = int(robot.classify(np.array([0]), [view])[0])
            timings.append((time.perf_counter() - start[0], time.thread_time() - start[1]))
            confusion[c, predicted] += 1  # -1 lands in the last column
    return _summary(classes, confusion, train_per_class, timings)


def _summary(classes: list[str], confusion: np.ndarray, train_per_class: int,
             timings: list[tuple[float, float]]) -> dict[str, Any]:
    totals = confusion.sum(axis=1)
    correct = np.diag(confusion[:, : len(classes)])
    ms = np.asarray(timings).reshape(-1, 2) * 1000.0
    wall, cpu = ms[:, 0], ms[:, 1]
    return {
        "perceiver": "sift",
        "classes": classes,
        "accuracy": float(correct.sum() / totals.sum()),
        "per_class": {name: float(correct[c] / totals[c]) for c, name in enumerate(classes)},
        "confusion": confusion[:, : len(classes)].tolist(),
        "not_informed": {name: int(confusion[c, -1]) for c, name in enumerate(classes)},
        "train_per_class": train_per_class,
        "test_images": int(totals.sum()),
        # Per image: SIFT + VF + prediction (+ learning for the training images). Wall clock;
        # the cpu_ figures count this thread's CPU only, so they hold up on a busy machine.
        "ms_per_image_median": float(np.median(wall)) if len(wall) else None,
        "ms_per_image_p95": float(np.percentile(wall, 95)) if len(wall) else None,
        "cpu_ms_per_image_median": float(np.median(cpu)) if len(cpu) else None,
        "cpu_ms_per_image_p95": float(np.percentile(cpu, 95)) if len(cpu) else None,
    }


def evaluate_rendered(train_per_class: int, seed: int, test_per_class: int = 30,
                      params: PerceptionParams = PerceptionParams(), generator: str = "rendered") -> dict[str, Any]:
    """``evaluate`` on fresh views of the study objects from one of the project's generators."""
    images = rendered_dataset(OBJECT_IDS, train_per_class + test_per_class, seed, generator)
    return evaluate(images, train_per_class, seed, params)
