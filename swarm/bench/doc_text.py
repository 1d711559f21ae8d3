"""The fixed text of docs/benchmarks.md that swarm/bench/doc.py renders around the figures: the
command behind each benchmark's JSON (COMMANDS), what limits each target (TARGET_LIMITS) and
what limits scale on this machine (LIMITS)."""

COMMANDS = {
    "baseline": "swarm bench baseline --json docs/results/bench-baseline.json",
    "latency": "swarm bench latency --json docs/results/bench-latency.json",
    "scale": (
        "swarm bench scale --n 12 24 30 36 --rates 50 --duration 15 --allow tight-4.49 "
        "--json docs/results/bench-scale.json"
    ),
    "scale-cells": (
        "swarm bench scale --scenario demo-lattice --n 250 500 1000 --rates 20 --per-host 250 --cell 1.0 "
        "--duration 15 --json docs/results/bench-scale-cells.json"
    ),
    "scale-flat-lattice": (
        "swarm bench scale --scenario demo-lattice --n 25 50 100 --rates 20 --per-host 25 --duration 15 "
        "--json docs/results/bench-scale-flat-lattice.json"
    ),
    "scale-cells-50": (
        "swarm bench scale --scenario demo-lattice --n 100 200 --rates 50 --per-host 50 --cell 1.0 "
        "--duration 15 --json docs/results/bench-scale-cells-50.json"
    ),
    "scale-lockstep": (
        "swarm bench scale --scenario demo-lattice --mode lockstep --n 250 500 1000 --rates 20 --per-host 125 "
        "--cell 1.0 --duration 4 --json docs/results/bench-scale-lockstep.json"
    ),
    "lockstep": "swarm bench lockstep --whole --json docs/results/bench-lockstep.json",
    "host": "swarm bench host --batch 1 10 100 300 --json docs/results/bench-host.json",
    "fidelity": "swarm bench fidelity --json docs/results/bench-fidelity.json",
    "fastrt": "swarm bench fastrt --json docs/results/bench-fastrt.json",
    "dashboard": "swarm bench dashboard -n 12 --duration 30 --json docs/results/bench-dashboard.json",
    "dashboard-large": "swarm bench dashboard --large --duration 20 --json docs/results/bench-dashboard-large.json",
    "tick": "swarm bench tick -n 100 --batch 1 100 --json docs/results/bench-tick.json",
}


#: What the profiles showed limits each target here (prose; the figures come from the JSON).
TARGET_LIMITS: dict[str, str] = {
    "agents per process": (
        "met in this run (0.64 %). The hosts and the supervisor fill most of the 2 cores. This round each "
        "session declares the concrete keys its wildcard subscriptions hear (swarm/runtime/bus/routes.py): "
        "Zenoh had routed every cell-key state afresh by walking its key tree (perf: get_matches, key "
        "intersections, ~70 % of a host's receive threads). 8 hosts of 125 (`swarm launch demo-lattice "
        "-n 1000 --hosts 8 --cell 1.0`, 40 s): misses 10.9 -> 1.8 %; the README's 8-host command with the "
        "dashboard: 2.0 and 3.0 % misses in two runs (robots' loops at a median 20.0 Hz), 1.2 % without; "
        "the round before, 21 and 33 %. What is left (py-spy): in a host's main thread its puts ~27 %, "
        "taking in states ~30 %, the neighbour choice ~15 %; in the supervisor decoding and recording "
        "20 000 states/s. The machine ran about twice as slow as last round on pure Python today "
        "(centralised lockstep tick 0.21 ms against 0.093 ms), so figures near the limit vary by run"
    ),
    "agents per process, 50 Hz": (
        "the same per-robot costs 2.5 times as often: 200 robots in 4 hosts of 50 (this command) hold "
        "50 Hz with 0.033 % misses (also 0.033 % in a trial run the same hour), where 8 hosts of 25 missed "
        "1.16 % the round before: fewer processes, fewer border states"
    ),
    "one process per agent": (
        "beyond this machine: the raw baseline itself, one plain zenoh-python process per agent with "
        "every state to every process as in the switching demo, holds 24 at 50 Hz but misses 5.0 % at 30 "
        "and 37 % at 36 (same run). An agent process costs 0.12 cores at N = 12 (raw 0.04): the "
        "one-robot tick's Python (~0.2 ms: numpy on one-element arrays, `host` at B = 1), its put fanned "
        "out to every peer, and on Zenoh's receive threads a Python callback per state, each taking the "
        "GIL from a Zenoh thread (PyGILState_Ensure and PyThreadState_New in perf); 24 such processes "
        "fill 2 cores"
    ),
    "per-robot cost in a host": (
        "per robot: one encoded 29-field AgentState and its publication, the in-memory bus's key matching "
        "(~5 µs), the peer table and neighbour choice; the vectorised core is a few µs of it"
    ),
    "exchange latency": (
        "a state waits for its receiver to get a core and its GIL (each receiver's tick runs ~0.3 ms of "
        "Python beside Zenoh's threads); the raw ping-pong runs 2 otherwise idle processes. The ticks "
        "spread over the period (phases k/12) took p50 from 4.3-5.7 ms to 1.1 ms two rounds ago; agents' "
        "tokens out of agent/ to 0.94-1.01 ms (p99 4.3-6.4 ms) the round before; this round, with the "
        "keys heard through the wildcard declared (swarm/runtime/bus/routes.py), 0.57 ms and p99 3.4 ms in "
        "one run of this command"
    ),
    "lockstep thesis-6.4": (
        "the whole run met. One host 0.88 ms per tick here, but the machine ran slow: the centralised "
        "tick took 0.21 ms in the same run against 0.093 ms last round (0.52 ms per tick then). "
        "Interleaved 3 s runs of the code before and after this round's change: 0.81, 0.88 against 0.83, "
        "0.79 ms (no change). 12 processes: 11.5 times the raw ring in 12 processes, itself CPU-bound "
        "(0.47 ms per tick, 1.9 cores): each agent process spends ~0.6 ms of CPU per tick (0.43 ms of "
        "Python: a one-robot tick and a loop wake-up for its neighbours' states; 0.2 ms in Zenoh's "
        "threads) and 12 share 2 cores"
    ),
    "lockstep, 1000 agents": (
        "8 hosts and the supervisor fill both cores: in a host the 125 puts (~16 % of its main thread), "
        "the reach sets and neighbour choice (~20 %), taking in states; in the supervisor decoding and "
        "recording every state. 85.2 ms per tick in this run, on a machine running about twice as slow as "
        "last round's (81.4 ms then)"
    ),
    "fast real time": (
        "3 processes at 500 Hz must finish a one-robot tick (~0.2 ms of Python; 0.35-0.4 cores per agent) "
        "within 2 ms beside the supervisor on 2 cores: 6.4 % misses here with the 3 agents' ticks spread "
        "over the period (3.4 % in the round before's run); aligned, 9.7 %, 2.8 %, 8 % and 0.94 % in "
        "earlier runs of this command (raw agents at the same rate: 0-0.36 %); 333 Hz holds (0.59 % here)"
    ),
}

