"""The ``mhw`` command in a fresh process, without paying Python's and mhw's start-up for every run.

A test that runs the command line runs ``[*mhw_command(), ARGS...]`` where it would run the console script
``[.venv/bin/mhw, ARGS...]``. ``mhw_command()`` is a small client (the standard library only, started with
``python -S``) that hands its arguments, working folder, environment and its own stdin, stdout and
stderr to a server over a Unix socket, and exits as the command exited. The server (one per test
process, started on first use) has imported mhw and does nothing else. For each run it forks a
process that takes the client's file descriptors as 0, 1 and 2, its folder, environment and
``sys.argv``, and then does what the console script does, ``sys.exit(main())``, ending as CPython
ends a script (:func:`_exit_as_the_interpreter_would`): an exception that escapes ``main`` prints its
traceback and exits 1. So every run is still a process of its own (its own exit status and output
streams, no state shared with the test or with another run), forked from one that imported mhw once.

The console script itself is run as installed where that is the claim (``tests/ui/test_cli.py``'s
``--help``, ``tests/test_stop.py``'s signals, the wheel of ``tests/mesh/test_install.py``).

A client that is killed (a ``subprocess.run`` timeout) ends its command's process too: the process
that waits for the command watches the client's socket.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable
from pathlib import Path

#: the console script the command's process stands for (its ``sys.argv[0]``)
CONSOLE_SCRIPT = Path(sys.executable).with_name("mhw")

_CLIENT = Path(__file__).with_name("launcher_client.py")
_server: tuple[subprocess.Popen, Path] | None = None


def mhw_command() -> list[str]:
    """The argv prefix that runs ``mhw``: the client, connected to this process's server."""
    return [sys.executable, "-S", str(_CLIENT), str(_socket())]


def _socket() -> Path:
    global _server
    if _server is None or _server[0].poll() is not None:
        folder = Path(tempfile.mkdtemp(prefix="mhw-launcher-"))
        path = folder / "socket"
        server = subprocess.Popen([sys.executable, __file__, str(path), str(os.getpid())],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, env=dict(os.environ))
        assert server.stdout is not None
        if server.stdout.readline().strip() != b"ready":
            raise RuntimeError(f"the mhw launcher did not start (exit {server.wait()})")
        server.stdout.close()
        atexit.register(_stop_server, server, folder)
        _server = (server, path)
    return _server[1]


def _stop_server(server: subprocess.Popen, folder: Path) -> None:
    server.terminate()  # it removes its folder
    try:
        server.wait(timeout=10)
    except subprocess.TimeoutExpired:
        server.kill()
        shutil.rmtree(folder, ignore_errors=True)


# -- the server (run as a script: python launcher.py SOCKET PARENT_PID) ----------------------------

def _receive(conn: socket.socket) -> tuple[dict, list[int]]:
    """A request: its JSON (argv, cwd, env) and the client's three file descriptors."""
    head, fds, _, _ = socket.recv_fds(conn, 8, 3)
    (size,) = struct.unpack("!Q", head)
    data = b""
    while len(data) < size:
        chunk = conn.recv(size - len(data))
        if not chunk:
            raise EOFError("the client went away")
        data += chunk
    return json.loads(data), fds


def _wait_for(pid: int, conn: socket.socket) -> None:
    """Wait for the command's process; tell the client how it ended. If the client goes away first
    (killed by a timeout), kill the command."""
    import select

    pidfd = os.pidfd_open(pid)
    ready, _, _ = select.select([pidfd, conn], [], [])
    if pidfd not in ready:  # the client closed its end: it was killed
        os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    with contextlib.suppress(OSError):  # the client is gone
        conn.sendall(struct.pack("!i", os.waitstatus_to_exitcode(status)))


def _remove_and_exit(path: str) -> None:
    """The server's end (SIGTERM: from the test process, or as it ends): its socket and folder go."""
    folder = os.path.dirname(path)
    for name in os.listdir(folder):
        os.unlink(os.path.join(folder, name))
    os.rmdir(folder)
    os._exit(0)


def serve(path: str, parent: int) -> dict:
    """Accept requests until terminated. Returns only in a command's process, with its request."""
    from mhw import _stop

    _stop.tie_to_parent(parent, signal.SIGTERM)  # the test process's end ends this server, which cleans up
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(64)
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the waiting processes reap themselves
    signal.signal(signal.SIGTERM, lambda *_: _remove_and_exit(path))
    print("ready", flush=True)
    while True:
        conn, _ = listener.accept()
        if os.fork() != 0:
            conn.close()
            continue
        # the process that waits for one command
        listener.close()
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        try:
            request, fds = _receive(conn)
        except (OSError, EOFError, ValueError):
            os._exit(1)
        pid = os.fork()
        if pid == 0:  # the command's process
            conn.close()
            for target, fd in enumerate(fds):
                os.dup2(fd, target)
            for fd in fds:
                if fd > 2:
                    os.close(fd)
            return request
        for fd in fds:
            os.close(fd)
        _wait_for(pid, conn)
        os._exit(0)


def _become(request: dict) -> None:
    """Take the client's folder, environment and arguments, and the signal dispositions of a fresh
    process."""
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGCHLD):
        signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # SIGPIPE stays ignored, as CPython sets it
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    sys.argv = [str(CONSOLE_SCRIPT), *request["argv"]]


def _exit_as_the_interpreter_would(body: Callable[[], object]) -> None:
    """``sys.exit(body())`` as CPython ends a script: an escaping exception's traceback on stderr and
    status 1; SystemExit's code (None 0, an int itself, anything else printed, 1); then the non-daemon
    threads joined, the atexit functions run and the streams flushed; an escaping KeyboardInterrupt
    ends the process by SIGINT. What is skipped is the interpreter's teardown of every module, most of
    a short command's time once pyvista and VTK are imported, on which no output depends."""
    killed_by = None
    try:
        code = body()
    except SystemExit as stop:
        code = stop.code
    except KeyboardInterrupt:  # CPython ends by SIGINT then, so the caller sees the signal
        sys.excepthook(*sys.exc_info())
        code, killed_by = 1, signal.SIGINT
    except BaseException:
        sys.excepthook(*sys.exc_info())
        code = 1
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code & 0xFF
    else:
        print(code, file=sys.stderr)
        status = 1
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError) as error:  # as CPython: reported, and status 120
            print(f"Exception ignored in: {stream!r}", file=sys.__stderr__)
            traceback.print_exception(error, file=sys.__stderr__)
            status = 120
    if killed_by is not None:
        signal.signal(killed_by, signal.SIG_DFL)
        os.kill(os.getpid(), killed_by)
    os._exit(status)


if __name__ == "__main__":
    import pyvista  # noqa: F401  for the commands that draw

    import mhw.ui.cli  # what every run imports, once
    import mhw.ui.plot  # with pyvista: what the commands that draw import

    sys.stdout.flush()
    _become(serve(sys.argv[1], int(sys.argv[2])))
    _exit_as_the_interpreter_would(mhw.ui.cli.main)
