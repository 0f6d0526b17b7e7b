"""Write the notebooks of this folder from the cells below, without outputs.

The notebooks are generated so that their source stays reviewable as plain
Python and no output is ever stored.  After editing a cell, run::

    .venv/bin/python notebooks/build_notebooks.py

and commit the regenerated ``.ipynb`` files with this script.
``tests/test_notebooks.py`` checks that the committed notebooks equal what
this script writes, that they hold no outputs, and executes each of them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

# A cell is ("md", text) or ("py", source).

HILL_VS_TIME_DOMAIN = [
    ("md", """\
# Hill's method against time-domain Floquet analysis

Two ways to the Floquet exponents of a linear periodic system:

* **Hill's method** (`hill.analyze`): expand the solution in `2N+1` harmonics and solve
  one (generalised) eigenproblem; the error falls geometrically with `N`;
* **the monodromy matrix** (`floquet_ref.analyze` / `floquet_ref.monodromy`): integrate one
  period from the identity and take the eigenvalues; the error falls like `h^p` with the step
  (order 4 for the two-stage Gauss-Legendre rule), or with the tolerance of DOP853.

This notebook measures both on Mathieu's equation and on the paper's driveline: exponent error
against harmonics and against integration steps, and time per evaluation."""),
    ("py", """\
import time
import warnings

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import linear_sum_assignment

import floquet_ref
import hill

warnings.simplefilter("ignore", hill.ConvergenceWarning)  # fixed truncations on purpose


def distance(a, b, omega):
    \"\"\"Largest exponent error after optimal matching, imaginary parts modulo omega.\"\"\"
    d = np.asarray(a)[:, None] - np.asarray(b)[None, :]
    im = d.imag - omega * np.round(d.imag / omega)
    cost = np.hypot(d.real, im)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def exponents_from_monodromy(phi, system):
    return hill.canonical_exponents(np.log(np.linalg.eigvals(phi).astype(complex)) / system.period,
                                    system.omega)


def seconds(fn, repeat=3):
    \"\"\"Best wall time of a few calls.\"\"\"
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best"""),
    ("md", """\
## Mathieu's equation

`x'' + (a - 2 q cos 2t) x = 0` at `a = 2.5, q = 1` (stable, between the first two tongues).
The reference exponents come from Hill's method at a truncation far beyond convergence,
cross-checked against DOP853 at its tightest tolerance."""),
    ("py", """\
a, q = 2.5, 1.0
mathieu = hill.PeriodicSystem.from_fourier(2.0, M=[[1.0]], K={0: [[a]], 1: ([[-2 * q]], [[0.0]])})
reference = hill.analyze(mathieu, harmonics=40).exponents
dop = floquet_ref.analyze(mathieu, rtol=1e-13, atol=1e-15, tol=1e-6)
print("reference exponents:", reference)
print(f"DOP853 (rtol 1e-13) differs by {distance(dop.exponents, reference, mathieu.omega):.1e}")"""),
    ("py", """\
def hill_errors(system, reference, harmonics):
    return np.array([distance(hill.analyze(system, harmonics=int(N)).exponents, reference, system.omega)
                     for N in harmonics])


def gauss_errors(system, reference, steps):
    return np.array([distance(exponents_from_monodromy(floquet_ref.monodromy(system, method="gauss",
                                                                             steps=int(s)), system),
                              reference, system.omega) for s in steps])


m_harmonics = np.arange(1, 13)
m_steps = np.array([8, 16, 32, 64, 128, 256, 512])
m_hill = hill_errors(mathieu, reference, m_harmonics)
m_gauss = gauss_errors(mathieu, reference, m_steps)
for N, e in zip(m_harmonics, m_hill):
    print(f"N = {N:2d}: error {e:.1e}")"""),
    ("md", """\
## The driveline

The paper's 9-DOF driveline inside the first torsion-bending zone of Fig. 4(d): 5 degrees of
offset misalignment, `c_d = 0.004`, `f0 = 0.5625` (unstable).  Reference: Hill's method at 14
harmonics (the adaptive scheme converges at about 5)."""),
    ("py", """\
