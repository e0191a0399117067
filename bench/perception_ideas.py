"""Ideas for perception on pictures made apart from the renderer, measured beside the defaults.

Not a test; prints one JSON object: per idea and image set, accuracy after 10 views per object,
mean over 5 seeds with a 95 % t-interval (each seed: its own visual development, robot and split).

The ideas (keypoint scale, choice and density (a dense grid of SIFT descriptors), SIFT settings,
spatial layouts, unit weights, soft assignment, larger maps, changed development views,
replayed Widrow–Hoff passes, encoding a view by its descriptors' residuals to their units
(VLAD) instead of the histogram, a foveal crop described at its own resolution, a second map
for the centre, a test-time mirror, local contrast equalisation, the shape of the object's
outline beside the histograms) are not options of the pipeline: this script re-counts the codebook
histogram of the real pipeline's parts (OpenCV SIFT, ``train_som``, ``best_matching_units``,
``adapt_online``, ``widrow_hoff``, the seeded split) with each change. Every row starts from the
earlier defaults (``EARLIER_DEFAULTS``: today's defaults with ``sift.fovea`` 0) and says which
changes it makes. The rows of the earlier and the current defaults are checked against
``evaluate`` itself (seed 0, committed shaded folder): a mismatch stops the run.

No figure here is measured on the committed held-out folders. The sets are validation sets made
in memory by the same scripts at indices the folders do not hold:
  - shaded: ``tests/data/shaded/make_shaded.py`` views 40–79 per object (the folder has 0–39),
    saved as JPEG quality 85 like the folder; the script's own object masks give the
    ``oracle`` rows (only keypoints on the object: a ceiling, not something a robot can do);
  - drawn: ``tests/data/photos/make_photos.py`` views 20–39 (the folder has 0–19);
  - rendered, cluttered: the project's generators, pools from seeds 1000–1004.

``--timing`` instead times, per shaded validation view on one core, the pipeline's SIFT
(detection and description of the foveated frame) and what each dense grid adds to it; and, from
the descriptors to the Widrow–Hoff step, the histograms against each residual encoding.

``--timing-crop`` times, per shaded validation view, the pipeline's ``sift_features`` against
each foveal crop's two SIFTs (the smaller whole frame and the crop).

``--timing-outline`` times, per shaded validation view, the pipeline's ``sift_features`` against
GrabCut's outline and its shape, and measures how well GrabCut's outlines overlap the true ones.

Usage:  nice -n 10 .venv/bin/python bench/perception_ideas.py [--only fovea ...] [--timing] [--timing-crop]
            [--timing-outline]
        (all ideas: ≈35 min CPU)
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import io
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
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
from babblelab.mind.perception.features import (
    SiftParams,
    foveated,
    mirrored,
    normalise_descriptors,
    sift_features,
    to_gray,
)
from babblelab.mind.perception.perceptron import initial_weights, widrow_hoff
from babblelab.mind.perception.sift import _DEVELOPMENT, _WEIGHTS, PerceptionParams, _development_views, derive_seed
from babblelab.mind.perception.som import SomParams, adapt_online, best_matching_units, train_som

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
SEEDS = 5
VIEWS_LEARNT = 10
SETS = ("shaded", "drawn", "cluttered", "rendered")
Keypoints = dict[str, np.ndarray]
EARLIER_DEFAULTS = PerceptionParams.from_mapping({"sift.fovea": 0.0})


SIFT, SOM = EARLIER_DEFAULTS.sift, EARLIER_DEFAULTS.som
LEARNING_RATE = EARLIER_DEFAULTS.learning_rate


@dataclass(frozen=True)
class Idea:
    """One change from the earlier defaults (every field's default is the pipeline's own setting
    in ``EARLIER_DEFAULTS``, so a changed default of the pipeline moves these rows with it)."""

    work_size: int = SIFT.work_size
    octave_layers: int = SIFT.octave_layers
    edge_threshold: float = SIFT.edge_threshold
    contrast_threshold: float = SIFT.contrast_threshold
    sigma: float = 1.6  # OpenCV's, which the pipeline does not change
    detected: int = SIFT.max_keypoints
    """Keypoints SIFT keeps (by response); 0: all, and ``choose`` picks ``kept`` of them."""
    kept: int = SIFT.max_keypoints
    choose: str = "response"  # response | size | centre (response × Gaussian of distance from the centre)
    choose_sigma: float = 0.25
    min_size: float = 0.0
    """Keypoints smaller than this fraction of the frame are dropped."""
    size_vote: float = 0.0
    """Each keypoint votes with weight size ** this (0: one vote each, the paper's count)."""
    whole_sigma: float = 0.0
    centre_sigma: float = 0.0
    """Above 0: the centre histogram counts keypoints with a Gaussian weight instead of the disc."""
    inner_radius: float = 0.0
    """Above 0: a third histogram, of the keypoints within this fraction of the frame from its centre."""
    centre_quadrants: bool = False
    """Four more histograms, one per quadrant of the centre disc."""
    frame_quadrants: bool = False
    """Four more histograms, one per quadrant of the frame (``som.layout = "pyramid"`` beside the centre)."""
    surround: bool = False
    """The first histogram counts only the keypoints outside the centre disc (centre and surround)."""
    whole_only: bool = False
    """Only the whole frame's cell, no centre (``som.layout = "global"``)."""
    unit_weights: str = "none"  # none | spread (1/√std over development) | centreness
    soft: int = 0
    """Above 0: each keypoint's vote is shared among its nearest ``soft`` units."""
    som_side: int = SOM.rows
    passes: int = 1
    """Widrow–Hoff passes over the views seen (1: each view learnt once, as in a session)."""
    mirrored: bool = False
    """Each view seen is learnt a second time as its mirror image (descriptors permuted, x → 1 − x)."""
    fovea: float = SIFT.fovea
    """``sift.fovea`` of the pipeline (0 in the earlier defaults these ideas started from)."""
    dense: int = 0
    """Above 0: SIFT also describes a ``dense`` × ``dense`` grid of upright keypoints over the
    frame's middle ``dense_span``, at ``dense_scales`` diameters from ``dense_size`` pixels up."""
    dense_span: float = 0.6
    dense_size: float = 8.0
    dense_scales: int = 1
    dense_alone: bool = False
    """The grid's descriptors only, no detected keypoints."""
    dense_kept: float = 1.0
    """The share of the grid's points kept, those with the most gradient around them (a flat
    patch's descriptor is its noise, normalised to unit length like any other)."""
    dense_cell: bool = False
    """The grid's descriptors get their own histogram, after the detected keypoints' two."""
    augment: str = "none"
    """Development views changed before SIFT: ``none``; ``replaced`` (each view turned, scaled,
    blurred, noised and relit at random); ``added`` (the changed copies beside the originals)."""
    encoding: str = "histogram"
    """``histogram``: the paper's counts of best-matching units; ``residual``: per unit, the sum of
    (descriptor − prototype) over the descriptors it won (VLAD); ``both``: the two side by side."""
    residual_norm: str = "intra"
    """How residual sums are normalised before each cell is scaled to unit length, ``+``-joined:
    ``intra`` (each unit's sum to unit length), ``ssr`` (signed square root of every entry),
    ``rn`` (each descriptor's residual to unit length before it is summed)."""
    habitual: bool = True
    """VF is taken relative to the habitual (development-mean) encoding; False: the encoding itself."""
    oracle: bool = False
    crop: float = 0.0
    """Above 0 (foveal resolution): SIFT also runs on the frame's centre square of this side (a
    fraction of the frame), cut from the full-resolution frame and resized to ``crop_size``
    pixels; the centre histograms count the crop's keypoints, the whole frame's the frame's."""
    crop_size: int = 154
    crop_keypoints: int = SIFT.max_keypoints
    crop_contrast: float = 0.0
    """Above 0: the crop's own SIFT contrast threshold (else ``contrast_threshold``): at the
    original resolution JPEG blocks and shot noise are larger in pixels and can pass as keypoints."""
    """Keypoints SIFT keeps in the crop (by response); 0: all (for the oracle rows)."""
    crop_beside: bool = False
    """The crop's centre histogram comes after the frame's own two (whole frame, centre) instead
    of replacing the frame's centre histogram."""
    centre_som: bool = False
    """A second map of the same size, trained only on the development keypoints in the centre
    disc, gives the centre histograms their units."""
    test_mirror: bool = False
    """Classify by the mean ISP of the view and its mirror image (descriptors permuted)."""
    clahe: float = 0.0
    """Above 0: local contrast equalisation (OpenCV CLAHE, this clip limit, ``clahe_tiles``²
    tiles) of the grey frame (and crop) before the fovea: a dim, smoothly shaded object gets
    gradients as strong as a brightly lit wall's, so SIFT's strongest cut does not favour the
    lighting."""
    clahe_tiles: int = 4
    centre_gain: float = 1.0
    """The centre's histograms (every cell after the whole frame's) weigh this much more in VF
    than the whole frame's before VF is scaled to unit length."""
    outline: str = "none"
    """The shape of the object's outline beside VF (beyond the paper): ``grabcut`` (OpenCV's
    GrabCut from the frame's middle, what a robot could do), ``true`` (the generator's own mask,
    shaded validation views only: a ceiling), or ``none``."""
    outline_weight: float = 0.5
    """How long the outline's part of VF is beside the histograms' (each is scaled to unit length
    first); 0: the outline alone, without the histograms."""

    def __post_init__(self) -> None:
        if SOM.rows != SOM.cols or SOM.layout != "centre" or not SIFT.root_sift or EARLIER_DEFAULTS.colour_bins:
            raise SystemExit("the ideas re-count RootSIFT on a square map's centre layout, without colour")
        if self.encoding not in ("histogram", "residual", "both") or not set(self.residual_norm.split("+")) <= {
                "intra", "ssr", "rn"}:
            raise SystemExit(f"unknown encoding {self.encoding!r} or residual_norm {self.residual_norm!r}")
        if self.centre_som and (self.encoding != "histogram" or self.dense_cell or self.unit_weights != "none"
                                or self.whole_only or self.soft):
            raise SystemExit("a centre map is measured with the plain histograms only")
        if self.crop and self.dense:
            raise SystemExit("a foveal crop is measured without dense grids")
        if self.outline not in ("none", "grabcut", "true") or (self.outline != "none" and self.test_mirror):
            raise SystemExit(f"unknown outline {self.outline!r}, or an outline with a test-time mirror")

    @property
    def sift_key(self) -> tuple:
        return (self.work_size, self.octave_layers, self.edge_threshold, self.contrast_threshold, self.sigma,
                self.detected, self.fovea,
                self.dense, self.dense_span, self.dense_size, self.dense_scales, self.dense_alone,
                self.crop, self.crop_size, self.crop_keypoints, self.crop_contrast, self.clahe, self.clahe_tiles)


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
    "fovea 0.3 + dense grid 8×8, 8 px": (Idea(fovea=0.3, dense=8), SETS),
    "fovea 0.3 + dense grid 8×8, 8 and 16 px": (Idea(fovea=0.3, dense=8, dense_scales=2), SETS),
    "fovea 0.3 + dense grid 10×10, 8 and 16 px": (Idea(fovea=0.3, dense=10, dense_scales=2), SETS),
    "fovea 0.3 + dense grid 8×8, 8, 16 and 32 px": (Idea(fovea=0.3, dense=8, dense_scales=3), SETS),
    "fovea 0.3 + dense grid 8×8, 16 px": (Idea(fovea=0.3, dense=8, dense_size=16.0), SETS),
    "fovea 0.3 + dense grid 8×8 over 0.8, 8 and 16 px": (Idea(fovea=0.3, dense=8, dense_span=0.8, dense_scales=2), SETS),
    "fovea 0.3 + dense grid 10×10 alone, 8 and 16 px": (Idea(fovea=0.3, dense=10, dense_scales=2, dense_alone=True), SETS),
    "fovea 0.3 + dense grid 12×12 alone, 8, 16 and 32 px": (Idea(fovea=0.3, dense=12, dense_scales=3, dense_alone=True), SETS),
    "fovea 0.3 + 75 keypoints + dense grid 8×8, 8 and 16 px": (Idea(fovea=0.3, detected=75, kept=75, dense=8, dense_scales=2), SETS),
    "fovea 0.3 + dense grid 8×8, 8 and 16 px + SOM 12×12": (Idea(fovea=0.3, dense=8, dense_scales=2, som_side=12), SETS),
    "fovea 0.3 + dense grid 8×8, 8 px, own histogram": (Idea(fovea=0.3, dense=8, dense_cell=True), SETS),
    "fovea 0.3 + dense grid 8×8, 8 and 16 px, own histogram": (Idea(fovea=0.3, dense=8, dense_scales=2, dense_cell=True), SETS),
    "fovea 0.3 + dense grid 10×10, 8 px, half with the most gradient": (Idea(fovea=0.3, dense=10, dense_kept=0.5), SETS),
    "fovea 0.3 + dense grid 10×10, 8 and 16 px, half with the most gradient, own histogram": (
        Idea(fovea=0.3, dense=10, dense_scales=2, dense_kept=0.5, dense_cell=True), SETS),
    "fovea 0.3 + development views changed": (Idea(fovea=0.3, augment="replaced"), SETS),
    "fovea 0.3 + development views and changed copies": (Idea(fovea=0.3, augment="added"), SETS),
    "fovea 0.3 + the frame's 4 quadrants": (Idea(fovea=0.3, frame_quadrants=True), SETS),
    "fovea 0.3 + centre and surround (the first histogram without the centre's keypoints)": (
        Idea(fovea=0.3, surround=True), SETS),
    "fovea 0.3 + contrast threshold 0.01": (Idea(fovea=0.3, contrast_threshold=0.01), SETS),
    "fovea 0.3 + contrast threshold 0.005": (Idea(fovea=0.3, contrast_threshold=0.005), SETS),
    "fovea 0.3 + contrast threshold 0.01 + 300 keypoints": (
        Idea(fovea=0.3, contrast_threshold=0.01, detected=300, kept=300), SETS),
    "fovea 0.3 + 10 Widrow–Hoff passes": (Idea(fovea=0.3, passes=10), SETS),
    "fovea 0.3 + a third histogram within 0.15 of the centre": (Idea(fovea=0.3, inner_radius=0.15), SETS),
    "fovea 0.3 + the centre disc's 4 quadrants": (Idea(fovea=0.3, centre_quadrants=True), SETS),
    "fovea 0.3 + 75 keypoints + SOM 16×16 + learn mirrored": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=16, mirrored=True), SETS),
    "fovea 0.3 + 75 keypoints + SOM 16×16 + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=16, mirrored=True, inner_radius=0.15), SETS),
    "fovea 0.3 + 75 keypoints + SOM 16×16 + learn mirrored + dense grid 8×8, 8 px, own histogram": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=16, mirrored=True, dense=8, dense_cell=True), SETS),
    "fovea 0.3 + SOM 16×16 + a third histogram within 0.15": (Idea(fovea=0.3, som_side=16, inner_radius=0.15), SETS),
    "fovea 0.3 + 75 keypoints + SOM 16×16 + octave layers 5 + learn mirrored + a third histogram within 0.15 + 3 passes": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=16, octave_layers=5, mirrored=True, inner_radius=0.15,
             passes=3), SETS),
    "fovea 0.3 + 75 keypoints + SOM 12×12 + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=12, mirrored=True, inner_radius=0.15), SETS),
    "fovea 0.3 + 50 keypoints + SOM 16×16 + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, detected=50, kept=50, som_side=16, mirrored=True, inner_radius=0.15), SETS),
    "fovea 0.3 + 75 keypoints + SOM 20×20 + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=20, mirrored=True, inner_radius=0.15), SETS),
    "fovea 0.3 + 75 keypoints + SOM 12×12 + a third histogram within 0.15": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=12, inner_radius=0.15), SETS),
    "fovea 0.3 + learn mirrored + a third histogram within 0.15": (Idea(fovea=0.3, mirrored=True, inner_radius=0.15), SETS),
    "fovea 0.3 + residuals (VLAD), intra-normalised": (Idea(fovea=0.3, encoding="residual"), SETS),
    "fovea 0.3 + residuals, signed square root": (Idea(fovea=0.3, encoding="residual", residual_norm="ssr"), SETS),
    "fovea 0.3 + residuals, signed square root and intra-normalised": (
        Idea(fovea=0.3, encoding="residual", residual_norm="ssr+intra"), SETS),
    "fovea 0.3 + residuals to the 2 nearest units": (Idea(fovea=0.3, encoding="residual", soft=2), SETS),
    "fovea 0.3 + residuals to the 3 nearest units": (Idea(fovea=0.3, encoding="residual", soft=3), SETS),
    "fovea 0.3 + residuals beside the histograms": (Idea(fovea=0.3, encoding="both"), SETS),
    "fovea 0.3 + residuals + SOM 12×12": (Idea(fovea=0.3, encoding="residual", som_side=12), SETS),
    "fovea 0.3 + residuals + learn mirrored": (Idea(fovea=0.3, encoding="residual", mirrored=True), SETS),
    "fovea 0.3 + 75 keypoints + SOM 12×12 + learn mirrored + a third histogram within 0.15, as residuals": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=12, mirrored=True, inner_radius=0.15, encoding="residual"),
        SETS),
    "fovea 0.3 + residuals, without the habitual baseline": (Idea(fovea=0.3, encoding="residual", habitual=False), SETS),
    "fovea 0.3 + residuals to the 2 nearest units + learn mirrored": (
        Idea(fovea=0.3, encoding="residual", soft=2, mirrored=True), SETS),
    "fovea 0.3 + residuals, whole frame only": (Idea(fovea=0.3, encoding="residual", whole_only=True), SETS),
    "fovea 0.3 + residuals, each to unit length, intra-normalised": (
        Idea(fovea=0.3, encoding="residual", residual_norm="rn+intra"), SETS),
    "fovea 0.3 + residuals, each to unit length, signed square root and intra-normalised": (
        Idea(fovea=0.3, encoding="residual", residual_norm="rn+ssr+intra"), SETS),
    "fovea 0.3 + foveal crop 0.6 at 154 px, whole frame at 144 px": (
        Idea(fovea=0.3, crop=0.6, crop_size=154, work_size=144), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 160 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=160), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.7 at 179 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.7, crop_size=179, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.6 at 192 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.6, crop_size=192, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.5 at 192 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=192, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 112 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=112), SETS),
    "fovea 0.3 + foveal crop 0.5 at 64 px, whole frame at 128 px (the crop at the frame's scale)": (
        Idea(fovea=0.3, crop=0.5, crop_size=64, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.5 at 96 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=96, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.5 at 160 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=160, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.4 at 102 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.4, crop_size=102, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.4 at 128 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.4, crop_size=128, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px, 75 keypoints each": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, detected=75, kept=75, crop_keypoints=75), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + centre map": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, centre_som=True), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + SOM 16×16": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, som_side=16), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, mirrored=True, inner_radius=0.15), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + 75 keypoints + SOM 12×12 + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, detected=75, kept=75, som_side=12, mirrored=True,
             inner_radius=0.15), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + 75 keypoints + SOM 16×16 + learn mirrored + a third histogram within 0.15": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, detected=75, kept=75, som_side=16, mirrored=True,
             inner_radius=0.15), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + 75 keypoints + SOM 16×16 + octave layers 5 + learn mirrored + a third histogram within 0.15 + 3 passes": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, detected=75, kept=75, som_side=16, octave_layers=5,
             mirrored=True, inner_radius=0.15, passes=3), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px, 75 keypoints each + SOM 16×16 + octave layers 5 + learn mirrored + a third histogram within 0.15 + 3 passes": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, detected=75, kept=75, crop_keypoints=75, som_side=16,
             octave_layers=5, mirrored=True, inner_radius=0.15, passes=3), SETS),
    "fovea 0.3 + local contrast equalised (CLAHE clip 2, 4×4 tiles)": (Idea(fovea=0.3, clahe=2.0), SETS),
    "fovea 0.3 + local contrast equalised (CLAHE clip 2, 8×8 tiles)": (Idea(fovea=0.3, clahe=2.0, clahe_tiles=8), SETS),
    "fovea 0.3 + local contrast equalised (CLAHE clip 4, 4×4 tiles)": (Idea(fovea=0.3, clahe=4.0), SETS),
    "fovea 0.3 + the centre's histograms weigh 1.5× in VF": (Idea(fovea=0.3, centre_gain=1.5), SETS),
    "fovea 0.3 + the centre's histograms weigh 2× in VF": (Idea(fovea=0.3, centre_gain=2.0), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px beside the frame's centre, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, crop_beside=True), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px beside the frame's centre, whole frame at 192 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, crop_beside=True), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + 3 Widrow–Hoff passes": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, passes=3), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + octave layers 5": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, octave_layers=5), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + residuals (VLAD)": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, encoding="residual"), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px (its 300 strongest keypoints), whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, crop_keypoints=300), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + learn mirrored + a third histogram within 0.15 + 3 passes": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, mirrored=True, inner_radius=0.15, passes=3), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + SOM 12×12 + 3 passes": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, som_side=12, passes=3), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px (contrast threshold 0.04), whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, crop_contrast=0.04), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 144 px": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=144), SETS),
    "fovea 0.3 + foveal crop 0.45 at 115 px, whole frame at 128 px": (
        Idea(fovea=0.3, crop=0.45, crop_size=115, work_size=128), SETS),
    "fovea 0.3 + foveal crop 0.5 at 128 px, whole frame at 128 px + SOM 12×12": (
        Idea(fovea=0.3, crop=0.5, crop_size=128, work_size=128, som_side=12), SETS),
    "fovea 0.3 + centre map": (Idea(fovea=0.3, centre_som=True), SETS),
    "fovea 0.3 + test-time mirror": (Idea(fovea=0.3, test_mirror=True), SETS),
    "fovea 0.3 + learn mirrored + test-time mirror": (Idea(fovea=0.3, mirrored=True, test_mirror=True), SETS),
    "oracle + residuals": (Idea(detected=0, oracle=True, encoding="residual"), ("shaded",)),
    "oracle + residuals to the 2 nearest units + learn mirrored + a third cell within 0.15": (
        Idea(detected=0, oracle=True, encoding="residual", soft=2, mirrored=True, inner_radius=0.15), ("shaded",)),
    "oracle + foveal crop 0.5 at 128 px, whole frame at 128 px": (
        Idea(detected=0, oracle=True, fovea=0.3, crop=0.5, crop_size=128, work_size=128, crop_keypoints=0), ("shaded",)),
    "oracle + fovea 0.3": (Idea(detected=0, oracle=True, fovea=0.3), ("shaded",)),
    "oracle: keypoints on the object only": (Idea(detected=0, oracle=True), ("shaded",)),
    "oracle + SOM 16×16": (Idea(detected=0, oracle=True, som_side=16), ("shaded",)),
    "oracle + dense grid 8×8, 8 and 16 px": (Idea(detected=0, oracle=True, dense=8, dense_scales=2), ("shaded",)),
    "oracle + dense grid 8×8, 8 and 16 px, own histogram": (
        Idea(detected=0, oracle=True, dense=8, dense_scales=2, dense_cell=True), ("shaded",)),
    "oracle + SOM 16×16 + learn mirrored + a third histogram within 0.15": (
        Idea(detected=0, oracle=True, som_side=16, mirrored=True, inner_radius=0.15), ("shaded",)),
    "oracle + 10 Widrow–Hoff passes": (Idea(detected=0, oracle=True, passes=10), ("shaded",)),
    "fovea 0.3 + outline (GrabCut) beside the histograms": (Idea(fovea=0.3, outline="grabcut"), SETS),
    "fovea 0.3 + outline (GrabCut) beside the histograms, weight 1": (
        Idea(fovea=0.3, outline="grabcut", outline_weight=1.0), SETS),
    "outline (GrabCut) alone": (Idea(fovea=0.3, outline="grabcut", outline_weight=0.0), SETS),
    "fovea 0.3 + 75 keypoints + SOM 16×16 + octave layers 5 + learn mirrored + a third histogram within 0.15 + 3 passes + outline (GrabCut)": (
        Idea(fovea=0.3, detected=75, kept=75, som_side=16, octave_layers=5, mirrored=True, inner_radius=0.15, passes=3,
             outline="grabcut"), SETS),
    "fovea 0.3 + true outline beside the histograms": (Idea(fovea=0.3, outline="true"), ("shaded",)),
    "fovea 0.3 + true outline beside the histograms, weight 1": (
        Idea(fovea=0.3, outline="true", outline_weight=1.0), ("shaded",)),
    "fovea 0.3 + true outline beside the histograms, weight 2": (
        Idea(fovea=0.3, outline="true", outline_weight=2.0), ("shaded",)),
    "true outline alone": (Idea(fovea=0.3, outline="true", outline_weight=0.0), ("shaded",)),
    "oracle + true outline beside the histograms, weight 1": (
        Idea(detected=0, oracle=True, outline="true", outline_weight=1.0), ("shaded",)),
    "oracle + SOM 16×16 + learn mirrored + a third histogram within 0.15 + true outline, weight 1": (
        Idea(detected=0, oracle=True, som_side=16, mirrored=True, inner_radius=0.15, outline="true",
             outline_weight=1.0), ("shaded",)),
}


