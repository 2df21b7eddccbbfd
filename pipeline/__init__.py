"""Data reduction for vibration-control experiments on smart structures.

The reference case is J. E. Bailey's 1988 MIT S.M. thesis *Distributed Parameter Active
Vibration Control of Smart Structures*: beams with distributed PVF2 film sensors and actuators.
Stages are pure functions on the frozen records of :mod:`pipeline.records`; file I/O happens only
in :mod:`pipeline.io` (readers) and :mod:`pipeline.outputs` (writers).
"""

__version__ = "0.1.0"
