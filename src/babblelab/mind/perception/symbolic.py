"""The symbolic perceiver: told the object's identity, it predicts exactly.

It stands in for the SIFT pipeline when speed matters, and every output that used it says
``perception = symbolic``.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from babblelab.study.config import Study


class SymbolicPerceiver:
    name = "symbolic"
    needs_views = False

    def __init__(self, study: Study, session_ids: np.ndarray, seed: int):
        n_needs = len(study.needs)
        self.affordance = np.asarray(study.affordances(), dtype=np.int64)  # the need each object satisfies
        response = np.zeros((len(study.objects), n_needs))
        response[np.arange(len(study.objects)), self.affordance] = study.motivation.satiation
        # s_i = max over the objects in view (all of them, on the table) of clip(ISP_i, 0, 1).
        self._stimulus = np.clip(response, 0.0, 1.0).max(axis=0)
        self._every_row = np.broadcast_to(self._stimulus, (len(session_ids), n_needs))  # asked for every trial

    def stimulus(self) -> np.ndarray:
        return self._every_row

    def observe(self, rows: np.ndarray, objects: np.ndarray, views: object, ris: np.ndarray | None) -> np.ndarray:
        """The need each object satisfies; told, not seen, so views and RIS are not needed."""
        return self.affordance[objects]

    def state_digest(self) -> str:
        return hashlib.sha256(self._stimulus.tobytes()).hexdigest()
