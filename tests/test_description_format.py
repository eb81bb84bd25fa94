"""docs/description-format.md: its worked example (Tsai's 3-UPU) is extracted from the Markdown,
derived and checked, and the reference documents every key of the format (issue 14 item 5).

Checks of the example, each independent of the code under test:

* the actuation rows of J against CasADi AD of the leg lengths written here from the geometry
  (q_i = |r + a e_i - b e_i|), and the actuator accelerations against AD's second derivatives
  (1e-12 relative: both exact, rounding only);
* the constraint rows are pure couples (zero in the columns that multiply v: no work on a
  translation) and J has rank 6; the platform only translates;
* forward kinematics inverts the inverse (1e-9, Newton's tolerance 1e-12 times cond);
* the inverse dynamics against Lagrange's equations by AD of the bodies' energies
  (tests/_lagrange.py, 1e-9 as in test_dynamics_lagrange).
"""

from __future__ import annotations

import re
from pathlib import Path

import _lagrange
import casadi as ca
import numpy as np
import pytest

from parakin.mechanism import Mechanism
from parakin.mechanisms import DescriptionError

DOC = Path(__file__).resolve().parents[1] / "docs" / "description-format.md"
BETA = np.radians([90.0, 210.0, 330.0])
A, B = 0.12, 0.30


def example_text() -> str:
    text = DOC.read_text()
    m = re.search(r"<!-- worked-example: upu3.toml -->\n```toml\n(.*?)\n```", text, re.S)
    assert m, "the worked example block is missing from docs/description-format.md"
    return m.group(1) + "\n"


@pytest.fixture(scope="module")
def upu3(tmp_path_factory):
    """The example derived as a user's description file is: ``Mechanism("upu3.toml")`` derives it
    with parakin.derive into the session's cache (runtime/description_cache.py, keyed by the
    text, derive's sources and the tool versions, so an edit of any of them derives again).
    Cached, its generated C (whose header names the file's first path) and so its compiled
    Newton kernels are the same from run to run: not recompiled (about 80 s) every run."""
    path = tmp_path_factory.mktemp("upu3") / "upu3.toml"
    path.write_text(example_text())
    return Mechanism(str(path))


def _legs():
    g = ca.SX.sym("g", 3)
    q = ca.vertcat(*[ca.norm_2(g + ca.DM([(A - B) * np.cos(b), (A - B) * np.sin(b), 0.0])) for b in BETA])
    gd = ca.SX.sym("gd", 3)
    J = ca.jacobian(q, g)
    qd = J @ gd
    qdd_bias = ca.jacobian(qd, g) @ gd  # gd^T H gd
    return ca.Function("legs", [g, gd], [q, J, qdd_bias])


def _samples(n=50, seed=3):
    rng = np.random.default_rng(seed)
    G = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n), rng.uniform(0.4, 0.6, n)])
    return G, rng.normal(size=(n, 3)) * 0.2, rng.normal(size=(n, 3))


def test_the_example_is_the_documented_file():
    spec = load_description_text(example_text())
    assert spec.name == "upu3" and spec.coordinate_names == ("x", "y", "z") and len(spec.limbs) == 3


def load_description_text(text):
    import tomllib

    from parakin.mechanisms import parse_description

    return parse_description(tomllib.loads(text), "upu3.toml", text)


