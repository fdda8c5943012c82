"""What an episode asks of the robot: the commands (:mod:`.commands`), pushes
(:mod:`.pushes`), domain randomization (:mod:`.randomization`), the terrains and their
curriculum (:mod:`.terrains`, :mod:`.curriculum`) and the start state (:mod:`.start`)."""
