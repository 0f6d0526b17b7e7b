"""Forced periodic response by harmonic balance (hill.forced).

References: the closed-form steady state of a damped oscillator, and direct
time integration (DOP853) of the forced equations, either long enough for
the transients to die out or, where the free decay is too slow for that, by
shooting (the periodic initial state from the monodromy matrix).
"""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hill
from hill.forced import ForcedResponse, ResonanceWarning, driveline_forced_response, forced_response

#: Machine epsilon: the unit of rounding errors below.
EPS = np.finfo(float).eps

#: Relative tolerance of the DOP853 reference runs (atol is RTOL times a
#: typical response size of 1e-2).
RTOL = 1e-10

#: Factor by which the slowest free solution must have decayed before the
#: last period of a run-to-steady-state simulation.
DECAY = 1e-9


def oscillator(m, c, k, omega):
    return hill.PeriodicSystem.from_fourier(omega, M=[[m]], C=[[c]], K=[[k]])


def _real_parts(system):
    """Exponential coefficients of M, C, K padded to the system bandwidth."""
    H = system.bandwidth
    return {name: system.fourier(name, H) for name in "MCK"}, np.arange(-H, H + 1)


def _forcing_table(forcing, n):
    P = max(forcing)
    table = np.zeros((P + 1, 2, n))
    for k, v in forcing.items():
        if k == 0:
            table[0, 0] = v
        else:
            table[k] = v
    return table


def second_order_rhs(system, forcing, columns=1):
    """Right-hand side of ``x' = [q', M^-1 (f - C q' - K q)]`` for DOP853.

    The state is ``columns`` stacked state vectors (for the monodromy
    matrix); the forcing acts on the last one only.  Coefficients are
    evaluated from their Fourier series directly (fast, no validation).
    """
    n = system.n
    w = system.omega
    coef, hs = _real_parts(system)
    table = _forcing_table(forcing, n)
    ks = np.arange(table.shape[0])

    def rhs(t, y):
        Y = y.reshape(2 * n, columns)
        e = np.exp(1j * w * t * hs)
        M, C, K = (np.tensordot(e, coef[name], axes=(0, 0)).real for name in "MCK")
        f = np.zeros((n, columns))
        f[:, -1] = np.cos(ks * w * t) @ table[:, 0] + np.sin(ks * w * t) @ table[:, 1]
        Q, V = Y[:n], Y[n:]
        return np.concatenate([V, np.linalg.solve(M, f - C @ V - K @ Q)]).ravel()

    return rhs


def simulate_to_steady_state(system, forcing, samples=41):
    """Integrate from rest until the free solution decayed by DECAY; last period.

    Returns the sample times of the last period, q there, and the number of
    periods integrated.
    """
    floquet = hill.analyze(system)
    assert floquet.stable
    sigma = -floquet.growth_rate
    T = system.period
    periods = int(np.ceil(np.log(1.0 / DECAY) / (sigma * T))) + 1
    t_eval = (periods - 1) * T + np.linspace(0.0, T, samples)
    sol = solve_ivp(
        second_order_rhs(system, forcing),
        (0.0, periods * T),
        np.zeros(2 * system.n),
        method="DOP853",
        rtol=RTOL,
        atol=RTOL * 1e-2,
        t_eval=t_eval,
    )
    assert sol.success
    return t_eval, sol.y[: system.n].T, periods, floquet