def keypoints(image: np.ndarray, idea: Idea) -> Keypoints:
    """RootSIFT descriptors, positions, sizes (fractions of the frame) and responses, strongest
    first; and the dense grid's descriptors and positions (``grid_desc``, ``grid_pos``)."""
    gray = equalised(to_gray(image, idea.work_size), idea)
    if idea.fovea:
        gray = foveated(gray, idea.fovea)
    detector = cv2.SIFT_create(nfeatures=idea.detected, nOctaveLayers=idea.octave_layers,  # type: ignore[attr-defined]
                               contrastThreshold=idea.contrast_threshold, edgeThreshold=idea.edge_threshold,
                               sigma=idea.sigma)
    frame = np.array([gray.shape[1], gray.shape[0]], float)
    grid: Keypoints = {"grid_desc": np.zeros((0, 128), np.float32), "grid_pos": np.zeros((0, 2)),
                       "grid_energy": np.zeros(0)}
    if idea.dense:
        grid = dict(zip(("grid_desc", "grid_pos", "grid_energy"), grid_descriptors(gray, idea)))
    if idea.crop:
        crop_desc, crop_pos = centre_crop_features(image, idea)
        grid = {"grid_desc": np.zeros((0, 128), np.float32), "grid_pos": np.zeros((0, 2)), "grid_energy": np.zeros(0),
                "crop_desc": crop_desc, "crop_pos": crop_pos}
    found, described = detector.detectAndCompute(gray, None) if not idea.dense_alone else ((), None)
    if described is None or not found:
        return {"desc": np.zeros((0, 128), np.float32), "pos": np.zeros((0, 2)), "size": np.zeros(0),
                "resp": np.zeros(0), **grid}
    order = np.argsort([-k.response for k in found], kind="stable")
    return {"desc": normalise_descriptors(described[order], root_sift=True),
            "pos": np.array([found[i].pt for i in order]) / frame,
            "size": np.array([found[i].size for i in order]) / frame.max(),
            "resp": np.array([found[i].response for i in order]), **grid}


