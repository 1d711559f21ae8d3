"""Every Zenoh key expression swarm uses, built in one place.

swarm/<f>/agent/<i>/state         AgentState, put by agent i every tick (flat key space)
swarm/<f>/cell/<cx>/<cy>/agent/<i>/state
                                  the same with a range-partitioned key space (graph.cell_m): agent
                                  i puts on the cell it is in, and on both cells on a crossing tick
swarm/<f>/agent/<i>/log           StateLog: agent i's states since its last log (to the supervisor)
swarm/<f>/agent/<i>/view          AgentState: realtime, past VIEW_BUDGET_HZ (swarm/runtime/protocol/cadence.py),
                                  every n-th of agent i's states, for observers (the dashboard)
swarm/<f>/alive/<i>               liveliness token of agent i
swarm/<f>/perturb/<i>             queryable of agent i: displace the robot (supervisor only)
swarm/<f>/reference               Reference: queryable (current) and put (on change), by the supervisor
swarm/<f>/clock                   Clock: mission time, realtime mode
swarm/<f>/tick                    Tick: lockstep mode, a window of ticks
swarm/<f>/control                 Control: stop
swarm/<f>/metrics                 Metrics: live formation metrics, by the supervisor
swarm/<f>/events                  Event: perturbation, edges, joins/leaves, drops
swarm/<f>/cmd/perturb             queryable of the supervisor: `swarm perturb` asks here
swarm/<f>/cmd/reference           queryable of the supervisor: change the reference or gains
swarm/<f>/supervisor/alive        liveliness token of the supervisor

What each agent declares (its token, its queryable) lives outside agent/: Zenoh routes a sample by
walking its resource tree, comparing the sample's key with every sibling at each level, and a
thousand agents' tokens and queryables under agent/ made each state, log and view a thousand
comparisons at every receiver (perf on a supervisor's and a dashboard's receive threads:
Resource::get_matches under route_data).
"""

from __future__ import annotations

import re

ROOT = "swarm"
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


def check_formation(name: str) -> str:
    """Formation names become one key chunk: letters, digits, '_', '-', '.' only."""
    if not _NAME.match(name):
        raise ValueError(f"formation name {name!r} must use only letters, digits, '_', '-' and '.'")
    return name


_UNKNOWN = object()
#: Keys remembered by agent_of (cells x agents seen; a flood of made-up keys stops adding at this).
_MEMO = 1 << 16


class Keys:
    """Key expressions of one formation."""

    def __init__(self, formation: str) -> None:
        self.formation = check_formation(formation)
        self.base = f"{ROOT}/{formation}"
        self._agent_of: dict[str, int | None] = {}

    def state(self, agent: int) -> str:
        return f"{self.base}/agent/{agent}/state"

    def cell_state(self, cell: tuple[int, int], agent: int) -> str:
        return f"{self.base}/cell/{cell[0]}/{cell[1]}/agent/{agent}/state"

    def cell_states(self, cell: tuple[int, int]) -> str:
        """Every agent's state in one cell: what a partitioned agent subscribes to, per cell."""
        return f"{self.base}/cell/{cell[0]}/{cell[1]}/agent/*/state"

    @property
    def all_states(self) -> str:
        """Every agent's state, flat or partitioned (`**` also matches no chunk at all)."""
        return f"{self.base}/**/agent/*/state"

    def log(self, agent: int) -> str:
        return f"{self.base}/agent/{agent}/log"

    @property
    def all_logs(self) -> str:
        return f"{self.base}/agent/*/log"

    def view(self, agent: int) -> str:
        return f"{self.base}/agent/{agent}/view"

    @property
    def all_views(self) -> str:
        return f"{self.base}/agent/*/view"

    def alive(self, agent: int) -> str:
        return f"{self.base}/alive/{agent}"

    @property
    def all_alive(self) -> str:
        return f"{self.base}/alive/*"

    def agent_perturb(self, agent: int) -> str:
        return f"{self.base}/perturb/{agent}"

    @property
    def reference(self) -> str:
        return f"{self.base}/reference"

    @property
    def clock(self) -> str:
        return f"{self.base}/clock"

    @property
    def tick(self) -> str:
        return f"{self.base}/tick"

    @property
    def control(self) -> str:
        return f"{self.base}/control"

    @property
    def metrics(self) -> str:
        return f"{self.base}/metrics"

    @property
    def events(self) -> str:
        return f"{self.base}/events"

    @property
    def perturb(self) -> str:
        return f"{self.base}/cmd/perturb"

    @property
    def set_reference(self) -> str:
        return f"{self.base}/cmd/reference"

    @property
    def supervisor_alive(self) -> str:
        return f"{self.base}/supervisor/alive"

    def agent_of(self, key: str) -> int | None:
        """The agent id in an agent key (…/agent/<i>/…, alive/<i>, perturb/<i>), or None (memoised:
        every state names one of a few thousand keys, and this runs for each)."""
        known = self._agent_of.get(key, _UNKNOWN)
        if known is not _UNKNOWN:
            return known  # type: ignore[return-value]
        got = self._parse_agent(key)
        if len(self._agent_of) < _MEMO:
            self._agent_of[key] = got
        return got

    def _parse_agent(self, key: str) -> int | None:
        if not key.startswith(self.base + "/"):
            return None
        parts = key[len(self.base) + 1 :].split("/")
        if parts[0] in ("alive", "perturb"):  # alive/<i>, perturb/<i>
            if len(parts) != 2:
                return None
        else:
            if parts[0] == "cell":  # cell/<cx>/<cy>/agent/<i>/...
                parts = parts[3:]
            if len(parts) < 2 or parts[0] != "agent":
                return None
        try:
            return int(parts[1])
        except ValueError:
            return None
