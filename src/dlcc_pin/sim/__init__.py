"""The closed loop run: the plant, the controller sampled with zero-order hold, the records."""
