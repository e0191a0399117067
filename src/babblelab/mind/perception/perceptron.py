"""The multi-class perceptron of paper eq. 2: ISP = Wᵀ·VF, learnt by the Widrow–Hoff rule.

W has one row per visual feature (codebook units plus the bias term) and one column per need.
ISP is the predicted change of each homeostatic variable; RIS is the change actually observed.
"""

from __future__ import annotations

import numpy as np


def initial_weights(rng: np.random.Generator, n_features: int, n_needs: int, scale: float) -> np.ndarray:
    """Small random weights, so an untrained robot's guesses are arbitrary rather than all 'need 0'."""
    return rng.normal(0.0, scale, (n_features, n_needs))


def internal_state_prediction(weights: np.ndarray, vf: np.ndarray) -> np.ndarray:
    """ISP_j = Σ_i W_ij · VF_i."""
    # einsum, as for the table's ISPs (sift.stimulus): BLAS's summation order depends on the
    # processor's kernels, which would make a replay on another machine differ in the last bit.
    return np.einsum("...f,fn->...n", vf, weights)


def widrow_hoff(weights: np.ndarray, vf: np.ndarray, ris: np.ndarray, learning_rate: float) -> np.ndarray:
    """New weights after one Widrow–Hoff (LMS) step: ΔW_ij = ε · VF_i · (RIS_j − ISP_j)."""
    error = np.asarray(ris, dtype=float) - internal_state_prediction(weights, vf)
    return weights + learning_rate * np.outer(vf, error)