# ---------------------------------------------------------- closed form
@pytest.mark.parametrize("omega", [0.4, 1.3, 1.58, 3.0])
def test_damped_oscillator_closed_form(omega):
    m, c, k = 2.0, 0.3, 5.0
    fc, fs = 1.0, -0.5
    r = forced_response(oscillator(m, c, k, omega), {1: ([fc], [fs])})
    # q = Re(Q e^{i w t}) with Q = (fc - i fs) / (k - m w^2 + i c w)
    denom = np.hypot(k - m * omega**2, c * omega)
    amplitude = np.hypot(fc, fs) / denom
    phase = np.arctan2(c * omega, k - m * omega**2)  # lag behind the force
    a, b = r.amplitudes[1, :, 0]
    # A time-invariant system couples no harmonics, so the only error is the
    # rounding of an LU solve: a few eps times the condition number (< 1e3).
    tol = 10 * EPS * r.condition
    assert r.converged and not r.near_resonance and r.stable
    assert np.hypot(a, b) == pytest.approx(amplitude, rel=tol)
    # f = |F| cos(w t - phi_F) gives q = A cos(w t - phi_F - phase) = a cos + b sin
    force_phase = np.arctan2(fs, fc)
    assert np.angle(np.exp(1j * (np.arctan2(b, a) - (force_phase + phase)))) == pytest.approx(0.0, abs=tol)
    assert r.max_amplitude == pytest.approx(amplitude, rel=tol)
    assert np.all(r.amplitudes[2:] == 0) and np.all(r.amplitudes[0] == 0)


def test_mean_and_higher_harmonic_forcing():
    m, c, k, w = 1.0, 0.1, 3.0, 0.7
    r = forced_response(oscillator(m, c, k, w), {0: [2.0], 3: ([0.0], [1.0])})
    Q3 = -1j / 2 / (k - m * (3 * w) ** 2 + 1j * c * 3 * w)  # f = sin(3wt) = Im-part form
    # rounding only, as in test_damped_oscillator_closed_form
    tol = 10 * EPS * r.condition
    assert r.amplitudes[0, 0, 0] == pytest.approx(2.0 / k, rel=tol)
    assert r.coefficients[r.harmonics + 3, 0] == pytest.approx(Q3, rel=tol)
    t = np.linspace(0, r.period, 7)
    expect = 2.0 / k + 2 * np.real(Q3 * np.exp(3j * w * t))
    np.testing.assert_allclose(r.at(t)[:, 0], expect, rtol=0, atol=tol)


def test_first_order_form_matches_second_order():
    m, c, k, w = 2.0, 0.3, 5.0, 1.3
    A = np.array([[0.0, 1.0], [-k / m, -c / m]])
    dA = np.array([[0.0, 0.0], [-k / m, -c / m]])  # modulate the lower row only
    first = hill.PeriodicSystem.first_order(w, {0: A, 1: (0.1 * dA, 0.05 * dA)})
    # x' = A(t) x + f with f = [0, (cos wt)/m]
    r1 = forced_response(first, {1: ([0.0, 1.0 / m], [0.0, 0.0])})
    second = hill.PeriodicSystem.from_fourier(
        w, M=[[m]], C={0: [[c]], 1: ([[0.1 * c]], [[0.05 * c]])}, K={0: [[k]], 1: ([[0.1 * k]], [[0.05 * k]])}
    )
    # the same equation times m: m q'' + m(c/m)(1 + ...) q' + ... = cos wt
    r2 = forced_response(second, {1: ([1.0], [0.0])}, harmonics=r1.harmonics)
    assert r1.order == 1 and r1.n == 2
    t = np.linspace(0, r1.period, 11)
    # both converged to 1e-10 of the response; the comparison allows that
    np.testing.assert_allclose(r1.at(t)[:, 0], r2.at(t)[:, 0], rtol=0, atol=1e-9 * r2.max_amplitude)
    # and the second state component is the velocity
    Q = r2.coefficients[:, 0] * 1j * w * np.arange(-r2.harmonics, r2.harmonics + 1)
    np.testing.assert_allclose(r1.coefficients[:, 1], Q, rtol=0, atol=1e-9 * np.abs(Q).max())


# ------------------------------------------------ against time integration
def _compare_with_simulation(system, forcing):
    t, q_sim, periods, floquet = simulate_to_steady_state(system, forcing)
    r = forced_response(system, forcing, floquet=floquet)
    assert r.converged and r.stable and not r.near_resonance
    err = np.abs(q_sim - r.at(t)).max() / r.max_amplitude
    # The remaining transient is DECAY times the initial deviation from the
    # steady state (the response itself, times a modal non-normality factor
    # of order one for these well-separated modes), and DOP853's global error
    # on a decaying problem is a few RTOL; the harmonic balance error is
    # 1e-10 relative.  A factor 10 of safety over the sum:
    tol = 10 * (DECAY + RTOL + r.tol)
    assert err < tol, (err, tol, periods)
    return r


