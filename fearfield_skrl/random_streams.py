"""Per-trial random streams that no batching can change.

Every random number of a trial (exploration draws, tie-breaks, model init,
pretraining data, minibatch shuffles, the env's own noise) is a pure function of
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

from fearfield_skrl.compiled import kernel

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_SHIFT1, _SHIFT2, _SHIFT3 = np.uint64(30), np.uint64(27), np.uint64(31)
_TO_FLOAT_SHIFT = np.uint64(11)
_TO_UNIT = 2.0**-53

STREAMS = ("explore", "init", "pretrain", "shuffle", "env", "pretrain_tiles")
"""The streams each trial owns (``env``: the seed of its env's moves, see :func:`env_seeds`;
``pretrain_tiles``: the tiles of the categorical model's pretraining samples)."""


@kernel
def mix(z: np.uint64) -> np.uint64:
    """SplitMix64's output mix of one ``uint64`` (wrapping arithmetic)."""
    z = z ^ (z >> _SHIFT1)
    z = z * _MIX1
    z = z ^ (z >> _SHIFT2)
    z = z * _MIX2
    return z ^ (z >> _SHIFT3)


@kernel
def stream_bit(key: np.uint64, index: np.uint64) -> np.uint64:
    """Output number ``index`` of the SplitMix64 stream whose key is ``key``."""
    return mix(key + (index + np.uint64(1)) * _GAMMA)


@kernel
def stream_uniform(key: np.uint64, index: np.uint64) -> float:
    """The same output as a float64 in ``[0, 1)`` (its top 53 bits)."""
    return float(stream_bit(key, index) >> _TO_FLOAT_SHIFT) * _TO_UNIT


@kernel
def _stream_bits(keys: np.ndarray, starts: np.ndarray, count: int) -> np.ndarray:
    bits = np.empty((keys.shape[0], count), dtype=np.uint64)
    for e in range(keys.shape[0]):
        for j in range(count):
            bits[e, j] = stream_bit(keys[e], starts[e] + np.uint64(j))
    return bits


def stream_keys(seed: int, trials: np.ndarray, stream: str) -> np.ndarray:
    """One ``uint64`` key per trial for the named stream (see :data:`STREAMS`)."""
    if stream not in STREAMS:
        raise ValueError(f"unknown random stream {stream!r}; known: {STREAMS}")
    trials = np.asarray(trials, dtype=np.uint64).reshape(-1)
    with np.errstate(over="ignore"):
        base = mix(np.uint64(seed) * _GAMMA + np.uint64(zlib.crc32(stream.encode())))
        return np.array([mix(base + (trial + np.uint64(1)) * _GAMMA) for trial in trials], dtype=np.uint64)


def env_seeds(seed: int, trials: np.ndarray) -> list[int]:
    """Each trial's env seed, for ``vector_env.reset(seed=env_seeds(seed, trials))``: its ``env`` stream key.

    Sub-env ``i`` then moves as a single env reset with ``seed=env_seeds(seed, [trials[i]])[0]``, so a
    trial's env noise (step lengths, slips) depends on ``(seed, trial)`` alone, never on its batch position.
    """
    return [int(key) for key in stream_keys(seed, trials, "env")]


def stream_bits(keys: np.ndarray, start: np.ndarray | int, count: int) -> np.ndarray:
    """Outputs ``start .. start+count-1`` of each key's SplitMix64 stream, ``uint64`` ``(E, count)``.

    ``keys`` has shape ``(E,)`` and ``start`` is ``(E,)`` or a scalar.
    """
    keys = np.asarray(keys, dtype=np.uint64)
    starts = np.broadcast_to(np.asarray(start).astype(np.uint64), keys.shape).copy()
    return _stream_bits(keys, starts, count)


def uniforms(keys: np.ndarray, start: np.ndarray | int, count: int) -> np.ndarray:
    """The same stream outputs as float64 in ``[0, 1)`` (53 random bits each)."""
    return (stream_bits(keys, start, count) >> _TO_FLOAT_SHIFT).astype(np.float64) * _TO_UNIT


def uniform_integers(keys: np.ndarray, start: np.ndarray | int, count: int, high: int) -> np.ndarray:
    """The same stream outputs as uniform int64 in ``0 .. high - 1`` (``floor(u * high)``)."""
    return (uniforms(keys, start, count) * high).astype(np.int64).clip(0, high - 1)
