"""Phonological module: infant-babbling vocabulary (paper §3.1; Davis & MacNeilage 1994).

Canonical babbling at about 8 months is made of consonant–vowel syllables whose consonants
are stops, nasals and glides. Davis & MacNeilage found CV co-occurrences: labials with central
vowels, coronals with front vowels, dorsals with back vowels; low and central vowels dominate.
Words are two syllables, reduplicated ("nana") or variegated ("wada").
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from babblelab import kernels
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


@lru_cache(maxsize=1)
def syllable_table() -> tuple[tuple[str, ...], np.ndarray]:
    """All CV syllables and their babbling probabilities (consonants equiprobable)."""
    syllables, weights = [], []
    for consonant in CONSONANTS:
        for vowel, weight in zip(VOWELS, _VOWEL_WEIGHTS[_PLACE[consonant]]):
            syllables.append(consonant + vowel)
            weights.append(weight / len(CONSONANTS))
    return tuple(syllables), np.asarray(weights)


def is_babble(word: str) -> bool:
    """True for a two-syllable word of this phonology ("nana", "wada")."""
    syllables, _ = syllable_table()
    return len(word) == 4 and word[:2] in syllables and word[2:] in syllables


def _candidate_codes(seed: int, sessions: np.ndarray, lanes: np.ndarray) -> np.ndarray:
    """Candidate words (sessions, lanes) as syllable-pair codes; lane k is a session's k-th draw."""
    syllables, _ = syllable_table()
    # One 64-bit hash per candidate gives its three 21-bit uniforms (first syllable,
    # reduplicate or not, second syllable): a third of the hashing of three draws.
    bits = rng.hash64(seed, sessions[:, None], lanes[None, :], "vocabulary")
    mask = np.uint64((1 << 21) - 1)
    u = [((bits >> np.uint64(21 * k)) & mask).astype(np.int64) for k in range(3)]
    syllable_of = _syllable_of_bits()
    first, second = syllable_of[u[0]], syllable_of[u[2]]
    second = np.where(u[1] < REDUPLICATED_SHARE * (1 << 21), first, second)
    return first * len(syllables) + second


@lru_cache(maxsize=1)
def _syllable_of_bits() -> np.ndarray:
    """The syllable drawn by each 21-bit uniform: a lookup table, computed once per process."""
    syllables, weights = syllable_table()
    cumulative = np.cumsum(weights)
    u = np.arange(1 << 21, dtype=np.float64) * (1.0 / (1 << 21))
    index = np.searchsorted(cumulative, u * cumulative[-1], side="right")
    return np.minimum(index, len(syllables) - 1).astype(np.int16)


@lru_cache(maxsize=1)
def _syllable_starts() -> np.ndarray:
    """The first 21-bit uniform that draws each syllable but the first (the table is a staircase)."""
    return np.searchsorted(_syllable_of_bits(), np.arange(1, len(syllable_table()[0])), side="left").astype(np.int64)


def _first_distinct(codes: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The first ``size`` distinct codes of each row in lane order, and which rows have enough."""
    # A stable sort puts equal codes next to each other in lane order, so a code is a repeat
    # exactly when it equals its sorted predecessor.
    order = np.argsort(codes, axis=1, kind="stable")
    ordered = np.take_along_axis(codes, order, axis=1)
    repeat_sorted = np.zeros(codes.shape, dtype=bool)
    repeat_sorted[:, 1:] = ordered[:, 1:] == ordered[:, :-1]
    repeated = np.empty_like(repeat_sorted)
    np.put_along_axis(repeated, order, repeat_sorted, axis=1)
    fresh = ~repeated
    rank = np.cumsum(fresh, axis=1)
    keep = fresh & (rank <= size)
    enough = rank[:, -1] >= size
    picked = np.zeros((len(codes), size), dtype=codes.dtype)
    picked[enough] = codes[enough][keep[enough]].reshape(-1, size)
    return picked, enough


class Vocabularies(Sequence[tuple[str, ...]]):
    """One vocabulary (a tuple of words) per session, spelled out only when asked for.

    A batch of ten thousand robots needs the words' indices, not their strings; the strings
    matter only for the events and exports of the sessions someone looks at.
    """

    def __init__(self, codes: np.ndarray | None = None, fixed: tuple[str, ...] | None = None, count: int = 0):
        self._codes, self._fixed = codes, fixed
        self._count = len(codes) if codes is not None else count

    def __len__(self) -> int:
        return self._count

    @overload
    def __getitem__(self, row: int) -> tuple[str, ...]: ...
    @overload
    def __getitem__(self, row: slice) -> list[tuple[str, ...]]: ...

    def __getitem__(self, row: int | slice) -> tuple[str, ...] | list[tuple[str, ...]]:
        if isinstance(row, slice):
            return [self[i] for i in range(*row.indices(self._count))]
        if not -self._count <= row < self._count:
            raise IndexError(row)
        if self._fixed is not None:
            return self._fixed
        assert self._codes is not None, "a vocabulary is either fixed or coded"
        return tuple(map(_spelled, self._codes[row].tolist()))

    def indexed(self, low: int, high: int) -> tuple[np.ndarray, list[str]]:
        """The words of sessions ``low .. high − 1`` as (sessions, size) indices into a list of
        distinct words, each spelled once: what a writer of many sessions' words needs."""
        if self._fixed is not None:
            return np.broadcast_to(np.arange(len(self._fixed)), (high - low, len(self._fixed))), list(self._fixed)
        assert self._codes is not None, "a vocabulary is either fixed or coded"
        distinct, where = np.unique(self._codes[low:high], return_inverse=True)
        return where.reshape(high - low, -1), list(map(_spelled, distinct.tolist()))

    @classmethod
    def repeated(cls, words: tuple[str, ...], count: int) -> Vocabularies:
        return cls(fixed=tuple(words), count=count)


def _spelled(code: int) -> str:
    """The word of a code: its first syllable's index times the syllables' count, plus its second's."""
    syllables, _ = syllable_table()
    return syllables[code // len(syllables)] + syllables[code % len(syllables)]


def vocabularies(size: int, seed: int, sessions: ArrayLike) -> Vocabularies:
    """``size`` distinct two-syllable words per session, a pure function of (seed, session).

    Words are the first ``size`` distinct candidates in lane order, so a session's
    vocabulary does not depend on which other sessions are drawn with it.
    """
    sessions = np.atleast_1d(np.asarray(sessions, dtype=np.int64))
    syllables, _ = syllable_table()
    if kernels.on(len(sessions)) and size <= len(syllables) ** 2:  # more words than exist: no vocabulary ever fills
        from babblelab.mind.kernels import first_distinct_words

        keys = rng.session_keys(seed, sessions, "vocabulary")
        return Vocabularies(first_distinct_words(keys, size, _syllable_starts(), len(syllables),
                                                 REDUPLICATED_SHARE * (1 << 21)))
    codes = np.zeros((len(sessions), size), dtype=np.int64)
    pending, lanes = np.arange(len(sessions)), 3 * size
    while len(pending):  # a row short of distinct words draws again with more lanes
        picked, enough = _first_distinct(_candidate_codes(seed, sessions[pending], np.arange(lanes)), size)
        codes[pending[enough]] = picked[enough]
        pending, lanes = pending[~enough], lanes * 2
    return Vocabularies(codes)


def vocabulary(size: int, seed: int, session: int) -> tuple[str, ...]:
    return vocabularies(size, seed, [session])[0]
