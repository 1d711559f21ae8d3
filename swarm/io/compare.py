"""`swarm compare`: one scenario under several controllers, measured side by side.

The controllers come from swarm/scenario/controllers/<scenario>.toml: one table per law name
holding overrides of the base scenario (deep-merged, then validated like any scenario; an entry
marked draft = true runs only when named, and is skipped, saying why, while it does not validate),
and a [compare] table with the path windows and the gain variants ("strong-tracking": C_i^e
times a factor; "strong-coupling": C_ij^sigma and c_ij^theta times a factor). Every law runs at its
nominal gains and in each variant; the measured numbers decide Section 6.5's findings
(swarm.io.compare_report). What is measured, per run (discrete: exact under the zero-order hold):

- tracking error: RMS over time and robots of ||e_i||, e_i = p_i^d - p_i (world frame);
- coordination error: RMS over time of max_ij ||sigma_ij||, sigma_ij = e_i - e_j, all pairs;
- I(t) (3.54): its time mean, and its peak from the first perturbation on;
- excursion: after the first perturbation, how far the robots it did not displace leave their
  own paths: max over them of max_t ||e_j(t)|| - ||e_j(t_p^-)|| (0 if they only converge);
- settle times of max_i ||e_i|| and max ||sigma_ij|| (tolerance: the scenario's) in each phase;
- control effort J = integral of sum_i (v_i^2 + omega_i^2) dt of the applied inputs, in
  m^2/s + rad^2/s (the two terms are also kept apart in compare.json); omega_i is the robot's
  turn rate: a car-like's v_i tan(phi_i) / l_i (5.1), not its steering rate, so that the laws
  compare on one scale.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import TypeAdapter, ValidationError

from swarm.core.geometry import FloatArray
from swarm.core.laws import LawName
from swarm.core.metrics import formation_index, max_coordination_error, phase_settle_times, rounded
from swarm.core.run import Run
from swarm.exceptions import ConditionError, ScenarioError, SwarmError
from swarm.scenario import Scenario, parse_scenario_json
from swarm.scenario.conditions import enforce, stability_limit

CONTROLLERS_DIR = Path(__file__).resolve().parent.parent / "scenario" / "controllers"
NOMINAL = "nominal"
#: A variant's dt is divided by the least integer k that puts it below this share of its limit.
DT_MARGIN = 0.9
#: Samples kept per run for the figures.
PLOT_SAMPLES = 4000
_CHUNK = 4096
_LAW_NAMES: TypeAdapter[Any] = TypeAdapter(LawName)


@dataclass(frozen=True)
class GainVariant:
    name: str
    tracking: float = 1.0
    coupling: float = 1.0


@dataclass
class Controllers:
    """A parsed controllers file: entries (name -> overrides), windows, variants."""

    source: str
    entries: dict[str, dict[str, Any]]
    windows_s: list[float] | None = None
    variants: list[GainVariant] = field(default_factory=list)


def controllers_path(scenario_name: str) -> Path:
    return CONTROLLERS_DIR / f"{scenario_name}.toml"


def load_controllers(path: Path) -> Controllers:
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SwarmError(f"controllers file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    settings = data.pop("compare", {})
    variants = []
    for name, v in settings.get("variants", {}).items():
        unknown = set(v) - {"tracking", "coupling"}
        factors = [v.get("tracking", 1.0), v.get("coupling", 1.0)]
        if unknown or not all(isinstance(f, int | float) and math.isfinite(f) and f > 0 for f in factors):
            raise ScenarioError(f"{path}: [compare.variants.{name}] takes tracking and coupling, positive factors")
        variants.append(GainVariant(name, float(factors[0]), float(factors[1])))
    bad = [k for k, v in data.items() if not _entry_ok(v)]
    if bad:
        raise ScenarioError(f"{path}: {', '.join(bad)}: not tables of scenario overrides ([law] a table, draft a bool)")
    windows = settings.get("windows_s")
    return Controllers(str(path), data, None if windows is None else [float(w) for w in windows], variants)


def _entry_ok(v: object) -> bool:
    return isinstance(v, dict) and isinstance(v.get("draft", False), bool) and isinstance(v.get("law", {}), dict)


def law_known(name: str) -> bool:
    """Whether the installed LawConfig accepts this law name (swarm.core.laws.LawName)."""
    try:
        _LAW_NAMES.validate_python(name)
    except ValidationError:
        return False
    return True


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """over onto base, table by table; lists, and a table of another `kind` (graph, plant), replace."""
    out = dict(base)
    for k, v in over.items():
        b = out.get(k)
        same = isinstance(v, Mapping) and isinstance(b, Mapping) and v.get("kind", b.get("kind")) == b.get("kind")
        out[k] = deep_merge(b, v) if same else v  # type: ignore[arg-type]
    return out


def validated(data: dict[str, Any], source: str) -> Scenario:
    """A scenario dict through the catalogue's parse path; errors as one ScenarioError line."""
    try:
        return parse_scenario_json(json.dumps(data), source)
    except ScenarioError as exc:
        head, *fields = (line.strip() for line in str(exc).splitlines())
        raise ScenarioError(" ".join([head, "; ".join(fields)]).strip()) from None


