"""Finite-element rotors: beam elements, disks and bearings, with asymmetric shaft sections.

Each node has four coordinates, ``(x, y, alpha, beta)``: the two lateral
displacements and the two tilts (``alpha`` about ``x``, ``beta`` about
``y``; the slopes are ``dx/dz = beta``, ``dy/dz = -alpha``), the layout ROSS
uses for its lateral coordinates.  The shaft turns at ``Omega`` about ``+z``.

* :class:`ShaftElement`: an Euler-Bernoulli beam element with consistent
  mass, and principal bending stiffnesses ``EI (1 +- asymmetry)`` that turn
  with the shaft (a keyway, a flat, a crack held open);
* :class:`Disk`: a rigid disk with mass, diametral and polar inertia (the
  gyroscopic term);
* :class:`Bearing`: an isotropic linear bearing with stiffness and damping;
* :class:`Rotor`: the chain of elements, its matrices, its periodic system
  at a speed, and the exact rotating-frame matrix of an isotropic rotor;
  ``hinges=(...)`` makes nodes hinges (U-joints): the shafts either side
  share the node's displacements but have their own tilts, the right-hand
  tilts two more coordinates after the node's four;
* :func:`jeffcott`: the two-degree-of-freedom Jeffcott rotor with an
  asymmetric shaft.

The derivations are in ``docs/rotors.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._checks import real_number
from ..system import PeriodicSystem
from .periodic_terms import PeriodicTerm, assemble, rotating_term

__all__ = ["ShaftElement", "Disk", "Bearing", "Rotor", "jeffcott", "rotating_frame_matrix"]

#: Coordinates per node: x, y, alpha, beta.
NODE_DOF = 4

#: Newton steps refining each rotating-frame eigenvalue of
#: :meth:`Rotor.rotating_frame_exponents` (quadratic convergence from LAPACK's
#: eigenvalues, which are good to about 1e-9 at 100 coordinates).
REFINE_STEPS = 3

#: A matrix commutes with the shaft rotation (is isotropic) when ``|R X R^T - X|``
#: at 90 degrees is below this fraction of ``|X|``: assembly rounding only.
ISOTROPY_TOL = 1e-12


def _plane_stiffness(EI: float, L: float) -> np.ndarray:
    """Euler-Bernoulli element stiffness for ``(w_i, w'_i, w_j, w'_j)``."""
    return EI / L**3 * np.array([
        [12.0, 6 * L, -12.0, 6 * L],
        [6 * L, 4 * L**2, -6 * L, 2 * L**2],
        [-12.0, -6 * L, 12.0, -6 * L],
        [6 * L, 2 * L**2, -6 * L, 4 * L**2],
    ])


def _plane_mass(m: float, L: float) -> np.ndarray:
    """Consistent translational mass for ``(w_i, w'_i, w_j, w'_j)``."""
    return m * L / 420.0 * np.array([
        [156.0, 22 * L, 54.0, -13 * L],
        [22 * L, 4 * L**2, 13 * L, -3 * L**2],
        [54.0, 13 * L, 156.0, -22 * L],
        [-13 * L, -3 * L**2, -22 * L, 4 * L**2],
    ])


#: Extra coordinates of a hinge node: the tilts (alpha, beta) of the shaft on
#: its right, after the node's four.
HINGE_DOF = 2


def _planes(i: int, ti: int, j: int, tj: int):
    """Element coordinates of the x-z and y-z bending planes, and the slope signs.

    ``i``, ``j``: the first coordinate (``x``) of the element's two nodes;
    ``ti``, ``tj``: the first of the tilts ``(alpha, beta)`` the element uses
    at each (``i + 2`` and ``j + 2`` except at a hinge).
    """
    xz = [i, ti + 1, j, tj + 1]  # x, beta = dx/dz
    yz = [i + 1, ti, j + 1, tj]  # y, alpha = -dy/dz
    return xz, yz, np.array([1.0, -1.0, 1.0, -1.0])


def _positive(value, name):
    return real_number(value, name, positive=True)


@dataclass(frozen=True)
class ShaftElement:
    """A beam element of the shaft between two consecutive nodes.

    Attributes
    ----------
    length : float
        Element length (> 0).
    EI : float
        Mean bending stiffness (> 0).
    mass_per_length : float
        Mass per unit length (> 0).
    asymmetry : float, optional
        ``a`` in the principal bending stiffnesses ``EI (1 + a)`` (bending
        along the first principal axis) and ``EI (1 - a)`` (along the
        second), ``-1 < a < 1``; default 0 (a round shaft).
    axis_angle : float, optional
        Angle of the first principal axis from ``x`` at ``t = 0``, radians
        (default 0).
    """

    length: float
    EI: float
    mass_per_length: float
    asymmetry: float = 0.0
    axis_angle: float = 0.0

    def __post_init__(self):
        for name in ("length", "EI", "mass_per_length"):
            object.__setattr__(self, name, _positive(getattr(self, name), f"ShaftElement.{name}"))
        a = real_number(self.asymmetry, "ShaftElement.asymmetry")
        if not -1.0 < a < 1.0:
            raise ValueError(f"ShaftElement.asymmetry must lie in (-1, 1), got {a!r}")
        object.__setattr__(self, "asymmetry", a)
        object.__setattr__(self, "axis_angle", real_number(self.axis_angle, "ShaftElement.axis_angle"))


@dataclass(frozen=True)
class Disk:
    """A rigid disk at a node.

    Attributes
    ----------
    node : int
        Node index (0 .. number of elements).
    mass : float
        Mass (>= 0).
    Id : float, optional
        Diametral moment of inertia (>= 0), default 0.
    Ip : float, optional
        Polar moment of inertia (>= 0), default 0; gives the gyroscopic term.
    """

    node: int
    mass: float
    Id: float = 0.0
    Ip: float = 0.0

    def __post_init__(self):
        _check_node(self.node, "Disk.node")
        for name in ("mass", "Id", "Ip"):
            v = real_number(getattr(self, name), f"Disk.{name}")
            if v < 0:
                raise ValueError(f"Disk.{name} must be >= 0, got {v!r}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class Bearing:
    """An isotropic linear bearing at a node (stiffness and damping in x and y).

    Attributes
    ----------
    node : int
        Node index.
    k : float
        Stiffness (>= 0).
    c : float, optional
        Viscous damping (>= 0), default 0.
    """

    node: int
    k: float
    c: float = 0.0

    def __post_init__(self):
        _check_node(self.node, "Bearing.node")
        for name in ("k", "c"):
            v = real_number(getattr(self, name), f"Bearing.{name}")
            if v < 0:
                raise ValueError(f"Bearing.{name} must be >= 0, got {v!r}")
            object.__setattr__(self, name, v)


def _check_node(node, name):
    if isinstance(node, bool) or not isinstance(node, (int, np.integer)) or node < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {node!r}")


@dataclass(frozen=True)
class Rotor:
    """A chain of shaft elements with disks and isotropic bearings.

    Attributes
    ----------
    elements : tuple of ShaftElement
        Shaft elements, node ``e`` to node ``e + 1``.
    disks : tuple of Disk, optional
    bearings : tuple of Bearing, optional
    pinned : tuple of int, optional
        Nodes held at ``x = y = 0`` (ideal pinned supports; their tilts stay
        free).  Their two displacement coordinates are removed from every
        matrix.
    hinges : tuple of int, optional
        Interior nodes (1 .. elements - 1) where the shaft is hinged, as at a
        U-joint: the elements either side share the node's ``x, y`` but each
        has its own tilts, and no bending moment passes the hinge.  The
        node's ``alpha, beta`` belong to the element on its left; two more
        coordinates right after them, ``alpha_r, beta_r``, to the element on
        its right (:meth:`hinge_slopes` gives the slopes either side, for
        :class:`hill.models.UJoint`).  A disk at a hinge may have mass but
        no ``Id`` or ``Ip`` (it would be unclear which shaft carries it).
        Default none: the layout and every matrix are then as without the
        option.
    """

    elements: tuple
    disks: tuple = field(default=())
    bearings: tuple = field(default=())
    pinned: tuple = field(default=())
    hinges: tuple = field(default=())

    def __post_init__(self):
        for name, kind in (("elements", ShaftElement), ("disks", Disk), ("bearings", Bearing)):
            items = tuple(getattr(self, name))
            if any(not isinstance(x, kind) for x in items):
                raise ValueError(f"Rotor.{name} must hold {kind.__name__} objects")
            object.__setattr__(self, name, items)
        if not self.elements:
            raise ValueError("a Rotor needs at least one ShaftElement")
        last = len(self.elements)
        for x in self.disks + self.bearings:
            if x.node > last:
                raise ValueError(f"{type(x).__name__} at node {x.node}, but the rotor has nodes 0..{last}")
        pinned = tuple(self.pinned)
        for p in pinned:
            _check_node(p, "Rotor.pinned")
            if p > last:
                raise ValueError(f"pinned node {p}, but the rotor has nodes 0..{last}")
        if len(set(pinned)) != len(pinned):
            raise ValueError(f"Rotor.pinned repeats a node: {pinned}")
        object.__setattr__(self, "pinned", tuple(int(p) for p in pinned))
        hinges = tuple(self.hinges)
        for h in hinges:
            _check_node(h, "Rotor.hinges")
            if not 0 < h < last:
                raise ValueError(f"hinge at node {h}: a hinge joins two elements, so it must be an interior "
                                 f"node 1..{last - 1}")
        if len(set(hinges)) != len(hinges):
            raise ValueError(f"Rotor.hinges repeats a node: {hinges}")
        for d in self.disks:
            if d.node in hinges and (d.Id or d.Ip):
                raise ValueError(f"the disk at hinge node {d.node} has Id or Ip, but a hinge's two shafts tilt "
                                 "separately; put the disk's rotary inertia at a neighbouring node")
        object.__setattr__(self, "hinges", tuple(sorted(int(h) for h in hinges)))

    @classmethod
    def uniform(cls, n_elements: int, length: float, EI: float, mass_per_length: float, *,
                asymmetry: float = 0.0, disks=(), bearings=(), pinned=(), hinges=()) -> "Rotor":
        """A uniform shaft of ``n_elements`` equal elements.

        Parameters
        ----------
        n_elements : int
            Number of elements (>= 1); the rotor has ``4 (n_elements + 1)``
            coordinates.
        length : float
            Total shaft length.
        EI, mass_per_length : float
            Mean bending stiffness and mass per length of every element.
        asymmetry : float, optional
            Asymmetry of every element (see :class:`ShaftElement`).
        disks, bearings : sequence, optional
            :class:`Disk` and :class:`Bearing` objects.
        pinned : sequence of int, optional
            Nodes held at ``x = y = 0``.
        hinges : sequence of int, optional
            Interior nodes that are hinges (see :class:`Rotor`).

        Returns
        -------
        Rotor
        """
        if isinstance(n_elements, bool) or not isinstance(n_elements, (int, np.integer)) or n_elements < 1:
            raise ValueError(f"n_elements must be a positive integer, got {n_elements!r}")
        L = _positive(length, "length") / n_elements
        el = ShaftElement(L, EI, mass_per_length, asymmetry)
        return cls((el,) * int(n_elements), tuple(disks), tuple(bearings), tuple(pinned), tuple(hinges))

    # ------------------------------------------------------------ matrices
    @property
    def _base(self) -> list:
        """First coordinate (``x``) of each node in the full layout."""
        out, i = [], 0
        for k in range(len(self.elements) + 1):
            out.append(i)
            i += NODE_DOF + (HINGE_DOF if k in self.hinges else 0)
        return out

    @property
    def _full(self) -> int:
        return NODE_DOF * (len(self.elements) + 1) + HINGE_DOF * len(self.hinges)

    def _element_planes(self, e: int):
        """:func:`_planes` of element ``e``: at a hinge on its left it takes the right-hand tilts."""
        base = self._base
        i, j = base[e], base[e + 1]
        return _planes(i, i + (NODE_DOF if e in self.hinges else 2), j, j + 2)

    @property
    def _kept(self) -> np.ndarray:
        """Coordinates of the full node layout that are not pinned."""
        base = self._base
        drop = {base[p] + a for p in self.pinned for a in (0, 1)}
        return np.array([i for i in range(self._full) if i not in drop])

    def _restrict(self, X: np.ndarray) -> np.ndarray:
        k = self._kept
        return X[np.ix_(k, k)]

    @property
    def n(self) -> int:
        """Number of coordinates: ``4 (elements + 1)``, plus two per hinge, less two per pinned node."""
        return self._kept.size

    @property
    def pairs(self) -> list:
        """Coordinate pairs that turn with the shaft: ``(x, y)`` and ``(alpha, beta)`` of each node.

        A hinge node has a third pair, ``(alpha_r, beta_r)``.  Indices are
        those of the (restricted) matrices.
        """
        where = {int(c): i for i, c in enumerate(self._kept)}
        return [(where[i], where[j]) for i, j in self._full_pairs if i in where]

    @property
    def _full_pairs(self) -> list:
        out = []
        for k, b in enumerate(self._base):
            extra = (NODE_DOF,) if k in self.hinges else ()
            out += [(b + a, b + a + 1) for a in (0, 2) + extra]
        return out

    def hinge_slopes(self, node: int) -> np.ndarray:
        """Rows giving the slopes either side of a hinge, for :class:`hill.models.UJoint`.

        Parameters
        ----------
        node : int
            A node of :attr:`hinges`.

        Returns
        -------
        ndarray, shape (4, n)
            ``v'`` and ``w'`` of the shaft on the left (the driving shaft when
            power flows towards higher nodes), then of the shaft on the right,
            as ``rows @ q``: ``v' = dx/dz = beta`` and ``w' = dy/dz = -alpha``.

        Raises
        ------
        ValueError
            If ``node`` is not a hinge.
        """
        if isinstance(node, bool) or not isinstance(node, (int, np.integer)) or node not in self.hinges:
            raise ValueError(f"node {node!r} is not a hinge of this rotor (hinges: {self.hinges})")
        where = {int(c): i for i, c in enumerate(self._kept)}
        b = self._base[node]
        rows = np.zeros((4, self.n))
        for r, (index, sign) in enumerate(((b + 3, 1.0), (b + 2, -1.0), (b + 5, 1.0), (b + 4, -1.0))):
            rows[r, where[index]] = sign
        return rows

    def _shaft_matrix(self, plane_matrix) -> np.ndarray:
        """The shaft elements' ``plane_matrix(element)`` (4 x 4, one bending plane) assembled in both planes."""
        A = np.zeros((self._full, self._full))
        for e, el in enumerate(self.elements):
            ae = plane_matrix(el)
            xz, yz, sgn = self._element_planes(e)
            A[np.ix_(xz, xz)] += ae
            A[np.ix_(yz, yz)] += sgn[:, None] * ae * sgn[None, :]
        return A

    def mass(self) -> np.ndarray:
        """Mass matrix (shaft consistent mass, disk mass and diametral inertia).

        Returns
        -------
        ndarray, shape (n, n)
        """
        M = self._shaft_matrix(lambda el: _plane_mass(el.mass_per_length, el.length))
        for d in self.disks:
            i = self._base[d.node]
            M[i, i] += d.mass
            M[i + 1, i + 1] += d.mass
            M[i + 2, i + 2] += d.Id
            M[i + 3, i + 3] += d.Id
        return self._restrict(M)

    def gyroscopic(self) -> np.ndarray:
        """Gyroscopic matrix ``G`` (skew); the damping matrix holds ``Omega G``.

        For a disk, ``Id alpha'' + Ip Omega beta' = M_x`` and
        ``Id beta'' - Ip Omega alpha' = M_y``.

        Returns
        -------
        ndarray, shape (n, n)
        """
        G = np.zeros((self._full, self._full))
        for d in self.disks:
            i = self._base[d.node]
            G[i + 2, i + 3] += d.Ip
            G[i + 3, i + 2] -= d.Ip
        return self._restrict(G)

    def damping(self) -> np.ndarray:
        """Bearing damping matrix (without the gyroscopic term).

        Returns
        -------
        ndarray, shape (n, n)
        """
        C = np.zeros((self._full, self._full))
        for b in self.bearings:
            i = self._base[b.node]
            C[i, i] += b.c
            C[i + 1, i + 1] += b.c
        return self._restrict(C)

    def stiffness(self) -> np.ndarray:
        """Mean stiffness: the shafts at their mean ``EI`` plus the bearings.

        Returns
        -------
        ndarray, shape (n, n)
        """
        K = self._shaft_matrix(lambda el: _plane_stiffness(el.EI, el.length))
        for b in self.bearings:
            i = self._base[b.node]
            K[i, i] += b.k
            K[i + 1, i + 1] += b.k
        return self._restrict(K)

    def asymmetric_stiffness(self) -> np.ndarray:
        """Deviatoric stiffness of the asymmetric sections, in the rotating frame.

        For an element with asymmetry ``a`` and first principal axis at
        ``axis_angle`` ``phi``, ``R(phi) a EI (k_1 - k_2) R(phi)^T``, where
        ``k_1`` and ``k_2`` are the unit-``EI`` element stiffnesses of bending
        along the rotating axes (the x-z and y-z planes of the frame that
        coincides with the fixed frame at ``t = 0``).

        Returns
        -------
        ndarray, shape (n, n)
        """
        D = np.zeros((self._full, self._full))
        for e, el in enumerate(self.elements):
            if el.asymmetry == 0.0:
                continue
            ke = el.asymmetry * _plane_stiffness(el.EI, el.length)
            xz, yz, sgn = self._element_planes(e)
            De = np.zeros((self._full, self._full))
            De[np.ix_(xz, xz)] += ke
            De[np.ix_(yz, yz)] -= sgn[:, None] * ke * sgn[None, :]
            if el.axis_angle:
                from .periodic_terms import _rotation

                R = _rotation(self._full, self._full_pairs, el.axis_angle)
                De = R @ De @ R.T
            D += De
        return self._restrict(D)

    def periodic_terms(self) -> list:
        """The fixed-frame periodic terms of the asymmetric sections (harmonic ``2 Omega``).

        Returns
        -------
        list of PeriodicTerm
            Empty for a round shaft.
        """
        D = self.asymmetric_stiffness()
        return [rotating_term(D, self.pairs)] if np.any(D) else []

    def system(self, speed: float, periodic=()) -> PeriodicSystem:
        """The rotor at the speed ``Omega``, in the fixed frame.

        Parameters
        ----------
        speed : float
            Shaft speed ``Omega`` (> 0).
        periodic : sequence of PeriodicTerm, optional
            Further periodic terms (harmonics in multiples of the speed), for
            example :func:`hill.models.periodic_support`.

        Returns
        -------
        PeriodicSystem
            ``omega = 2 Omega`` when only the asymmetric sections vary.
        """
        speed = _positive(speed, "speed")
        C = self.damping() + speed * self.gyroscopic()
        return assemble(speed, self.mass(), C, self.stiffness(), self.periodic_terms() + list(periodic))

    def rotating_frame_matrix(self, speed: float) -> np.ndarray:
        """Constant first-order matrix of the rotor in the frame turning with the shaft.

        Exact for this model (isotropic mass, damping, gyroscopics and
        bearings); see :func:`rotating_frame_matrix`.

        Parameters
        ----------
        speed : float
            Shaft speed ``Omega`` (> 0).

        Returns
        -------
        ndarray, shape (2n, 2n)
        """
        speed = _positive(speed, "speed")
        return rotating_frame_matrix(speed, self.mass(), self.damping() + speed * self.gyroscopic(),
                                     self.stiffness() + self.asymmetric_stiffness(), self.pairs)

    def rotating_frame_exponents(self, speed: float) -> np.ndarray:
        """Eigenvalues ``mu`` of the rotating-frame system, to rounding: the exact reference.

        The fixed-frame Floquet multipliers over ``T = pi / Omega`` are
        ``-exp(mu T)``.  Computed from the rotating-frame quadratic
        eigenproblem in balanced coordinates and refined by Newton's method
        on it (LAPACK's eigenvalues of the unbalanced first-order matrix are
        good only to about 1e-9 at 100 coordinates, whose fast modes reach
        1.5e5).

        Parameters
        ----------
        speed : float
            Shaft speed ``Omega`` (> 0).

        Returns
        -------
        ndarray of complex, shape (2n,)
        """
        speed = _positive(speed, "speed")
        M, C = self.mass(), self.damping() + speed * self.gyroscopic()
        J = _generator(self.n, self.pairs)
        K = self.stiffness() + self.asymmetric_stiffness()
        return _refined_eigenvalues(M, C + 2 * speed * M @ J, K - speed**2 * M + speed * C @ J)


