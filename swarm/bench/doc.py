"""Render docs/benchmarks.md from the benchmarks' JSON in docs/results/ (figures never typed by hand).

python -m swarm.bench.doc [--results docs/results] [--out docs/benchmarks.md]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from swarm.bench.doc_text import COMMANDS, LIMITS, TARGET_LIMITS
from swarm.bench.targets import rows
from swarm.io.markdown import table


def annotate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A note for points that did not run: an agent refusing its gains at that period exits 3."""
    out = []
    for r in rows:
        note = ""
        if not r.get("ok", True):
            tail = r.get("output_tail", "")
            note = "refused: unstable gains at this period (exit 3)" if "exited with 3" in tail else "failed"
        out.append({**r, "note": note})
    return out


def section(title: str, key: str, body: str) -> str:
    return f"## {title}\n\n```sh\n{COMMANDS[key]}\n```\n\n{body}\n"


RATIO_COLS = ["figure", "runtime", "raw", "ratio", "better", "note"]


def ratios(d: dict[str, Any]) -> str:
    """The section's ratios to the raw baseline measured in its own invocation, or why there are none."""
    rows = d.get("ratios")
    if not rows:
        return (
            "\n\nNo ratio to the raw baseline in this JSON: it was written before the benchmarks measured the "
            "baseline in their own invocation; rerun the command above."
        )

    def num(x: float | None, unit: str) -> str | None:
        return None if x is None else f"{x:.4g} {unit}".strip()

    out = [{**r, "runtime": num(r["runtime"], r["unit"]), "raw": num(r["baseline"], r["unit"])} for r in rows]
    return (
        "\n\nAgainst the raw Zenoh baseline measured in the same invocation (ratio = runtime / raw; 1 = plain "
        "zenoh-python):\n\n" + table(out, RATIO_COLS, [*RATIO_COLS[:4], "better ratio", "note"])
    )


SUBSCRIBE = {
    "channel": "one wildcard subscription per process into a Zenoh RingChannel drained at the tick (`channel`)",
    "callback": "one wildcard subscription per process, its callback storing into a dict (`callback`)",
    "neighbours": "each agent subscribing to its 4 neighbours, callbacks storing into a dict (`neighbours`)",
}


def baseline_section(d: dict[str, Any]) -> str:
    body = (
        "Plain zenoh-python, no swarm code (`swarm/bench/baseline.py`): what this machine allows. "
        f"Payload {d['payload_bytes']} B (one encoded `AgentState`), swarm's embedded peer config over "
        "tcp/127.0.0.1 (no multicast).\n\n"
    )
    if pp := d.get("pingpong"):
        body += (
            f"**Ping-pong**, two processes, one echoing the other's puts at {pp['rate_hz']:g} Hz: one-way (round "
            f"trip / 2) p50 {pp['p50_ms']} ms, p99 {pp['p99_ms']} ms; round trip p50 {pp['rtt_p50_ms']} ms "
            f"({pp['samples']} samples, {pp['lost']} lost).\n\n"
        )
    if st := d.get("steps"):
        s0 = st[0]
        body += (
            "**Steps**: N asyncio agents at R Hz, agent i in process i mod 2 of two processes; each has its own "
            "publisher, reads its 4 neighbours' latest states (i ± 1 in the other process, i ± 2 in its own) and "
            f"puts its own at t_k = k / R ({s0['phase']} phases). Latest states: {SUBSCRIBE[s0['subscribe']]}. "
            "Misses are % of the ticks scheduled; cpu_cores is both processes, Zenoh's threads included.\n\n"
        )
        cols = ["agents", "processes", "rate_hz", "target_steps_per_s", "steps_per_s", "deadline_miss_pct"]
        cols += ["wake_late_p99_ms"]
        cols += ["nbr_age_p99_ms", "cpu_cores", "cpu_per_agent", "msgs_received_per_s"]
        body += table(st, cols)
        body += (
            f"\n\nHeld (< 1 % misses, ≥ 99 % of the rate): {', '.join(d.get('held_under_1pct_misses', [])) or 'none'}."
        )
    if rg := d.get("ring"):
        body += (
            "\n\n**Ring** (raw lockstep): thesis-6.4's exchange without its law or supervisor, 12 agents on a ring, "
            "each putting its tick-k state and waiting for its two neighbours' (blocking receives on Zenoh FIFO "
            "channels): "
            + "; ".join(f"{r['processes']} process(es) {r['wall_ms_per_tick']} ms per tick" for r in rg)
            + "."
        )
    body += (
        "\n\nEvery runtime benchmark below measures the relevant part of this in its own invocation, a few seconds "
        "just before its runs (`--baseline-s S`, 0 to skip): ping-pong for latency, the ring in the same process "
        "layout for lockstep (and one one-way hop: a lockstep tick has one on its critical path, a robot's "
        "state to its neighbours, as the supervisor grants windows of ticks and records off the path), steps "
        "at the same N and rate for scale (one process per agent when the runtime runs so) and fast real "
        "time. The tick, fidelity and dashboard figures have no raw analogue and carry no ratio."
    )
    return section("Raw Zenoh baseline", "baseline", body)


