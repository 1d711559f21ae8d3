"""Live Rerun dashboard of a formation: one process, one recording, mission-time timeline.

model      FormationModel: pure; decoded messages in, batches of what to log out (batch.py)
source     BusSource: the formation's keys on a bus, drained into the model on a timer
sink       RerunSink: the batches into a Rerun recording stream (entities listed there)
blueprint  the viewer's layout, timelines and colours
app        Dashboard: source -> model -> sink, until stop or the supervisor's Control(stop)
"""

from swarm.io.dashboard.app import Dashboard, Sink
from swarm.io.dashboard.batch import Batch, CoordinationRows, GraphFrame, Layout, MetricRows, RobotRows, TextRow
from swarm.io.dashboard.blueprint import TICKS, TIMELINE, TRAIL_S, blueprint, colour
from swarm.io.dashboard.model import (
    FormationModel,
    mutual_edges,
    scene_extent,
    sigma_max,
)
from swarm.io.dashboard.sink import RerunSink
from swarm.io.dashboard.source import BusSource

__all__ = [
    "TICKS",
    "TIMELINE",
    "TRAIL_S",
    "Batch",
    "BusSource",
    "CoordinationRows",
    "Dashboard",
    "FormationModel",
    "GraphFrame",
    "Layout",
    "MetricRows",
    "RerunSink",
    "RobotRows",
    "Sink",
    "TextRow",
    "blueprint",
    "colour",
    "mutual_edges",
    "scene_extent",
    "sigma_max",
]
