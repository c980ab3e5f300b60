"""Reproducible random streams, one per purpose (docs/design.md "Reproducibility").

Each stream is a PCG64 generator seeded through ``SeedSequence`` with a key made by sha256
from (seed, shot, character, stream name), so adding a character or a stream never changes
the others. Uniforms are built here from the raw 64-bit output, because numpy promises a
fixed stream for its bit generators but not for ``Generator`` distribution methods across
versions.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

KEY_VERSION = "usdgaze-rng-1"
_BLOCK = 256
_TWO_POW_M53 = 2.0**-53


def stream_key(seed: int, shot: str, character: str, stream: str) -> list[int]:
    """Eight 32-bit words of sha256 over an unambiguous encoding of the four names."""
    text = json.dumps([KEY_VERSION, int(seed), shot, character, stream], ensure_ascii=True)
    digest = hashlib.sha256(text.encode("ascii")).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4)]


class Stream:
    """Uniform and normal numbers from one PCG64 stream, made by our own code.

    Numbers come out in the same order whatever sizes they are asked for in, so drawing one
    at a time or in blocks gives the same values.
    """

    def __init__(self, key: list[int]) -> None:
        self._bits = np.random.PCG64(np.random.SeedSequence(key))
        self._buffer = np.empty(0, dtype=np.uint64)
        self._pos = 0

    def _raw(self, n: int) -> np.ndarray:
        out = np.empty(n, dtype=np.uint64)
        filled = 0
        while filled < n:
            if self._pos >= len(self._buffer):
                self._buffer = np.asarray(self._bits.random_raw(max(_BLOCK, n - filled)),
                                          dtype=np.uint64)
                self._pos = 0
            take = min(n - filled, len(self._buffer) - self._pos)
            out[filled : filled + take] = self._buffer[self._pos : self._pos + take]
            self._pos += take
            filled += take
        return out

    def uniforms(self, n: int) -> np.ndarray:
        """``n`` doubles in ``[0, 1)``: the top 53 bits of each raw word."""
        return (self._raw(n) >> np.uint64(11)).astype(np.float64) * _TWO_POW_M53

    def uniform(self) -> float:
        return float(self.uniforms(1)[0])

    def normals(self, n: int) -> np.ndarray:
        """``n`` standard normal numbers by the Box-Muller transform of our uniforms."""
        pairs = (n + 1) // 2
        u = self.uniforms(2 * pairs)
        radius = np.sqrt(-2.0 * np.log1p(-u[:pairs]))  # 1 - u is in (0, 1]
        angle = 2.0 * np.pi * u[pairs:]
        return np.concatenate([radius * np.cos(angle), radius * np.sin(angle)])[:n]

    def choice(self, probabilities: np.ndarray) -> int:
        """Index drawn from a probability row; a zero-probability entry is never chosen."""
        cumulative = np.cumsum(probabilities)
        u = self.uniform() * cumulative[-1]
        k = int(np.searchsorted(cumulative, u, side="right"))
        # Guard the top end and skip zero-width entries left by floating-point ties.
        k = min(k, len(probabilities) - 1)
        while probabilities[k] <= 0.0:
            k -= 1
        return k


class Streams:
    """The named streams of one character in one shot."""

    def __init__(self, seed: int, shot: str, character: str) -> None:
        self.seed, self.shot, self.character = int(seed), shot, character
        self._streams: dict[str, Stream] = {}

    def __getitem__(self, name: str) -> Stream:
        stream = self._streams.get(name)
        if stream is None:
            stream = Stream(stream_key(self.seed, self.shot, self.character, name))
            self._streams[name] = stream
        return stream
