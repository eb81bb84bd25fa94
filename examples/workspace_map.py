"""Condition number of the Sprint Z3's unit-scaled J over (psi, theta) at z = 645 mm, as a figure.

    python examples/workspace_map.py [OUT.png]        (PARAKIN_EXAMPLE_SMALL=1: a coarse grid)
"""

import os
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no window
import matplotlib.pyplot as plt
import numpy as np

from parakin import prs3

n = 12 if os.environ.get("PARAKIN_EXAMPLE_SMALL") else 181
psi = np.linspace(-np.pi, np.pi, n)                  # [rad]
theta = np.radians(np.linspace(0.5, 60.0, n))        # [rad]
P, T = np.meshgrid(psi, theta, indexing="ij")
g = np.stack([P, T, np.full_like(P, 0.645)], axis=-1)     # (n, n, 3): psi, theta [rad], z [m]

cond = prs3.conditioning(g, errors="mask")           # (n, n); NaN where unreachable or singular
kappa = np.where(cond.valid, cond.value, np.nan)

fig, ax = plt.subplots(figsize=(6, 4))
im = ax.pcolormesh(np.degrees(psi), np.degrees(theta), np.log10(kappa).T, shading="auto")
fig.colorbar(im, ax=ax, label="log10 condition number of J")
ax.set(xlabel="psi [deg]", ylabel="theta [deg]", title="Sprint Z3, z = 645 mm")
out = sys.argv[1] if len(sys.argv) > 1 else "workspace_conditioning.png"
fig.savefig(out, dpi=100)
print(f"median condition number {np.nanmedian(kappa):.3f}, worst {np.nanmax(kappa):.3g}; wrote {out}")
