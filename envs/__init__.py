"""Task suite for corde_rl: MuJoCo task models and scripted multi-modal demonstrators."""