driveline = hill.Driveline.offset(5.0, c_d=0.004)
d_system = driveline.system(0.5625)
d_reference = hill.analyze(d_system, harmonics=14).exponents
d_dop = floquet_ref.analyze(d_system, rtol=1e-12, tol=1e-6)
print(f"growth rate {d_reference.real.max():.6e}; DOP853 (rtol 1e-12) differs by "
      f"{distance(d_dop.exponents, d_reference, d_system.omega):.1e}")

d_harmonics = np.arange(1, 9)
d_steps = np.array([25, 50, 100, 200, 400])
d_hill = hill_errors(d_system, d_reference, d_harmonics)
d_gauss = gauss_errors(d_system, d_reference, d_steps)"""),
    ("md", """\
## Error against work

Hill's error falls geometrically with the truncation (a straight line on a log-linear plot);
the Gauss-Legendre error falls like `steps^-4` (slope -4 on log-log)."""),
    ("py", """\
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
axes[0].semilogy(m_harmonics, np.maximum(m_hill, 1e-17), "o-", label="Mathieu")
axes[0].semilogy(d_harmonics, np.maximum(d_hill, 1e-17), "s-", label="driveline")
axes[0].set_xlabel("harmonics N (each side)")
axes[0].set_ylabel("exponent error")
axes[0].set_title("Hill's method")
axes[0].legend()
axes[1].loglog(m_steps, np.maximum(m_gauss, 1e-17), "o-", label="Mathieu")
axes[1].loglog(d_steps, np.maximum(d_gauss, 1e-17), "s-", label="driveline")
ref_line = m_gauss[2] * (m_steps / m_steps[2]) ** -4.0
axes[1].loglog(m_steps, ref_line, "k:", label="slope -4")
axes[1].set_xlabel("Gauss-Legendre steps per period")
axes[1].set_title("monodromy matrix")
axes[1].legend()
plt.tight_layout()"""),
    ("py", """\
slope = np.polyfit(np.log(m_steps[1:5]), np.log(m_gauss[1:5]), 1)[0]
print(f"measured Gauss-Legendre order on Mathieu: {-slope:.2f}")"""),
    ("md", """\
## Time per evaluation

Each method at a setting that reaches about `1e-8` on the exponents: Hill's adaptive
truncation with `tol=1e-8` (which builds several truncations and an error estimate), Hill at
the smallest fixed truncation that reached `1e-8` above, DOP853 with `rtol=1e-10` (one
integration, no error-estimate rerun), and Gauss-Legendre at the smallest step count that
reached `1e-8` above (or the largest tried)."""),
    ("py", """\
def first_reaching(errors, settings, target=1e-8):
    ok = np.flatnonzero(errors <= target)
    return int(settings[ok[0]]) if ok.size else int(settings[-1])


rows = []
for name, system, ref, h_err, h_n, g_err, g_steps in (
        ("Mathieu", mathieu, reference, m_hill, m_harmonics, m_gauss, m_steps),
        ("driveline", d_system, d_reference, d_hill, d_harmonics, d_gauss, d_steps)):
    n_gauss = first_reaching(g_err, g_steps)
    n_hill = first_reaching(h_err, h_n)
    t_hill = seconds(lambda: hill.analyze(system, tol=1e-8))
    t_fixed = seconds(lambda: hill.analyze(system, harmonics=n_hill))
    t_dop = seconds(lambda: floquet_ref.monodromy(system, rtol=1e-10))
    t_gauss = seconds(lambda: floquet_ref.monodromy(system, method="gauss", steps=n_gauss))
    e_hill = distance(hill.analyze(system, tol=1e-8).exponents, ref, system.omega)
    e_dop = distance(exponents_from_monodromy(floquet_ref.monodromy(system, rtol=1e-10), system), ref,
                     system.omega)
    e_gauss = g_err[list(g_steps).index(n_gauss)]
    rows.append((name, t_hill, e_hill, t_dop, e_dop, t_gauss, n_gauss, e_gauss, t_fixed, n_hill))

print(f"{'system':10} {'Hill ms':>8} {'error':>8} {'Hill N':>7} {'ms':>6} {'DOP853 ms':>10} {'error':>8}"
      f" {'Gauss ms':>9} {'steps':>6} {'error':>8}")
