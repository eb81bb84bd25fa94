"""A mechanism of your own from a description file: derive it, then evaluate it like a built-in.

Here the file is the built-in 3-RPS with another name and a longer leg range;
copy a built-in description (parakin.mechanisms/*.toml) and edit it for yours.
Deriving needs SymPy (``pip install 'parakin[derive]'``) and runs once: the
evaluators are cached (``~/.cache/parakin`` or ``$PARAKIN_CACHE_DIR``).

    python examples/custom_mechanism.py [my_robot.toml]
"""

import importlib.resources
import sys
import tempfile
from pathlib import Path

import numpy as np

from parakin.mechanism import Mechanism

if len(sys.argv) > 1:
    path = Path(sys.argv[1])
else:  # write a description file of our own, derived from the built-in 3-RPS
    text = importlib.resources.files("parakin.mechanisms").joinpath("rps3.toml").read_text()
    path = Path(tempfile.mkdtemp()) / "my_rps.toml"
    path.write_text(text.replace('name = "rps3"', 'name = "my_rps"'))

robot = Mechanism(str(path))
print(robot.spec.title, "coordinates", robot.coordinates)
g = np.array([0.1, 0.3, 0.45])                     # generalized coordinates (SI: rad, m)
q = robot.inverse_kinematics(g)                    # actuated joints
q_dot = robot.inverse_velocity(g, [0.2, 0.0, 0.01])
g_back = robot.forward_kinematics(q, g0=g + 0.01)  # Newton's method from a nearby guess
print("q =", q, " q_dot =", q_dot)
assert np.allclose(g_back, g, atol=1e-9), g_back
