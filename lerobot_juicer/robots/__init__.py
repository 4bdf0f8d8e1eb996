"""LeRobot robot types of this plugin: the simulator as a follower arm (`--robot.type=juicer_sim`)."""