def controller_scenario(base: Scenario, entry: str, overrides: Mapping[str, Any], source: str) -> Scenario:
    """The base scenario with an entry's overrides. [law] is the entry's when it names another law."""
    over = dict(overrides)
    law = {"name": entry, **over.pop("law", {})}
    data = base.model_dump(mode="json")
    data["law"] = deep_merge(data["law"], law) if law["name"] == base.law.name else law
    return validated(deep_merge(data, over), f"{source} [{entry}]")


def scaled(s: Scenario, v: GainVariant, source: str) -> Scenario:
    """C_i^e times v.tracking; C_ij^sigma, c_ij^theta (the default and every edge's own) times v.coupling."""
    data = s.model_dump(mode="json")
    g = data["gains"]
    g["c_e"] = (np.asarray(g["c_e"], dtype=float) * v.tracking).tolist()
    g["c_sigma"] = [c * v.coupling for c in g["c_sigma"]]
    g["c_theta_pair"] *= v.coupling
    for edge in data["graph"].get("edges", []):
        for key in ("c_sigma", "c_sigma_reverse"):
            if edge.get(key) is not None:
                edge[key] = [c * v.coupling for c in edge[key]]
        if edge.get("c_theta") is not None:
            edge["c_theta"] *= v.coupling
    return validated(data, f"{source} [{s.law.name}, {v.name}]")


def fit_dt(s: Scenario) -> tuple[Scenario, str | None]:
    """Divide dt by the least integer k that puts it below DT_MARGIN of the sampled-data limit."""
    limit = stability_limit(s).dt_max_s
    if s.dt_s < DT_MARGIN * limit:
        return s, None
    k = math.ceil(s.dt_s / (DT_MARGIN * limit))
    note = f"dt {s.dt_s * 1e3:g} ms -> {s.dt_s / k * 1e3:.4g} ms (sampled-data limit {limit * 1e3:.3g} ms)"
    return s.replace(dt_s=s.dt_s / k), note


@dataclass
class Measured:
    """One run, reduced: scalars in `numbers`, decimated series for the figures."""

    entry: str
    variant: str
    scenario: Scenario
    numbers: dict[str, Any]
    t: FloatArray
    q: FloatArray  # (T', N, 2)
    p_d: FloatArray
    series: dict[str, FloatArray]  # I, e_rms (RMS over robots of ||e_i||), sigma_max


def _chunked(f: Callable[[slice], FloatArray], n: int) -> FloatArray:
    return np.concatenate([f(slice(a, min(a + _CHUNK, n))) for a in range(0, n, _CHUNK)])


def turn_rates(run: Run, s: Scenario) -> np.ndarray:
    """Each robot's turn rate theta' (T, N): the applied omega of a unicycle, v tan(phi) / l (5.1)
    of a car-like (whose second input is its steering rate)."""
    plants = s.plants()
    rows = getattr(plants, "rows", None)
    if rows is None or run.plant_state is None or not rows.carlike.any():
        return run.omega_applied
    car = rows.carlike
    yaw = run.v_applied * np.tan(run.plant_state[..., 0]) / np.where(car, rows.wheelbase_m, 1.0)
    return np.where(car[None, :], yaw, run.omega_applied)


