"""Phonological module: infant-babbling vocabulary (paper §3.1; Davis & MacNeilage 1994).

Canonical babbling at about 8 months is made of consonant–vowel syllables whose consonants
are stops, nasals and glides. Davis & MacNeilage found CV co-occurrences: labials with central
vowels, coronals with front vowels, dorsals with back vowels; low and central vowels dominate.
Words are two syllables, reduplicated ("nana") or variegated ("wada").
"""

from __future__ import annotations

import numpy as np

from babblelab.mind import rng

CONSONANTS = ("b", "d", "g", "m", "n", "p", "t", "w")
VOWELS = ("a", "e", "i", "o", "u")
_PLACE = {"b": "labial", "m": "labial", "p": "labial", "w": "labial", "d": "coronal", "n": "coronal", "t": "coronal", "g": "dorsal"}
# Vowel weights per consonant place: central /a/ everywhere dominant, with the
# labial–central, coronal–front, dorsal–back preferences on top.
_VOWEL_WEIGHTS = {
    "labial": (0.70, 0.10, 0.05, 0.10, 0.05),
    "coronal": (0.55, 0.20, 0.15, 0.05, 0.05),
    "dorsal": (0.55, 0.05, 0.05, 0.20, 0.15),
}
REDUPLICATED_SHARE = 0.5


def syllable_table() -> tuple[tuple[str, ...], np.ndarray]:
    """All CV syllables and their babbling probabilities (consonants equiprobable)."""
    syllables, weights = [], []
    for consonant in CONSONANTS:
        for vowel, weight in zip(VOWELS, _VOWEL_WEIGHTS[_PLACE[consonant]]):
            syllables.append(consonant + vowel)
            weights.append(weight / len(CONSONANTS))
    return tuple(syllables), np.asarray(weights)


def _candidate_words(seed: int, sessions: np.ndarray, lanes: np.ndarray) -> np.ndarray:
    """Candidate words (sessions, lanes) as strings; lane k is the k-th draw of a session."""
    syllables, weights = syllable_table()
    cumulative = np.cumsum(weights)
    u = rng.uniform(seed, sessions[:, None, None], lanes[None, :, None], "vocabulary", np.arange(3)[None, None, :])
    first = np.minimum(np.searchsorted(cumulative, u[..., 0] * cumulative[-1], side="right"), len(syllables) - 1)
    second = np.minimum(np.searchsorted(cumulative, u[..., 2] * cumulative[-1], side="right"), len(syllables) - 1)
    second = np.where(u[..., 1] < REDUPLICATED_SHARE, first, second)
    table = np.asarray(syllables, dtype=object)
    return table[first] + table[second]


def vocabularies(size: int, seed: int, sessions) -> list[tuple[str, ...]]:
    """``size`` distinct two-syllable words per session, a pure function of (seed, session).

    Words are the first ``size`` distinct candidates in lane order, so a session's
    vocabulary does not depend on which other sessions are drawn with it.
    """
    sessions = np.atleast_1d(np.asarray(sessions, dtype=np.int64))
    result: list[tuple[str, ...] | None] = [None] * len(sessions)
    lanes_done, width = 0, 4 * size
    pending = np.arange(len(sessions))
    found: list[list[str]] = [[] for _ in sessions]
    while len(pending):
        lanes = np.arange(lanes_done, lanes_done + width)
        candidates = _candidate_words(seed, sessions[pending], lanes)
        still = []
        for row, words in zip(pending, candidates):
            chosen = found[row]
            for word in words:
                if word not in chosen:
                    chosen.append(word)
                    if len(chosen) == size:
                        break
            if len(chosen) == size:
                result[row] = tuple(chosen)
            else:
                still.append(row)
        pending = np.asarray(still, dtype=np.int64)
        lanes_done += width
    return result  # type: ignore[return-value]


def vocabulary(size: int, seed: int, session: int) -> tuple[str, ...]:
    return vocabularies(size, seed, [session])[0]