def equalised(gray: np.ndarray, idea: Idea) -> np.ndarray:
    """The grey frame with its local contrast equalised (CLAHE) when the idea asks for it."""
    if not idea.clahe:
        return gray
    return cv2.createCLAHE(clipLimit=idea.clahe, tileGridSize=(idea.clahe_tiles, idea.clahe_tiles)).apply(gray)


def centre_crop(image: np.ndarray, idea: Idea) -> np.ndarray:
    """The grey centre square of side ``crop`` (of the frame), cut at full resolution and resized
    to ``crop_size`` pixels; foveated as that part of the foveated frame would be (σ in the
    crop's own fractions is σ / crop), so the crop sees the same object with more pixels."""
    gray = to_gray(image, max(image.shape[:2]))
    rows, cols = gray.shape
    side = max(8, int(round(idea.crop * min(rows, cols))))
    top, left = (rows - side) // 2, (cols - side) // 2
    square = gray[top:top + side, left:left + side]
    shrink = cv2.INTER_AREA if idea.crop_size < side else cv2.INTER_LINEAR
    square = equalised(cv2.resize(square, (idea.crop_size, idea.crop_size), interpolation=shrink), idea)
    return foveated(square, idea.fovea / idea.crop) if idea.fovea else square


def centre_crop_features(image: np.ndarray, idea: Idea) -> tuple[np.ndarray, np.ndarray]:
    """RootSIFT descriptors of the centre crop, strongest first, and their positions as fractions
    of the whole frame (the crop is centred, so mirror images and the centre disc still apply)."""
    square = centre_crop(image, idea)
    found, described = _crop_detector(idea.crop_keypoints, idea.octave_layers, idea.crop_contrast or idea.contrast_threshold,
                                      idea.edge_threshold, idea.sigma).detectAndCompute(square, None)
    if described is None or not found:
        return np.zeros((0, 128), np.float32), np.zeros((0, 2))
    order = np.argsort([-k.response for k in found], kind="stable")[: idea.crop_keypoints or None]  # 0: all
    inside = np.array([found[i].pt for i in order]).reshape(-1, 2) / idea.crop_size
    return normalise_descriptors(described[order], root_sift=True), 0.5 + (inside - 0.5) * idea.crop


