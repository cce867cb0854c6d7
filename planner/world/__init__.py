"""The world a hop meets: terrain, the robot's contact body, the bounce and settle models
(the paper's rule of section 2.1, the impulse model, MuJoCo), and one hop flown through it for
many rows at once (:mod:`.hops`).

The bottom layer of the planner: it imports nothing of the decisions, the execution or the I/O.
"""