def test_damped_mathieu_against_time_integration():
    # q'' + 0.2 q' + (1 + 0.3 cos 1.4 t) q = 0.2 + cos 1.4t + 0.5 sin 1.4t
    w = 1.4
    system = hill.PeriodicSystem.from_fourier(
        w, M=[[1.0]], C=[[0.2]], K={0: [[1.0]], 1: ([[0.3]], [[0.0]])}
    )
    r = _compare_with_simulation(system, {0: [0.2], 1: ([1.0], [0.5])})
    # the modulation spreads the response over many harmonics
    assert r.harmonics > 3 and np.count_nonzero(r.magnitudes[:, 0] > 1e-6) >= 4


def test_time_varying_mass_against_time_integration():
    w = 1.1
    M = {0: np.eye(2), 1: (np.array([[0.3, 0.05], [0.05, 0.2]]), np.array([[0.0, 0.1], [0.1, 0.1]]))}
    C = {0: np.array([[0.15, -0.02], [-0.02, 0.25]])}
    K = {0: np.array([[2.0, -0.5], [-0.5, 1.5]]), 1: (np.diag([0.2, 0.1]), np.zeros((2, 2)))}
    system = hill.PeriodicSystem.from_fourier(w, M=M, C=C, K=K)
    assert not system.mass_is_constant
    _compare_with_simulation(system, {1: ([1.0, 0.0], [0.0, 0.5]), 2: ([0.0, 0.3], [0.1, 0.0])})


def test_unstable_system_periodic_solution_still_solves_the_equation():
    # damped Mathieu inside its first tongue: a = 1, q = 0.5 (omega = 2)
    system = hill.PeriodicSystem.from_fourier(
        2.0, M=[[1.0]], C=[[0.05]], K={0: [[1.0]], 1: ([[-1.0]], [[0.0]])}
    )
    forcing = {1: ([1.0], [0.0])}
    r = forced_response(system, forcing)
    assert not r.stable and r.growth_rate > 0 and not r.near_resonance
    # one period from the harmonic-balance state returns to it: it is the
    # periodic solution, even though a simulation from rest diverges
    k = np.arange(-r.harmonics, r.harmonics + 1)
    x0 = np.concatenate([r.at(0.0), [np.sum(r.coefficients[:, 0] * 1j * system.omega * k).real]])
    sol = solve_ivp(second_order_rhs(system, forcing), (0, r.period), x0, method="DOP853", rtol=RTOL, atol=RTOL * 1e-2)
    # one period of DOP853 (a few RTOL), amplified by at most the dominant
    # multiplier exp(growth_rate T) (< 2 here), plus the 1e-10 of harmonic balance
    mult = np.exp(r.growth_rate * r.period)
    assert np.abs(sol.y[:, -1] - x0).max() < 10 * mult * (RTOL + r.tol) * np.abs(x0).max()


# ------------------------------------------------------------- resonance
def test_undamped_oscillator_at_natural_frequency():
    with pytest.warns(ResonanceWarning, match=r"no periodic response.*harmonic 1 .*exponent 0\+1j"):
        r = forced_response(oscillator(1.0, 0.0, 1.0, 1.0), {1: ([1.0], [0.0])})
    assert r.near_resonance and not r.exists and not r.converged
    assert r.resonance_harmonic == 1 and r.resonance_distance < 1e-12
    assert r.condition == np.inf and np.all(np.isnan(r.coefficients))


def test_undamped_oscillator_just_off_resonance():
    wn, w = 1.0, 1.002
    with pytest.warns(ResonanceWarning, match=r"near resonance: harmonic 1 .*condition number"):
        r = forced_response(oscillator(1.0, 0.0, wn**2, w), {1: ([1.0], [0.0])})
    assert r.near_resonance and r.exists
    assert r.resonance_distance == pytest.approx(w - wn, rel=1e-9)
    # rounding only (time-invariant): eps times the condition number (~1e3)
    assert r.magnitudes[1, 0] == pytest.approx(1.0 / abs(wn**2 - w**2), rel=10 * EPS * r.condition)