for name, th, eh, td, ed, tg, ng, eg, tf, nh in rows:
    print(f"{name:10} {1e3 * th:8.1f} {eh:8.1e} {nh:7d} {1e3 * tf:6.1f} {1e3 * td:10.1f} {ed:8.1e}"
          f" {1e3 * tg:9.1f} {ng:6d} {eg:8.1e}")"""),
    ("py", """\
fig, ax = plt.subplots(figsize=(6, 3.5))
labels = [r[0] for r in rows]
x = np.arange(len(rows))
bars = ((1, "Hill (tol 1e-8)"), (8, "Hill (fixed N)"), (3, "DOP853 (rtol 1e-10)"), (5, "Gauss-Legendre"))
for k, (col, name) in enumerate(bars):
    ax.bar(x + (k - 1.5) * 0.2, [1e3 * r[col] for r in rows], width=0.2, label=name)
ax.set_xticks(x, labels)
ax.set_ylabel("ms per evaluation")
ax.set_yscale("log")
ax.legend(fontsize="small");"""),
    ("md", """\
**Reading the numbers.**  On these systems both routes reach `1e-8` with a few
harmonics or a few hundred steps; which is faster depends on the system and the setting,
and the table is measured on this machine each time the notebook runs.  Hill's method also reports its own error estimate
(`result.error_estimate`) from the truncation correction, and the eigenvectors' harmonic
content, which the time-domain route does not give."""),
]

PAPER_WALKTHROUGH = [
    ("md", """\
# The paper, walked through

The segmented triple-U-joint driveline of DeSmidt et al.: two flexible shaft segments,
three U-joints phased 0, pi/2, 0, internal and external damping, misalignment and load
torque.  The model (`hill.Driveline`) is Eq. 18 of the paper with the Appendix A matrices;
see `docs/model.md` for every judgement made on the printed text.

This notebook follows Sec. 4: the model and its frequencies, the nominal whirl map
(Fig. 3), and a coarse misalignment chart (Fig. 4(d)) with its zones labelled by the
Eq. 28 predictions."""),
    ("py", """\
import warnings

import matplotlib.pyplot as plt
import numpy as np

import hill
from hill import plotting
from hill.chart import stability_chart
from hill.models import driveline_factory
from hill.zones import panel_zones, traced_zones
from hill.resonance import predict

model = hill.Driveline()            # the paper's Sec. 4 parameters
print(model)
print(f"f1 = {model.f1:.5f}, f2 = {model.f2:.5f}, f_phi = {model.f_phi:.5f}, "
      f"tau_max = {model.tau_max:.4g}, k_phi = {model.k_phi:.4g}")"""),
    ("md", """\
## The model

Nine modal coordinates: first and second bending of each segment in two planes (v, w) and one
torsion coordinate.  The coefficients vary at twice the shaft speed, `omega = 2 f0`; the
periodic parts are proportional to the misalignment angles and the torque."""),
    ("py", """\
m = hill.Driveline.offset(5.0, c_d=0.004).matrices(0.5625)
for name in ("M0", "Mc2", "Ms2", "C0", "Cc2", "Cs2", "K0", "Kc2", "Ks2"):
    print(f"{name:4} max |entry| = {np.abs(m[name]).max():.3e}")
system = hill.Driveline.offset(5.0, c_d=0.004).system(0.5625)
print(system)"""),
    ("md", """\
## Nominal whirl map (Fig. 3)

Without misalignment and torque the system is time-invariant.  Internal damping drives
supercritical whirl above the whirl speed `f_w`; external damping `c_d` (ratio
`r_d = c_d / xi_v`) delays it.  The Campbell diagram shows the nominal frequencies
against speed."""),
    ("py", """\
for r_d in (0.0, 1.0, 2.0):
    w = model.replace(c_d=r_d * model.xi_v).whirl_speeds()
    print(f"r_d = {r_d}: f_w1 = {w.f_w1:.4f}, f_w2 = {w.f_w2:.4f}")

fig, axes = plt.subplots(1, 2, figsize=(12, 4))
plotting.plot_whirl_map(model, np.linspace(0.0, 4.0, 6), ax=axes[0])
axes[0].set_title("nominal whirl map")
plotting.plot_campbell(model, np.linspace(0.05, 4.4, 40), ax=axes[1])
axes[1].set_title("Campbell diagram");"""),
    ("md", """\
## A misalignment chart (part of Fig. 4(d)), traced