@functools.lru_cache(maxsize=8)
def _crop_detector(keypoints: int, octave_layers: int, contrast: float, edge: float, sigma: float) -> cv2.SIFT:
    return cv2.SIFT_create(nfeatures=keypoints, nOctaveLayers=octave_layers,  # type: ignore[attr-defined]
                           contrastThreshold=contrast, edgeThreshold=edge, sigma=sigma)


def dense_keypoints(shape: tuple[int, ...], grid: int, span: float, size: float, scales: int,
                    octave_layers: int) -> tuple[cv2.KeyPoint, ...]:
    """A ``grid`` × ``grid`` lattice of upright keypoints over the middle ``span`` of a frame of
    ``shape``, at ``scales`` diameters ``size``, 2·``size``, … (pixels of the frame).

    Each keypoint names the pyramid octave and layer whose blur matches its size, as SIFT's own
    keypoints do: SIFT then describes it on a frame 2^octave times smaller, so a large keypoint
    costs no more than a small one (at octave 0 a 16-pixel keypoint reads ≈ 30 000 pixels)."""
    rows, cols = shape[:2]
    steps = np.linspace(0.5 - span / 2, 0.5 + span / 2, grid) if grid > 1 else np.array([0.5])
    points = []
    for scale in range(scales):
        diameter = size * 2.0**scale
        octave, layer = octave_and_layer(diameter, octave_layers)
        for y in steps * rows:
            for x in steps * cols:
                keypoint = cv2.KeyPoint(float(x), float(y), float(diameter))
                keypoint.octave = (octave & 255) | (layer << 8)
                points.append(keypoint)
    return tuple(points)


def octave_and_layer(diameter: float, octave_layers: int) -> tuple[int, int]:
    """Where SIFT's pyramid blurs as much as a keypoint of this diameter: SIFT's keypoints have
    diameter 2 · 1.6 · 2^(octave + layer / layers) pixels of the frame."""
    level = max(0.0, float(np.log2(diameter / 3.2)))
    octave = int(np.floor(level))
    layer = int(round((level - octave) * octave_layers))
    return (octave + 1, 0) if layer == octave_layers else (octave, layer)


def gradient_energy(gray: np.ndarray, placed: Sequence[cv2.KeyPoint]) -> np.ndarray:
    """Mean gradient magnitude over a box of each keypoint's diameter around it."""
    pixels = gray.astype(np.float32)
    magnitude = np.abs(cv2.Sobel(pixels, cv2.CV_32F, 1, 0)) + np.abs(cv2.Sobel(pixels, cv2.CV_32F, 0, 1))
    energy = np.zeros(len(placed))
    for diameter in sorted({k.size for k in placed}):
        side = max(3, int(round(diameter)) | 1)
        mean = cv2.blur(magnitude, (side, side))
        for i, k in enumerate(placed):
            if k.size == diameter:
                x, y = min(int(k.pt[0]), gray.shape[1] - 1), min(int(k.pt[1]), gray.shape[0] - 1)
                energy[i] = mean[y, x]
    return energy


