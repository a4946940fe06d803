"""Per-trial random streams that no batching can change.

Every random number of a trial (exploration draws, tie-breaks, model init,
pretraining data, minibatch shuffles) is a pure function of
``(base seed, trial, stream, index)``: SplitMix64 output number ``index`` of a
stream whose key is hashed from the base seed, the trial and the stream's name.
Nothing is drawn from a shared generator, so trial ``i`` gives the same numbers
alone, inside a batch of 50, or frozen and resumed; the method is not part of
the key, so the three methods see common random numbers (a paired comparison).
A checkpoint needs only the counters (steps taken, retrains done), not a
generator state.
"""

from __future__ import annotations

import zlib

import numpy as np

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_SHIFT1, _SHIFT2, _SHIFT3 = np.uint64(30), np.uint64(27), np.uint64(31)
_TO_UNIT = 2.0**-53

STREAMS = ("explore", "init", "pretrain", "shuffle")
"""The streams each trial owns."""


def splitmix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's output mix of a ``uint64`` array (wrapping arithmetic)."""
    with np.errstate(over="ignore"):
        z = x.astype(np.uint64, copy=True)
        z ^= z >> _SHIFT1
        z *= _MIX1
        z ^= z >> _SHIFT2
        z *= _MIX2
        z ^= z >> _SHIFT3
        return z


def stream_keys(seed: int, trials: np.ndarray, stream: str) -> np.ndarray:
    """One ``uint64`` key per trial for the named stream (see :data:`STREAMS`)."""
    if stream not in STREAMS:
        raise ValueError(f"unknown random stream {stream!r}; known: {STREAMS}")
    trials = np.asarray(trials, dtype=np.uint64)
    with np.errstate(over="ignore"):
        base = splitmix64(np.array([seed], dtype=np.uint64) * _GAMMA + np.uint64(zlib.crc32(stream.encode())))
        return splitmix64(base + (trials + np.uint64(1)) * _GAMMA)


def stream_bits(keys: np.ndarray, start: np.ndarray | int, count: int) -> np.ndarray:
    """Outputs ``start .. start+count-1`` of each key's SplitMix64 stream, ``uint64`` ``(E, count)``.

    ``keys`` has shape ``(E,)`` and ``start`` is ``(E,)`` or a scalar.
    """
    offsets = np.arange(1, count + 1, dtype=np.uint64) * _GAMMA
    with np.errstate(over="ignore"):
        states = keys.reshape(-1, 1) + np.asarray(start, dtype=np.uint64).reshape(-1, 1) * _GAMMA + offsets
        return splitmix64(states)


def uniforms(keys: np.ndarray, start: np.ndarray | int, count: int) -> np.ndarray:
    """The same stream outputs as float64 in ``[0, 1)`` (53 random bits each)."""
    return (stream_bits(keys, start, count) >> np.uint64(11)).astype(np.float64) * _TO_UNIT
