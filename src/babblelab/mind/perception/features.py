"""Local visual features: SIFT descriptors (Lowe 1999) from OpenCV, on a grayscale frame.

A blank or featureless frame is not an error: it yields zero descriptors, and the robot is
simply not informed by that view.
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass

import cv2
import numpy as np

from babblelab.mind.perception.ranges import Range, check_ranges

DESCRIPTOR_SIZE = 128


@dataclass(frozen=True)
class SiftParams:
    """How the robot's eye turns a frame into descriptors (every value is an assumption)."""

    max_keypoints: int = 150
    """Keep the strongest keypoints only: bounds the per-image cost and the SOM's workload."""
    work_size: int = 192
    """SIFT runs on the frame shrunk so its longest side is at most this many pixels."""
    contrast_threshold: float = 0.02
    edge_threshold: float = 10.0
    octave_layers: int = 3
    root_sift: bool = True
    """Hellinger ("RootSIFT") descriptors: Euclidean distance then compares histograms fairly."""
    fovea: float = 0.3
    """Contrast falls off as a Gaussian of this standard deviation (a fraction of the frame)
    from the frame's centre before SIFT: the room around a handed object yields weaker
    keypoints, so fewer of the strongest 150 are the room's. 0: the whole frame as it is."""

    def __post_init__(self) -> None:
        check_ranges(self, "sift.", SIFT_RANGES)


SIFT_RANGES = {
    "max_keypoints": Range(1, 10_000),
    "work_size": Range(16, 4096),
    "contrast_threshold": Range(0, 1),
    "edge_threshold": Range(0, 1000, low_open=True),
    "octave_layers": Range(1, 10),
    "fovea": Range(0, 10),  # 0: off
}


_per_thread = threading.local()


def use_one_opencv_thread() -> None:
    """For processes that run many perceptions side by side (sessions of a batch, a server's
    request threads, timing runs): OpenCV's own thread pool only fights them, ≈65 ms per
    image instead of ≈7 ms on a loaded 2-core machine. Results do not change."""
    cv2.setNumThreads(1)


def _detector(params: SiftParams) -> cv2.SIFT:
    """One detector per parameter set and thread: creating one is cheap but not free, and a
    server may perceive from several threads, which should not share an OpenCV object."""
    detectors = _per_thread.__dict__.setdefault("detectors", {})
    if params not in detectors:
        detectors[params] = cv2.SIFT_create(  # type: ignore[attr-defined]  # missing from OpenCV's stubs
            nfeatures=params.max_keypoints,
            nOctaveLayers=params.octave_layers,
            contrastThreshold=params.contrast_threshold,
            edgeThreshold=params.edge_threshold,
        )
    return detectors[params]


