"""The control loop between the measured state and the controller's forces
(:mod:`.control_loop`), a maneuver's run in an episode (:mod:`.maneuver_run`) and the swing
paths of the feet (:mod:`.swing`)."""
