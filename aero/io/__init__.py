"""Readers for turbine input files as users hold them (AeroDyn v15 blade and main files, AirfoilInfo polars).

Every reader raises ``InputFileError`` (a ValueError) naming the file, line and field on malformed input.
"""

from aero.io.aerodyn import AeroDynOptions, read_aerodyn
from aero.io.airfoil import Polar, read_airfoil
from aero.io.blade import BladeTable, read_blade
from aero.io.errors import InputFileError

__all__ = ["AeroDynOptions", "BladeTable", "InputFileError", "Polar", "read_aerodyn", "read_airfoil", "read_blade"]
