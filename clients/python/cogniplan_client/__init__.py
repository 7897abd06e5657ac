"""cogniplan-client: Python clients of the cogniplan planning service.

* :class:`Client` (blocking gRPC), :class:`AsyncClient` (``grpc.aio``), :class:`HttpClient`
  (HTTP/JSON): ``plan``, ``predict``, ``stream`` (a robot's loop), ``info``, and
  ``simulator.reset/step/observe/close``. All return the dataclasses of :mod:`cogniplan_client.types`.
* :class:`Grid`: occupancy grids as numpy ``int8`` arrays, from ROS messages, ``map_server`` YAML
  or PNG files; :class:`RawGrid` sends fields to the server unchecked.
* :mod:`cogniplan_client.errors`: server errors as exceptions (``InvalidArgument`` with ``.field``,
  ``NotFound``, ``Overloaded``, ``Unavailable``, ``ServerUnreachable``, ...).
* :mod:`cogniplan_client.envs`: Gymnasium environments ``Exploration`` and ``Navigation``.
"""

from .aio import AsyncClient, AsyncPlanStream
from .client import Client, PlanStream
from .errors import (
    ClientClosed,
    CogniplanError,
    DeadlineExceeded,
    InternalError,
    InvalidArgument,
    NotFound,
    Overloaded,
    ServerUnreachable,
    Unavailable,
)
from .grid import Grid, RawGrid
from .http import HttpClient, HttpPlanStream
from .types import (
    EpisodeState,
    GraphObservation,
    Info,
    Limits,
    ModelInfo,
    Observation,
    PlanGraph,
    PlanResult,
    PredictResult,
    ResetResult,
    Timings,
)

__version__ = "0.1.0"

__all__ = [
    "AsyncClient",
    "AsyncPlanStream",
    "Client",
    "PlanStream",
    "HttpClient",
    "HttpPlanStream",
    "Grid",
    "RawGrid",
    "CogniplanError",
    "InvalidArgument",
    "NotFound",
    "Overloaded",
    "DeadlineExceeded",
    "Unavailable",
    "ServerUnreachable",
    "InternalError",
    "ClientClosed",
    "EpisodeState",
    "GraphObservation",
    "Info",
    "Limits",
    "ModelInfo",
    "Observation",
    "PlanGraph",
    "PlanResult",
    "PredictResult",
    "ResetResult",
    "Timings",
]
