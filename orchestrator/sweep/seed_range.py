"""Which seeds a sweep runs (``--seeds A:B`` or ``N``) and how they are cut into chunks."""

from __future__ import annotations

from orchestrator.sweep.errors import SweepError


def parse_seeds(text: str) -> range:
    """``"A:B"`` -> ``range(A, B)`` (half-open), ``"N"`` -> ``range(0, N)``.

    Raises:
        SweepError: not of either form, negative, or empty.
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
            f"--seeds: expected A:B (half-open range) or N (meaning 0:N), got {text!r}"
        ) from err
    if start < 0 or stop <= start:
        raise SweepError(
            f"--seeds: expected 0 <= A < B, got {text!r} (an empty or negative range)"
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


def chunks(seeds: range, size: int) -> list[list[int]]:
    """``seeds`` cut into consecutive lists of ``size`` (the last may be shorter)."""
    values = list(seeds)
    return [values[i : i + size] for i in range(0, len(values), size)]