def _refined_eigenvalues(M, C, K) -> np.ndarray:
    """Eigenvalues of ``lam^2 M + lam C + K``: balanced companion, then Newton per eigenvalue."""
    from ..system import companion_matrix

    d = 1.0 / np.sqrt(np.maximum(np.abs(np.diag(K)), np.abs(np.diag(M)) * max(1.0, np.abs(np.diag(K)).max()
                                                                             / max(np.abs(np.diag(M)).max(), 1e-300))))
    Mb, Cb, Kb = (X * d[:, None] * d[None, :] for X in (M, C, K))
    lam, vec = np.linalg.eig(companion_matrix(Mb, Cb, Kb))
    n = M.shape[0]
    for i in range(lam.size):
        m, v = lam[i], vec[:n, i] / np.linalg.norm(vec[:n, i])
        for _ in range(REFINE_STEPS):
            try:
                x = np.linalg.solve(m * m * Mb + m * Cb + Kb, (2 * m * Mb + Cb) @ v)
            except np.linalg.LinAlgError:
                break  # singular to rounding: m is an eigenvalue
            step = -1.0 / np.vdot(v, x)
            if not np.isfinite(step):
                break
            m, v = m + step, x / np.linalg.norm(x)
            if abs(step) <= 4 * np.finfo(float).eps * abs(m):
                break
        lam[i] = m
    return lam


