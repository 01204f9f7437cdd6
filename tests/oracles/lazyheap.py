"""A lazy min-heap on ``heapq``: the oracle of ``_gridkernels.lazy_push`` / ``lazy_pop``.

With ``ties`` the kernel orders entries by ``(k1, k2, cell)``, a total order, so it must pop
exactly what ``heapq`` pops; without, it orders on ``k1`` alone and must pop the same sequence of
``k1`` (which of equal keys comes first is the heap's own business).
"""

from __future__ import annotations

import heapq


class LazyHeap:
    def __init__(self, ties: bool) -> None:
        self.ties = ties
        self.items: list[tuple[float, float, int]] = []

    def push(self, cell: int, k1: float, k2: float) -> None:
        heapq.heappush(self.items, (k1, k2 if self.ties else 0.0, cell if self.ties else 0))

    def pop(self) -> tuple[float, ...]:
        """The minimum's ``(k1, k2, cell)`` with ``ties``, else ``(k1,)``."""
        k1, k2, c = heapq.heappop(self.items)
        return (k1, k2, c) if self.ties else (k1,)

    def __len__(self) -> int:
        return len(self.items)