Seen = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(descriptors, positions, vote weights, where each comes from: DETECTED, GRID or CROP)"""
DETECTED, GRID, CROP = 0, 1, 2


def chosen(found: Keypoints, idea: Idea) -> Seen:
    """The keypoints the idea keeps, then the grid's."""
    keep = np.flatnonzero(found["size"] >= idea.min_size)
    if idea.choose == "size":
        keep = keep[np.argsort(-found["size"][keep], kind="stable")]
    elif idea.choose == "centre":
        near = np.exp(-((found["pos"][keep] - 0.5) ** 2).sum(axis=1) / (2 * idea.choose_sigma**2))
        keep = keep[np.argsort(-found["resp"][keep] * near, kind="stable")]
    keep = keep[: idea.kept]
    votes = (found["size"][keep] / 0.02) ** idea.size_vote
    grid = np.argsort(-found["grid_energy"], kind="stable")[: int(round(idea.dense_kept * len(found["grid_energy"])))]
    grid.sort()
    crop_desc, crop_pos = found.get("crop_desc", np.zeros((0, 128), np.float32)), found.get("crop_pos", np.zeros((0, 2)))
    return (np.vstack([found["desc"][keep], found["grid_desc"][grid], crop_desc]),
            np.vstack([found["pos"][keep], found["grid_pos"][grid], crop_pos]),
            np.r_[votes, np.ones(len(grid)), np.ones(len(crop_desc))],
            np.r_[np.full(len(keep), DETECTED), np.full(len(grid), GRID), np.full(len(crop_desc), CROP)])


def assignment(codebook: np.ndarray, descriptors: np.ndarray, idea: Idea) -> tuple[np.ndarray, np.ndarray]:
    """Each descriptor's units and its share of one vote in each: the best-matching unit alone,
    or with ``soft`` its nearest ``soft`` units, shared by a Gaussian of the squared distance."""
    if not idea.soft:
        return best_matching_units(codebook, descriptors)[:, None], np.ones((len(descriptors), 1))
    distances = np.einsum("kd,kd->k", codebook, codebook)[None] - 2 * np.einsum("nd,kd->nk", descriptors, codebook)
    units = np.argsort(distances, axis=1)[:, : idea.soft]
    nearest = np.take_along_axis(distances, units, axis=1)
    shares = np.exp(-(nearest - nearest[:, :1]) / 0.02)
    return units, shares / shares.sum(axis=1, keepdims=True)


def cell_weights(seen: Seen, idea: Idea) -> tuple[np.ndarray, ...]:
    """Per spatial cell of the idea's layout, each descriptor's weight in it (whole frame, centre, …).
    With a foveal crop the whole frame's cells count the small frame's keypoints and the centre's
    cells the crop's, each set where it was seen at its own resolution."""
    _, positions, votes, source = seen
    on_grid = source == GRID
    outer, inner = (votes * (source != CROP), votes * (source == CROP)) if idea.crop else (votes, votes)
    squared = ((positions - 0.5) ** 2).sum(axis=1)
    whole = np.exp(-squared / (2 * idea.whole_sigma**2)) if idea.whole_sigma else np.ones(len(squared))
    centre = (np.exp(-squared / (2 * idea.centre_sigma**2)) if idea.centre_sigma
              else (squared < SOM.centre_radius**2).astype(float))
    if idea.surround:
        whole = whole * (squared >= SOM.centre_radius**2)
    weights: tuple[np.ndarray, ...] = ((whole * votes * ~on_grid, centre * votes * ~on_grid, votes * on_grid)
                                       if idea.dense_cell else (whole * outer, centre * inner))
    if idea.crop_beside:
        weights = (whole * outer, centre * outer, centre * inner)
    if idea.whole_only:
        weights = weights[:1]
    if idea.inner_radius:
        weights += (inner * (squared < idea.inner_radius**2),)
    if idea.centre_quadrants:
        quadrant = (positions[:, 1] >= 0.5) * 2 + (positions[:, 0] >= 0.5)
        weights += tuple(centre * inner * (quadrant == q) for q in range(4))
    if idea.frame_quadrants:
        quadrant = (positions[:, 1] >= 0.5) * 2 + (positions[:, 0] >= 0.5)
        weights += tuple(outer * (quadrant == q) for q in range(4))
    return weights


def histogram(codebook: np.ndarray, seen: Seen, idea: Idea) -> np.ndarray:
    """The centre layout's two histograms (whole frame, centre), each vote weighted as the idea
    says; with ``dense_cell`` the grid's own histogram follows them. With ``centre_som`` the
    codebook holds two maps one after the other, and every cell after the first counts on the
    second (the centre's) map."""
    maps = np.split(codebook, 2) if idea.centre_som else [codebook]
    assigned = [assignment(units_of, seen[0], idea) for units_of in maps]
    cells = []
    for c, weight in enumerate(cell_weights(seen, idea)):
        units, shares = assigned[min(c, len(maps) - 1)]
        counts = np.bincount(units.ravel(), weights=(weight[:, None] * shares).ravel(), minlength=len(maps[0]))
        cells.append((counts / max(weight.sum(), 1e-12)) ** SOM.power)
    return np.concatenate(cells)


def in_centre(seen: Seen, idea: Idea) -> np.ndarray:
    """Which of a view's descriptors the centre histogram counts (what a centre map learns from)."""
    return cell_weights(seen, idea)[1] > 0


def trained_maps(seen: list[Seen], som: SomParams, seed: int, idea: Idea) -> np.ndarray:
    """The development codebook: one map on every descriptor, and with ``centre_som`` a second
    one of the same size on the centre's descriptors only, stacked after it."""
    codebook = train_som(np.vstack([s[0] for s in seen]), som, np.random.default_rng(derive_seed(seed, _DEVELOPMENT)))
    if not idea.centre_som:
        return codebook
    central = np.vstack([s[0][in_centre(s, idea)] for s in seen])
    return np.vstack([codebook, train_som(central, som, np.random.default_rng(derive_seed(seed, _DEVELOPMENT, _CENTRE_MAP)))])


def adapted(codebook: np.ndarray, seen: Seen, views_seen: int, som: SomParams, idea: Idea) -> np.ndarray:
    """One online step: the map on every descriptor, a centre map on the centre's (when it has any)."""
    if not idea.centre_som:
        return adapt_online(codebook, seen[0], views_seen, som)
    whole, centre = np.split(codebook, 2)
    central = seen[0][in_centre(seen, idea)]
    return np.vstack([adapt_online(whole, seen[0], views_seen, som),
                      adapt_online(centre, central, views_seen, som) if len(central) else centre])


_CENTRE_MAP = 0xCE27E  # the centre map's development stream (the views' own streams are 0, 1, … 71)


def residuals(codebook: np.ndarray, seen: Seen, idea: Idea) -> np.ndarray:
    """VLAD over the same cells: per cell and unit, the sum of (descriptor − prototype) over the
    descriptors that unit won (their shares of it with ``soft``), normalised as
    ``residual_norm`` says (``ssr``: signed square root of each entry; ``intra``: each unit's
    sum to unit length, so a unit won by many descriptors does not outweigh the rest), then
    each cell to unit length, so the whole frame and the centre weigh alike."""
    descriptors = seen[0].astype(np.float64)
    units, shares = assignment(codebook, descriptors, idea)
    n_units, depth = codebook.shape
    offsets = descriptors[:, None, :] - codebook[units].astype(np.float64)  # (descriptors, units each, 128)
    if "rn" in idea.residual_norm.split("+"):  # each residual to unit length before the sums (Delhumeau et al. 2013)
        lengths = np.linalg.norm(offsets, axis=2, keepdims=True)
        offsets = np.divide(offsets, lengths, out=np.zeros_like(offsets), where=lengths > 0)
    index = (units[..., None] * depth + np.arange(depth)).ravel()
    cells = []
    for weight in cell_weights(seen, idea):
        summed = np.bincount(index, weights=((weight[:, None] * shares)[..., None] * offsets).ravel(),
                             minlength=n_units * depth).reshape(n_units, depth)
        if "ssr" in idea.residual_norm.split("+"):
            summed = np.sign(summed) * np.sqrt(np.abs(summed))
        if "intra" in idea.residual_norm.split("+"):
            lengths = np.linalg.norm(summed, axis=1, keepdims=True)
            summed = np.divide(summed, lengths, out=np.zeros_like(summed), where=lengths > 0)
        length = np.linalg.norm(summed)
        cells.append((summed / length if length > 0 else summed).ravel())
    return np.concatenate(cells)


def encoded(codebook: np.ndarray, seen: Seen, idea: Idea) -> np.ndarray:
    """What the idea makes of a view before the habitual baseline: the histograms, the residuals,
    or both (histograms first; ``features`` then scales the two parts alike)."""
    if idea.encoding == "histogram":
        return histogram(codebook, seen, idea)
    if idea.encoding == "residual":
        return residuals(codebook, seen, idea)
    return np.r_[histogram(codebook, seen, idea), residuals(codebook, seen, idea)]


