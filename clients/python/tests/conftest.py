"""Fixtures: real cogniplan servers on free loopback ports.

The server binary comes from ``$COGNIPLAN_BIN`` (default ``target/debug/cogniplan`` of the
repository). It is copied to a temporary file first, so a rebuild of the original during the run
cannot pull the binary out from under the servers. Each server's log is kept in the pytest temp
folder and its tail is printed when it fails to start.
"""

from __future__ import annotations

import asyncio
import inspect
import os
import shutil
import socket
import stat
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, List

import pytest
import requests

import cogniplan_client as cc

HERE = Path(__file__).resolve().parent
PKG = HERE.parent
REPO = PKG.parent.parent


def binary_path() -> Path:
    p = Path(os.environ.get("COGNIPLAN_BIN") or (REPO / "target" / "debug" / "cogniplan"))
    return p if p.is_absolute() else (Path.cwd() / p)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    proc: subprocess.Popen
    grpc_port: int
    http_port: int
    log: Path

    @property
    def grpc(self) -> str:
        return f"127.0.0.1:{self.grpc_port}"

    @property
    def http(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    def log_tail(self, n: int = 40) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return "(no log)"

    def readyz(self) -> "tuple[int, str]":
        r = requests.get(self.http + "/readyz", timeout=10)
        return r.status_code, r.text.strip()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)


@pytest.fixture(scope="session")
def server_binary(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    src = binary_path()
    deadline = time.time() + 120
    while not src.exists() and time.time() < deadline and os.environ.get("COGNIPLAN_WAIT_BIN") == "1":
        time.sleep(5)
    if not src.exists():
        pytest.fail(
            f"no cogniplan server binary at {src}: build it (cargo build) or set COGNIPLAN_BIN", pytrace=False
        )
    dst = tmp_path_factory.mktemp("bin") / "cogniplan"
    for _ in range(5):  # the original may be mid-rewrite by a concurrent build
        try:
            shutil.copy2(src, dst)
            break
        except OSError:
            time.sleep(2)
    dst.chmod(dst.stat().st_mode | stat.S_IXUSR)
    yield dst
    dst.unlink(missing_ok=True)  # a few hundred MB; pytest keeps its temp folders


def start_server(binary: Path, folder: Path, *args: str, models: bool = False, timeout: float = 60.0) -> Server:
    """Starts ``cogniplan serve`` on free ports; waits until both front ends answer."""
    gp, hp = free_port(), free_port()
    while hp == gp:
        hp = free_port()
    log = folder / f"server-{gp}.log"
    cmd = [str(binary), "serve", "--grpc", f"127.0.0.1:{gp}", "--http", f"127.0.0.1:{hp}", *args]
    if not models:
        cmd.append("--no-models")
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "info")
    # cwd = the repository, where the server looks for ONNX Runtime in .ort/.
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=log.open("wb"), stderr=subprocess.STDOUT, env=env)
    srv = Server(proc, gp, hp, log)
    t0 = time.time()
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited with {proc.returncode}: {' '.join(cmd)}\n{srv.log_tail()}")
        try:
            if requests.get(srv.http + "/healthz", timeout=2).status_code == 200:
                break
        except requests.RequestException:
            pass
        if time.time() - t0 > timeout:
            srv.stop()
            raise RuntimeError(f"the server did not answer /healthz within {timeout} s\n{srv.log_tail()}")
        time.sleep(0.1)
    with cc.Client(srv.grpc) as c:
        c.wait_ready(timeout=max(1.0, timeout - (time.time() - t0)))
    return srv


