"""The tests' way of running the command line against the console script, side by side (issue 38).

    python benchmarks/bench_launcher.py [--repeat 10]

Runs ``mhw --help``, a command refused before any work (``mhw cwt MESH`` without ``--scales``) and
a small solve (``mhw eigen data/sphere.obj -k 20 --no-cache``), alternating between the installed
console script and ``tests/launcher.py``'s forked processes, ``--repeat`` times each. Printed: the
median seconds of each, their ratio, and whether the two gave the same exit status and stderr.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from launcher import CONSOLE_SCRIPT, mhw_command  # noqa: E402  (tests/ is not a package)


def timed(argv: list[str], cwd: str) -> tuple[float, subprocess.CompletedProcess]:
    start = time.perf_counter()
    r = subprocess.run(argv, capture_output=True, text=True, cwd=cwd, env=dict(os.environ, MHW_PROGRESS="0"))
    return time.perf_counter() - start, r


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    sphere = str(REPO / "data" / "sphere.obj")
    cases = {"--help": ["--help"], "refused": ["cwt", sphere],
             "eigen k=20": ["eigen", sphere, "-k", "20", "--no-cache", "-o", "e.npz", "--force"]}
    mhw_command()  # the server starts once, outside the timings
    print(f"{'command':12} {'console script':>15} {'launcher':>10} {'ratio':>7}  same status and stderr")
    with tempfile.TemporaryDirectory() as work:
        for name, argv in cases.items():
            script, launched, same = [], [], True
            for _ in range(args.repeat):
                t1, r1 = timed([str(CONSOLE_SCRIPT), *argv], work)
                t2, r2 = timed([*mhw_command(), *argv], work)
                script.append(t1)
                launched.append(t2)
                same &= r1.returncode == r2.returncode and r1.stderr == r2.stderr
            a, b = statistics.median(script), statistics.median(launched)
            print(f"{name:12} {a:14.3f}s {b:9.3f}s {a / b:6.1f}x  {same}")


if __name__ == "__main__":
    main()
