"""Control-loop style evaluation: one pose per cycle, with the plain API.

Every cycle the set point (g, g_dot, g_ddot) gives the feed-forward joint rates,
accelerations and motor forces.  Single-pose calls take the same functions as
batches; in a loop, pass plain arrays and one backend ('c' is fastest per call
after its one-time compilation).

    python examples/control_loop.py            (PARAKIN_EXAMPLE_SMALL=1: fewer cycles)
"""

import os
import time

import numpy as np

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION

cycles = 50 if os.environ.get("PARAKIN_EXAMPLE_SMALL") else 4000
period = 1e-3                                        # [s], a 1 kHz loop
law = SPRINT_Z3_MOTION
start = time.perf_counter()
for k in range(cycles):
    s = law.sample(np.array([k * period]))           # set point at this cycle
    g, g_dot, g_ddot = s.g[0], s.g_dot[0], s.g_ddot[0]
    q_dot = prs3.inverse_velocity(g, g_dot)          # (3,) [m/s] velocity feed-forward
    q_ddot = prs3.inverse_acceleration(g, g_dot, g_ddot)   # (3,) [m/s^2]
    force = prs3.inverse_dynamics(g, g_dot, g_ddot).force  # (3,) [N] force feed-forward
elapsed = time.perf_counter() - start
print(f"{cycles} cycles, {elapsed / cycles * 1e6:.0f} us per cycle; last q_dot {q_dot}, force {force}")
