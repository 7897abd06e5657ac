#!/usr/bin/env python3
"""Regenerates the gRPC stubs in ``cogniplan_client/_proto/`` from ``proto/cogniplan/v1/planner.proto``.

Usage (from anywhere)::

    python clients/python/generate.py            # rewrite the committed stubs
    python clients/python/generate.py --check    # exit 1 if the committed stubs are stale
    python clients/python/generate.py --out DIR  # write them somewhere else

Needs ``grpcio-tools`` (the package's ``test`` extra pins the exact version the committed stubs were
made with, so a regeneration is byte-for-byte reproducible). protoc is run with ``-I proto`` so the
descriptor keeps its canonical name ``cogniplan/v1/planner.proto``; the one import protoc writes for
that layout (``from cogniplan.v1 import planner_pb2``) is rewritten to a relative import so the
stubs work as the ``cogniplan_client._proto`` subpackage.
"""

from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
PROTO_ROOT = REPO / "proto"
PROTO_FILE = "cogniplan/v1/planner.proto"
TARGET = HERE / "cogniplan_client" / "_proto"
#: The grpcio-tools version the committed stubs come from (keep in step with pyproject.toml).
GRPCIO_TOOLS_VERSION = "1.85.4"
FILES = ("__init__.py", "planner_pb2.py", "planner_pb2.pyi", "planner_pb2_grpc.py")

INIT = '''"""Generated gRPC stubs for ``cogniplan.v1`` (do not edit; run ``clients/python/generate.py``)."""

from . import planner_pb2, planner_pb2_grpc

__all__ = ["planner_pb2", "planner_pb2_grpc"]
'''


def _fix(text: str) -> str:
    text = text.replace(
        "from cogniplan.v1 import planner_pb2 as", "from . import planner_pb2 as"
    )
    return text.replace(
        "generated code in cogniplan/v1/planner_pb2_grpc.py",
        "generated code in cogniplan_client/_proto/planner_pb2_grpc.py",
    )


def generate(out: Path, proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Writes the stubs into ``out`` (created if needed); returns the files written."""
    from grpc_tools import protoc  # imported here: only this script needs grpcio-tools

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        include = Path(protoc.__file__).resolve().parent / "_proto"
        args = [
            "grpc_tools.protoc",
            f"-I{proto_root}",
            f"-I{include}",
            f"--python_out={tmp}",
            f"--pyi_out={tmp}",
            f"--grpc_python_out={tmp}",
            PROTO_FILE,
        ]
        rc = protoc.main(args)
        if rc != 0:
            raise RuntimeError(f"protoc failed with exit code {rc} on {proto_root / PROTO_FILE}")
        gen = Path(tmp) / "cogniplan" / "v1"
        written = []
        for name in FILES[1:]:
            text = _fix((gen / name).read_text(encoding="utf-8"))
            (out / name).write_text(text, encoding="utf-8")
            written.append(out / name)
    (out / "__init__.py").write_text(INIT, encoding="utf-8")
    written.insert(0, out / "__init__.py")
    return written


def stale(committed: Path = TARGET) -> list[str]:
    """The stub files in ``committed`` that differ from a fresh regeneration (empty when current)."""
    with tempfile.TemporaryDirectory() as tmp:
        generate(Path(tmp))
        return [
            n
            for n in FILES
            if not (committed / n).exists() or not filecmp.cmp(Path(tmp) / n, committed / n, shallow=False)
        ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=TARGET, help="output folder (default: the package's _proto/)")
    ap.add_argument("--check", action="store_true", help="only check that the committed stubs are current")
    a = ap.parse_args(argv)
    try:
        import grpc_tools  # noqa: F401
        from importlib.metadata import version

        have = version("grpcio-tools")
    except ImportError:
        print("grpcio-tools is not installed: pip install 'grpcio-tools==%s'" % GRPCIO_TOOLS_VERSION, file=sys.stderr)
        return 2
    if have != GRPCIO_TOOLS_VERSION:
        print(
            f"warning: grpcio-tools {have} is installed; the committed stubs come from {GRPCIO_TOOLS_VERSION}",
            file=sys.stderr,
        )
    if a.check:
        bad = stale(a.out)
        if bad:
            print(f"stale stubs in {a.out}: {', '.join(bad)}; run {Path(__file__).name}", file=sys.stderr)
            return 1
        print("stubs are current")
        return 0
    for p in generate(a.out):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
