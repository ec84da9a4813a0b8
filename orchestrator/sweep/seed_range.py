"""Which seeds a sweep runs (``--seeds A:B`` or ``N``) and how they are cut into chunks.

A sweep runs at most :data:`MAX_SEEDS` worlds, seeds below :data:`MAX_SEED`; the seeds
stay a ``range`` and the chunks are computed when asked for (:class:`Chunks`), so no list
of them is ever built.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import overload

from orchestrator.sweep.errors import SweepError

#: most worlds in one sweep (at ~0.3 s each, weeks of CPU time: split larger sweeps)
MAX_SEEDS = 10_000_000
#: seeds are below this (a signed 64-bit integer in every file that records them)
MAX_SEED = 2**63
_SHOWN = 40  # longest --seeds text quoted in a message


def _quoted(text: str) -> str:
    return repr(text if len(text) <= _SHOWN else text[: _SHOWN - 3] + "...")


def parse_seeds(text: str) -> range:
    """``"A:B"`` -> ``range(A, B)`` (half-open), ``"N"`` -> ``range(0, N)``.

    Raises:
        SweepError: not of either form, negative, empty, more than :data:`MAX_SEEDS`
            seeds or a seed of :data:`MAX_SEED` or more.
    """
    parts = text.strip().split(":")
    try:
        if len(parts) == 1:
            start, stop = 0, int(parts[0])
        elif len(parts) == 2:
            start, stop = int(parts[0]), int(parts[1])
        else:
            raise ValueError(text)
    except ValueError as err:
        raise SweepError(
            f"--seeds: expected A:B (half-open range) or N (meaning 0:N), got {_quoted(text)}"
        ) from err
    if start < 0 or stop <= start:
        raise SweepError(
            f"--seeds: expected 0 <= A < B, got {_quoted(text)} (an empty or negative range)"
        )
    if stop > MAX_SEED:
        raise SweepError(f"--seeds: expected seeds below 2**63, got {_quoted(text)}")
    if stop - start > MAX_SEEDS:
        raise SweepError(
            f"--seeds: expected at most {MAX_SEEDS} seeds in one sweep, got {stop - start} "
            f"({_quoted(text)}); split it into several sweeps"
        )
    return range(start, stop)


def format_seeds(seeds: range) -> str:
    """The ``A:B`` form of a range."""
    return f"{seeds.start}:{seeds.stop}"


def chunk_size(n_worlds: int, workers: int, max_size: int = 8) -> int:
    """Worlds per task: about four tasks per worker (load balance at the end of the
    sweep), at most ``max_size`` (a world takes ~0.3 s, so IPC per task is negligible)."""
    per = -(-n_worlds // max(1, 4 * workers))
    return max(1, min(max_size, per))


class Chunks(Sequence[range]):
    """``seeds`` cut into consecutive ranges of ``size`` (the last may be shorter),
    each made when asked for.

    Args:
        seeds: the sweep's seeds; size: seeds per chunk (at least 1).
    """

    def __init__(self, seeds: range, size: int) -> None:
        if size < 1:
            raise ValueError(f"expected a chunk size of at least 1, got {size}")
        self.seeds = seeds
        self.size = size

    def __len__(self) -> int:
        return -(-len(self.seeds) // self.size)

    @overload
    def __getitem__(self, index: int) -> range: ...

    @overload
    def __getitem__(self, index: slice) -> list[range]: ...

    def __getitem__(self, index: int | slice) -> range | list[range]:
        if isinstance(index, slice):
            return [self[i] for i in range(len(self))[index]]
        i = range(len(self))[index]  # IndexError beyond the end, negative from it
        return self.seeds[i * self.size : (i + 1) * self.size]


def chunks(seeds: range, size: int) -> Chunks:
    """``seeds`` cut into consecutive ranges of ``size`` (the last may be shorter)."""
    return Chunks(seeds, size)