Offset misalignment (`delta = -gamma`) from 0 to 10 degrees against speed, `c_d = 0.004`,
no torque, over the speeds from just below the first torsion-bending zone to the
`(f1+f2)/4` zone.  `hill.trace_boundaries` follows every stability boundary (the curve on
which a Floquet multiplier sits on the unit circle) and certifies its points with full
analyses; `hill figures` draws the paper's full panels the same way."""),
    ("py", """\
f0_range, offset_range = (0.45, 1.35), (0.0, 10.0)
factory = driveline_factory(model.replace(c_d=0.004), x="f0", y="offset_deg")
traced = hill.trace_boundaries(factory, f0_range, offset_range)
print(f"{len(traced)} curves, {traced.evaluations} Floquet analyses, {traced.timings['wall']:.1f} s "
      f"on {traced.timings['workers']} workers")"""),
    ("md", """\
## Zones, labelled

Each traced curve is named after the Eq. 28 prediction whose modes carry the crossing
exponent's eigenvector at the curve's lowest point (`(f_phi+f1)/2` is the first
torsion-bending zone, `f1` the principal bending-bending zone), or `whirl`.  Each zone gets an
id, written at its tip (the least misalignment at which it appears), and a line in the key."""),
    ("py", """\
at = model.replace(c_d=0.004)
table = predict(at, f0_range, k_max=2)
found = traced_zones(traced, table)
for z in found:
    print(f"{z.id}: {z.formula} ({z.kind}, {z.families}) from {max(z.tip[1], 0):.3g} deg at f0 = {z.tip[0]:.4f}")
fig, _ = plotting.traced_figure([traced], [found], panel_zones([found]), ["unstable, c_d = 0.004"],
                                "offset misalignment against speed, c_d = 0.004")"""),
    ("md", """\
The first torsion-bending zone near `(f_phi + f1)/2 = 0.5624` opens with misalignment
(from well under a degree), and so do the bending-bending zones near `f1` and `(f1+f2)/4`.
The paper's observation that external damping shrinks the zones can be checked by
rerunning the two cells above with another `c_d`."""),
]

RESONANCE_TABLES = [
    ("md", """\
# Resonance tables: prediction, verification, participation

`hill.resonance` predicts where parametric instability can occur (Eq. 28: `2 f0` near a
principal, sum or difference combination of natural frequencies), then probes each
predicted zone with Hill's method.  Here: the prediction over the paper's speed range,
the verification of two zones, and how to read the eigenvector participation that
labels a zone."""),
    ("py", """\
import warnings

import matplotlib.pyplot as plt
import numpy as np

import hill
from hill.resonance import predict
from hill.resonance.predict import driveline_modes
from hill.resonance.verify import mode_shares

model = hill.Driveline.offset(6.0, c_d=0.004)
table = predict(model, (0.05, 4.0), k_max=2)
print(table)"""),
    ("md", """\
## Verification

Verifying the whole range samples every window and takes minutes; here two
zones are checked with a few samples each: the first torsion-bending zone
`(f_phi+f1)/2` and the principal bending zone `f1`."""),
    ("py", """\
checked = []
for lo, hi in ((0.53, 0.60), (0.96, 1.04)):
    sub = predict(model, (lo, hi), k_max=2)
    checked.append(sub.verify(model, points=5, scan_points=0))
for t in checked:
    print(t)
    print()"""),
    ("py", """\
for t in checked:
    print(t.to_markdown())"""),
    ("md", """\
`to_records()` gives the same table as plain dicts (what `hill table --format json` prints):"""),
    ("py", """\
checked[0].to_records()[0]"""),
    ("md", """\
## Reading the eigenvector participation

At the zone's peak, the dominant Floquet exponent's eigenvector says which coordinates move
and at which harmonics.  `result.participation` is the share of each coordinate;
`mode_shares` weighs each coordinate's harmonics by kinetic energy and keeps only those near
the mode's own frequency, which is what confirms a zone's label."""),
    ("py", """\
row = checked[0].rows[0]
f_peak = row.verification.f0_peak
system = model.system(f_peak)
result = hill.analyze(system, tol=1e-8)
d = result.dominant
names = ["v1 b1", "w1 b1", "v2 b1", "w2 b1", "v1 b2", "w1 b2", "v2 b2", "w2 b2", "torsion"]
print(f"peak at f0 = {f_peak:.4f}: growth rate {result.growth_rate:.3e}, crossing {result.crossing}")
for name, share in zip(names, result.participation[d]):
    print(f"  {name:8} displacement share {share:.4f}")
print("resonant energy shares:", mode_shares(result, system, driveline_modes(model)))"""),
    ("py", """\
content = result.harmonic_content[d]           # (2N+1, 9)
N = (content.shape[0] - 1) // 2
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
axes[0].bar(names, result.participation[d])
axes[0].set_yscale("log")
axes[0].set_ylabel("displacement share")
axes[0].tick_params(axis="x", rotation=60)
axes[0].set_title("participation of the dominant exponent")
im = axes[1].imshow(np.log10(np.maximum(content.T, 1e-16)), aspect="auto", cmap="viridis",
                    extent=(-N - 0.5, N + 0.5, 8.5, -0.5))
axes[1].set_yticks(range(9), names)
axes[1].set_xlabel("harmonic k")
axes[1].set_title("log10 harmonic content")
fig.colorbar(im, ax=axes[1])
plt.tight_layout()"""),
    ("md", """\
The torsion coordinate dominates the displacement, yet the bending coordinates carry a
substantial part of the *energy* at the bending frequency: the zone is a genuine
torsion-bending combination, as its label `(f_phi+f1)/2, torsion-bending` says."""),
]


