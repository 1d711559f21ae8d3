"""What every closed-loop harness of the laws starts from: the virtual centre's path and the formation's shape."""

from __future__ import annotations

from dataclasses import dataclass

from swarm.core.reference import Shape, Trajectory


@dataclass(frozen=True)
class FormationReference:
    """The reference q_vc^d(t) and the shape l_i^d(t) that together give the desired states ((4.2), (5.3)).

    The base of the Chapter 3 and Chapter 5 harnesses' formations (chapter3.closed_loop.FixedFormation,
    chapter5.closed_loop.CarLikeFormation), which add their laws' gains: its two fields come first.
    """

    trajectory: Trajectory
    shape: Shape


__all__ = ["FormationReference"]
