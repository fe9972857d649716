"""Small text helpers shared by the commands' tables."""

from __future__ import annotations


def ranges(indices: list[int]) -> str:
    """Sorted indices as ranges: [1, 2, 3, 5] -> "1-3, 5"."""
    parts: list[str] = []
    start = prev = indices[0]
    for i in [*indices[1:], None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if i is not None:
            start = prev = i
    return ", ".join(parts)