LIMITS = """## What limits scale here

- **Python per tick, per agent.** The tick benchmark above is the floor: a few hundred µs of
  Python per tick for one robot (desired states, the law and the plant on one-element arrays),
  a few µs per robot when a host's core ticks all its robots at once, plus a couple of µs per
  neighbour state decoded. Two cores give at most 2 core-seconds per second divided by that
  per-tick cost, before Zenoh's own threads, the supervisor (which takes in every state) and the
  event loops take their share.
- **Messages per agent.** With flat keys every agent takes in every state: cost grows with N per
  agent and N² in all. Partitioned keys make it grow with the robots in the 9 cells around an
  agent (compare `msgs_received_per_agent_s` in the two lattice tables).
- **Processes.** One process per agent costs ~65 MiB, its own Zenoh threads and a wake-up per
  message on 2 cores; even plain zenoh-python, one process per agent and every state to every
  process, misses 6 % of its 50 Hz ticks at 30 processes here (`scale` above). `swarm host`
  shares the interpreter (states then wait in a Zenoh queue until the tick: no Python per message
  until then).
- **Aligned ticks.** Nodes that all tick at the same t_k ask the 2 cores for a tick's CPU at once:
  the last node to get a core ends its tick late even when the average load would fit. `swarm
  launch` now releases its K robot processes at t_k + k/K of a period (`--phase`, the states still
  those of t_k; `--aligned` for the old behaviour, `swarm/runtime/node/drivers.py`): a 250-robot host's
  tick 21-23 -> 9.5-10 ms at the median, the latency at N = 12 p50 4.3-5.7 -> 1.1 ms. The raw
  baseline keeps aligned phases (`swarm bench baseline --phase spread` spreads its agents too).
- **Lockstep** has no barrier through the supervisor any more (it grants windows of 256 ticks and
  records from the agents' logs): a tick's wall time is the chain of neighbours' ticks, each a
  wake-up of its process for the states it waits on.
- **Zenoh's callbacks** run on Zenoh's own threads (`indirect=False`, swarm/runtime/bus/zenoh_bus.py):
  with zenoh-python's default, a Python thread per subscription, every local put handed the GIL
  to a woken thread and waited to get it back (half of one host's lockstep tick).

Profiles were taken with py-spy (`pip install -e '.[profile]'`, then
`py-spy record --gil -d 6 -f raw -o prof.txt -p PID` on a `swarm host` process of
`swarm launch demo-lattice -n 100 --hosts 4 --cell 1.0 --dt 0.05 --mode realtime`). Before the
changes of this round, per-message handling (decode with a field-by-field finiteness walk, a
loop wake-up per message) took about half of the interpreter's time; the decoder now checks the
scalar floats at once (decoding one state is timed by the tick benchmark) and hosts drain a
Zenoh queue at the tick.
"""
