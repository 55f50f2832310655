"""The client of tests/launcher.py: ``python -S launcher_client.py SOCKET ARGS...`` runs ``mhw ARGS...``
in a process forked by the launcher's server, on this process's stdin, stdout and stderr, in its
folder and environment, and exits as that command exited (killed by a signal: by the same signal)."""

import json
import os
import signal
import socket
import struct
import sys


def main() -> None:
    path, argv = sys.argv[1], sys.argv[2:]
    request = json.dumps({"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ)}).encode()
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.connect(path)
        socket.send_fds(conn, [struct.pack("!Q", len(request))], [0, 1, 2])
        conn.sendall(request)
        status = b""
        while len(status) < 4:
            chunk = conn.recv(4 - len(status))
            if not chunk:
                sys.stderr.write("launcher_client: the launcher went away\n")
                os._exit(125)
            status += chunk
    (code,) = struct.unpack("!i", status)
    if code < 0:  # killed by signal -code: end the same way
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    os._exit(code)


if __name__ == "__main__":
    main()
