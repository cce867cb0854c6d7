"""Events: what happened during a run, in order, for the recording's log and the summary.

A value shared by the layers that make events (the decisions announce a routed or approached
waypoint, the run its launches and landings) and those that show them (results, recordings).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, eq=False)
class Event:
    """Something that happened during the run, for the recording's log.

    Attributes
    ----------
    time : float
        Mission time (s).
    hop : int
        Hop index within its run (-1 for run-level events).
    kind : str
        ``"launch"``, ``"landing"``, ``"impact"``, ``"settle"``, ``"route"``, ``"approach"``,
        ``"choice"``.
    text : str
        One line for the log.
    level : str
        ``"INFO"`` or ``"WARN"``.
    """

    time: float
    hop: int
    kind: str
    text: str
    level: str = "INFO"
