"""Motor sizing for the Sprint Z3 along the paper's motion law, from inverse_dynamics.

For each slider motor: peak and RMS force [N], peak speed [m/s] and peak
mechanical power [W], with a cutting force at the tool tip and gravity.

    python examples/motor_sizing.py            (PARAKIN_EXAMPLE_SMALL=1: a coarse time step)
"""

import os

import numpy as np

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION

dt = 2e-2 if os.environ.get("PARAKIN_EXAMPLE_SMALL") else 1e-3      # [s]
traj = SPRINT_Z3_MOTION.sample(dt=dt)                                # one turn, 4.48 s

# a cutting force [N] at the tool tip, 200 mm below O' on the platform axis
tool = prs3.wrench_at_point([300.0, -200.0, -500.0], [0.0, 0.0, 0.2], g=traj.g)
d = prs3.inverse_dynamics(traj.g, traj.g_dot, traj.g_ddot, wrench=tool)
q_dot = prs3.inverse_velocity(traj.g, traj.g_dot)                   # (n, 3) [m/s]

# RMS over time with the trapezoidal rule (the samples may end on a shorter step)
rms = np.sqrt(np.trapezoid(d.force**2, traj.t, axis=0) / (traj.t[-1] - traj.t[0]))
print("motor   peak |F| [N]   RMS F [N]   peak |v| [m/s]   peak |P| [W]")
for i in range(3):
    print(f"q{i + 1}     {np.abs(d.force[:, i]).max():11.1f}  {rms[i]:10.1f}  "
          f"{np.abs(q_dot[:, i]).max():14.4f}  {np.abs(d.power[:, i]).max():12.1f}")
# the power the solver gives is force times the actuator rate
assert np.allclose(d.power, d.force * q_dot, rtol=1e-12, atol=1e-9)
