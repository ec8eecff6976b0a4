"""truckassist: the equations of the inattention-aware truck assistant, once, in numpy.

Modules, one topic each:

- :mod:`truckassist.model`       the Model contract shared by all subsystems
- :mod:`truckassist.vehicle`     truck kinematics, eq. 1-2
- :mod:`truckassist.path`        path as points, closest point, errors, curvature eq. 4
- :mod:`truckassist.tracks`      built-in tracks and CSV tracks
- :mod:`truckassist.inattention` inattention index eq. 5 and the distraction warning
- :mod:`truckassist.controller`  desired speed eq. 3 and shared control eq. 8-10
- :mod:`truckassist.feedback`    steering-wheel torque eq. 11
- :mod:`truckassist.driver`      a synthetic distracted driver, and replay of traces

Everything here runs inside the FMUs: it imports only the standard library and numpy,
knows nothing of FMI, and every FMU bundles the package as it is. The closed loop,
KPIs, figures, stability and study are the application's (``truckapp``).
"""
import hashlib
import pathlib

__version__ = "0.1.0"


def fingerprint() -> str:
    """SHA-256 over this package's source files, to tell two copies of the core apart."""
    digest = hashlib.sha256()
    for source in sorted(pathlib.Path(__file__).parent.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()
