"""Read a user's trajectory CSV with lengths in mm and evaluate the Sprint Z3 along it.

The file has a header naming the columns, each with its unit:
``t[s],psi[rad],theta[rad],z[mm]`` (any order; extra columns are ignored; plain
names ``t,psi,theta,z`` work too, and a stated unit must match how the file is
read: ``z[mm]`` needs ``length_scale=1e-3``).  Rates and accelerations, when
the file does not give them, are computed by finite differences on the file's
own time grid, with an error estimate.

    python examples/read_trajectory_mm.py [FILE.csv]      (default: examples/data/circle_mm.csv)
"""

import sys
from pathlib import Path

import numpy as np

from parakin import prs3
from parakin.analysis.trajectory import read_trajectory_csv

path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "data" / "circle_mm.csv"
traj = read_trajectory_csv(path, length_scale=1e-3)     # mm -> m; everything returned is SI
q_ddot = prs3.inverse_acceleration(traj.g, traj.g_dot, traj.g_ddot)   # (n, 3) [m/s^2]
print(f"{len(traj.t)} samples over {traj.t[-1]:.3f} s; z from {traj.g[:, 2].min():.4f} to "
      f"{traj.g[:, 2].max():.4f} m")
if traj.derivative_error is not None:
    print(f"estimated max error of the finite differences: rates {traj.derivative_error[0]:.2e}, "
          f"accelerations {traj.derivative_error[1]:.2e}")
print("peak |q_ddot| per slider [m/s^2]:", np.abs(q_ddot).max(axis=0))
