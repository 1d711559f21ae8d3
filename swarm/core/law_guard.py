"""The run-time guard of plug-in laws (swarm.core.general): a law that raises or returns
non-finite inputs halts its robot(s) from that instant on, the others go on. A group's call that
raises is repeated on each robot alone, so only the robots it fails for are halted (a law's rows
are independent: the same bits whether called for one robot or for many). Built-in laws are
called as they are: what they raise is a misuse of the core, and propagates.
"""

from __future__ import annotations

import numpy as np

from swarm.core.geometry import FloatArray
from swarm.core.laws.protocol import LawInputs
from swarm.core.registry import BoundLaw
from swarm.core.step import IntArray, LawFailure


class LawGuard:
    """When each robot of a batch (formation indices `indices`) had its law fail, and the failures
    not yet handed to the runner."""

    def __init__(self, indices: IntArray) -> None:
        self.indices = indices
        self.failed_at = np.full(indices.size, np.inf)  # inf: its law runs
        self._failures: list[LawFailure] = []

    def halted(self, t: float) -> np.ndarray:
        """Which robots are halted at t."""
        return self.failed_at <= t

    def call(
        self, law: BoundLaw, x: LawInputs, r: IntArray, t: float, speed_only: bool
    ) -> tuple[FloatArray, FloatArray]:
        """The law on x (rows r of the batch); the rows it fails for get (0, 0) and are halted."""
        if law.builtin:
            out: tuple[FloatArray, FloatArray] = law.impl(x)
            return out
        try:
            a, c = outputs(law.impl(x), x.size)
        except Exception as exc:  # a plug-in's failure, whatever it is: its robots halt, the rest go on
            if x.size == 1:
                self._fail(r, law, t, f"{type(exc).__name__}: {exc}")
                return np.zeros(1), np.zeros(1)
            each = [self.call(law, x.rows(np.array([i])), r[i : i + 1], t, speed_only) for i in range(x.size)]
            return np.concatenate([o[0] for o in each]), np.concatenate([o[1] for o in each])
        bad = ~np.isfinite(a) if speed_only else ~(np.isfinite(a) & np.isfinite(c))
        if bad.any():
            pairs = ", ".join(f"({p:g}, {q:g})" for p, q in zip(a[bad], c[bad], strict=True))
            self._fail(r[bad], law, t, f"non-finite inputs {pairs}")
            a, c = np.where(bad, 0.0, a), np.where(bad, 0.0, c)
        return a, c

    def _fail(self, rows: IntArray, law: BoundLaw, t: float, reason: str) -> None:
        for b in rows.tolist():
            if self.failed_at[b] > t:
                self.failed_at[b] = t
                self._failures.append(LawFailure(int(self.indices[b]), law.name, t, reason))

    def drain(self) -> list[LawFailure]:
        """The failures since the last call (each robot once)."""
        out, self._failures = self._failures, []
        return out


def outputs(out: object, b: int) -> tuple[FloatArray, FloatArray]:
    """A law's return value as two float arrays (B,), or ValueError saying what it was."""
    if not isinstance(out, tuple | list) or len(out) != 2:
        raise ValueError(f"returned {type(out).__name__}, not a pair (u1, u2) of arrays of shape ({b},)")
    a, c = (np.asarray(o, dtype=float) for o in out)
    if a.shape != (b,) or c.shape != (b,):
        raise ValueError(f"returned arrays of shapes {a.shape} and {c.shape}; each must be ({b},), one value per robot")
    return a, c


__all__ = ["LawGuard", "outputs"]