def test_lightly_damped_oscillator_at_resonance():
    zeta = 1e-3
    with pytest.warns(ResonanceWarning) as record:
        r = forced_response(oscillator(1.0, 2 * zeta, 1.0, 1.0), {1: ([1.0], [0.0])})
    message = str(record[0].message)
    assert "harmonic 1" in message and "a forcing harmonic" in message
    assert f"{r.condition:.3g}" in message and "-0.001+0.9999" in message
    assert r.near_resonance and r.converged
    assert r.nearest_exponent == pytest.approx(-zeta + 1j * np.sqrt(1 - zeta**2), abs=1e-12)
    # Q = 1/(2 zeta) at resonance; the matrix is 1/(2 zeta) worse conditioned
    assert r.max_amplitude == pytest.approx(1 / (2 * zeta), rel=10 * EPS * r.condition)
    assert r.condition > 0.5 / zeta


def test_parametric_resonance_through_modulation_is_flagged():
    # natural frequency 2 = harmonic 2 of omega = 1; forcing at harmonic 1 only
    system = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[0.002]], K={0: [[4.0]], 1: ([[0.1]], [[0.0]])})
    with pytest.warns(ResonanceWarning, match="harmonic 2 .*not forced directly"):
        r = forced_response(system, {1: ([1.0], [0.0])})
    assert r.resonance_harmonic == 2
    assert r.magnitudes[2, 0] > r.magnitudes[1, 0]  # the resonant harmonic dominates


def test_away_from_resonance_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = forced_response(oscillator(1.0, 0.0, 1.0, 1.5), {1: ([1.0], [0.0])})
        # a mode at an unforced harmonic of a time-invariant system is harmless
        r2 = forced_response(oscillator(1.0, 0.002, 4.0, 1.0), {1: ([1.0], [0.0])})
    assert not r.near_resonance and not r2.near_resonance
    assert r.resonance_distance == pytest.approx(0.5)