def _generator(n: int, pairs) -> np.ndarray:
    """``J`` with ``dR/dtheta = R J``: ``[[0, -1], [1, 0]]`` on each pair."""
    J = np.zeros((n, n))
    for i, j in pairs:
        J[i, j], J[j, i] = -1.0, 1.0
    return J


def rotating_frame_matrix(speed: float, M, C, K_rot, pairs) -> np.ndarray:
    """First-order matrix in the rotating frame of ``M u'' + C u' + R K_rot R^T u = 0``.

    With ``u = R(Omega t) u_r`` and ``M``, ``C`` isotropic (commuting with
    ``R``), the rotating-frame coordinates obey the constant system

        M u_r'' + (C + 2 Omega M J) u_r' + (K_rot - Omega^2 M + Omega C J) u_r = 0,

    ``J = [[0, -1], [1, 0]]`` on each pair.  Its exponents ``mu`` give the
    fixed-frame Floquet multipliers over ``T = pi / Omega`` as
    ``-exp(mu T)`` (``docs/rotors.md``).

    Parameters
    ----------
    speed : float
        Shaft speed ``Omega`` (> 0).
    M, C : array_like, shape (n, n)
        Isotropic mass and damping (gyroscopic term included).
    K_rot : array_like, shape (n, n)
        Stiffness in the rotating frame.
    pairs : sequence of (int, int)
        Coordinates that turn with the shaft; every coordinate must be in
        one pair.

    Returns
    -------
    ndarray, shape (2n, 2n)
        For the state ``[u_r, u_r']``.

    Raises
    ------
    ValueError
        If the pairs do not cover all coordinates, or ``M`` or ``C`` is not
        isotropic (then no constant rotating-frame form exists).
    """
    from ..system import companion_matrix
    from .periodic_terms import _check_pairs, _rotation

    speed = _positive(speed, "speed")
    M, C, K_rot = (np.asarray(X, dtype=float) for X in (M, C, K_rot))
    n = M.shape[0]
    pairs = _check_pairs(pairs, n)
    if 2 * len(pairs) != n:
        raise ValueError(f"every coordinate must turn with the shaft: {2 * len(pairs)} of {n} are in pairs")
    R = _rotation(n, pairs, 0.5 * np.pi)
    for name, X in (("M", M), ("C", C)):
        if np.abs(R @ X @ R.T - X).max() > ISOTROPY_TOL * max(np.abs(X).max(), 1e-300):
            raise ValueError(f"{name} is not isotropic, so the rotor has no constant rotating-frame form")
    J = _generator(n, pairs)
    return companion_matrix(M, C + 2 * speed * M @ J, K_rot - speed**2 * M + speed * C @ J)