def to_gray(image: np.ndarray, work_size: int) -> np.ndarray:
    """An 8-bit grayscale copy of an RGB (or already gray) frame, at most ``work_size`` wide."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError("a view must be a uint8 numpy array (H×W gray or H×W×3 RGB)")
    if image.ndim == 3 and image.shape[2] == 3:
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    elif image.ndim == 2:
        gray = image
    else:
        raise ValueError(f"a view must be H×W or H×W×3, got shape {image.shape}")
    longest = max(gray.shape)
    if longest > work_size:
        scale = work_size / longest
        size = (max(1, round(gray.shape[1] * scale)), max(1, round(gray.shape[0] * scale)))
        gray = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    return gray


def sift_descriptors(image: np.ndarray, params: SiftParams = SiftParams()) -> np.ndarray:
    """SIFT descriptors of one frame, strongest first: float32 array (n ≤ max_keypoints, 128).

    Rows have unit Euclidean length. An image without keypoints gives shape (0, 128).
    """
    return sift_features(image, params)[0]


def sift_features(image: np.ndarray, params: SiftParams = SiftParams()) -> tuple[np.ndarray, np.ndarray]:
    """(descriptors, positions) of one frame, strongest keypoint first.

    ``positions`` (n × 2, float64) are the keypoints' x and y as fractions of the frame's width
    and height, so a spatial layout of the features does not depend on the frame's size.
    """
    gray = to_gray(image, params.work_size)
    if params.fovea:
        gray = foveated(gray, params.fovea)
    keypoints, descriptors = _detector(params).detectAndCompute(gray, None)
    if descriptors is None or len(keypoints) == 0:
        return np.zeros((0, DESCRIPTOR_SIZE), np.float32), np.zeros((0, 2))
    # OpenCV may keep a few extra keypoints on response ties; enforce the cap exactly.
    strongest = np.argsort([-k.response for k in keypoints], kind="stable")[: params.max_keypoints]
    points = np.array([keypoints[i].pt for i in strongest], dtype=np.float64).reshape(-1, 2)
    positions = points / np.array([gray.shape[1], gray.shape[0]], dtype=np.float64)
    return normalise_descriptors(descriptors[strongest], params.root_sift), positions


def foveated(gray: np.ndarray, sigma: float) -> np.ndarray:
    """The frame with its contrast around its mean grey scaled by exp(−r² / 2σ²), r the distance
    from the centre as a fraction of the frame: sharp in the middle, faint at the edges."""
    weight = _fovea_weight(gray.shape, sigma)
    pixels = gray.astype(np.float32)
    mean = np.float32(pixels.mean())
    return np.clip((pixels - mean) * weight + (mean + np.float32(0.5)), 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _fovea_weight(shape: tuple[int, ...], sigma: float) -> np.ndarray:
    rows, cols = shape[:2]
    y, x = np.ogrid[0:rows, 0:cols]
    squared = ((x + 0.5) / cols - 0.5) ** 2 + ((y + 0.5) / rows - 0.5) ** 2
    weight = np.exp(squared / (-2.0 * sigma * sigma)).astype(np.float32)
    weight.setflags(write=False)
    return weight


# OpenCV lays a descriptor out as 4 × 4 cells × 8 orientations, in the keypoint's own frame; the
# mirror image's descriptor has the cell rows reversed and every orientation negated (found by
# matching the keypoints of frames and their mirror images: 4 % relative error, 85 % unpermuted).
MIRRORED_BINS = np.arange(DESCRIPTOR_SIZE).reshape(4, 4, 8)[::-1][:, :, (-np.arange(8)) % 8].ravel()


def mirrored(descriptors: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What SIFT would give for the frame's mirror image (left and right swapped), without
    running it: the descriptors' bins permuted, the positions' x turned to 1 − x."""
    return descriptors[:, MIRRORED_BINS], np.column_stack([1.0 - positions[:, 0], positions[:, 1]])


def normalise_descriptors(descriptors: np.ndarray, root_sift: bool) -> np.ndarray:
    """Unit-length rows; RootSIFT takes the square root of the L1-normalised histogram first."""
    d = descriptors.astype(np.float32)
    if root_sift:
        d = np.sqrt(d / np.maximum(d.sum(axis=1, keepdims=True), 1e-12))
    else:
        d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return d


def colour_histogram(image: np.ndarray, bins: int, centre_radius: float) -> np.ndarray:
    """Square-rooted shares of hue around the frame's centre: ``bins`` hue bins weighted by
    saturation, then one bin for the colourless (grey, white, black) rest; length bins + 1.

    Not part of the paper's SIFT pipeline: an option (``PerceptionParams.colour_bins``), off by
    default. A gray frame puts everything in the last bin.
    """
    if image.ndim != 3:
        image = np.repeat(image[..., None], 3, axis=2)
    small = cv2.resize(image, (48, 48), interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV_FULL).reshape(-1, 3).astype(np.float64)
    yy, xx = (np.mgrid[0:48, 0:48] + 0.5) / 48
    inside = (((xx - 0.5) ** 2 + (yy - 0.5) ** 2) < centre_radius**2).ravel()
    hue, saturation = hsv[inside, 0], hsv[inside, 1] / 255.0
    shares = np.bincount((hue * bins / 256).astype(np.int64), weights=saturation, minlength=bins)
    shares = np.r_[shares, (1.0 - saturation).sum()]
    return np.sqrt(shares / max(shares.sum(), 1e-12))
