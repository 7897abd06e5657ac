"""The committed gRPC stubs are what generate.py makes from the proto file today."""

from __future__ import annotations

import importlib.util
import sys
from importlib.metadata import version
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent


def _generate_module():
    spec = importlib.util.spec_from_file_location("cogniplan_generate", PKG / "generate.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_stubs_match_a_fresh_regeneration(tmp_path: Path) -> None:
    gen = _generate_module()
    written = gen.generate(tmp_path)
    assert {p.name for p in written} == set(gen.FILES)
    committed = PKG / "cogniplan_client" / "_proto"
    have = version("grpcio-tools")
    for name in gen.FILES:
        fresh = (tmp_path / name).read_text(encoding="utf-8")
        old = (committed / name).read_text(encoding="utf-8")
        assert fresh == old, (
            f"cogniplan_client/_proto/{name} is stale: proto/cogniplan/v1/planner.proto changed (or "
            f"grpcio-tools {have} differs from the pinned {gen.GRPCIO_TOOLS_VERSION}); "
            f"run `python clients/python/generate.py` and commit the result"
        )


def test_stubs_work_as_a_subpackage() -> None:
    from cogniplan_client._proto import planner_pb2, planner_pb2_grpc

    assert planner_pb2.DESCRIPTOR.name == "cogniplan/v1/planner.proto"
    assert planner_pb2_grpc.cogniplan_dot_v1_dot_planner__pb2 is planner_pb2
    # The relative import: no top-level `cogniplan` package is needed or loaded.
    assert "cogniplan.v1" not in sys.modules
    assert {"Planner", "Simulator"} <= set(planner_pb2.DESCRIPTOR.services_by_name)


def test_check_reports_a_stale_stub(tmp_path: Path) -> None:
    import shutil

    gen = _generate_module()
    committed = PKG / "cogniplan_client" / "_proto"
    copy = tmp_path / "_proto"
    shutil.copytree(committed, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert gen.stale(copy) == []
    (copy / "planner_pb2.py").write_text((copy / "planner_pb2.py").read_text() + "# edited\n")
    assert gen.stale(copy) == ["planner_pb2.py"]
    assert gen.main(["--check", "--out", str(copy)]) == 1
