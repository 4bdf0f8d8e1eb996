"""LeRobot teleoperator types of this plugin: `--teleop.type=juicer_script` (a replayed script)."""
