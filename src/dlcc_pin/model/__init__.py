"""The robot: its URDF read and checked, its actuators, its payload, its ZMP."""
