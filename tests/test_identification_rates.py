"""Identification from positions and forces only (issue 28): rates and accelerations computed by
parakin.identification.data, the recovery statistics at 100 Hz and 1 kHz, the rates' error
estimate and its warning, and the Measurement's own checks."""

from __future__ import annotations

import _identification_data as sim
import numpy as np
import pytest

import parakin
from parakin.identification.base import base_parameters
from parakin.identification.data import (
    Measurement,
    filtered_derivatives,
    measurement_from_positions,
    poses,
    reference_derivatives,
)
from parakin.identification.estimate import IdentificationError, least_squares
from parakin.identification.run import identify, model_regressor


@pytest.fixture(scope="module")
def prs3():
    mech = parakin.get("prs3")
    return mech, base_parameters(mech, samples=60)


def _record(mech, fs, period, cutoff=None):
    """A positions-only record of one period of a fast motion (harmonics up to 2.5 Hz for a 2 s
    period) with its noise-free forces (the true rates' friction), and the Measurement."""
    t, g, gd, gdd = sim.motion(mech, n=round(period * fs), period=period)
    m = mech.motion(g, gd, gdd)
    exact = sim.forces(mech, g, gd, gdd, m.q_a_dot)
    meas = measurement_from_positions(t, m.q, exact, cutoff=cutoff)
    return meas, exact[np.searchsorted(t, meas.t[0]):][:len(meas.t)]


def _regressor(mech, base, motion):
    g, gd, gdd = poses(mech, *motion)
    return model_regressor(mech, base, g, gd, gdd, motion[1], motion[2], width=sim.WIDTH, gravity=sim.GRAVITY)


@pytest.mark.parametrize("fs", [100.0, 1000.0])
def test_recovery_statistics_from_positions_only(prs3, fs):
    """200 noise draws on the forces of a positions-only record: the estimates (rates by the
    filter and fourth-order differences, as identify fits them; standard deviations with the
    rates' error added as identify adds it) within 3 sigma of the truth in >= 99% of the cases and
    the standard deviations matching the spread within 20% (sampling error of the spread 5%).
    Nested second-order differences failed this at 100 Hz: 85% inside, a bias of 16 sigma on
    one parameter, the noise's sigma overestimated by 1.4 to 2 times from the model error in the
    residuals (measured)."""
    mech, base = prs3
    meas, exact = _record(mech, fs, period=2.0)
    truth = np.concatenate([base.values(mech.inertial_parameters()), np.tile(sim.FRICTION, mech.f)])
    noisy = exact + np.array([0.05, 0.1, 0.2]) * np.random.default_rng(2026).standard_normal((200,) + exact.shape)
    est = least_squares(_regressor(mech, base, (meas.q, meas.q_dot, meas.q_ddot)), noisy)
    ref = least_squares(_regressor(mech, base, meas.reference), noisy)
    std = np.sqrt(est.std**2 + (est.theta - ref.theta) ** 2)
    inside = np.abs(est.theta - truth) <= 3 * std
    assert inside.mean() >= 0.99, inside.mean()
    ratio = est.theta.std(axis=0) / std.mean(axis=0)
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio
    # identify fits the same and reports the same rates' error (the first draw through the whole path)
    ident = identify(Measurement(meas.t, meas.q, meas.q_dot, meas.q_ddot, noisy[0], "force", meas.filter,
                                 meas.reference), mech, base=base, width=sim.WIDTH)
    np.testing.assert_allclose(ident.rate_error, est.theta[0] - ref.theta[0], rtol=1e-6, atol=1e-9 * std.max())
    np.testing.assert_allclose(ident.estimate.std, std[0], rtol=1e-6)
    assert ident.warnings == ()


def test_a_low_cutoff_warns_and_widens_the_standard_deviations(prs3):
    """A 3 Hz cutoff on a motion with harmonics up to 2.5 Hz: the filter takes 30% of the top
    harmonic's amplitude (1/(1 + (2.5/3)^8)), a bias beyond the noise's sigma.  identify says so
    in one line and its standard deviations, which include the rates' error, still cover the truth
    (3 sigma); the noise's own sigma alone does not (the bias is real)."""
    mech, base = prs3
    meas, exact = _record(mech, 100.0, period=4.0, cutoff=3.0)
    noisy = exact + 0.05 * np.random.default_rng(5).standard_normal(exact.shape)
    with pytest.warns(UserWarning, match="rates computed from the positions move the estimates") as rec:
        ident = identify(Measurement(meas.t, meas.q, meas.q_dot, meas.q_ddot, noisy, "force", meas.filter,
                                     meas.reference), mech, base=base, width=sim.WIDTH)
    assert len(rec) == 1 and "\n" not in str(rec[0].message) and ident.warnings == (str(rec[0].message),)
    truth = np.concatenate([base.values(mech.inertial_parameters()), np.tile(sim.FRICTION, mech.f)])
    err = np.abs(ident.estimate.theta - truth)
    assert np.max(err / ident.noise_std) > 5  # measured 7.5: a bias the noise alone does not explain
    assert np.all(err <= 3 * ident.estimate.std)


