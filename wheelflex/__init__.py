"""wheelflex: a railway wheelset turned into a validated flexible body for multibody simulation.

The chain is split into top-level packages that depend on each other in one direction only:
``meshes`` -> ``fe`` -> ``reduction`` -> ``formats`` -> ``mbs``. This package holds what they all
share (the version and the user-facing error type) and the command-line interface.
"""

__version__ = "0.1.0"
