"""DLCC of an example-robot-data arm (UR5) along a line of your choosing: any URDF works the same.

Usage: python examples/custom_robot.py
"""

import numpy as np

from dlcc_pin import Case, ControllerSpec, SimSettings, Task, desired_trajectory, load_robot, search
from dlcc_pin.task.trajectory import line, time_grid

robot = load_robot("ur5", payload_frame="tool0")
seed = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
start = robot.frame_pose(robot.configuration(seed)).translation
task = Task(line(start, start + [0.0, 0.25, -0.15], 4.0), seed=seed)
desired = desired_trajectory(robot, task, time_grid(4.0, 1e-3))
case = Case(robot, desired, delta=0.01, controller=ControllerSpec(kind="exact"),
            sim=SimSettings(1e-3, 1e-3), name="ur5_line")
result = search(case, tol=0.05)
print(f"UR5 DLCC = {result.dlcc:.2f} kg, bound by {result.binding}; "
      f"open-loop bound {result.open_loop.mass:.2f} kg, static {result.static.mass:.2f} kg, "
      f"{result.simulations} simulations")