def jeffcott(speed: float, mass: float, k1: float, k2: float, damping: float = 0.0) -> PeriodicSystem:
    """The Jeffcott rotor with an asymmetric shaft, in the fixed frame.

    A disk of mass ``m`` at the middle of a massless shaft whose stiffness is
    ``k1`` along one principal axis and ``k2`` along the other, both turning
    at ``Omega``; ``damping`` is a non-rotating viscous damping.  In the fixed
    frame ``m q'' + c q' + K(t) q = 0`` with
    ``K(t) = (k1 + k2)/2 I + (k1 - k2)/2 [[cos 2 Omega t, sin 2 Omega t],
    [sin 2 Omega t, -cos 2 Omega t]]``; undamped, it is unstable for
    ``Omega^2`` between ``k1 / m`` and ``k2 / m``.

    Parameters
    ----------
    speed : float
        Shaft speed ``Omega`` (> 0).
    mass : float
        Disk mass (> 0).
    k1, k2 : float
        Principal shaft stiffnesses (> 0).
    damping : float, optional
        Viscous damping (>= 0), default 0.

    Returns
    -------
    PeriodicSystem
        Two coordinates ``(x, y)``, ``omega = 2 Omega`` (or ``Omega`` when
        ``k1 == k2``).
    """
    speed = _positive(speed, "speed")
    m = _positive(mass, "mass")
    k1, k2 = _positive(k1, "k1"), _positive(k2, "k2")
    c = real_number(damping, "damping")
    if c < 0:
        raise ValueError(f"damping must be >= 0, got {c!r}")
    term = rotating_term(np.diag([0.5 * (k1 - k2), 0.5 * (k2 - k1)]), [(0, 1)])
    return assemble(speed, m * np.eye(2), c * np.eye(2), 0.5 * (k1 + k2) * np.eye(2), [term] if k1 != k2 else [])
