"""Recording: runs written to MCAP with Foxglove's schemas, and read back.

``Recorder`` writes a run (the simulation loop calls ``Recorder.step`` once per
step), ``BackgroundRecorder`` the same file from a second process, so that the
loop only hands each step over; ``fleet.logs.reader`` reads it back
(``iter_steps``), ``fleet.logs.checks`` checks it (``inspect``) and
``fleet.logs.recovery`` saves what a killed run left (``recover``).
``foxglove-layout.json`` in this package is a Foxglove layout for the
recordings: a 3D panel, a plot of throughput and waiting robots, and the event log.
"""

from fleet.logs._types import Event, RecordingError, RobotState
from fleet.logs.background import BackgroundRecorder
from fleet.logs.checks import Check, Report, TopicInfo, inspect
from fleet.logs.lorr_output import check_output, decode_paths
from fleet.logs.reader import Step, iter_steps, read_metadata, read_warehouse
from fleet.logs.recorder import Recorder
from fleet.logs.recovery import recover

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
    "check_output",
    "decode_paths",
    "inspect",
    "iter_steps",
    "read_metadata",
    "read_warehouse",
    "recover",
]
