"""Models of physical systems built on :class:`hill.PeriodicSystem`.

:class:`Driveline` is the segmented triple-U-joint driveline of DeSmidt et
al. (Eq. 18 of the paper in ``docs/model.md``); :mod:`hill.models.nominal`
holds its time-invariant (nominal) analysis with python-control.

:mod:`hill.models.factories` holds the picklable ``factory(x, y)`` callables
that charts and tracers evaluate: :func:`driveline_factory` /
:class:`DrivelineFactory` (with :data:`DRIVELINE_PARAMETERS`),
:class:`MathieuFactory` and :class:`TwoDofFactory`.

:mod:`hill.models.rotor` builds finite-element rotors (:class:`Rotor` of
:class:`ShaftElement`, :class:`Disk`, :class:`Bearing`; :func:`jeffcott`)
with asymmetric shaft sections, and :mod:`hill.models.periodic_terms` the
periodic building blocks (:func:`rotating_term`, :func:`periodic_support`,
:func:`assemble`); see ``docs/rotors.md``.  :func:`from_ross` takes a
rotor assembled by ROSS (optional dependency, never imported here).

:mod:`hill.models.ujoint` holds misaligned U-joints (:class:`UJoint`,
:class:`UJointChain`, :func:`driveline_chain`): the periodic terms of a load
torque and a load inertia carried through them (Eq. 5b of the paper), for a
hinged :class:`Rotor` or a modal model.
"""

from .driveline import FORCE_NAMES, MATRIX_NAMES, N_DOF, Driveline, ValidityWarning
from .factories import DRIVELINE_PARAMETERS, DrivelineFactory, MathieuFactory, TwoDofFactory, driveline_factory
from .periodic_terms import PeriodicTerm, assemble, periodic_support, rotating_term
from .rotor import Bearing, Disk, Rotor, ShaftElement, jeffcott, rotating_frame_matrix
from .ross import from_ross, ross_asymmetric_section, ross_coordinates
from .ujoint import UJoint, UJointChain, driveline_chain

__all__ = ["Driveline", "ValidityWarning", "MATRIX_NAMES", "FORCE_NAMES", "N_DOF", "DrivelineFactory",
           "driveline_factory", "MathieuFactory", "TwoDofFactory", "DRIVELINE_PARAMETERS",
           "PeriodicTerm", "assemble", "periodic_support", "rotating_term",
           "Rotor", "ShaftElement", "Disk", "Bearing", "jeffcott", "rotating_frame_matrix",
           "from_ross", "ross_asymmetric_section", "ross_coordinates",
           "UJoint", "UJointChain", "driveline_chain"]