@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_example_rates_and_accelerations_match_ad(upu3, backend):
    legs = _legs()
    G, GD, GDD = _samples()
    J = upu3.jacobian(G, backend=backend)
    qdd = upu3.inverse_acceleration(G, GD, GDD, backend=backend)
    q = upu3.inverse_kinematics(G, backend=backend)
    for k in range(len(G)):
        q_ref, Jq, bias = (np.array(x).ravel() if i != 1 else np.array(x) for i, x in enumerate(legs(G[k], GD[k])))
        np.testing.assert_allclose(q[k], q_ref, rtol=1e-13)
        np.testing.assert_allclose(J[k, :3, :3], Jq, rtol=0, atol=1e-12 * np.abs(Jq).max())
        ref = Jq @ GDD[k] + bias
        np.testing.assert_allclose(qdd[k], ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_example_constraint_rows_are_couples_and_the_platform_translates(upu3):
    G, GD, _ = _samples()
    J = upu3.jacobian(G)
    assert upu3.N == 6
    # J $_t = (q_dot; 0) for a translation $_t = (v; 0): the constraint rows' v-columns vanish
    np.testing.assert_allclose(J[:, 3:, :3], 0, atol=1e-14)
    assert all(np.linalg.matrix_rank(Jk, tol=1e-9) == 6 for Jk in J)
    tw = upu3.twist(G, GD)
    np.testing.assert_allclose(tw[:, 3:], 0, atol=0)  # R is constant
    np.testing.assert_allclose(np.einsum("nrk,nk->nr", J, tw)[:, 3:], 0, atol=1e-14)


def test_example_forward_kinematics_inverts_the_inverse(upu3):
    G, _, _ = _samples(30, 5)
    q = upu3.inverse_kinematics(G)
    np.testing.assert_allclose(upu3.forward_kinematics(q), G, atol=1e-9)
    np.testing.assert_allclose(upu3.forward_kinematics(q, backend="c"), G, atol=1e-9)


def test_example_dynamics_match_lagrange(upu3):
    G, GD, GDD = _samples(20, 7)
    W = np.zeros((len(G), 6))
    pi = upu3.inertial_parameters()
    ref = _lagrange.evaluate(upu3.key, G, GD, GDD, pi, np.array(upu3.spec.gravity), W)["force"]
    f = upu3.inverse_dynamics(G, GD, GDD).force
    assert (np.abs(f - ref).max(axis=1) / np.abs(ref).max(axis=1)).max() < 1e-9


def test_example_limits_are_enforced(upu3):
    from parakin import JointLimitError

    with pytest.raises(JointLimitError, match=r"leg \d: stroke"):
        upu3.inverse_kinematics([0.0, 0.0, 0.95])  # legs of ~0.97 m, beyond the 0.75 m stroke


# every key of the format, as the parser accepts them (spec.py, joint_limits.py, bodies.py)
KEYS = ["name", "title", "description", "family", "length", "parameters", "default", "unit", "doc",
        "conditions", "smaller", "than", "label", "pose", "coordinates", "constrained", "R", "r", "solution",
        "home", "canonical", "periodic", "nonnegative", "flip", "workspace", "limbs", "foreach", "let",
        "joints", "type", "axis", "axes", "point", "pitch", "actuated", "actuator", "reference", "reach",
        "reach_doc", "shortfall", "transmission", "transmission_doc", "constraints", "restriction", "wrenches",
        "bodies", "after", "origin", "mass", "com", "inertia", "limits", "stroke", "angles", "joint", "about",
        "from", "to", "range", "cone", "half_angle", "platform", "gravity",
        "compliance", "beams", "E", "G", "section", "circle", "tube", "rectangle", "width_along", "y_along"]


def test_the_reference_documents_every_key():
    text = DOC.read_text()
    missing = [k for k in KEYS if not re.search(rf"`(\[+)?(limbs\.)?{re.escape(k)}(\]+)?`|\b{re.escape(k)} = ", text)]
    assert not missing, missing


def test_the_keys_listed_are_the_parsers():
    """The list above is complete: a key the parser does not know is refused naming the allowed
    ones, which must all be in KEYS."""
    text = example_text().replace('family = 1', 'family = 1\nzzz = 1', 1)
    with pytest.raises(DescriptionError) as exc:
        load_description_text(text)
    allowed = re.search(r"\(allowed: (.*)\)", str(exc.value)).group(1).split(", ")
    assert set(allowed) <= set(KEYS)
