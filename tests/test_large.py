"""Large models: the sparse structured path and ``select=`` against the dense path and exact references.

The models are the beam rotors of docs/rotors.md (52 and 100 coordinates),
whose rotating frame is constant: the exact multipliers are ``-exp(mu T)``.
The reference ``mu`` are computed here in balanced coordinates and refined
by Newton's method on the rotating-frame quadratic eigenproblem, because
LAPACK's eigenvalues of the physical-unit matrix are only good to about
1e-9 at 100 coordinates (frequencies up to 1.5e5), the accuracy being tested.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import hill
from hill.models import Bearing, Disk, Rotor
from hill.models.rotor import _generator
from hill.system import companion_matrix

SPEED = 2.0


def _rotor(n_elements):
    return Rotor.uniform(n_elements, 1.0, 1.0, 1.0, asymmetry=0.1, disks=[Disk(n_elements // 2, 1.0, 0.02, 0.04)],
                         bearings=[Bearing(0, 200.0, 0.5), Bearing(n_elements, 200.0, 0.5)])


def _exact_exponents(rotor, speed):
    """Rotating-frame eigenvalues mu, balanced and refined (see the module docstring)."""
    M = rotor.mass()
    C = rotor.damping() + speed * rotor.gyroscopic()
    J = _generator(rotor.n, rotor.pairs)
    K = rotor.stiffness() + rotor.asymmetric_stiffness()
    C2, K2 = C + 2 * speed * M @ J, K - speed**2 * M + speed * C @ J
    d = 1.0 / np.sqrt(np.maximum(np.abs(np.diag(K2)), speed**2 * np.diag(M)))
    Mb, Cb, Kb = (X * d[:, None] * d[None, :] for X in (M, C2, K2))
    mu, vec = np.linalg.eig(companion_matrix(Mb, Cb, Kb))
    out = mu.copy()
    for i, (m, v) in enumerate(zip(mu, vec[: rotor.n].T)):
        v = v / np.linalg.norm(v)
        for _ in range(3):
            try:
                x = np.linalg.solve(m * m * Mb + m * Cb + Kb, (2 * m * Mb + Cb) @ v)
            except np.linalg.LinAlgError:
                break  # exact to rounding already
            step = -1.0 / np.vdot(v, x)
            m, v = m + step, x / np.linalg.norm(x)
            if abs(step) < 1e-15 * abs(m):
                break
        out[i] = m
    return out


def _nearest(values, reference):
    return np.abs(np.asarray(values)[:, None] - np.asarray(reference)[None, :]).min(axis=1)


@pytest.fixture(scope="module")
def rotor52():
    rot = _rotor(12)
    s = rot.system(SPEED)
    return rot, s, hill.analyze(s, tol=1e-9), hill.analyze(s, tol=1e-9, solver="dense")


def test_52_dof_rotor_takes_the_sparse_path_and_agrees_with_dense(rotor52):
    rot, s, fast, dense = rotor52
    assert s.n == 52
    assert fast.info["eigensolvers"][-1] == "structured-sparse"
    assert "structured" not in "".join(dense.info["eigensolvers"])
    assert fast.converged and dense.converged
    # the two paths' own estimates bound their difference
    diff = hill.exponent_distance(fast.exponents, dense.exponents, s.omega)
    assert diff <= fast.error_estimate + dense.error_estimate
    # and both agree with the exact rotating-frame multipliers at the 1e-8
    exact = -np.exp(_exact_exponents(rot, SPEED) * np.pi / SPEED)
    assert _nearest(fast.multipliers, exact).max() < 1e-8


def test_100_dof_rotor_multipliers_are_exact():
    rot = _rotor(24)
    s = rot.system(SPEED)
    r = hill.analyze(s, tol=1e-8)
    assert s.n == 100 and r.converged and r.exponents.size == 200
    assert r.info["eigensolvers"][-1] == "structured-sparse"
    exact = _exact_exponents(rot, SPEED)
    assert _nearest(r.multipliers, -np.exp(exact * np.pi / SPEED)).max() < 1e-8
    # exponent errors within the estimate, plus the reference's own rounding
    # (its residual-limited accuracy, eps |lam| ~ 3e-11 at |lam| = 1.5e5, is
    # covered by twice the estimate)
    lam = hill.canonical_exponents(exact + 1j * SPEED, s.omega)
    d = r.exponents[:, None] - lam[None, :]
    d = np.hypot(d.real, d.imag - s.omega * np.round(d.imag / s.omega)).min(axis=1)
    assert d.max() <= 2 * r.error_estimate + 1e-10


def test_select_least_damped_gives_the_top_of_the_full_result(rotor52):
    _, s, full, _ = rotor52
    part = hill.analyze(s, tol=1e-9, select=("least_damped", 12))
    assert part.exponents.size == 12 and part.converged
    assert part.info["liouville_residual"] is None and part.info["select"] == ("least_damped", 12)
    # the full result is sorted by decreasing real part: its first 12 are the least damped
    assert hill.exponent_distance(part.exponents, full.exponents[:12], s.omega) <= part.error_estimate + full.error_estimate
    assert part.error_estimate <= 1e-9


def test_select_band_gives_the_full_result_in_that_band(rotor52):
    _, s, full, _ = rotor52
    raw = full.info["start"][0]  # unfolded central exponents of the full result
    band = (10.0, 2000.0)
    inside = (np.abs(raw.imag) >= band[0]) & (np.abs(raw.imag) <= band[1])
    part = hill.analyze(s, tol=1e-9, select=("band",) + band)
    assert part.exponents.size == inside.sum() > 0
    # (info["start"] is in the order of the exponents)
    assert hill.exponent_distance(part.exponents, full.exponents[inside], s.omega) <= \
        part.error_estimate + full.error_estimate


def test_select_works_on_the_dense_path_and_warm_starts():
    s = _rotor(4).system(SPEED)
    full = hill.analyze(s, tol=1e-10, solver="dense")
    part = hill.analyze(s, tol=1e-10, solver="dense", select=("least_damped", 4))
    assert hill.exponent_distance(part.exponents, full.exponents[:4], s.omega) <= 1e-10
    again = hill.analyze(_rotor(4).system(SPEED * 1.01), tol=1e-10, select=("least_damped", 4), guess=part)
    assert again.exponents.size == 4 and again.converged
    with pytest.raises(ValueError, match="select"):
        hill.analyze(s, guess=part)  # a partial result cannot start a full analysis


@pytest.mark.parametrize("select,match", [
    (("least_damped", 0), "integer k"),
    (("least_damped", 2.5), "integer k"),
    (("band", 5.0, 1.0), "f_lo <= f_hi"),
    (("band", 1.0), "two frequencies"),
    (("fastest", 3), "least_damped"),
    ("least_damped", "least_damped"),
    (("band", 1e9, 2e9), "selects no exponent"),
])
def test_bad_select_raises_value_error(select, match):
    with pytest.raises(ValueError, match=match):
        hill.analyze(_rotor(4).system(SPEED), select=select)


def test_balancing_changes_neither_exponents_nor_participation():
    s = _rotor(4).system(SPEED)
    a = hill.analyze(s, tol=1e-10, balance=True)
    # unbalanced, the rounding estimate is 1.4e-9 here (the reason for balancing)
    b = hill.analyze(s, tol=1e-8, balance=False, solver="dense")
    assert a.info["balance"] is not None and b.info["balance"] is None
    assert hill.exponent_distance(a.exponents, b.exponents, s.omega) <= a.error_estimate + b.error_estimate
    # participation in the system's own coordinates (rows matched by exponent)
    order = [int(np.argmin(np.abs(b.exponents - z))) for z in a.exponents]
    np.testing.assert_allclose(a.participation, b.participation[order], atol=1e-6)
    with pytest.raises(ValueError, match="balance"):
        hill.analyze(s, balance="yes")


def test_200_dof_least_damped_20_are_the_exact_least_damped():
    rot = _rotor(49)
    s = rot.system(SPEED)
    r = hill.analyze(s, tol=1e-8, select=("least_damped", 20))
    assert s.n == 200 and r.exponents.size == 20 and r.converged
    exact = _exact_exponents(rot, SPEED)
    assert _nearest(r.multipliers, -np.exp(exact * np.pi / SPEED)).max() < 1e-8
    # the right ones: the 20 largest real parts of the exact exponents (the
    # growth rates are the real parts in both frames)
    np.testing.assert_allclose(np.sort(r.exponents.real), np.sort(exact.real)[-20:], rtol=0, atol=1e-8)


def test_warm_started_sweep_on_the_sparse_path_stays_one_level(rotor52):
    # a start from a point 5% away in speed: before the frozen Newton step was
    # limited to small first steps, its stale factors gave a left vector whose
    # condition read 4e12 and the truncation grew from call to call (a warm
    # start may begin below its guess's truncation where the guess's
    # eigenvectors resolve the edge: hill.solver._resolved_harmonics)
    _, _, full, _ = rotor52
    prev = full
    for speed in (2.1, 2.2):
        rot = _rotor(12)
        r = hill.analyze(rot.system(speed), tol=1e-8, guess=prev)
        assert r.info["single_level"] and r.harmonics <= full.harmonics and r.converged
        exact = -np.exp(_exact_exponents(rot, speed) * np.pi / speed)
        assert _nearest(r.multipliers, exact).max() < 1e-8
        prev = r


def test_sparse_newton_runs_give_the_same_numbers_on_threads_and_serially(rotor52, monkeypatch):
    """Each exponent's Newton run is one computation wherever it runs: 2 threads and 1 give identical results."""
    import hill.structured_sparse as SS

    rot, s, r, _ = rotor52
    assert "structured-sparse" in r.info["eigensolvers"]
    results = []
    for threads in (1, 2):
        monkeypatch.setattr(SS, "_newton_threads", lambda m, t=threads: t)
        results.append(hill.analyze(s, tol=1e-9))
    serial, threaded = results
    assert np.array_equal(serial.exponents, threaded.exponents)
    assert serial.error_estimate == threaded.error_estimate and serial.harmonics == threaded.harmonics


