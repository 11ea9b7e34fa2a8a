"""Recording: runs written to MCAP with Foxglove's schemas, and read back.

``Recorder`` writes a run (the simulation loop calls ``Recorder.step`` once per
step), ``BackgroundRecorder`` the same file from a second process, so that the
loop only hands each step over; ``fleet.logs.reader`` reads it back (``iter_steps``, ``inspect``, ``recover``).
``foxglove-layout.json`` in this package is a Foxglove layout for the
recordings: a 3D panel, a plot of throughput and waiting robots, and the event log.
"""

from fleet.logs._types import Event, RecordingError, RobotState
from fleet.logs.background import BackgroundRecorder
from fleet.logs.reader import (
    Check,
    Report,
    Step,
    TopicInfo,
    inspect,
    iter_steps,
    read_metadata,
    read_warehouse,
    recover,
)
from fleet.logs.recorder import Recorder

__all__ = [
    "BackgroundRecorder",
    "Check",
    "Event",
    "Recorder",
    "RecordingError",
    "Report",
    "RobotState",
    "Step",
    "TopicInfo",
    "inspect",
    "iter_steps",
    "read_metadata",
    "read_warehouse",
    "recover",
]
