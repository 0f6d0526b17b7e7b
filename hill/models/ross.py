"""Rotors assembled by ROSS (``ross-rotordynamics``), with periodic terms added.

ROSS assembles finite-element rotors (shaft elements, disks, bearings,
seals) and analyses them as time-invariant systems,
``M q'' + (C + Omega G) q' + K q = 0`` (its ``Rotor.A``).  :func:`from_ross`
takes those matrices at one speed and adds periodic terms, such as an
asymmetric shaft section (:func:`ross_asymmetric_section`) or a periodic
support (:func:`hill.models.periodic_support`), giving a
:class:`hill.PeriodicSystem` for :func:`hill.analyze`.

ROSS is an optional dependency (``pip install -e .[ross]``); nothing here
imports it: a rotor is used through its methods ``M``, ``C``, ``K``, ``G``,
its ``number_dof`` and its ``shaft_elements`` (``n`` and
``dof_global_index`` of each, and its ``K()``).  ROSS orders each node's
coordinates ``x, y, z, alpha, beta, theta``; the lateral ones ``x, y, alpha,
beta`` are those of :mod:`hill.models.rotor`.
"""

from __future__ import annotations

import numpy as np

from .._checks import real_number
from ..system import PeriodicSystem
from .periodic_terms import PeriodicTerm, assemble, rotating_term

__all__ = ["from_ross", "ross_asymmetric_section", "ross_coordinates"]

#: ROSS's coordinates of a node, in order.
ROSS_NODE_DOFS = ("x", "y", "z", "alpha", "beta", "theta")

#: The coordinates kept by ``dofs="lateral"``: bending in two planes.  Axial
#: and torsional coordinates are uncoupled from them in ROSS's shaft
#: elements, and without axial or torsional supports they are rigid-body
#: modes (zero exponents, Jordan blocks) that only cost accuracy.
LATERAL = ("x", "y", "alpha", "beta")


