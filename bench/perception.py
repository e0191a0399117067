"""Benchmark of the SIFT visual system; prints one JSON object (not a test).

Two parameter sets are measured in the same run:
  - ``baseline``: the earlier defaults, the whole frame given to SIFT as it is (``sift.fovea`` 0);
  - ``current``: today's defaults (``PerceptionParams()``), whose SIFT sees the frame's contrast
    fall off away from its centre.

Latency, on one core, per 256×256 rendered image, timed interleaved image by image so a busy
machine slows all of them alike:
  - sift_opencv_default: OpenCV SIFT alone with its default parameters on the full-size frame;
  - sift_alone: SIFT alone with the perceiver's parameters (shrunk frame, keypoint cap) but
    without the fovea, the yardstick of the target "perception ≤ SIFT alone + 1 ms";
  - pipeline_<set>: one full ``SiftPerceiver.observe`` (SIFT + best-matching units + VF +
    prediction + Widrow–Hoff + online SOM step) with that parameter set;
  - pipeline_<set>_beyond_sift: the same call with SIFT's results handed over, i.e. what the
    pipeline adds to SIFT alone (the fovea included), timed directly.

Accuracy: train on K views per object, test on the rest, for K in 1, 3, 5, 10, on every image
set: the project's two generators (``rendered``, ``cluttered``: a fresh pool per seed) and the
folders made apart from the renderer (``tests/data/photos``: drawn with Pillow;
``tests/data/shaded``: lit 3-D surfaces). Each seed is a fresh robot and a fresh split; the
figures are the mean over seeds and a 95 % t-interval of that mean. ``OPTIONS`` (off by
default) are measured after 10 views per object on every set, in the same run.

Usage:  nice -n 10 .venv/bin/python bench/perception.py [--images 60] [--seeds 5] [--test-per-class 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import time
from pathlib import Path

# One core: BLAS reads this when numpy loads, so it must be set before the imports below.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np
from scipy import stats

from babblelab.images.folder import load_folder
from babblelab.images.render import GENERATORS, OBJECT_IDS, rendered_view
from babblelab.mind.perception import sift as sift_module
from babblelab.mind.perception.evaluate import evaluate, rendered_dataset
from babblelab.mind.perception.features import foveated, sift_descriptors, to_gray
from babblelab.mind.perception.sift import PerceptionParams, SiftPerceiver, derive_seed
from babblelab.study.config import default_study

TRAINING_SIZES = (1, 3, 5, 10)
DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
FOLDERS = {"drawn": DATA / "photos", "shaded": DATA / "shaded"}
BASELINE = {"sift.fovea": 0.0}
PARAMETER_SETS = {"baseline": PerceptionParams.from_mapping(BASELINE), "current": PerceptionParams()}
# The yardstick: SIFT on the shrunk frame with the perceiver's settings, without the fovea (which
# is the perceiver's own step and counted with what it adds).
SIFT_ALONE = dataclasses.replace(PARAMETER_SETS["current"].sift, fovea=0.0)
# Options off by default, measured after 10 views per object beside the defaults: the hue
# histogram (beyond the paper), and the most accurate setting on validation views of
# docs/perception.md (chosen there, measured here on the held-out folders once).
OPTIONS = {
    "colour": {"colour_bins": 8},
    "best_on_validation": {"sift.max_keypoints": 75, "som.rows": 12, "som.cols": 12, "som.layout": "nested",
                           "mirror_learning": True},
}
# Timed as well: a 12×12 or 16×16 map on the 75 strongest keypoints, to show what they cost.
TIMED_SETS = {**PARAMETER_SETS, **{f"som{side}_75_keypoints": PerceptionParams.from_mapping(
    {"som.rows": side, "som.cols": side, "sift.max_keypoints": 75}) for side in (12, 16)},
    "best_on_validation": PerceptionParams.from_mapping(OPTIONS["best_on_validation"])}


def _stats(ms: list[float]) -> dict:
    return {"median": round(float(np.median(ms)), 3), "p95": round(float(np.percentile(ms, 95)), 3)}


def _observer(robot: SiftPerceiver):
    """A timing step: hand view k (object k mod 3, which satisfies need k mod 3) to ``robot``."""
    return lambda k, view: robot.observe(np.array([0]), np.array([k % 3]), [view], np.eye(3)[k % 3][None])


def latency(n_images: int, seed: int) -> dict:
    views = [rendered_view(OBJECT_IDS[k % 3], derive_seed(seed, 0xBE7C, k)) for k in range(n_images)]
    study = default_study()  # cookie→hunger, drink→thirst, teddy→curiosity: object k is need k
    robots = {name: SiftPerceiver(study, np.array([0]), seed, params)  # pre-training happens here, untimed
              for name, params in TIMED_SETS.items()}
    opencv_default = cv2.SIFT_create()
    steps = {
        "sift_opencv_default": lambda k, view: opencv_default.detectAndCompute(to_gray(view, 256), None),
        "sift_alone": lambda k, view: sift_descriptors(view, SIFT_ALONE),
    }
    for name, robot in robots.items():
        steps[f"pipeline_{name}"] = _observer(robot)
    wall: dict[str, list[float]] = {name: [] for name in steps}
    cpu: dict[str, list[float]] = {name: [] for name in steps}
    for k, view in enumerate(views):
        for name, step in steps.items():
            start, own = time.perf_counter(), time.thread_time()
            step(k, view)
            wall[name].append((time.perf_counter() - start) * 1000)
            cpu[name].append((time.thread_time() - own) * 1000)
    result = {name: {**_stats(wall[name]), "cpu": _stats(cpu[name])} for name in steps}
    for name in robots:
        result[f"pipeline_{name}_minus_sift_alone_cpu_median_ms"] = round(
            result[f"pipeline_{name}"]["cpu"]["median"] - result["sift_alone"]["cpu"]["median"], 3)
    result.update(beyond_sift(views, study, seed))
    result["ratio_current_to_baseline_cpu_median"] = round(
        result["pipeline_current"]["cpu"]["median"] / result["pipeline_baseline"]["cpu"]["median"], 3)
    result["note"] = ("median/p95: wall-clock ms; cpu: this thread's CPU ms (robust to other load). "
                      "OpenCV and BLAS limited to one thread.")
    result["images"] = n_images
    return result


def beyond_sift(views: list[np.ndarray], study, seed: int) -> dict:
    """CPU ms per view of everything ``observe`` does besides SIFT, timed directly: SIFT's
    results are computed first and handed over. On a loaded machine the difference of two
    medians above swings by a millisecond; this does not."""
    computed = sift_module.sift_features
    known = {(id(view), params.sift): computed(view, params.sift) for view in views for params in TIMED_SETS.values()}
    gray = {id(view): to_gray(view, SIFT_ALONE.work_size) for view in views}
    robots = {name: SiftPerceiver(study, np.array([1]), seed, params) for name, params in TIMED_SETS.items()}

    def after_sift(view, params):  # the fovea is the perceiver's step before SIFT: it is timed
        if params.fovea:
            foveated(gray[id(view)], params.fovea)
        return known[(id(view), params)]

    # Looked up by identity: hashing the pixels, as _RememberedFeatures does, would be timed too.
    sift_module.sift_features = after_sift
    cpu: dict[str, list[float]] = {name: [] for name in robots}
    try:
        for k, view in enumerate(views):
            for name, robot in robots.items():
                own = time.thread_time()
                robot.observe(np.array([0]), np.array([k % 3]), [view], np.eye(3)[k % 3][None])
                cpu[name].append((time.thread_time() - own) * 1000)
    finally:
        sift_module.sift_features = computed
    return {f"pipeline_{name}_beyond_sift_cpu": _stats(ms) for name, ms in cpu.items()}


def interval(values: list[float]) -> dict:
    """Mean over seeds and a 95 % t-interval of that mean."""
    mean = float(np.mean(values))
    half = float(stats.t.ppf(0.975, len(values) - 1) * stats.sem(values)) if len(values) > 1 else float("nan")
    return {"mean": round(mean, 4), "ci95": [round(mean - half, 4), round(min(1.0, mean + half), 4)],
            "min": round(float(np.min(values)), 4), "per_seed": [round(v, 4) for v in values]}


class _RememberedFeatures:
    """SIFT of each distinct image once per run: both parameter sets share the SIFT settings, and
    every K and seed reuses the same pictures. The results are those of SIFT itself
    (it is deterministic); only the repeated work is skipped. Latency is timed without it."""

    def __init__(self, compute):
        self._compute, self._known = compute, {}

    def __call__(self, image, params):
        key = (hashlib.sha1(np.ascontiguousarray(image).tobytes()).digest(), image.shape, params)
        if key not in self._known:
            self._known[key] = self._compute(image, params)
        return self._known[key]


def accuracy(seeds: int, test_per_class: int) -> dict:
    """Per image set and parameter set: accuracy after K views per object, over ``seeds`` robots.

    A generated set draws one pool of 10 + ``test_per_class`` views per object and seed; every K
    trains on K of them and tests on the rest (a seeded split), as it does on the folders."""
    sift_module.sift_features = _RememberedFeatures(sift_module.sift_features)
    folders = {name: load_folder(path) for name, path in FOLDERS.items()}
    out: dict = {}
    for image_set in (*GENERATORS, *FOLDERS):
        pools = [folders[image_set] if image_set in folders
                 else rendered_dataset(OBJECT_IDS, max(TRAINING_SIZES) + test_per_class, seed, image_set)
                 for seed in range(seeds)]
        out[image_set] = {}
        for name, params in PARAMETER_SETS.items():
            curve = {}
            for k in TRAINING_SIZES:
                runs = [evaluate(pools[seed], k, seed, params) for seed in range(seeds)]
                curve[str(k)] = {**interval([r["accuracy"] for r in runs]),
                                 "test_images_per_seed": runs[0]["test_images"]}
            out[image_set][name] = curve
    return out


def options(seeds: int, test_per_class: int) -> dict:
    """Each of ``OPTIONS`` after 10 views per object on every set, over ``seeds`` robots."""
    out: dict = {}
    for name, values in OPTIONS.items():
        params = PerceptionParams.from_mapping(values)
        accuracy = {}
        for image_set in (*GENERATORS, *FOLDERS):
            folder = load_folder(FOLDERS[image_set]) if image_set in FOLDERS else None
            runs = [evaluate(folder if folder is not None else
                             rendered_dataset(OBJECT_IDS, max(TRAINING_SIZES) + test_per_class, seed, image_set),
                             max(TRAINING_SIZES), seed, params) for seed in range(seeds)]
            accuracy[image_set] = interval([r["accuracy"] for r in runs])
        out[name] = {"params": values, "accuracy_after_10": accuracy}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--images", type=int, default=60, help="images timed (default 60)")
    parser.add_argument("--seeds", type=int, default=5, help="robots per accuracy figure (default 5)")
    parser.add_argument("--test-per-class", type=int, default=30, help="generated test views per class")
    parser.add_argument("--latency-only", action="store_true", help="time the steps, skip the accuracy sweeps")
    args = parser.parse_args()
    cv2.setNumThreads(1)  # one core, as the target is stated
    result = {
        "perceiver": "sift",
        "image_size": [256, 256],
        "threads": cv2.getNumThreads(),
        "baseline": BASELINE,
        "latency_ms": latency(args.images, 12345),
        "targets": {"pipeline_beyond_sift_ms": 1.0, "accuracy_after_10_on_sets_not_rendered": 0.95},
    }
    if not args.latency_only:
        result["accuracy_after_training_images_per_class"] = accuracy(args.seeds, args.test_per_class)
        result["options"] = options(args.seeds, args.test_per_class)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
