"""Reference systems for the tests (re-exported from :mod:`hill.examples`)."""

from hill.examples import mathieu, meissner, random_system
from hill.result import exponent_distance as wrapped_error

__all__ = ["mathieu", "meissner", "random_system", "wrapped_error"]