def test_newton_threads_follow_the_blas_limit():
    """One thread where BLAS is held to one (a sweep's worker, a tracer), at most one per 8 runs otherwise."""
    from threadpoolctl import threadpool_limits

    import hill.structured_sparse as SS

    with threadpool_limits(limits=1, user_api="blas"):
        assert SS._newton_threads(400) == 1
    assert SS._newton_threads(8) == 1
    assert 1 <= SS._newton_threads(400) <= (os.cpu_count() or 1)


def test_cold_start_pairs_every_conjugate_outside_the_band(rotor52):
    # The dense N = 1 classes that start the sparse path, taken in the
    # symmetric centroid window: every start off the self-conjugate band has
    # its exact mirror among them, so the structured solver refines one of
    # each such pair (before, the window rule's largest-gap window gave 99 of
    # 104 starts without a mirror at 52 DOF, and nearly all were refined).
    import hill.solver as solver

    _, s, _, _ = rotor52
    lam, Q = solver._dense_classes(s, 1)
    solve, partner = solver._conjugate_plan(lam, s.omega)
    im = np.mod(lam.imag + 0.5 * s.omega, s.omega) - 0.5 * s.omega
    band = solver.SELF_CONJUGATE_BAND * s.omega
    near = (np.abs(im) < band) | (0.5 * s.omega - np.abs(im) < band)
    assert solve.size == (lam.size + near.sum()) // 2 and partner.size == lam.size - solve.size
