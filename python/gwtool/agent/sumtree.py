"""Float64 sum tree for proportional prioritised sampling, vectorised over batches in numpy."""

from __future__ import annotations

import numpy as np


class SumTree:
    """Binary tree whose leaves hold priorities and whose nodes hold the sums of their children.

    Sums are float64 (float32 overshoot sends the descent past the last non-zero leaf). Updates
    de-duplicate indices (the last value of a repeated index wins) and recompute parents level by level.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self.leaf_base = 1 << max(0, (self.capacity - 1).bit_length())
        self.depth = self.leaf_base.bit_length() - 1
        self.nodes = np.zeros(2 * self.leaf_base, dtype=np.float64)

    @property
    def total(self) -> float:
        return float(self.nodes[1])

    def get(self, indices: np.ndarray) -> np.ndarray:
        """Leaf priorities of `indices`."""
        return self.nodes[self.leaf_base + np.asarray(indices, dtype=np.int64)]

    def leaves(self) -> np.ndarray:
        """All leaf priorities (a view)."""
        return self.nodes[self.leaf_base : self.leaf_base + self.capacity]

    def update(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Set leaf priorities; with repeated indices the last value wins."""
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if indices.size == 0:
            return
        if indices.min() < 0 or indices.max() >= self.capacity:
            raise IndexError("sum-tree index out of range")
        if np.any(values < 0) or not np.all(np.isfinite(values)):
            raise ValueError("priorities must be finite and non-negative")
        if indices.size == 1:  # one new transition per environment step: plain scalar walk up the tree
            node = int(indices[0]) + self.leaf_base
            tree = self.nodes
            tree[node] = values[0]
            while node > 1:
                node >>= 1
                tree[node] = tree[2 * node] + tree[2 * node + 1]
            return
        rev_unique, rev_pos = np.unique(indices[::-1], return_index=True)
        nodes = rev_unique + self.leaf_base
        self.nodes[nodes] = values[::-1][rev_pos]
        for _ in range(self.depth):
            # repeated parents just recompute the same sum from already-final children, so no unique here
            nodes = nodes >> 1
            self.nodes[nodes] = self.nodes[2 * nodes] + self.nodes[2 * nodes + 1]

    def rebuild(self) -> None:
        """Recompute every internal node from the leaves (after loading leaves in bulk)."""
        level = self.leaf_base
        while level > 1:
            half = level >> 1
            self.nodes[half:level] = self.nodes[level : 2 * level : 2] + self.nodes[level + 1 : 2 * level : 2]
            level = half

    def find(self, mass: np.ndarray) -> np.ndarray:
        """Leaf index whose prefix-sum interval contains each `mass` (clamped into [0, total))."""
        total = self.nodes[1]
        u = np.clip(np.asarray(mass, dtype=np.float64).reshape(-1), 0.0, np.nextafter(total, 0.0))
        target = u.copy()
        node = np.ones(u.shape, dtype=np.int64)
        for _ in range(self.depth):
            left = node << 1
            left_sum = self.nodes[left]
            right = u >= left_sum
            u = np.where(right, u - left_sum, u)
            node = left + right
        leaf = np.minimum(node - self.leaf_base, self.capacity - 1)
        bad = self.nodes[leaf + self.leaf_base] <= 0.0
        if np.any(bad):
            # rounding in the descent can step onto an empty leaf; resolve those exactly by prefix sums
            cumulative = np.cumsum(self.leaves())
            fixed = np.searchsorted(cumulative, target[bad], side="right")
            leaf[bad] = np.minimum(fixed, np.flatnonzero(self.leaves() > 0)[-1])
        return leaf

    def sample(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        """Stratified proportional sample: one draw in each of `batch_size` equal slices of the total mass."""
        total = self.nodes[1]
        if total <= 0.0:
            raise ValueError("cannot sample from an empty sum tree")
        edges = np.arange(batch_size, dtype=np.float64) * (total / batch_size)
        return self.find(edges + rng.random(batch_size) * (total / batch_size))