def _dof_indices(rotor, dofs) -> np.ndarray:
    per_node = int(getattr(rotor, "number_dof", 6))
    if per_node != len(ROSS_NODE_DOFS):
        raise ValueError(f"expected a ROSS rotor with 6 coordinates a node, got number_dof = {per_node}")
    n_total = np.shape(rotor.M())[0]
    if dofs == "all":
        return np.arange(n_total)
    if dofs != "lateral":
        raise ValueError(f"dofs must be 'lateral' or 'all', got {dofs!r}")
    keep = [ROSS_NODE_DOFS.index(d) for d in LATERAL]
    return np.array([node * per_node + k for node in range(n_total // per_node) for k in keep])


def ross_coordinates(rotor, dofs: str = "lateral") -> list:
    """Names of the coordinates of :func:`from_ross`, as ROSS names them (``"x_3"``, ...).

    Parameters
    ----------
    rotor : ross.Rotor
        The rotor (any object with ROSS's ``M`` and ``number_dof``).
    dofs : {"lateral", "all"}, optional
        ``"lateral"`` (default): ``x, y, alpha, beta`` of each node;
        ``"all"``: ROSS's six a node.

    Returns
    -------
    list of str
        Index ``i`` names coordinate ``i`` of the system.
    """
    idx = _dof_indices(rotor, dofs)
    return [f"{ROSS_NODE_DOFS[i % 6]}_{i // 6}" for i in idx]


def _turning_pairs(names) -> list:
    where = {name: i for i, name in enumerate(names)}
    pairs = []
    for name, i in where.items():
        kind, node = name.split("_")
        if kind in ("x", "alpha"):
            partner = ("y" if kind == "x" else "beta") + "_" + node
            if partner in where:
                pairs.append((i, where[partner]))
    return pairs


def ross_asymmetric_section(rotor, elements, asymmetry: float, axis_angle: float = 0.0,
                            dofs: str = "lateral") -> PeriodicTerm:
    """The periodic stiffness of shaft elements with unequal principal bending stiffnesses.

    Each listed element of ``rotor`` gets the principal stiffnesses
    ``EI (1 +- asymmetry)`` (first principal axis at ``axis_angle`` from
    ``x`` at ``t = 0``), turning with the shaft.  Its rotating-frame
    deviatoric stiffness is ``asymmetry (K_xz - K_yz)``, with ``K_xz`` and
    ``K_yz`` the bending blocks of ROSS's own element stiffness (coordinates
    ``x, beta`` and ``y, alpha``); the fixed-frame term follows from
    :func:`hill.models.rotating_term` (harmonic ``2 Omega``, zero mean).
    Exact for Euler-Bernoulli elements (``shear_effects=False``), whose
    stiffness is proportional to ``EI``; with shear effects the deviatoric
    part is the first-order approximation in ``asymmetry``.

    Parameters
    ----------
    rotor : ross.Rotor
        The rotor.
    elements : int or sequence of int
        Indices into ``rotor.shaft_elements``.
    asymmetry : float
        ``a`` in ``EI (1 +- a)``, ``-1 < a < 1``.
    axis_angle : float, optional
        Angle of the first principal axis, radians (default 0).
    dofs : {"lateral", "all"}, optional
        Coordinates of the system the term is for (as in :func:`from_ross`).

    Returns
    -------
    PeriodicTerm
        A stiffness term with the harmonic ``2`` (multiples of the speed).

    Raises
    ------
    ValueError
        On an element index out of range or an asymmetry outside (-1, 1).
    """
    a = real_number(asymmetry, "asymmetry")
    if not -1.0 < a < 1.0:
        raise ValueError(f"asymmetry must lie in (-1, 1), got {a!r}")
    phi = real_number(axis_angle, "axis_angle")
    elements = [elements] if np.ndim(elements) == 0 else list(elements)
    shafts = list(rotor.shaft_elements)
    names = ross_coordinates(rotor, dofs)
    where = {name: i for i, name in enumerate(names)}
    n = len(names)
    D = np.zeros((n, n))
    for e in elements:
        if isinstance(e, bool) or not isinstance(e, (int, np.integer)) or not 0 <= e < len(shafts):
            raise ValueError(f"elements must be indices 0..{len(shafts) - 1} of rotor.shaft_elements, got {e!r}")
        el = shafts[e]
        Ke = np.asarray(el.K(), dtype=float)
        local = list(el.dof_global_index)  # ROSS's local order: names of the element's coordinates
        planes = {"xz": ("x", "beta"), "yz": ("y", "alpha")}
        for plane, sign in (("xz", 1.0), ("yz", -1.0)):
            sel = [i for i, name in enumerate(local) if name.split("_")[0] in planes[plane]]
            glob = [where[local[i]] for i in sel]
            D[np.ix_(glob, glob)] += sign * a * Ke[np.ix_(sel, sel)]
    pairs = _turning_pairs(names)
    if phi:
        from .periodic_terms import _rotation

        R = _rotation(n, pairs, phi)
        D = R @ D @ R.T
    return rotating_term(D, pairs)


def from_ross(rotor, speed: float, periodic=(), dofs: str = "lateral") -> PeriodicSystem:
    """A ROSS rotor at one speed as a periodic system, with periodic terms added.

    The constant part is ROSS's ``M q'' + (C + Omega G) q' + K q = 0`` at
    ``frequency = speed`` (``rotor.M(speed)``, ``rotor.C(speed)``,
    ``rotor.K(speed)``, ``rotor.G()``), the matrices of ROSS's ``Rotor.A``.
    ROSS is never imported here: any object with those methods works.

    Parameters
    ----------
    rotor : ross.Rotor
        The assembled rotor.
    speed : float
        Shaft speed ``Omega``, rad/s (> 0).
    periodic : sequence of PeriodicTerm, optional
        Periodic terms in the coordinates of the returned system (see
        :func:`ross_coordinates`), harmonics in multiples of the speed:
        :func:`ross_asymmetric_section`, :func:`hill.models.periodic_support`.
    dofs : {"lateral", "all"}, optional
        ``"lateral"`` (default) keeps ``x, y, alpha, beta`` of each node;
        ``"all"`` keeps ROSS's six (axial and torsional too).

    Returns
    -------
    PeriodicSystem
        ``omega = g * speed`` for the common divisor ``g`` of the harmonics
        (``2 speed`` with an asymmetric section alone).

    Raises
    ------
    ValueError
        If ``speed`` is not positive, ``dofs`` is unknown, the rotor's
        matrices are not square of one size, or a term has the wrong size.
    """
    speed = real_number(speed, "speed", positive=True)
    idx = _dof_indices(rotor, dofs)
    mats = {}
    for name, X in (("M", rotor.M(speed)), ("C", rotor.C(speed)), ("K", rotor.K(speed)), ("G", rotor.G())):
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] != X.shape[1]:
            raise ValueError(f"rotor.{name} is not a square matrix: shape {X.shape}")
        mats[name] = X[np.ix_(idx, idx)]
    return assemble(speed, mats["M"], mats["C"] + speed * mats["G"], mats["K"], list(periodic))
