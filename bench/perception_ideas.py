"""Ideas for perception on pictures made apart from the renderer, measured beside the defaults.

Not a test; prints one JSON object: per idea and image set, accuracy after 10 views per object,
mean over 5 seeds with a 95 % t-interval (each seed: its own visual development, robot and split).

The ideas (keypoint scale and choice, SIFT settings, soft spatial weights, unit weights, soft
assignment, a larger map, replayed Widrow–Hoff passes) are not options of the pipeline: this
script re-counts the codebook histogram of the real pipeline's parts (OpenCV SIFT, ``train_som``,
``best_matching_units``, ``adapt_online``, ``widrow_hoff``, the seeded split) with each change.
Every row but the fovea's starts from the earlier defaults (``sift.fovea`` 0, the default when
these were measured). The rows of the earlier and the new defaults are checked against
``evaluate`` itself (seed 0, committed shaded folder): a mismatch stops the run.

No figure here is measured on the committed held-out folders. The sets are validation sets made
in memory by the same scripts at indices the folders do not hold:
  - shaded: ``tests/data/shaded/make_shaded.py`` views 40–79 per object (the folder has 0–39),
    saved as JPEG quality 85 like the folder; the script's own object masks give the
    ``oracle`` rows (only keypoints on the object: a ceiling, not something a robot can do);
  - drawn: ``tests/data/photos/make_photos.py`` views 20–39 (the folder has 0–19);
  - rendered, cluttered: the project's generators, pools from seeds 1000–1004.

Usage:  nice -n 10 .venv/bin/python bench/perception_ideas.py [--only fovea ...]   (all: ≈8 min CPU)
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2
import numpy as np
from PIL import Image
from scipy import stats

from babblelab.images.folder import load_folder
from babblelab.images.render import OBJECT_IDS
from babblelab.mind.perception.evaluate import evaluate, rendered_dataset, split_train_test
from babblelab.mind.perception.features import foveated, to_gray
from babblelab.mind.perception.perceptron import initial_weights, widrow_hoff
from babblelab.mind.perception.sift import PerceptionParams, _development_views, derive_seed
from babblelab.mind.perception.som import SomParams, adapt_online, best_matching_units, train_som

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
SEEDS = 5
VIEWS_LEARNT = 10
SETS = ("shaded", "drawn", "cluttered", "rendered")
Keypoints = dict[str, np.ndarray]
# OpenCV lays a descriptor out as 4 × 4 cells × 8 orientations, in the keypoint's own frame; the
# mirror image's descriptor has the cell rows reversed and every orientation negated (found by
# matching the keypoints of frames and their mirrors: 4 % relative error, against 85 % unpermuted).
MIRRORED_BINS = np.arange(128).reshape(4, 4, 8)[::-1][:, :, (-np.arange(8)) % 8].ravel()
EARLIER_DEFAULTS = PerceptionParams.from_mapping({"sift.fovea": 0.0})


@dataclass(frozen=True)
class Idea:
    """One change from the defaults (the defaults: every field as given here)."""

    work_size: int = 192
    octave_layers: int = 3
    edge_threshold: float = 10.0
    sigma: float = 1.6
    detected: int = 150
    """Keypoints SIFT keeps (by response); 0: all, and ``choose`` picks ``kept`` of them."""
    kept: int = 150
    choose: str = "response"  # response | size | centre (response × Gaussian of distance from the centre)
    choose_sigma: float = 0.25
    min_size: float = 0.0
    """Keypoints smaller than this fraction of the frame are dropped."""
    size_vote: float = 0.0
    """Each keypoint votes with weight size ** this (0: one vote each, the paper's count)."""
    whole_sigma: float = 0.0
    centre_sigma: float = 0.0
    """Above 0: the centre histogram counts keypoints with a Gaussian weight instead of the 0.3 disc."""
    unit_weights: str = "none"  # none | spread (1/√std over development) | centreness
    soft: int = 0
    """Above 0: each keypoint's vote is shared among its nearest ``soft`` units."""
    som_side: int = 8
    passes: int = 1
    """Widrow–Hoff passes over the views seen (1: each view learnt once, as in a session)."""
    mirrored: bool = False
    """Each view seen is learnt a second time as its mirror image (descriptors permuted, x → 1 − x)."""
    fovea: float = 0.0
    """``sift.fovea`` of the pipeline (0: off, as in the defaults these ideas started from)."""
    oracle: bool = False

    @property
    def sift_key(self) -> tuple:
        return (self.work_size, self.octave_layers, self.edge_threshold, self.sigma, self.detected, self.fovea)


IDEAS: dict[str, tuple[Idea, tuple[str, ...]]] = {
    "earlier defaults": (Idea(), SETS),
    "octave layers 5": (Idea(octave_layers=5), SETS),
    "work size 224": (Idea(work_size=224), SETS),
    "150 of all keypoints, by response × centre Gaussian σ 0.25": (Idea(detected=0, choose="centre"), SETS),
    "centre histogram with a Gaussian weight σ 0.15": (Idea(centre_sigma=0.15), SETS),
    "3 Widrow–Hoff passes over the views seen": (Idea(passes=3), SETS),
    "vote weight = keypoint size": (Idea(detected=0, size_vote=1.0), SETS[:2]),
    "drop keypoints under 0.02 of the frame": (Idea(detected=0, min_size=0.02), SETS[:2]),
    "the 150 largest keypoints": (Idea(detected=0, choose="size"), SETS[:2]),
    "300 keypoints": (Idea(detected=300, kept=300), SETS[:2]),
    "edge threshold 20": (Idea(edge_threshold=20.0), SETS[:2]),
    "SIFT σ 2.4": (Idea(sigma=2.4), SETS[:2]),
    "whole-frame votes with a Gaussian weight σ 0.3": (Idea(detected=0, whole_sigma=0.3), SETS[:2]),
    "unit weights 1/√spread over development": (Idea(unit_weights="spread"), SETS[:2]),
    "unit weights: share of hits near the centre": (Idea(unit_weights="centreness"), SETS[:2]),
    "soft assignment to 3 units": (Idea(soft=3), SETS[:2]),
    "SOM 16×16": (Idea(som_side=16), SETS[:2]),
    "learn each view mirrored too": (Idea(mirrored=True), SETS),
    "fovea σ 0.2": (Idea(fovea=0.2), SETS),
    "fovea σ 0.3 (the new default)": (Idea(fovea=0.3), SETS),
    "fovea σ 0.4": (Idea(fovea=0.4), SETS),
    "fovea 0.3 + learn mirrored": (Idea(fovea=0.3, mirrored=True), SETS),
    "fovea 0.3 + SOM 16×16": (Idea(fovea=0.3, som_side=16), SETS),
    "fovea 0.3 + SOM 16×16 + learn mirrored": (Idea(fovea=0.3, som_side=16, mirrored=True), SETS),
    "fovea 0.3 + SOM 12×12": (Idea(fovea=0.3, som_side=12), SETS),
    "fovea 0.3 + 100 keypoints + SOM 12×12": (Idea(fovea=0.3, detected=100, kept=100, som_side=12), SETS),
    "fovea 0.3 + 75 keypoints + SOM 16×16": (Idea(fovea=0.3, detected=75, kept=75, som_side=16), SETS),
    "fovea 0.3 + 75 keypoints + SOM 12×12": (Idea(fovea=0.3, detected=75, kept=75, som_side=12), SETS),
    "fovea 0.3 + octave layers 5": (Idea(fovea=0.3, octave_layers=5), SETS[:3]),
    "fovea 0.3 + 3 Widrow–Hoff passes": (Idea(fovea=0.3, passes=3), SETS[:3]),
    "oracle: keypoints on the object only": (Idea(detected=0, oracle=True), ("shaded",)),
    "oracle + SOM 16×16": (Idea(detected=0, oracle=True, som_side=16), ("shaded",)),
}


def keypoints(image: np.ndarray, idea: Idea) -> Keypoints:
    """RootSIFT descriptors, positions, sizes (fractions of the frame) and responses, strongest first."""
    gray = to_gray(image, idea.work_size)
    if idea.fovea:
        gray = foveated(gray, idea.fovea)
    detector = cv2.SIFT_create(nfeatures=idea.detected, nOctaveLayers=idea.octave_layers,  # type: ignore[attr-defined]
                               contrastThreshold=0.02, edgeThreshold=idea.edge_threshold, sigma=idea.sigma)
    found, described = detector.detectAndCompute(gray, None)
    if described is None or not found:
        return {"desc": np.zeros((0, 128), np.float32), "pos": np.zeros((0, 2)), "size": np.zeros(0),
                "resp": np.zeros(0)}
    order = np.argsort([-k.response for k in found], kind="stable")
    desc = described[order].astype(np.float32)
    frame = np.array([gray.shape[1], gray.shape[0]], float)
    return {"desc": np.sqrt(desc / np.maximum(desc.sum(axis=1, keepdims=True), 1e-12)),
            "pos": np.array([found[i].pt for i in order]) / frame,
            "size": np.array([found[i].size for i in order]) / frame.max(),
            "resp": np.array([found[i].response for i in order])}


def chosen(found: Keypoints, idea: Idea) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(descriptors, positions, vote weights) of the keypoints the idea keeps."""
    keep = np.flatnonzero(found["size"] >= idea.min_size)
    if idea.choose == "size":
        keep = keep[np.argsort(-found["size"][keep], kind="stable")]
    elif idea.choose == "centre":
        near = np.exp(-((found["pos"][keep] - 0.5) ** 2).sum(axis=1) / (2 * idea.choose_sigma**2))
        keep = keep[np.argsort(-found["resp"][keep] * near, kind="stable")]
    keep = keep[: idea.kept]
    votes = (found["size"][keep] / 0.02) ** idea.size_vote
    return found["desc"][keep], found["pos"][keep], votes


def histogram(codebook: np.ndarray, seen: tuple[np.ndarray, np.ndarray, np.ndarray], idea: Idea) -> np.ndarray:
    """The centre layout's two histograms (whole frame, centre), each vote weighted as the idea says."""
    descriptors, positions, votes = seen
    if idea.soft:
        distances = np.einsum("kd,kd->k", codebook, codebook)[None] - 2 * np.einsum("nd,kd->nk", descriptors, codebook)
        units = np.argsort(distances, axis=1)[:, : idea.soft]
        nearest = np.take_along_axis(distances, units, axis=1)
        shares = np.exp(-(nearest - nearest[:, :1]) / 0.02)
        shares /= shares.sum(axis=1, keepdims=True)
    else:
        units, shares = best_matching_units(codebook, descriptors)[:, None], np.ones((len(descriptors), 1))
    squared = ((positions - 0.5) ** 2).sum(axis=1)
    whole = np.exp(-squared / (2 * idea.whole_sigma**2)) if idea.whole_sigma else np.ones(len(squared))
    centre = (np.exp(-squared / (2 * idea.centre_sigma**2)) if idea.centre_sigma
              else (squared < 0.3**2).astype(float))
    cells = []
    for weight in (whole * votes, centre * votes):
        counts = np.bincount(units.ravel(), weights=(weight[:, None] * shares).ravel(), minlength=len(codebook))
        cells.append((counts / max(weight.sum(), 1e-12)) ** 0.5)
    return np.concatenate(cells)


def features(histogram_: np.ndarray, development: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """VF as ``som.visual_features`` makes it, with the idea's per-entry unit weights."""
    _, baseline, weights = development
    relative = (histogram_ - baseline) * weights
    length = np.linalg.norm(relative)
    return np.r_[relative / length if length > 0 else relative, 0.3]


class Bench:
    def __init__(self, masks: dict[str, np.ndarray]):
        self._found: dict[tuple, list[Keypoints]] = {}
        self._developments: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.masks = masks

    def described(self, name: str, images: list[np.ndarray], idea: Idea) -> list[Keypoints]:
        key = (name, idea.sift_key)
        if key not in self._found:
            self._found[key] = [keypoints(image, idea) for image in images]
        return self._found[key]

    def development(self, seed: int, idea: Idea) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Codebook, habitual histogram and unit weights after the robot's development (as the
        pipeline's, with the idea's keypoints)."""
        key = (seed, idea.sift_key, idea.kept, idea.choose, idea.min_size, idea.size_vote, idea.som_side,
               idea.whole_sigma, idea.centre_sigma, idea.soft, idea.unit_weights)
        if key not in self._developments:
            views = _development_views(seed, SomParams().pretrain_views, "varied")
            seen = [chosen(found, idea) for found in self.described(f"development {seed}", views, idea)]
            som = SomParams(rows=idea.som_side, cols=idea.som_side)
            codebook = train_som(np.vstack([s[0] for s in seen]), som, np.random.default_rng(derive_seed(seed, 0xDE7E10)))
            histograms = np.array([histogram(codebook, s, idea) for s in seen if len(s[0])])
            self._developments[key] = (codebook, histograms.mean(axis=0), unit_weights(codebook, seen, histograms, idea))
        return self._developments[key]

    def accuracy(self, pool: dict[str, list[np.ndarray]], name: str, seed: int, idea: Idea) -> float:
        codebook, baseline, weights = self.development(seed, idea)
        classes = sorted(pool)
        found = {c: self.described(f"{name} {c}", pool[c], idea) for c in classes}
        if idea.oracle:
            found = {c: [on_object(f, mask) for f, mask in zip(found[c], self.masks[c])] for c in classes}
        train, test = split_train_test({c: list(range(len(pool[c]))) for c in classes}, VIEWS_LEARNT, seed)
        som = SomParams(rows=idea.som_side, cols=idea.som_side)
        w = initial_weights(np.random.default_rng(derive_seed(seed, 0x3E16475, 0)), len(baseline) + 1, len(classes), 0.01)
        learnt, views_seen = [], 0
        for k in range(VIEWS_LEARNT):
            for c, cls in enumerate(classes):
                seen = chosen(found[cls][train[cls][k]], idea)
                if len(seen[0]):
                    vf = features(histogram(codebook, seen, idea), (codebook, baseline, weights))
                    w = widrow_hoff(w, vf, np.eye(len(classes))[c], 0.3)
                    if idea.mirrored:
                        mirror = (seen[0][:, MIRRORED_BINS], np.c_[1 - seen[1][:, 0], seen[1][:, 1]], seen[2])
                        mirror_vf = features(histogram(codebook, mirror, idea), (codebook, baseline, weights))
                        w = widrow_hoff(w, mirror_vf, np.eye(len(classes))[c], 0.3)
                        learnt.append((mirror_vf, c))
                    codebook = adapt_online(codebook, seen[0], views_seen, som)
                    views_seen += 1
                    learnt.append((vf, c))
        for _ in range(idea.passes - 1):
            for vf, c in learnt:
                w = widrow_hoff(w, vf, np.eye(len(classes))[c], 0.3)
        right = total = 0
        for c, cls in enumerate(classes):
            for i in test[cls]:
                seen = chosen(found[cls][i], idea)
                total += 1
                right += bool(len(seen[0])) and int(np.argmax(features(histogram(codebook, seen, idea),
                                                                        (codebook, baseline, weights)) @ w)) == c
        return right / total


def unit_weights(codebook: np.ndarray, seen: list, histograms: np.ndarray, idea: Idea) -> np.ndarray:
    if idea.unit_weights == "spread":  # units that fire alike on every development view say little
        weights = 1.0 / np.sqrt(np.maximum(histograms.std(axis=0), 1e-3))
        return weights / weights.mean()
    if idea.unit_weights == "centreness":  # units whose hits lie near the centre more often than most
        near, hits = np.zeros(len(codebook)), np.zeros(len(codebook))
        for descriptors, positions, _ in seen:
            if len(descriptors):
                units = best_matching_units(codebook, descriptors)
                near += np.bincount(units[((positions - 0.5) ** 2).sum(axis=1) < 0.09], minlength=len(codebook))
                hits += np.bincount(units, minlength=len(codebook))
        share = near.sum() / hits.sum()
        return np.tile((near + share) / (hits + 1) / share, 2)
    return np.ones(histograms.shape[1])


def on_object(found: Keypoints, mask: np.ndarray) -> Keypoints:
    """Only the keypoints within 3 px of the object (the oracle rows)."""
    if not len(found["pos"]):
        return found
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    x, y = np.clip((found["pos"] * np.array(mask.shape[::-1])).astype(int), 0, np.array(mask.shape[::-1]) - 1).T
    inside = grown[y, x]
    return {key: value[inside] for key, value in found.items()}


def saved_as_the_folder(image: Image.Image) -> np.ndarray:
    buffer = io.BytesIO()
    image.save(buffer, "JPEG", quality=85)  # as make_photos.write_folder saves every view
    return np.asarray(Image.open(io.BytesIO(buffer.getvalue())).convert("RGB"))


def validation_folders() -> tuple[dict[str, list[np.ndarray]], dict[str, list[np.ndarray]], dict[str, np.ndarray]]:
    """(shaded, drawn, shaded object masks) at the indices the committed folders do not hold."""
    sys.path[:0] = [str(DATA / "shaded"), str(DATA / "photos")]
    import make_photos
    import make_shaded

    masks: dict[str, list[np.ndarray]] = {}
    shaded_surfaces: list[np.ndarray] = []
    shade: Callable = make_shaded.shade

    def shade_and_keep_mask(surface, rng):  # the object is shaded first, what is in front of it next
        shaded_surfaces.append(surface.mask.copy())
        return shade(surface, rng)

    make_shaded.shade = shade_and_keep_mask
    shaded: dict[str, list[np.ndarray]] = {}
    for obj in make_shaded.OBJECTS:
        shaded[obj], masks[obj] = [], []
        for index in range(make_shaded.PER_CLASS, 2 * make_shaded.PER_CLASS):
            shaded_surfaces.clear()
            shaded[obj].append(saved_as_the_folder(make_shaded.make(obj, index)))
            visible = shaded_surfaces[0] & ~shaded_surfaces[1] if len(shaded_surfaces) > 1 else shaded_surfaces[0]
            masks[obj].append(visible.reshape(256, 2, 256, 2).mean(axis=(1, 3)) > 0.5)
    make_shaded.shade = shade
    drawn = {obj: [saved_as_the_folder(make_photos.make(obj, index))
                   for index in range(make_photos.PER_CLASS, 2 * make_photos.PER_CLASS)] for obj in make_photos.DRAW}
    return shaded, drawn, {obj: np.stack(m) for obj, m in masks.items()}


def interval(values: list[float]) -> dict:
    mean = float(np.mean(values))
    half = float(stats.t.ppf(0.975, len(values) - 1) * stats.sem(values))
    return {"mean": round(mean, 3), "ci95": [round(max(0.0, mean - half), 3), round(min(1.0, mean + half), 3)],
            "per_seed": [round(v, 3) for v in values]}


def check_against_the_pipeline(bench: Bench) -> None:
    """The rows of the earlier and the new defaults re-count what the pipeline counts: they must
    give ``evaluate``'s own figures."""
    folder = load_folder(DATA / "shaded")
    for idea, params in ((Idea(), EARLIER_DEFAULTS), (Idea(fovea=0.3), PerceptionParams())):
        ours = bench.accuracy(folder, "committed shaded", 0, idea)
        theirs = evaluate(folder, VIEWS_LEARNT, 0, params)["accuracy"]
        if abs(ours - theirs) > 1e-9:
            raise SystemExit(f"{idea}: the bench gives {ours}, evaluate {theirs}: the re-count is not faithful")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", nargs="*", default=None, help="measure only the ideas whose names contain one of these")
    args = parser.parse_args()
    ideas = {name: idea for name, idea in IDEAS.items()
             if args.only is None or any(part in name for part in args.only)}
    cv2.setNumThreads(1)
    shaded, drawn, masks = validation_folders()
    bench = Bench(masks)
    check_against_the_pipeline(bench)
    pools = {"shaded": [shaded] * SEEDS, "drawn": [drawn] * SEEDS}
    for generator in ("rendered", "cluttered"):
        pools[generator] = [rendered_dataset(OBJECT_IDS, 40, 1000 + seed, generator) for seed in range(SEEDS)]
    out: dict = {}
    for name, (idea, sets) in ideas.items():
        out[name] = {image_set: interval([bench.accuracy(pools[image_set][seed], f"{image_set} {seed}"
                                                         if image_set in ("rendered", "cluttered") else image_set,
                                                         seed, idea) for seed in range(SEEDS)])
                     for image_set in sets}
        print(json.dumps({name: {s: r["mean"] for s, r in out[name].items()}}), file=sys.stderr, flush=True)
    print(json.dumps({"views_learnt": VIEWS_LEARNT, "seeds": SEEDS, "ideas": out}, indent=1, ensure_ascii=False))


if __name__ == "__main__":
    main()
