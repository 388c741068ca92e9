"""A numpy client for the rotation service.

>>> from rotation_service import Client
>>> c = Client("http://127.0.0.1:8080")
>>> c.distances(a, b, metrics="geodesic")["geodesic"]   # doctest: +SKIP
"""

from ._answer import Answer
from ._errors import ProblemError
from ._request import Stacked
from ._results import (
    Alignment,
    Contour,
    CovarianceResult,
    Distances,
    EssentialResult,
    FitResult,
    IsoErrorResult,
    MeanResult,
    Selected,
    TrajectoryResult,
)
from ._rotations import AxisAngles, Euler, Matrices, Quaternions, RotationVectors
from ._client import Client
from ._transport import __version__

__all__ = [
    "Alignment",
    "Answer",
    "AxisAngles",
    "Client",
    "Contour",
    "CovarianceResult",
    "Distances",
    "EssentialResult",
    "Euler",
    "FitResult",
    "IsoErrorResult",
    "Matrices",
    "MeanResult",
    "ProblemError",
    "Quaternions",
    "RotationVectors",
    "Selected",
    "Stacked",
    "TrajectoryResult",
    "__version__",
]
