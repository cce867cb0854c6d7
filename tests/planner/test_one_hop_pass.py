"""One hop through the code: the run asks the layers in one pass, decide → fly → settle → record.

The run (:mod:`hopmission.planner.execute.run`) is the only orchestrator of a hop. Traced with
:func:`sys.setprofile`, every call it makes into another layer is classed by what it is for:

* ``decide`` — the decisions (:mod:`hopmission.planner.decide`): route, via site, aim and γ_f;
* ``fly`` — the law, the launch and the flight (:mod:`hopmission.guidance`, the world's
  :mod:`~hopmission.planner.world.hops` and terrain);
* ``settle`` — the bounce chain to rest (:mod:`hopmission.planner.world.bounce` and its
  values in :mod:`~hopmission.planner.world.chain`, the world's
  :func:`~hopmission.planner.world.hops.settle_landed` and what it gives);
* ``record`` — the hop's record and events (:mod:`hopmission.planner.execute.results`).

Calls into the shared values (the mission, the tolerance) are not a step. For every hop the
steps come in that order, each once: no decision after the flight, no flight after the settle,
and where the robot rests is part of the hop's record (no second look at the bounce chain).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from hopmission.planner.execute import run as run_module
from hopmission.planner.mission import load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

#: Every hop once through the four steps; after the last, the decision's inputs for a next hop
#: may be made (the carried robust samples) with no hop left to fly.
PASS = r"(decide fly settle record )+(decide )?"


def _step(code):
    """The step a call into ``code`` (a code object) is for, or None (shared values, outside
    the project)."""
    f = code.co_filename.replace("\\", "/")
    if "/planner/decide/" in f:
        return "decide"
    if f.endswith(("/planner/world/bounce.py", "/planner/world/chain.py")) or (
            f.endswith("/planner/world/hops.py")
            and code.co_qualname.startswith(("settle", "Landed."))):
        return "settle"
    if "/guidance/" in f or "/planner/world/" in f:
        return "fly"
    if f.endswith("/planner/execute/results.py"):
        return "record"
    return None


def _steps_of_run(mission):
    """The steps the run's own frames call, in order, consecutive repeats merged."""
    run_file = run_module.__file__
    steps = []

    def profile(frame, event, arg):
        if event != "call" or frame.f_back is None or frame.f_back.f_code.co_filename != run_file:
            return
        step = _step(frame.f_code)
        if step is not None and (not steps or steps[-1] != step):
            steps.append(step)

    old = sys.getprofile()
    sys.setprofile(profile)
    try:
        result = run_module.run_mission(mission)
    finally:
        sys.setprofile(old)
    return steps, result


@pytest.mark.parametrize("name", ["paper-case-4.yaml", "examples/route-around-ridge.yaml"])
def test_each_hop_goes_once_through_decide_fly_settle_record(name):
    mission = load_mission(MISSIONS / name)
    steps, result = _steps_of_run(mission)
    hops = sum(len(run.hops) for run in result.runs)
    assert hops >= 2
    assert re.fullmatch(PASS, " ".join(steps) + " "), steps
    assert steps.count("settle") == hops  # one pass per hop flown


def test_the_trace_sees_a_step_out_of_order():
    # the check itself: a run that decided again after the flight would not match
    assert re.fullmatch(PASS, "decide fly decide settle record ") is None
    assert re.fullmatch(PASS, "decide fly settle record settle record ") is None
    assert re.fullmatch(PASS, "decide fly settle record decide fly settle record decide ")
