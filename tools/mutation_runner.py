#!/usr/bin/env python3
"""A fork server for mutation testing: a mutant's tests take a fraction of a second, but a
fresh interpreter spends most of a second importing numpy, scipy and pytest. The server
imports those once (never the plugin's own modules, which a mutant changes) and forks a child
per run, which imports the package from disk and runs pytest as `python -m pytest` would.

    serve SOCKET TIMEOUT      run by tools/mutation.py with the tests' interpreter
    run SOCKET PYTEST-ARGS…   cosmic-ray's test command: exits with pytest's status
"""
import os
import socket
import sys
from pathlib import Path

#: what the core modules and their tests import; nothing of street_asset_geotagger
PRELOAD = ("numpy", "scipy.spatial", "scipy.sparse", "scipy.sparse.csgraph", "scipy.optimize", "scipy.linalg",
           "pyproj", "pytest", "_pytest.python", "_pytest.assertion.rewrite")


def _child(conn, args, cwd, timeout):
    """Runs pytest on `args` with its output on `conn`; never returns."""
    import signal

    signal.alarm(int(timeout))  # a mutant that loops dies here (cosmic-ray only kills the client)
    os.dup2(conn.fileno(), 1)
    os.dup2(conn.fileno(), 2)
    os.chdir(cwd)
    sys.path.insert(0, cwd)  # as `python -m pytest` does
    sys.dont_write_bytecode = True  # a mutant must never leave (or meet) a stale .pyc:
    for stale in Path(cwd, "core", "__pycache__").glob("*.pyc"):  # a test's own subprocess may write one
        stale.unlink(missing_ok=True)
    import pytest

    try:
        code = int(pytest.main(args))
    except BaseException:  # noqa: BLE001 (any failure kills the mutant)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def serve(path, timeout):
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    if os.path.exists(path):
        os.unlink(path)
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(1)
    while True:
        conn, _ = server.accept()
        with conn, conn.makefile("rb") as request:
            cwd = request.readline().decode().rstrip("\n")
            args = [line.decode().rstrip("\n") for line in request]
            pid = os.fork()
            if pid == 0:
                server.close()
                _child(conn, args, cwd, timeout)
            _, status = os.waitpid(pid, 0)
            code = os.waitstatus_to_exitcode(status)
            conn.sendall(b"\n%d\n" % (code if 0 <= code < 256 else 1))


def run(path, args):
    client = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    client.connect(path)
    client.sendall(("\n".join([os.getcwd(), *args]) + "\n").encode())
    client.shutdown(socket.SHUT_WR)
    output = b""
    while chunk := client.recv(65536):
        output += chunk
    text, _, code = output.rstrip(b"\n").rpartition(b"\n")
    sys.stdout.write(text.decode(errors="replace") + "\n")
    return int(code) if code.strip().isdigit() else 1


if __name__ == "__main__":
    if sys.argv[1] == "serve":
        serve(sys.argv[2], float(sys.argv[3]))
    else:
        sys.exit(run(sys.argv[2], sys.argv[3:]))
