"""The plug-ins of a scenario tried once before anything runs: every plug-in plant stepped and
differentiated, every plug-in law called, on a sample batch, the scenario's initial states at
t = 0 with every robot of the graph visible (a range graph: all pairs). What fails is refused
with one line naming the plug-in and the problem (a PluginError: exit code 2 at the CLI): an
exception, outputs that are not two arrays (B,) (a plant's not (B, W)), non-finite outputs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm.core.general import GeneralCore
from swarm.core.graph import complete_graph
from swarm.core.registry import PluginError
from swarm.scenario.plants import ScenarioView, has_plugins, initial_states, make_core, plant_rows


def probe_plugins(s: ScenarioView) -> None:
    """Raise PluginError if a plug-in of scenario `s` fails on its sample batch (module docstring)."""
    if not has_plugins(s):
        return
    _probe_plants(s)
    core = make_core(s)
    assert isinstance(core, GeneralCore)
    state = initial_states(s)
    obs = core.observe(0.0, state)
    adjacency = s.formation_gains().adjacency
    nbrs = core.all_visible(obs, complete_graph(s.size) if adjacency is None else adjacency)
    if core.exchanges == 2:
        _probe_laws(core, core.law_inputs(obs, nbrs, speed_only=True), speed_only=True)
        nbrs = nbrs.with_e_rate_of(core.act_speed(obs, nbrs).e_rate)
    _probe_laws(core, core.law_inputs(obs, nbrs), speed_only=False)


def _probe_laws(core: GeneralCore, x: Any, speed_only: bool) -> None:
    for group in core.groups:
        law = group.law
        if law.builtin:
            continue
        xg = core.group_inputs(x, group)
        b = xg.size
        label = f"law plug-in {law.name!r}"
        try:
            out = law.impl(xg)
        except Exception as exc:  # the plug-in's own code: whatever it raises is its problem
            raise PluginError(
                f"{label} failed on a sample batch of {b} robots (t = 0): {type(exc).__name__}: {exc}"
            ) from exc
        if not isinstance(out, tuple | list) or len(out) != 2:
            raise PluginError(
                f"{label} returned {type(out).__name__}; it must return (u1, u2), two arrays of shape ({b},)"
            )
        shapes = [np.shape(o) for o in out]
        if any(sh != (b,) for sh in shapes):
            raise PluginError(
                f"{label} returned arrays of shapes {shapes[0]} and {shapes[1]} for a batch of {b} robots; "
                f"each must be ({b},), one value per robot"
            )
        a, c = (np.asarray(o, dtype=float) for o in out)
        bad = ~np.isfinite(a) if speed_only else ~(np.isfinite(a) & np.isfinite(c))
        if bad.any():
            robots = ", ".join(str(int(core.indices[group.rows[i]]) + 1) for i in np.flatnonzero(bad))
            raise PluginError(
                f"{label} returned non-finite inputs (NaN or inf) for robot(s) {robots} on a sample batch "
                "(the initial states, t = 0)"
            )


def _probe_plants(s: ScenarioView) -> None:
    rows = plant_rows(s)
    state = initial_states(s)
    for model, r in rows.groups:
        cls = type(model)
        if cls.__module__.startswith("swarm.core."):
            continue
        w = len(cls.state)
        x = state[r, :w]
        zero = np.zeros(r.size)
        label = f"plant plug-in {cls.kind!r} ({cls.__module__}:{cls.__qualname__})"
        for what in ("step", "rate"):
            args = (x.copy(), zero, zero, s.dt_s) if what == "step" else (x.copy(), zero, zero)
            try:
                out = np.asarray(getattr(model, what)(*args), dtype=float)
            except Exception as exc:  # the plug-in's own code
                raise PluginError(
                    f"{label}: {what} failed on a sample batch of {r.size} robots: {type(exc).__name__}: {exc}"
                ) from exc
            if out.shape != x.shape:
                raise PluginError(
                    f"{label}: {what} returned shape {out.shape} for states of shape {x.shape}; it must keep the shape"
                )
            if not np.isfinite(out).all():
                raise PluginError(
                    f"{label}: {what} returned non-finite values (NaN or inf) for zero inputs at the initial states"
                )


__all__ = ["probe_plugins"]
