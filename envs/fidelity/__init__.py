"""The fidelities: the physics an env steps and its MuJoCo scene.

The single rigid body (:mod:`.srb_fidelity`, its compiled period :mod:`.srb_physics`), the
articulated legs (:mod:`.articulated_fidelity`; its parts :mod:`.leg_parts`, its compiled
leg controller :mod:`.leg_period`), a robot read from its MJCF (:mod:`.mjcf_robot`) and the
scene both build on (:mod:`.scene`).
"""