@pytest.fixture(scope="session")
def server(server_binary: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A server without models (classic planners and the simulator)."""
    srv = start_server(server_binary, tmp_path_factory.mktemp("server"))
    yield srv
    srv.stop()


@pytest.fixture(scope="session")
def model_server(server_binary: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A server that loads the generator model (embedded, or ``$COGNIPLAN_MODELS``); the tests
    using it are skipped when its ``/readyz`` is not 200."""
    srv = start_server(server_binary, tmp_path_factory.mktemp("model-server"), models=True)
    try:
        code, text = srv.readyz()
        if code != 200:
            pytest.skip(f"the server's generator model is not loaded (/readyz {code}: {text})")
        yield srv
    finally:
        srv.stop()


@pytest.fixture(scope="session")
def start(server_binary: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., Server]]:
    """Starts extra servers with given flags (stopped at the end of the session)."""
    started: List[Server] = []

    def go(*args: str) -> Server:
        srv = start_server(server_binary, tmp_path_factory.mktemp("extra"), *args)
        started.append(srv)
        return srv

    yield go
    for s in started:
        s.stop()


# ------------------------------------------------------------------------------- transports


class _Sync:
    """Runs an async object's coroutine methods on one event loop, so the asyncio client can go
    through the same tests as the blocking ones."""

    def __init__(self, obj: Any, loop: asyncio.AbstractEventLoop) -> None:
        self._obj = obj
        self._loop = loop

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._obj, name)
        if inspect.iscoroutinefunction(attr):
            return lambda *a, **k: self._loop.run_until_complete(attr(*a, **k))
        if name == "stream":
            return lambda *a, **k: _Sync(attr(*a, **k), self._loop)
        if name == "simulator":
            return _Sync(attr, self._loop)
        return attr

    def __enter__(self) -> "_Sync":
        return self

    def __exit__(self, *exc: Any) -> None:
        self._loop.run_until_complete(self._obj.close())


class AioAdapter(_Sync):
    def __init__(self, target: str) -> None:
        loop = asyncio.new_event_loop()

        async def make() -> cc.AsyncClient:
            return cc.AsyncClient(target)

        super().__init__(loop.run_until_complete(make()), loop)

    def close(self) -> None:
        self._loop.run_until_complete(self._obj.close())
        self._loop.close()


def make_client(kind: str, srv: Server) -> Any:
    return make_client_at(kind, srv.grpc, srv.http)


def make_client_at(kind: str, grpc_target: str, http_url: str) -> Any:
    """A client of one transport ("grpc", "aio" through a blocking adapter, "http")."""
    if kind == "grpc":
        return cc.Client(grpc_target)
    if kind == "http":
        return cc.HttpClient(http_url)
    if kind == "aio":
        return AioAdapter(grpc_target)
    raise ValueError(kind)


@pytest.fixture(params=["grpc", "aio", "http"])
def client(request: pytest.FixtureRequest, server: Server) -> Iterator[Any]:
    """Each of the three clients in turn (the asyncio one through a blocking adapter)."""
    c = make_client(request.param, server)
    c.transport = request.param
    yield c
    c.close()


@pytest.fixture()
def grpc_client(server: Server) -> Iterator[cc.Client]:
    with cc.Client(server.grpc) as c:
        yield c


@pytest.fixture()
def http_client(server: Server) -> Iterator[cc.HttpClient]:
    with cc.HttpClient(server.http) as c:
        yield c


def belief_of_episode(c: Any, seed: int = 3, kind: str = "room") -> "tuple[cc.Grid, tuple[float, float], str]":
    """A real partial belief (the simulator's, after reset) and the robot's pose on it; the
    session is closed again."""
    r = c.simulator.reset(kind, seed=seed)
    try:
        o = c.simulator.observe(r.session, belief=True)
    finally:
        c.simulator.close(r.session)
    assert o.belief is not None
    return o.belief, o.belief.centre_of(*o.state.robot), r.session


@pytest.fixture(scope="session")
def belief(server: Server) -> "tuple[cc.Grid, tuple[float, float]]":
    with cc.Client(server.grpc) as c:
        g, pose, _ = belief_of_episode(c)
    return g, pose


def unused_target() -> str:
    return f"127.0.0.1:{free_port()}"