ROSS_ASYMMETRIC_SHAFT = [
    ("md", """\
# A ROSS rotor with an asymmetric shaft section

[ROSS](https://github.com/petrobras/ross) assembles finite-element rotors and draws their
Campbell diagrams, a time-invariant analysis.  An asymmetric shaft section (a keyway, a flat,
a crack held open) turns with the shaft, so seen from the fixed frame its stiffness varies
twice a revolution and opens parametric instability zones that no Campbell diagram shows.

Here a ROSS rotor (6 Euler-Bernoulli elements, a disk, two damped bearings) gets two
elements with principal bending stiffnesses `EI (1 +- 0.4)`; `hill.models.from_ross` takes
ROSS's assembled `M, C, G, K` at each speed and adds the `2 Omega` stiffness term
(`hill.models.ross_asymmetric_section`), and `hill.analyze` gives the Floquet exponents.
The unstable speed ranges are located on a sweep and their edges found by root finding on the
growth rate; they are drawn next to ROSS's own Campbell diagram (docs/rotors.md has the
derivations)."""),
    ("py", """\
import contextlib
import io
import time

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import brentq

import hill
from hill.models import from_ross, ross_asymmetric_section

with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    import ross as rs  # prints notes about optional libraries on import

    steel = rs.Material(name="Steel", rho=7810, E=211e9, G_s=81.2e9)
    shaft = [rs.ShaftElement(L=0.25, idl=0.0, odl=0.05, material=steel, shear_effects=False,
                             rotary_inertia=True, gyroscopic=True) for _ in range(6)]
    disk = [rs.DiskElement.from_geometry(n=3, material=steel, width=0.07, i_d=0.05, o_d=0.28)]
    bearings = [rs.BearingElement(n=0, kxx=1e6, cxx=20.0), rs.BearingElement(n=6, kxx=1e6, cxx=20.0)]
    rotor = rs.Rotor(shaft, disk, bearings)

keyway = ross_asymmetric_section(rotor, [2, 3], asymmetry=0.4)  # the two elements next to the disk
print(from_ross(rotor, 100.0, [keyway]))"""),
    ("md", """\
## ROSS's Campbell diagram

ROSS's damped natural frequencies over the speed range (its `run_campbell`), drawn from its
results with matplotlib."""),
    ("py", """\
speeds_c = np.linspace(0.0, 1250.0, 26)
t = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    campbell = rotor.run_campbell(speeds_c, frequencies=8)
print(f"ROSS Campbell diagram: {time.perf_counter() - t:.1f} s")
wn0 = np.sort(campbell.wd[0])[::2]  # each lateral frequency appears twice (two planes) at rest
print("natural frequencies at rest, rad/s:", np.round(wn0, 1))"""),
    ("md", """\
## Floquet growth rate over speed, and the unstable ranges

Each speed is warm-started from the previous one.  A zone's edges are the roots of the growth
rate (it crosses zero there), found by Brent's method between sweep points of different
sign."""),
    ("py", """\
tol = 1e-5  # rad/s; the exponents are of order 10..1e4 rad/s


def growth(speed, guess=None):
    return hill.analyze(from_ross(rotor, speed, [keyway]), tol=tol, guess=guess)


t = time.perf_counter()
speeds = np.linspace(20.0, 1250.0, 42)
results, prev = [], None
for w in speeds:
    prev = growth(w, prev)
    results.append(prev)
rates = np.array([r.growth_rate for r in results])
# each edge's evaluations warm-start from the sweep point just below it
edges = [brentq(lambda w, r=results[i]: growth(w, r).growth_rate, speeds[i], speeds[i + 1], xtol=1e-4 * speeds[i])
         for i in np.flatnonzero(rates[:-1] * rates[1:] < 0)]
assert rates[0] < 0 and rates[-1] < 0 and len(edges) % 2 == 0
zones = list(zip(edges[0::2], edges[1::2]))
print(f"sweep and edges: {time.perf_counter() - t:.1f} s")
for lo, hi in zones:
    print(f"unstable from {lo:8.2f} to {hi:8.2f} rad/s")
# the time-invariant rotor (round shaft) at the same speeds
mean_rate = max(hill.analyze(from_ross(rotor, w), tol=tol).growth_rate for w in speeds)
print(f"largest growth rate without the asymmetry: {mean_rate:.3g} 1/s")"""),
    ("py", """\
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
for k in range(campbell.wd.shape[1]):
    ax1.plot(speeds_c, campbell.wd[:, k], ".-", color="tab:blue", lw=0.8, ms=3)
ax1.plot(speeds_c, speeds_c, "k--", lw=0.8, label="1X")
for lo, hi in zones:
    for ax in (ax1, ax2):
        ax.axvspan(lo, hi, color="tab:red", alpha=0.25)
ax1.set_ylim(0, 1800)
ax1.set_ylabel("ROSS damped natural frequency, rad/s")
ax1.set_title("ROSS's Campbell diagram, with the unstable ranges from Hill's method (red)")
ax1.legend(loc="upper left")
ax2.semilogy(speeds, np.maximum(rates, 1e-6), color="tab:red")
ax2.set_ylabel("growth rate (floor 1e-6), 1/s")
ax2.set_xlabel("shaft speed, rad/s")
fig.tight_layout()"""),
    ("md", """\
The zones sit where the `2 Omega` stiffness meets the rotor's frequencies: at the critical
speeds (`Omega` equal to a natural frequency, the principal zones of the rotating-frame
split), and at combination speeds `Omega = (w_j + w_k) / 2` of two modes, such as
`(116 + 743) / 2 = 430` rad/s.  The Campbell diagram shows the frequencies but not the
zones: the time-invariant model of the same rotor (round shaft) is stable at every speed of
the sweep, as the last line printed above says."""),
]


