"""flowdata: quasi-static 2D Stokes flow around free robots in vessels, and stored solutions.

Units: micrometres, micrometres per second, pascal seconds; stresses come out in pascals.
See ``../shared/DESIGN.md`` (flow problem, angle and stress-sign conventions).
"""

__version__ = "0.1.0"