def view_features(codebook: np.ndarray, seen: Seen, idea: Idea,
                  development: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """VF of one view under the idea's encoding, relative to the habitual encoding."""
    split = len(cell_weights(seen, idea)) * len(codebook) if idea.encoding == "both" else 0
    return features(encoded(codebook, seen, idea), development, split)


def features(histogram_: np.ndarray, development: tuple[np.ndarray, np.ndarray, np.ndarray],
             split: int = 0) -> np.ndarray:
    """VF as ``som.visual_features`` makes it, with the idea's per-entry unit weights. With
    ``split`` > 0 the entries before and after it (histograms, residuals) are each scaled to
    length 1/√2, so neither part outweighs the other and VF keeps unit length."""
    _, baseline, weights = development
    relative = (histogram_ - baseline) * weights
    parts = (relative[:split], relative[split:]) if split else (relative,)
    scaled = [part / np.linalg.norm(part) / np.sqrt(len(parts)) if np.linalg.norm(part) > 0 else part
              for part in parts]
    return np.r_[np.concatenate(scaled), SOM.bias]


class Bench:
    def __init__(self, masks: dict[str, np.ndarray]):
        self._found: dict[tuple, list[Keypoints]] = {}
        self._developments: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._outlines: dict[tuple, np.ndarray] = {}
        self._outline_scales: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.masks = masks
        self.checks: list[tuple[float, float]] = []
        """Per ``accuracy`` call: accuracy on the views learnt from, largest share of one guess."""

    def described(self, name: str, images: list[np.ndarray], idea: Idea) -> list[Keypoints]:
        key = (name, idea.sift_key)
        if key not in self._found:
            self._found[key] = [keypoints(image, idea) for image in images]
        return self._found[key]

    def outline_shapes(self, name: str, cls: str, images: list[np.ndarray], seed: int,
                       idea: Idea) -> list[np.ndarray | None]:
        """Each view's outline shape, standardised by the shapes GrabCut finds on the seed's
        development views (what the robot has seen before it learns; the true outlines are
        scaled the same way); None per view when the idea has no outline."""
        if idea.outline == "none":
            return [None] * len(images)
        if idea.outline == "true" and name != "shaded":
            raise SystemExit("true outlines exist for the shaded validation views only")
        key = (name, cls, idea.outline)
        if key not in self._outlines:
            masks = self.masks[cls] if idea.outline == "true" else [grabcut_outline(image) for image in images]
            self._outlines[key] = np.array([outline_shape(mask) for mask in masks])
        if seed not in self._outline_scales:
            development = np.array([outline_shape(grabcut_outline(view))
                                    for view in _development_views(seed, SOM.pretrain_views, SOM.development)])
            self._outline_scales[seed] = (development.mean(axis=0), development.std(axis=0) + 1e-9)
        mean, spread = self._outline_scales[seed]
        return list((self._outlines[key] - mean) / spread)

    def development(self, seed: int, idea: Idea) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Codebook, habitual histogram and unit weights after the robot's development (as the
        pipeline's, with the idea's keypoints)."""
        key = (seed, dataclasses.replace(idea, passes=1, mirrored=False, oracle=False, test_mirror=False,
                                         outline="none", outline_weight=0.5))  # what learning alone changes
        if key not in self._developments:
            views = _development_views(seed, SOM.pretrain_views, SOM.development)
            if idea.augment != "none":
                rng = np.random.default_rng(derive_seed(seed, 0xA061))
                changed = [augmented(view, rng) for view in views]
                views = changed if idea.augment == "replaced" else views + changed
            seen = [chosen(found, idea) for found in self.described(f"development {seed} {idea.augment}", views, idea)]
            som = dataclasses.replace(SOM, rows=idea.som_side, cols=idea.som_side)
            codebook = trained_maps(seen, som, seed, idea)
            histograms = np.array([encoded(codebook, s, idea) for s in seen if len(s[0])])
            habitual = histograms.mean(axis=0) if idea.habitual else np.zeros(histograms.shape[1])
            self._developments[key] = (codebook, habitual, unit_weights(codebook, seen, histograms, idea))
        return self._developments[key]

    def accuracy(self, pool: dict[str, list[np.ndarray]], name: str, seed: int, idea: Idea) -> float:
        codebook, baseline, weights = self.development(seed, idea)
        classes = sorted(pool)
        found = {c: self.described(f"{name} {c}", pool[c], idea) for c in classes}
        if idea.oracle:
            found = {c: [on_object(f, mask) for f, mask in zip(found[c], self.masks[c])] for c in classes}
        shapes = {c: self.outline_shapes(name, c, pool[c], seed, idea) for c in classes}
        train, test = split_train_test({c: list(range(len(pool[c]))) for c in classes}, VIEWS_LEARNT, seed)
        som = dataclasses.replace(SOM, rows=idea.som_side, cols=idea.som_side)
        w = initial_weights(np.random.default_rng(derive_seed(seed, _WEIGHTS, 0)), feature_count(len(baseline), idea),
                            len(classes), EARLIER_DEFAULTS.weight_init_scale)

        def vf_of(seen: Seen, cls: str, i: int) -> np.ndarray:  # the codebook as it is when called
            return outlined(view_features(codebook, seen, idea, (codebook, baseline, weights)), shapes[cls][i], idea)

        learnt, views_seen = [], 0
        for k in range(VIEWS_LEARNT):
            for c, cls in enumerate(classes):
                i = train[cls][k]
                seen = chosen(found[cls][i], idea)
                if len(seen[0]):
                    vf = vf_of(seen, cls, i)
                    w = widrow_hoff(w, vf, np.eye(len(classes))[c], LEARNING_RATE)
                    if idea.mirrored:  # the outline's shape is (nearly) the same in a mirror
                        mirror_vf = vf_of((*mirrored(seen[0], seen[1]), seen[2], seen[3]), cls, i)
                        w = widrow_hoff(w, mirror_vf, np.eye(len(classes))[c], LEARNING_RATE)
                        learnt.append((mirror_vf, c))
                    codebook = adapted(codebook, seen, views_seen, som, idea)
                    views_seen += 1
                    learnt.append((vf, c))
        for _ in range(idea.passes - 1):
            for vf, c in learnt:
                w = widrow_hoff(w, vf, np.eye(len(classes))[c], LEARNING_RATE)
        def predicted(cls: str, i: int) -> int:
            seen = chosen(found[cls][i], idea)
            if not len(seen[0]):
                return -1
            isp = vf_of(seen, cls, i) @ w
            if idea.test_mirror:  # the view and its mirror image vote alike
                mirror = (*mirrored(seen[0], seen[1]), seen[2], seen[3])
                isp = (isp + view_features(codebook, mirror, idea, (codebook, baseline, weights)) @ w) / 2
            return int(np.argmax(isp))

        guesses = [(predicted(cls, i), c) for c, cls in enumerate(classes) for i in test[cls]]
        learnt_back = [(predicted(cls, i), c) for c, cls in enumerate(classes) for i in train[cls][:VIEWS_LEARNT]]
        # Whether Widrow–Hoff learnt the objects rather than the last label: the views it learnt
        # from, classified after learning, and the largest share of the test views one need got.
        self.checks.append((float(np.mean([g == c for g, c in learnt_back])),
                            max(np.bincount([g + 1 for g, _ in guesses], minlength=len(classes) + 1)) / len(guesses)))
        return sum(g == c for g, c in guesses) / len(guesses)


OUTLINE_FEATURES = 14


def feature_count(histogram_entries: int, idea: Idea) -> int:
    """Entries of VF (bias included): the histograms', the outline's, or both."""
    if idea.outline == "none":
        return histogram_entries + 1
    return (histogram_entries if idea.outline_weight else 0) + OUTLINE_FEATURES + 1


def outlined(vf: np.ndarray, shape: np.ndarray | None, idea: Idea) -> np.ndarray:
    """VF with the outline's standardised shape beside the histograms, both parts scaled to unit
    length and the whole to unit length again (so ε·‖VF‖² is what Widrow–Hoff had before); with
    ``outline_weight`` 0 the shape alone, and the bias."""
    if shape is None:
        return vf
    direction = shape / max(float(np.linalg.norm(shape)), 1e-12)
    if not idea.outline_weight:
        return np.r_[direction, SOM.bias]
    joined = np.r_[vf[:-1], idea.outline_weight * direction]
    return np.r_[joined / np.linalg.norm(joined), SOM.bias]


def grabcut_outline(image: np.ndarray, size: int = 128) -> np.ndarray:
    """The object's mask as GrabCut finds it on the frame shrunk to ``size``: a disc of radius
    0.38 in the middle probably object, the rest probably room, a border of 6 % surely room; four
    iterations; then the connected part with the most area near the middle."""
    small = cv2.cvtColor(cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2BGR)
    y, x = (np.indices((size, size)) + 0.5) / size
    mask = np.where(np.hypot(x - 0.5, y - 0.5) < 0.38, cv2.GC_PR_FGD, cv2.GC_PR_BGD).astype(np.uint8)
    border = int(0.06 * size)
    mask[:border], mask[-border:], mask[:, :border], mask[:, -border:] = (cv2.GC_BGD,) * 4
    cv2.setRNGSeed(0)  # GrabCut's colour models start from OpenCV's global random state
    cv2.grabCut(small, mask, (0, 0, size, size), np.zeros((1, 65)), np.zeros((1, 65)), 4, cv2.GC_INIT_WITH_MASK)
    found = np.isin(mask, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    parts, labels, stats_, _ = cv2.connectedComponentsWithStats(found)
    if parts <= 2:
        return found > 0
    centres = (stats_[1:, :2] + stats_[1:, 2:4] / 2) / size
    score = stats_[1:, cv2.CC_STAT_AREA] / (1 + 4 * np.hypot(*(centres - 0.5).T))
    return labels == 1 + int(np.argmax(score))


def outline_shape(mask: np.ndarray) -> np.ndarray:
    """What the largest outline's shape says, independent of where it lies and (but for the
    area's share) of its size: the 7 Hu moments (log-scaled), solidity, extent in its smallest
    rectangle, circularity, that rectangle's aspect, the second moments' eccentricity, the share
    of the frame it covers and perimeter / √area."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros(OUTLINE_FEATURES)
    contour = max(contours, key=cv2.contourArea)
    area, perimeter = cv2.contourArea(contour) + 1e-6, cv2.arcLength(contour, True) + 1e-6
    hull = cv2.contourArea(cv2.convexHull(contour)) + 1e-6
    _, (width, height), _ = cv2.minAreaRect(contour)
    moments = cv2.moments(mask.astype(np.uint8), True)
    hu = cv2.HuMoments(moments).ravel()
    spread = moments["mu20"] + moments["mu02"] + 1e-6
    eccentricity = np.hypot(moments["mu20"] - moments["mu02"], 2 * moments["mu11"]) / spread
    return np.r_[-np.sign(hu) * np.log10(np.abs(hu) + 1e-30), area / hull, area / (width * height + 1e-6),
                 4 * np.pi * area / perimeter**2, min(width, height) / (max(width, height) + 1e-6), eccentricity,
                 mask.mean(), perimeter / np.sqrt(area)]


