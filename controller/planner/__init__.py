"""The planner: what the controller is asked to track.

:mod:`.gaits` (contact schedules), :mod:`.maneuvers` (flips and transitions: a sampled
rotation with its own schedule) and :mod:`.reference` (the reference trajectory, the
footholds (13) and the problem a controller solves, from the command and the state).
"""