NOTEBOOKS = {
    "hill_vs_time_domain.ipynb": HILL_VS_TIME_DOMAIN,
    "paper_walkthrough.ipynb": PAPER_WALKTHROUGH,
    "resonance_tables.ipynb": RESONANCE_TABLES,
    "ross_asymmetric_shaft.ipynb": ROSS_ASYMMETRIC_SHAFT,
}


def build(cells) -> nbformat.NotebookNode:
    """A notebook (no outputs, no execution counts) from ``("md"|"py", text)`` cells."""
    nb = new_notebook()
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    for kind, text in cells:
        cell = new_markdown_cell(text) if kind == "md" else new_code_cell(text)
        cell.pop("id", None)
        nb.cells.append(cell)
    nb.nbformat, nb.nbformat_minor = 4, 4
    return nb


def render(cells) -> str:
    """The notebook file's text."""
    return nbformat.writes(build(cells))


def main(argv=None) -> int:
    """Write every notebook next to this script; ``--check`` only compares."""
    argv = sys.argv[1:] if argv is None else argv
    check = "--check" in argv
    stale = []
    for name, cells in NOTEBOOKS.items():
        path = HERE / name
        text = render(cells)
        if check:
            if not path.exists() or path.read_text() != text:
                stale.append(name)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print("out of date (run notebooks/build_notebooks.py): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