def test_fourth_order_differences_of_a_fast_sine():
    """A 2.5 Hz sine at 100 Hz through the default 10 Hz filter: the filter's gain 1 - 1.5e-5 and the
    stencils' (w h)^4 / 30 = 2e-5 and (w h)^4 / 90 = 7e-6 leave 1e-4 allowed; nested second-order
    differences err by (w h)^2 / 3 = 8e-3 on the acceleration (what biased the estimates)."""
    t = np.arange(0, 4, 0.01)
    w = 2 * np.pi * 2.5
    x = np.sin(w * t)[:, None]
    _, xd, xdd, keep, _ = filtered_derivatives(t, x)
    np.testing.assert_allclose(xd[keep, 0], w * np.cos(w * t[keep]), atol=1e-4 * w)
    np.testing.assert_allclose(xdd[keep, 0], -w**2 * np.sin(w * t[keep]), atol=1e-4 * w**2)
    # the reference (filter twiced: gain error (1.5e-5)^2; sixth-order stencils: (w h)^6 / 140 = 1e-7
    # and / 560) is 100 times closer away from the ends (measured 300 to 700 times); near them its
    # longer start-up makes it the worse one (measured 1.7e-4 on the acceleration: the estimate of
    # the rates' error is conservative there)
    _, rd, rdd = reference_derivatives(t, x)
    mid = slice(100, 300)  # 10 cutoff periods from either end
    for stated, ref, exact in ((xd, rd, w * np.cos(w * t)), (xdd, rdd, -w**2 * np.sin(w * t))):
        assert np.abs(ref - exact[:, None])[mid].max() < 0.01 * np.abs(stated - exact[:, None])[mid].max()


@pytest.mark.parametrize("change, message", [
    (dict(kind="forces"), "kind must be one of force, torque, current"),
    (dict(q=np.zeros((20, 3, 1))), "q must be a 2-d array"),
    (dict(q_dot=np.zeros((19, 3))), "q_dot must have the shape of q"),
    (dict(q=np.zeros((19, 3))), r"q must have shape \(20, f\) \(one row per time of t\), got shape \(19, 3\)"),
    (dict(effort=np.zeros((20, 2))), "effort must have the shape of q"),
    (dict(t=np.zeros(20)), "strictly increasing"),
    (dict(q_ddot=np.full((20, 3), np.nan)), "q_ddot has NaN"),
    (dict(t=["a"] * 20), "t must be an array of numbers"),
])
def test_measurement_checks_its_shapes_and_kind(change, message):
    good = dict(t=np.arange(20.0), q=np.zeros((20, 3)), q_dot=np.zeros((20, 3)), q_ddot=np.zeros((20, 3)),
                effort=np.zeros((20, 3)), kind="force")
    Measurement(**good)
    with pytest.raises(IdentificationError, match=message) as exc:
        Measurement(**{**good, **change})
    assert "\n" not in str(exc.value)


def test_a_measurement_of_other_actuators_is_refused(prs3):
    mech, base = prs3
    z = np.zeros((20, 2))
    with pytest.raises(IdentificationError, match="2 actuators, prs3 has 3"):
        identify(Measurement(np.arange(20.0), z, z, z, z, "force"), mech, base=base)


def test_encoder_steps_through_a_fitting_cutoff_do_not_warn(prs3, recwarn):
    """Positions rounded to 1 um encoder steps at 1 kHz through a 20 Hz cutoff: the estimates are
    within 3 sigma of the truth and the rates' error stays below the noise (no warning; measured 0 of
    200 draws warn, 99.5% within 3 sigma).  A reference at twice the cutoff passed an octave more of
    the steps' noise and warned on every draw, with standard deviations 4 times the spread."""
    mech, base = prs3
    t, g, gd, gdd = sim.motion(mech, n=10_000, period=10.0)
    m = mech.motion(g, gd, gdd)
    exact = sim.forces(mech, g, gd, gdd, m.q_a_dot)
    noisy = exact + np.array([0.5, 1.0, 2.0]) * np.random.default_rng(0).standard_normal(exact.shape)
    meas = measurement_from_positions(t, np.round(m.q / 1e-6) * 1e-6, noisy, cutoff=20.0)
    ident = identify(meas, mech, base=base, width=sim.WIDTH)
    assert ident.warnings == () and not [w for w in recwarn if "rates computed" in str(w.message)]
    truth = np.concatenate([base.values(mech.inertial_parameters()), np.tile(sim.FRICTION, mech.f)])
    assert np.all(np.abs(ident.estimate.theta - truth) <= 3 * ident.estimate.std)
    assert np.all(np.abs(ident.rate_error) < ident.noise_std)