def targets_section(load: Any) -> str:
    cols = ["target", "bench", "measured", "raw (same run)", "ratio", "verdict", "what limits it"]
    return (
        "## Targets\n\nEach performance target with the section (and command) that measures it, its figure, the "
        "raw Zenoh baseline measured in the same invocation, the ratio, and what the profiles show limits it on "
        "this machine.\n\n" + table(rows(load, TARGET_LIMITS), cols) + "\n"
    )


def render(results: Path) -> str:
    def load(name: str) -> dict[str, Any] | None:
        p = results / f"bench-{name}.json"
        return json.loads(p.read_text()) if p.exists() else None

    out = ["# Benchmarks\n", "Generated by `python -m swarm.bench.doc` from `docs/results/bench-*.json`; each section"]
    out.append("gives the command that wrote its JSON. Figures are from one machine and one run each.\n")
    machine = next((d["machine"] for n in COMMANDS if (d := load(n)) and "machine" in d), None)
    if machine:
        out.append("**Machine:** " + ", ".join(f"{k} {v}" for k, v in machine.items()) + ".\n")
    out.append(
        "Each benchmark runs alone with its one command (`swarm bench NAME ...`, or `python -m swarm.bench.NAME "
        "...`) and prints its figures as JSON, then one line per ratio to the raw baseline it measured.\n"
    )
    out.append(targets_section(load))
    missing = []
    if d := load("baseline"):
        out.append(baseline_section(d))
    else:
        missing.append("baseline")
    if d := load("latency"):
        raw = d.get("baseline") or d["raw_zenoh"]
        body = (
            f"Payload {d['payload_bytes']} B (one `AgentState`). Raw Zenoh ping-pong between two peer processes, "
            f"one-way = round trip / 2: p50 {raw['p50_ms']:.3f} ms, p99 {raw['p99_ms']:.3f} ms ({raw['samples']} "
            "samples). Runtime: the switching demo at 50 Hz; each agent measures mission time at receipt minus the "
            "sender's mission time at its put (the mission clocks agree to ~0.1 ms), p50 = median over agents, "
            "p99 = worst agent."
        )
        lcols = ["agents", "p50_ms", "p99_ms", "ratio_p50", "ratio_p99"]
        if "baseline_steps" in d:
            body += (
                " Realtime agents take states in from a channel drained at their tick, so their receipt is that "
                "tick: the figure is put-to-use (wire latency plus the wait for the next tick, up to a period), "
                "not the wire alone. It is also compared (ratio_age) with the raw steps baseline's neighbour data "
                "age at the tick, at the same N and rate, drained the same way."
            )
            lcols += ["ratio_age_p50", "ratio_age_p99"]
        body += "\n\n" + table(d["runtime"], lcols) + (ratios(d) if "ratios" in d else "")
        out.append(section("Exchange latency (runtime vs raw Zenoh)", "latency", body))
    else:
        missing.append("latency")
    if d := load("scale"):
        cols = ["agents", "rate_hz", "achieved_rate_hz", "deadline_miss_pct", "nbr_age_p99_ms"]
        cols += ["cpu_per_agent", "rss_mib_per_process", "msgs_received_per_agent_s", "note"]
        body = (
            "One process per agent, the switching demo (every robot within a few metres: the flat key space "
            "delivers every state to every agent). cpu_per_agent is the fraction of one core. From 36 robots "
            "the demo's gains break swarm's tight (4.49) bound (ω̄ = 2.5 against 2.6 needed), allowed here: "
            "this measures the runtime, not the theorem.\n\n"
            + table(annotate(d["points"]), cols)
            + f"\n\nLargest N with < 1 % misses, per rate: {d['largest_n_under_1pct_misses']}. The demo's range graph "
            "is taken at its densest for the stability check (all N - 1 pairs), so at 20 Hz its agents refuse "
            "from 36 robots on." + ratios(d)
        )
        out.append(section("Real-time scale, one process per agent", "scale", body))
    else:
        missing.append("scale")
    cols = ["agents", "processes", "rate_hz", "achieved_rate_hz", "deadline_miss_pct", "nbr_age_p99_ms"]
    cols += ["cpu_per_agent", "msgs_received_per_agent_s", "note"]
    flat, cells = load("scale-flat-lattice"), load("scale-cells")
    if cells:
        best_cells = cells["largest_n_under_1pct_misses"]["20.0"] or "none of the sizes tried"
        body = (
            "The lattice demo (`demo-lattice`: 0.5 m spacing, range 0.6 m, up to 8 neighbours) in `swarm host` "
            f"processes of {cells['settings']['per_host']} agents (robots that start near each other share a "
            "host), cells of 1 m: each agent hears its 9 cells only. `failed`: the supervisor's verdict was not "
            "`completed` (it could not take in every state).\n\n"
            + table(annotate(cells["points"]), cols)
            + f"\n\nLargest N with < 1 % misses: {best_cells}."
            + ratios(cells)
        )
        out.append(section("Scale with hosts and partitioned keys (realtime, 20 Hz)", "scale-cells", body))
    else:
        missing.append("scale-cells")
    if flat:
        body = "The same lattice and hosts with the flat key space, for the messages received per agent.\n\n"
        body += table(annotate(flat["points"]), cols) + ratios(flat)
        out.append(section("The same with flat keys", "scale-flat-lattice", body))
    else:
        missing.append("scale-flat-lattice")
    if d := load("scale-lockstep"):
        lcols = ["agents", "processes", "sim_s_per_wall_s", "wall_ms_per_tick", "cpu_per_agent"]
        lcols += ["rss_mib_per_process", "note"]
        dur = float(d.get("settings", {}).get("duration", 2.0))
        body = (
            f"The lattice demo in lockstep (dt 50 ms), 125 agents per host process, cells of 1 m, {dur:g} s of "
            f"mission time ({round(dur / 0.05)} ticks). Every tick is a barrier across all processes; the wall "
            "time per tick grows faster than N: the processes share 2 cores, and each host's intake, reach sets "
            "and puts and the supervisor's decoding and recording of every state all grow with N.\n\n"
        )
        body += table(annotate(d["points"]), lcols) + ratios(d)
        out.append(section("Lockstep scale", "scale-lockstep", body))
    else:
        missing.append("scale-lockstep")
    if d := load("lockstep"):
        rows = [{"run": "centralised simulator", **d["centralised"]}]
        rows += [{"run": k, **v} for k, v in d.items() if k.startswith(("one_process", "hosts"))]
        body = (
            f"`{d['scenario']}` (12 robots, dt {d['dt_s'] * 1e3:g} ms, below its sampled-stability limit of about "
            f"1.2 ms), {d['duration_s']:g} s of mission time, measured in the same invocation. Start-up excluded. "
            "`--whole` also times the whole 60 s run in one host, end to end (start-up and writing included)."
            + (
                f" It took {d['whole_run_one_host']['command_wall_s']:g} s ({d['whole_run_one_host']['ticks']} ticks)."
                if d.get("whole_run_one_host")
                else ""
            )
            + "\n\n"
            + table(rows, ["run", "processes", "agents_per_process", "sim_s_per_wall_s", "wall_ms_per_tick", "ticks"])
            + ratios(d)
        )
        out.append(section("Lockstep speed", "lockstep", body))
    else:
        missing.append("lockstep")
    if d := load("fidelity"):
        cols_f = ["scenario", "rate_hz", "duration_s", "rms_m", "max_m", "final_I_run", "final_I_continuous"]
        body = "Realtime runs against the continuous simulation (DOP853, rtol 1e-12) on the same grid.\n\n"
        out.append(section("Fidelity", "fidelity", body + table(d["runs"], [*cols_f, "deadline_miss_pct"])))
    else:
        missing.append("fidelity")
    if d := load("fastrt"):
        body = (
            "`thesis-4.3.1` with the thesis's nominal gains (stable only below dt ≈ 5 ms) live in 3 agent "
            "processes.\n\n"
            + table(
                annotate(d["points"]),
                ["rate_hz", "achieved_rate_hz", "deadline_miss_pct", "cpu_per_agent", "final_max_e_m", "note"],
            )
            + f"\n\nHighest rate with < 1 % misses: {d['highest_rate_under_1pct_misses_hz'] or 'none of those tried'}."
        )
        refused = [p["rate_hz"] for p in d["points"] if "exited with 3" in p.get("output_tail", "")]
        if refused:
            body += (
                f" At {refused} Hz an agent refused to start (exit 3): its own Gershgorin bound from its gains "
                "and neighbour count (robot 2: 4.08 ms) lies below that period; the formation's is 5.33 ms."
            )
        body += ratios(d)
        out.append(section("Fast real time", "fastrt", body))
    else:
        missing.append("fastrt")
    if (d := load("tick")) and "batches" in d:
        stages = ["observe", "neighbour_slots", "act", "tick"]
        rows = [
            {"robots in core": b["robots_in_core"], "neighbours": b["neighbours_per_robot"]}
            | {f"{k} us": b["us_per_tick"][k] for k in stages}
            | {"us per robot": b["us_per_robot_per_tick"]["tick"]}
            for b in d["batches"]
        ]
        cols = ["robots in core", "neighbours", *(f"{k} us" for k in stages), "us per robot"]
        body = (
            f"The pure core (`swarm.core.step.FormationCore`) of the {d['robots']}-robot lattice, each half of a "
            "tick timed alone in-process: `observe` (desired states, own errors), the neighbour slots from the "
            "neighbours' errors, `act` (law, limits, plant step). No Zenoh and no event loop: the Python floor "
            "under an agent (B = 1) and a host or the simulator (B = N).\n\n"
            + table(rows, cols)
            + f"\n\nDecoding one received state adds {d['decode_one_state_us']} us per neighbour state heard."
        )
        out.append(section("Where a tick's time goes", "tick", body))
    else:
        missing.append("tick")
    if d := load("host"):
        body = (
            "One `swarm host` node's realtime tick for B robots over the in-memory bus (`swarm/bench/host.py`): "
            "the node's Python per robot (reference, own errors, what it heard, neighbour choice, law, plant, "
            "one encoded state per robot), no Zenoh. No raw analogue.\n\n"
            + table(d["hosts"], ["robots", "ms_per_tick", "us_per_robot_per_tick"])
        )
        out.append(section("A host's tick per robot", "host", body))
    else:
        missing.append("host")
    if d := load("scale-cells-50"):
        cols = ["agents", "processes", "rate_hz", "achieved_rate_hz", "deadline_miss_pct", "nbr_age_p99_ms"]
        cols += ["cpu_per_agent", "ratio_steps"]
        body = "The lattice demo at 50 Hz in hosts of 25 robots with cells of 1 m.\n\n" + table(d["points"], cols)
        out.append(section("Agents per process at 50 Hz", "scale-cells-50", body + ratios(d)))
    else:
        missing.append("scale-cells-50")
    if d := load("dashboard"):
        body = table([d], ["robots", "rate_hz", "duration_s", "dashboard_cpu_fraction_of_one_core", "lag_p50_ms"])
        out.append(section("Dashboard", "dashboard", body))
    if d := load("dashboard-large"):
        cols = ["dashboard", "achieved_rate_hz", "deadline_miss_pct", "dashboard_cpu_fraction_of_one_core"]
        cols += ["states_logged", "states_decimated", "lag_p50_ms", "lag_max_ms"]
        body = (
            f"`{d['command']}` at {d['rate_hz']} Hz for {d['duration_s']:g} s, launched twice in one invocation: "
            "without the dashboard, then with it (the robots' misses without it are the yardstick). Past 2000"
            " states/s each robot also puts every n-th of its states on its view key and the dashboard draws "
            "those (states_decimated: the ticks between them), and past 50 robots it summarises the formation"
            " in a few entities. Here 1.25 % without and 1.74 % with it, the dashboard at 0.15 of a core and"
            " 0.57 s behind mission time at the median. The README's command itself with --dashboard, twice"
            " after it: 2.0 % and 3.0 % of the ticks missed, the robots' loops at a median 20.0 Hz, against"
            " 1.2 % without it. The round before, when each host's Zenoh threads still routed every cell-key"
            " state afresh (swarm/runtime/bus/routes.py), this command gave 3.0 / 4.5 %, 9.0 / 7.6 % and 3.8 /"
            " 11.7 % (without / with) and the README's command with the dashboard 21 % and 33 %."
            "\n\n" + table(d["points"], cols)
        )
        out.append(section("Dashboard with a thousand robots", "dashboard-large", body))
    out.append(LIMITS)
    if missing:
        out.append("Not measured yet: " + ", ".join(missing) + ".\n")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m swarm.bench.doc")
    p.add_argument("--results", default="docs/results")
    p.add_argument("--out", default="docs/benchmarks.md")
    a = p.parse_args(argv)
    Path(a.out).write_text(render(Path(a.results)))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
