"""Decisions: for every hop the aim and the impact angle ``γ_f`` (pinpointing its waypoint on
the predicted bounce chain, robust to the dispersions and steady under the guidance's own
landing accuracy), via sites and routes where a direct hop would not do, and the re-decision
of a hop from where the robot rests.

Above :mod:`hopmission.planner.world`, below the execution: it predicts with the world's
models and never flies a mission.
"""