def test_resonance_margin_is_a_setting():
    system = oscillator(1.0, 0.02, 1.0, 1.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not forced_response(system, {1: ([1.0], [0.0])}).near_resonance
    with pytest.warns(ResonanceWarning):
        assert forced_response(system, {1: ([1.0], [0.0])}, resonance_margin=0.1).near_resonance


# ----------------------------------------------------------- convergence
def test_error_falls_with_truncation_for_strong_modulation():
    # K(t) = 1 + 0.8 cos t + 0.3 sin 2t, M(t) = 1 + 0.3 cos t, forcing at harmonic 1
    system = hill.PeriodicSystem.from_fourier(
        1.0,
        M={0: [[1.0]], 1: ([[0.3]], [[0.0]])},
        C=[[0.3]],
        K={0: [[1.0]], 1: ([[0.8]], [[0.0]]), 2: ([[0.0]], [[0.3]])},
    )
    forcing = {1: ([1.0], [0.0])}
    ref = forced_response(system, forcing, harmonics=60)
    errors = []
    for N in (2, 4, 8, 16):
        with warnings.catch_warnings():
            # small fixed truncations are deliberately unconverged
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            r = forced_response(system, forcing, harmonics=N, floquet=ref.floquet)
        full = np.zeros_like(ref.coefficients)
        full[60 - N : 61 + N] = r.coefficients
        errors.append(np.linalg.norm(full - ref.coefficients) / np.linalg.norm(ref.coefficients))
    errors = np.array(errors)
    assert np.all(np.diff(np.log10(errors)) < -1), errors  # at least a decade per doubling
    assert errors[0] > 1e-3  # the modulation is strong: two harmonics are not enough
    adaptive = forced_response(system, forcing)
    assert adaptive.converged and adaptive.error_estimate <= adaptive.tol
    N = adaptive.harmonics
    full = np.zeros_like(ref.coefficients)
    full[60 - N : 61 + N] = adaptive.coefficients
    # the successive-truncation estimate bounds the true error (geometric
    # convergence: the last change exceeds what is left)
    assert np.linalg.norm(full - ref.coefficients) / np.linalg.norm(ref.coefficients) <= adaptive.tol
    assert [h[0] for h in adaptive.info["history"]] == sorted(h[0] for h in adaptive.info["history"])


def test_unconverged_truncation_warns():
    system = hill.PeriodicSystem.from_fourier(1.0, M=[[1.0]], C=[[0.3]], K={0: [[1.0]], 1: ([[0.8]], [[0.0]])})
    with pytest.warns(hill.ConvergenceWarning, match="did not reach tol"):
        r = forced_response(system, {1: ([1.0], [0.0])}, harmonics=3)
    assert not r.converged and r.error_estimate > r.tol


# --------------------------------------------------------------- result
def test_result_views_are_consistent():
    system = hill.PeriodicSystem.from_fourier(
        1.3, M=np.eye(2), C=0.1 * np.eye(2), K={0: np.diag([1.0, 3.0]), 1: (0.2 * np.ones((2, 2)), np.zeros((2, 2)))}
    )
    r = forced_response(system, {0: [0.1, 0.0], 1: ([1.0, 0.0], [0.0, 0.3])})
    assert isinstance(r, ForcedResponse) and r.is_real
    assert r.amplitudes.shape == (r.harmonics + 1, 2, 2) and r.coefficients.shape == (2 * r.harmonics + 1, 2)
    t = np.linspace(0, r.period, 50)
    k = np.arange(r.harmonics + 1)
    rebuilt = np.cos(np.outer(t, k) * r.omega) @ r.amplitudes[:, 0] + np.sin(np.outer(t, k) * r.omega) @ r.amplitudes[:, 1]
    # both are sums of the same few terms: rounding of order eps times the sum
    np.testing.assert_allclose(rebuilt, r.at(t), rtol=0, atol=1e-13)
    assert r.at(0.3).shape == (2,)
    dense = np.abs(r.at(np.linspace(0, r.period, 20001))).max()
    # the dense grid misses the peak by at most (pi/20000)^2/2 * (N w)^2 relative
    assert dense <= r.max_amplitude <= dense * (1 + 1e-6)
    with pytest.raises(AttributeError):
        r.harmonics = 3
    with pytest.raises(ValueError):
        r.coefficients[0, 0] = 1.0


def test_complex_forcing_gives_complex_amplitudes():
    system = oscillator(1.0, 0.1, 2.0, 1.0)
    real = forced_response(system, {1: ([1.0], [0.0])})
    r = forced_response(system, {1: ([1.0j], [0.0])})  # f = i cos t: response i q
    assert real.is_real and not r.is_real and np.iscomplexobj(r.amplitudes)
    # linearity is exact up to the rounding of one solve
    np.testing.assert_allclose(r.amplitudes, 1j * real.amplitudes, rtol=0, atol=10 * EPS * r.condition)
    np.testing.assert_allclose(r.at([0.0, 1.0]), 1j * real.at([0.0, 1.0]), rtol=0, atol=10 * EPS * r.condition)


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "forcing, match",
    [
        ({1: ([1.0, 2.0], [0.0, 0.0])}, r"forcing\[1\] must be a vector of length n = 1"),
        ({0: [1.0, 2.0]}, r"forcing\[0\] must be a vector of length n = 1"),
        ([1.0, 2.0], r"forcing\[0\]"),
        ({-1: ([1.0], [0.0])}, "forcing has key -1"),
        ({"1": ([1.0], [0.0])}, "forcing has key '1'"),
        ({True: ([1.0], [0.0])}, "forcing has key True"),
        ({1.0: ([1.0], [0.0])}, "forcing has key 1.0"),
        ({0: ([1.0], [0.0])}, r"forcing\[0\] must be a single vector"),
        ({1: [1.0]}, r"forcing\[1\] must be a pair"),
        ({1: ([np.nan], [0.0])}, "non-finite"),
        ({1: (["a"], [0.0])}, "numeric"),
        ({}, "forcing is empty"),
        ({1: ([[1.0]], [0.0])}, r"forcing\[1\] must be a vector"),
    ],
)
def test_bad_forcing(forcing, match):
    with pytest.raises(ValueError, match=match):
        forced_response(oscillator(1.0, 0.1, 1.0, 2.0), forcing)