def augmented(view: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The view turned up to 30°, scaled 0.7–1.3×, blurred up to σ 2 px, relit (contrast 0.5–1.5×,
    gamma 0.6–1.6, a brightness ramp across it) and given pixel noise up to σ 10 grey levels."""
    rows, cols = view.shape[:2]
    turn = cv2.getRotationMatrix2D((cols / 2, rows / 2), rng.uniform(-30, 30), rng.uniform(0.7, 1.3))
    pixels = cv2.warpAffine(view, turn, (cols, rows), borderMode=cv2.BORDER_REFLECT).astype(np.float32) / 255
    blur = rng.uniform(0, 2)
    if blur > 0.3:
        pixels = cv2.GaussianBlur(pixels, (0, 0), blur)
    ramp = np.linspace(-1, 1, cols, dtype=np.float32)[None, :, None] * rng.uniform(-0.25, 0.25)
    pixels = np.clip((pixels - 0.5) * rng.uniform(0.5, 1.5) + 0.5 + ramp, 0, 1) ** rng.uniform(0.6, 1.6)
    pixels = pixels * 255 + rng.normal(0, rng.uniform(0, 10), pixels.shape).astype(np.float32)
    return np.clip(pixels, 0, 255).astype(np.uint8)


def unit_weights(codebook: np.ndarray, seen: list, histograms: np.ndarray, idea: Idea) -> np.ndarray:
    if idea.unit_weights == "spread":  # units that fire alike on every development view say little
        weights = 1.0 / np.sqrt(np.maximum(histograms.std(axis=0), 1e-3))
        return weights / weights.mean()
    if idea.unit_weights == "centreness":  # units whose hits lie near the centre more often than most
        near, hits = np.zeros(len(codebook)), np.zeros(len(codebook))
        for descriptors, positions, _, _ in seen:
            if len(descriptors):
                units = best_matching_units(codebook, descriptors)
                near += np.bincount(units[((positions - 0.5) ** 2).sum(axis=1) < SOM.centre_radius**2], minlength=len(codebook))
                hits += np.bincount(units, minlength=len(codebook))
        share = near.sum() / hits.sum()
        return np.tile((near + share) / (hits + 1) / share, 2)
    weights = np.ones(histograms.shape[1])
    weights[len(codebook) // (2 if idea.centre_som else 1):] = idea.centre_gain  # the centre's cells
    return weights


def on_object(found: Keypoints, mask: np.ndarray) -> Keypoints:
    """Only the keypoints within 3 px of the object (the oracle rows)."""
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    frame = np.array(mask.shape[::-1])

    def inside(positions: np.ndarray) -> np.ndarray:
        x, y = np.clip((positions * frame).astype(int), 0, frame - 1).reshape(-1, 2).T
        return grown[y, x]

    kept = {"grid": inside(found["grid_pos"]), "crop": inside(found.get("crop_pos", np.zeros((0, 2)))),
            "": inside(found["pos"])}
    return {key: value[kept[key.partition("_")[0] if "_" in key else ""]] for key, value in found.items()}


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
    """Rows the pipeline can also run (the earlier and the current defaults, and its options for
    mirror learning and the nested layout) re-count what the pipeline counts: they must give
    ``evaluate``'s own figures."""
    folder = load_folder(DATA / "shaded")
    for idea, params in PIPELINE_ROWS:
        ours = bench.accuracy(folder, "committed shaded", 0, idea)
        theirs = evaluate(folder, VIEWS_LEARNT, 0, params)["accuracy"]
        if abs(ours - theirs) > 1e-9:
            raise SystemExit(f"{idea}: the bench gives {ours}, evaluate {theirs}: the re-count is not faithful")


PIPELINE_ROWS = (
    (Idea(), EARLIER_DEFAULTS),
    (Idea(fovea=PerceptionParams().sift.fovea), PerceptionParams()),
    (Idea(fovea=0.3, mirrored=True, inner_radius=SOM.centre_radius / 2),
     PerceptionParams.from_mapping({"mirror_learning": True, "som.layout": "nested"})),
)


def grid_cost(views: list[np.ndarray]) -> dict:
    """CPU ms per view: the pipeline's SIFT, and each dense idea's extra description (its grid's
    ``compute`` and, when it keeps a share of the grid, the gradient energy), interleaved."""
    current = PerceptionParams().sift
    grids = {name: idea for name, (idea, _) in IDEAS.items() if idea.dense and not idea.oracle}
    gray = [foveated(to_gray(view, current.work_size), current.fovea) for view in views]
    detector = cv2.SIFT_create(nfeatures=current.max_keypoints, nOctaveLayers=current.octave_layers,  # type: ignore[attr-defined]
                               contrastThreshold=current.contrast_threshold, edgeThreshold=current.edge_threshold)
    steps: dict[str, Callable[[np.ndarray], object]] = {"pipeline SIFT": lambda g: detector.detectAndCompute(g, None)}
    for name, idea in grids.items():
        steps[name] = functools.partial(grid_descriptors, idea=idea)
    return interleaved_cpu_ms(steps, gray)


def interleaved_cpu_ms(steps: dict[str, Callable], inputs: Sequence) -> dict:
    """Median and p95 CPU ms of each step per input, the steps taken in turn on each input, so a
    change in the machine's speed touches them all alike."""
    cpu: dict[str, list[float]] = {name: [] for name in steps}
    for item in inputs:
        for name, step in steps.items():
            start = time.thread_time()
            step(item)
            cpu[name].append((time.thread_time() - start) * 1000)
    return {name: {"median": round(float(np.median(ms)), 3), "p95": round(float(np.percentile(ms, 95)), 3)}
            for name, ms in cpu.items()}


def crop_cost(views: list[np.ndarray]) -> dict:
    """CPU ms per view from the RGB frame to its descriptors and positions, interleaved: the
    pipeline's own ``sift_features`` (the baseline: grey, shrunk to 192 px, foveated, ≤150
    keypoints, sorted and RootSIFT-normalised) against each foveal-crop idea (the same function
    on the smaller whole frame, then the centre crop's SIFT at its own size)."""
    current = PerceptionParams().sift
    ideas: dict[str, Idea] = {}
    for name, (idea, _) in IDEAS.items():  # one row per distinct pair of SIFTs
        if idea.crop and all(idea.sift_key != other.sift_key for other in ideas.values()):
            ideas[name] = idea

    def whole_and_crop(view: np.ndarray, idea: Idea, frame: SiftParams) -> object:
        return sift_features(view, frame), centre_crop_features(view, idea)

    steps: dict[str, Callable[[np.ndarray], object]] = {
        "pipeline SIFT (baseline)": functools.partial(sift_features, params=current)}
    for name, idea in ideas.items():
        if idea.clahe or idea.sigma != 1.6:
            continue  # not something sift_features can do
        frame = dataclasses.replace(current, work_size=idea.work_size, max_keypoints=idea.detected,
                                    octave_layers=idea.octave_layers, contrast_threshold=idea.contrast_threshold,
                                    edge_threshold=idea.edge_threshold, fovea=idea.fovea)
        steps[name] = functools.partial(whole_and_crop, idea=idea, frame=frame)
        steps[f"{name}: the crop alone"] = functools.partial(centre_crop_features, idea=idea)
    return interleaved_cpu_ms(steps, views)


def outline_cost(views: list[np.ndarray]) -> dict:
    """CPU ms per view, interleaved: the pipeline's ``sift_features`` (the baseline) against
    GrabCut's outline and its shape."""
    return interleaved_cpu_ms({"pipeline SIFT (baseline)": functools.partial(sift_features, params=PerceptionParams().sift),
                               "outline (GrabCut) and its shape": lambda view: outline_shape(grabcut_outline(view))},
                              views)


def outline_overlap(views: dict[str, list[np.ndarray]], masks: dict[str, np.ndarray]) -> dict:
    """How well GrabCut finds the object: intersection over union with the generator's own mask
    (what is visible of the object), per view, at GrabCut's 128 px."""
    overlaps = []
    for obj, object_views in views.items():
        for view, mask in zip(object_views, masks[obj]):
            found = grabcut_outline(view)
            true = cv2.resize(mask.astype(np.float32), found.shape[::-1], interpolation=cv2.INTER_AREA) > 0.5
            overlaps.append((found & true).sum() / max((found | true).sum(), 1))
    return {"mean": round(float(np.mean(overlaps)), 3), "median": round(float(np.median(overlaps)), 3),
            "under_0.5": round(float(np.mean(np.array(overlaps) < 0.5)), 3), "views": len(overlaps)}


def encoding_cost(views: list[np.ndarray]) -> dict:
    """CPU ms per view, interleaved: from the descriptors' best-matching units to the Widrow–Hoff
    step, for the histograms (the baseline, as the pipeline's defaults count them) and for each
    residual encoding the ideas measure (same descriptors, same development seed 0)."""
    bench = Bench({})
    encodings = {"histograms (defaults)": Idea(fovea=0.3)}
    encodings.update({name: idea for name, (idea, _) in IDEAS.items()
                      if idea.encoding != "histogram" and not idea.oracle and not idea.mirrored})
    steps, features = {}, {}
    for name, idea in encodings.items():
        development = bench.development(0, idea)
        seen = [chosen(found, idea) for found in bench.described("timed", views, idea)]
        features[name] = len(development[1]) + 1
        steps[name] = functools.partial(_encode_and_learn, idea, development, seen, np.zeros((features[name], 3)))
    timed = interleaved_cpu_ms(steps, list(range(len(views))))
    return {name: {**cells, "features": features[name]} for name, cells in timed.items()}


def _encode_and_learn(idea: Idea, development, seen: list, weights: np.ndarray, i: int) -> None:
    """View ``i``'s VF and one Widrow–Hoff step on it: what an encoding costs per view."""
    vf = view_features(development[0], seen[i], idea, development)
    widrow_hoff(weights, vf, np.eye(3)[0], LEARNING_RATE)


def grid_descriptors(gray: np.ndarray, idea: Idea) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid's descriptors, positions (fractions of the frame) and, when the idea keeps only a
    share of the grid, its points' gradient energy (else ones)."""
    lattice = dense_keypoints(gray.shape, idea.dense, idea.dense_span, idea.dense_size, idea.dense_scales,
                              idea.octave_layers)
    placed, described = _grid_describer(idea.octave_layers, idea.sigma).compute(gray, list(lattice))
    energy = gradient_energy(gray, placed) if idea.dense_kept < 1 else np.ones(len(placed))
    positions = np.array([k.pt for k in placed]) / np.array([gray.shape[1], gray.shape[0]], float)
    return normalise_descriptors(described, root_sift=True), positions, energy


@functools.lru_cache(maxsize=4)
def _grid_describer(octave_layers: int, sigma: float) -> cv2.SIFT:
    return cv2.SIFT_create(nOctaveLayers=octave_layers, sigma=sigma)  # type: ignore[attr-defined]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", nargs="*", default=None, help="measure only the ideas whose names contain one of these")
    parser.add_argument("--timing", action="store_true", help="time SIFT and the dense grids, measure nothing else")
    parser.add_argument("--timing-crop", action="store_true",
                        help="time the pipeline's SIFT against the foveal crops' two SIFTs, measure nothing else")
    parser.add_argument("--timing-outline", action="store_true",
                        help="time the pipeline's SIFT against GrabCut's outline, measure nothing else")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    if args.timing_crop or args.timing_outline:
        shaded, _, masks = validation_folders()
        views = [v for view_list in shaded.values() for v in view_list]
        cost = crop_cost(views) if args.timing_crop else outline_cost(views)
        found = {} if args.timing_crop else {"grabcut_overlap_with_true_outline": outline_overlap(shaded, masks)}
        print(json.dumps({"cpu_ms_per_view": cost, **found, "load_average": os.getloadavg()}, indent=1,
                         ensure_ascii=False))
        return
    if args.timing:
        shaded, _, _ = validation_folders()
        views = [v for view_list in shaded.values() for v in view_list]
        print(json.dumps({"cpu_ms_per_view": grid_cost(views), "encoding_cpu_ms_per_view": encoding_cost(views),
                          "load_average": os.getloadavg()}, indent=1, ensure_ascii=False))
        return
    ideas = {name: idea for name, idea in IDEAS.items()
             if args.only is None or any(part in name for part in args.only)}
    shaded, drawn, masks = validation_folders()
    bench = Bench(masks)
    check_against_the_pipeline(bench)
    pools = {"shaded": [shaded] * SEEDS, "drawn": [drawn] * SEEDS}
    for generator in ("rendered", "cluttered"):
        pools[generator] = [rendered_dataset(OBJECT_IDS, 40, 1000 + seed, generator) for seed in range(SEEDS)]
    out: dict = {}
    for name, (idea, sets) in ideas.items():
        out[name] = {}
        for image_set in sets:
            bench.checks.clear()
            out[name][image_set] = interval([bench.accuracy(pools[image_set][seed], f"{image_set} {seed}"
                                                            if image_set in ("rendered", "cluttered") else image_set,
                                                            seed, idea) for seed in range(SEEDS)])
            out[name][image_set]["learnt_views_right"] = round(float(np.mean([c[0] for c in bench.checks])), 3)
            out[name][image_set]["largest_guess_share"] = round(float(max(c[1] for c in bench.checks)), 3)
        print(json.dumps({name: {s: r["mean"] for s, r in out[name].items()}}), file=sys.stderr, flush=True)
    print(json.dumps({"views_learnt": VIEWS_LEARNT, "seeds": SEEDS, "ideas": out}, indent=1, ensure_ascii=False))


if __name__ == "__main__":
    main()