def measure(run: Run, s: Scenario, entry: str, variant: str) -> Measured:
    t, e = run.t, run.e
    T = t.size
    l = s.reference.shape.evaluate(t).l
    index = _chunked(lambda c: formation_index(run.q[c, :, :2], l[c]), T)
    sigma = _chunked(lambda c: max_coordination_error(e[c]), T)
    e_norm = np.linalg.norm(e, axis=-1)
    starts = [0.0, *sorted({p.t_s for p in s.perturbations if p.t_s < t[-1]})]
    tol = s.settle_tolerance_m
    held = np.diff(t, append=t[-1])  # each sample's input is held until the next (zero-order hold)
    v2 = float(np.sum(held[:, None] * run.v_applied**2))
    w2 = float(np.sum(held[:, None] * turn_rates(run, s) ** 2))
    numbers: dict[str, Any] = {
        "dt_s": s.dt_s,
        "tracks": s.law.tracks,
        "tracking_rms_m": rounded(math.sqrt(np.mean(e_norm**2))),
        "coordination_rms_m": rounded(math.sqrt(np.mean(sigma**2))),
        "I_mean": rounded(float(np.mean(index))),
        "I_peak_after_perturbation": None,
        "excursion_m": None,
        "final_e_max_m": rounded(float(e_norm[-1].max())),
        "final_sigma_max_m": rounded(float(sigma[-1])),
        "tracking_settle": phase_settle_times(t, e_norm.max(axis=1), tol, starts),
        "coordination_settle": phase_settle_times(t, sigma, tol, starts),
        "effort": rounded(v2 + w2),
        "effort_v": rounded(v2),
        "effort_omega": rounded(w2),
    }
    if len(starts) > 1:
        tp = starts[1]
        k0 = int(np.searchsorted(t, tp - 1e-9))
        k1 = int(np.searchsorted(t, starts[2] - 1e-9)) if len(starts) > 2 else T
        moved = {p.agent - 1 for p in s.perturbations if p.t_s == tp}
        others = [i for i in range(s.size) if i not in moved]
        numbers["I_peak_after_perturbation"] = rounded(float(index[k0:k1].max()))
        if others and k0 > 0:
            rise = e_norm[k0:k1, others].max(axis=0) - e_norm[k0 - 1, others]
            numbers["excursion_m"] = rounded(max(0.0, float(rise.max())))
    step = max(1, T // PLOT_SAMPLES)
    keep = np.r_[0:T:step, T - 1]
    series = {"I": index[keep], "e_rms": np.sqrt(np.mean(e_norm[keep] ** 2, axis=1)), "sigma_max": sigma[keep]}
    return Measured(entry, variant, s, numbers, t[keep], run.q[keep, :, :2], run.p_d[keep], series)


@dataclass
class Plan:
    """What a comparison runs: (entry, variant, scenario) jobs, with what was skipped and why."""

    jobs: list[tuple[str, GainVariant, Scenario]]
    skipped: list[str]
    notes: list[str]
    allowed: dict[str, list[str]] = field(default_factory=dict)  # condition -> the runs that break it


def plan(base: Scenario, ctl: Controllers, laws: list[str] | None, variants: list[str] | None) -> Plan:
    """Build and validate every controller's scenario before anything runs."""
    names = [n for n, e in ctl.entries.items() if not e.get("draft")] if laws is None else laws
    unknown = [n for n in names if n not in ctl.entries]
    if unknown:
        raise SwarmError(f"{', '.join(unknown)}: not in {ctl.source}; its controllers: {', '.join(ctl.entries)}")
    all_variants = [GainVariant(NOMINAL), *ctl.variants]
    chosen = all_variants if variants is None else [v for v in all_variants if v.name in variants]
    missing = set(variants or ()) - {v.name for v in all_variants}
    if missing:
        raise SwarmError(f"variants {sorted(missing)} unknown; known: {', '.join(v.name for v in all_variants)}")
    out = Plan([], [], [])
    if laws is None:
        out.skipped += [f"{n}: a draft entry (draft = true): name it in --laws to run it" for n in ctl.entries
                        if n not in names]  # fmt: skip
    for name in names:
        over = dict(ctl.entries[name])
        draft = over.pop("draft", False) is True
        law = str(over.get("law", {}).get("name", name))
        if not law_known(law):
            why = "is not known to this swarm's LawConfig yet (swarm.core.laws.LawName)"
            out.skipped.append(f"{name}: law {law!r} {why}")
            continue
        try:
            s = controller_scenario(base, name, over, ctl.source)
        except ScenarioError as exc:
            if not draft:
                raise
            out.skipped.append(f"{name}: a draft entry (draft = true) that does not validate yet: {exc}")
            continue
        for v in chosen:
            if v.name == NOMINAL:
                out.jobs.append((name, v, s))
                continue
            if v.coupling == 1.0 and not s.law.tracks:
                out.skipped.append(f"{name} {v.name}: the law uses no tracking gains")
                continue
            sv, note = fit_dt(scaled(s, v, ctl.source))
            if note:
                out.notes.append(f"{name} {v.name}: {note}")
            out.jobs.append((name, v, sv))
    for name, v, s in out.jobs:
        try:
            allowed = enforce(s)
        except ConditionError as exc:
            raise ConditionError(f"{name} ({v.name}): {exc}") from None
        for x in allowed:
            out.allowed.setdefault(x.condition, []).append(f"{name} {v.name}")
    if not out.jobs:
        raise SwarmError("nothing to compare: " + ("; ".join(out.skipped) or "no controllers selected"))
    return out


def windows(boundaries: list[float] | None, s: Scenario) -> list[tuple[float, float]]:
    """Path windows: the given boundaries cut to the run, else split at the perturbations (else at T/3)."""
    end = s.duration_s
    if boundaries is None:
        cuts = sorted({p.t_s for p in s.perturbations if 0 < p.t_s < end}) or [end / 3]
        boundaries = [0.0, *cuts]
    b = sorted({x for x in boundaries if 0 <= x < end} | {end})
    if b[0] > 0:
        b.insert(0, 0.0)
    return list(zip(b[:-1], b[1:], strict=True))


def parse_windows(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        values = []
    if not values or any(not math.isfinite(x) or x < 0 for x in values) or values != sorted(set(values)):
        raise SwarmError(f"--windows {text!r}: give increasing times in seconds, e.g. 0,27,90")
    return values


__all__ = [
    "CONTROLLERS_DIR", "NOMINAL", "Controllers", "GainVariant", "Measured", "Plan", "controller_scenario",
    "controllers_path", "deep_merge", "fit_dt", "law_known", "load_controllers", "measure", "parse_windows", "plan",
    "scaled", "windows",
]  # fmt: skip
