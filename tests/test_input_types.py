"""Inputs NumPy would convert silently, and overflow that looked like a singularity.

Masked arrays (whose mask ``np.asarray`` drops), extended precision beyond
the float64 range (whose cast warns and gives inf) and ``conditioning`` of
inputs too large for double precision (inf reported as a valid singularity)
each give a clear ``ValueError``, or an invalid sample with
``errors='mask'``, and no warning.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from parakin.mechanism import get
from parakin.runtime import evaluators as ev

MECHANISMS = ["prs3", "rps3", "tricept"]
HOME = {"prs3": [0.3, 0.7, 0.645], "rps3": [0.3, 0.5, 0.45], "tricept": [0.1, -0.05, 0.6]}


@pytest.fixture(autouse=True)
def no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


@pytest.mark.parametrize("name", MECHANISMS)
def test_masked_arrays_are_refused(name):
    m = get(name)
    g = np.ma.masked_array([HOME[name], [1e9, 1e9, 1e9]], mask=[[0, 0, 0], [1, 1, 1]])
    with pytest.raises(ValueError, match=r"inverse_kinematics: g is a numpy masked array.*np\.ma\.filled"):
        m.inverse_kinematics(g)
    with pytest.raises(ValueError, match=r"inverse_velocity: g_dot is a numpy masked array"):
        m.inverse_velocity(HOME[name], np.ma.masked_array([0.1, 0.0, 0.0], mask=[0, 1, 0]))
    # the same values unmasked are fine (the refusal is about the mask, not the values)
    assert np.isfinite(m.inverse_kinematics(np.ma.getdata(g)[:1])).all()


@pytest.mark.skipif(np.finfo(np.longdouble).max <= np.finfo(np.float64).max, reason="longdouble is float64 here")
@pytest.mark.parametrize("name", MECHANISMS)
def test_longdouble_beyond_float64_is_a_clear_error_without_warning(name):
    g = np.array(HOME[name], dtype=np.longdouble)
    g[2] = np.longdouble("1e400")
    with pytest.raises(ValueError, match=r"g has 1 value\(s\) beyond the float64 range .*1\.00e\+400"):
        get(name).inverse_kinematics(g)


def test_longdouble_within_range_is_converted():
    g = np.array(HOME["prs3"], dtype=np.longdouble)
    np.testing.assert_array_equal(get("prs3").inverse_kinematics(g), get("prs3").inverse_kinematics(HOME["prs3"]))


@pytest.mark.parametrize("name", MECHANISMS)
def test_conditioning_overflow_is_invalid_not_an_infinite_valid_value(name):
    m = get(name)
    g = np.array([HOME[name], [0.1, 0.1, 1e160]])  # J of the second sample overflows
    res = m.conditioning(g, errors="mask")
    assert res.valid.tolist() == [True, False]
    assert np.isfinite(res.value[0]) and res.value[0] >= 1 and np.isnan(res.value[1])
    with pytest.raises(ValueError, match=r"conditioning: .*overflows .* at sample 1: .*too large"):
        m.conditioning(g)


def test_conditioning_overflow_of_the_row_scaling_is_invalid(monkeypatch):
    """J finite but its constraint rows' norms overflow: overflow again, not cond = inf."""
    m = get("prs3")
    real = ev.evaluate

    def huge_J(name, *args, **kw):
        out = real(name, *args, **kw)
        if name == "jacobian":  # (not the joint limits' margins, evaluated too)
            out["J"] = out["J"].copy()
            out["J"][:, m.f:, :] *= 1e200  # finite (entries < 1e201), norms overflow when squared
        return out

    monkeypatch.setattr(ev, "evaluate", huge_J)
    # (backend 'numpy': the reference path, which takes J from ev.evaluate; the C kernel has its own J)
    res = m.conditioning(HOME["prs3"], errors="mask", backend="numpy")
    assert not res.valid and np.isnan(res.value)
    with pytest.raises(ValueError, match=r"unit-scaled J overflows"):
        m.conditioning(HOME["prs3"], backend="numpy")
