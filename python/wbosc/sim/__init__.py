"""The simulated world (world side): MuJoCo model building, configuration, and the closed loop."""