def test_bad_arguments():
    system = oscillator(1.0, 0.1, 1.0, 2.0)
    f = {1: ([1.0], [0.0])}
    with pytest.raises(ValueError, match="system must be a hill.PeriodicSystem"):
        forced_response("not a system", f)
    for name, kw in [("tol", {"tol": 0.0}), ("tol", {"tol": "x"}), ("resonance_margin", {"resonance_margin": -1}),
                     ("harmonics", {"harmonics": 0}), ("harmonics", {"harmonics": 2.5}),
                     ("max_harmonics", {"max_harmonics": True}), ("floquet", {"floquet": 3})]:
        with pytest.raises(ValueError, match=name):
            forced_response(system, f, **kw)
    with pytest.raises(ValueError, match="below the highest forcing harmonic 3"):
        forced_response(system, {3: ([1.0], [0.0])}, harmonics=2)
    first = hill.PeriodicSystem.first_order(1.0, -np.eye(3))
    with pytest.raises(ValueError, match="length n = 3"):
        forced_response(first, {1: ([1.0, 0.0], [0.0, 0.0])})


def test_driveline_duck_typing_errors():
    with pytest.raises(ValueError, match="system"):
        driveline_forced_response(object(), 0.4)

    class NoForce:
        def system(self, f0):
            return oscillator(1.0, 0.1, 1.0, 2 * f0)

        def matrices(self, f0):
            return {"F0": np.zeros(1)}

    with pytest.raises(ValueError, match=r"\['Fc2', 'Fs2'\]"):
        driveline_forced_response(NoForce(), 0.4)


# -------------------------------------------------------------- driveline
def test_driveline_forced_response_against_shooting():
    """Paper driveline, 3 deg offset misalignment, tau = 0.2 tau_max, c_d = 0.02, f0 = 0.4.

    The slowest free mode decays at |growth_rate| ~ 4e-5, so running to
    steady state would take ~5e5 time units; instead the periodic state of
    the time-domain solution is found by shooting: one DOP853 period of the
    monodromy matrix and the forced solution from rest give
    ``x0 = (I - Phi)^-1 x_f(T)``, which is then integrated over one period.
    """
    from hill.models import Driveline

    d = Driveline.offset(3.0, c_d=0.02, tau=0.2 * Driveline().tau_max)
    f0 = 0.4
    system = d.system(f0)
    floquet = hill.analyze(system)
    assert floquet.stable  # checked first: a stable, non-resonant point
    r = driveline_forced_response(d, f0, floquet=floquet)
    assert r.converged and not r.near_resonance and r.omega == 2 * f0

    mats = d.matrices(f0)
    forcing = {0: mats["F0"], 1: (mats["Fc2"], mats["Fs2"])}
    n, T = system.n, system.period
    s = 2 * n
    rhs = second_order_rhs(system, forcing, columns=s + 1)
    Y0 = np.zeros((s, s + 1))
    Y0[:, :s] = np.eye(s)
    end = solve_ivp(rhs, (0, T), Y0.ravel(), method="DOP853", rtol=RTOL * 0.1, atol=1e-14).y[:, -1]
    end = end.reshape(s, s + 1)
    shoot = np.eye(s) - end[:, :s]
    x0 = np.linalg.solve(shoot, end[:, s])
    t = np.linspace(0, T, 21)
    Y0 = np.zeros((s, s + 1))
    Y0[:, s] = x0
    q = solve_ivp(rhs, (0, T), Y0.ravel(), method="DOP853", rtol=RTOL * 0.1, atol=1e-14, t_eval=t).y
    q = q.reshape(s, s + 1, -1)[:n, s].T
    err = np.abs(q - r.at(t)).max() / r.max_amplitude
    # DOP853 at rtol 1e-11 over one period, amplified by cond(I - Phi) (~1e2)
    # in the shooting solve, plus 1e-10 of harmonic balance; factor 10 safety
    tol = 10 * (np.linalg.cond(shoot) * RTOL * 0.1 + r.tol)
    assert err < tol, (err, tol)
