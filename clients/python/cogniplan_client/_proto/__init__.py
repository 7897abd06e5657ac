"""Generated gRPC stubs for ``cogniplan.v1`` (do not edit; run ``clients/python/generate.py``)."""

from . import planner_pb2, planner_pb2_grpc

__all__ = ["planner_pb2", "planner_pb2_grpc"]
