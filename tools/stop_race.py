"""Ctrl-C at random moments of an eigen-solve's slices, many times: hangs, orphans and leftovers counted.

    PYTHONPATH=$PWD python tools/stop_race.py --runs 30            # SIGINT to the group, as a terminal
    PYTHONPATH=$PWD python tools/stop_race.py --runs 30 --signal TERM --main-only

Each run starts ``mhw eigen MESH -k K -o t.npz --no-cache`` in a fresh folder (in a session of its own),
waits until its slicing workers compute, waits a random time up to ``--spread`` seconds more (so that
the signal falls anywhere in a slice, between slices, or in the stitching), and sends the signal. It
counts a run as

- a hang: the command has not ended ``--hang`` seconds after the signal (it is then killed);
- an orphan: a process of the command's tree (recorded just before the signal) alive 2 s after the
  command ended;
- a leftover: a temporary file (``.tmp`` in its name) in the folder after the command;
- a wrong status: an exit status other than 128 + the signal (or 0, had the solve finished first).

Not a test (30 solves take minutes); tests/test_stop.py checks each case once.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

OUTLIVE = 2.0


def one_run(mesh: Path, k: int, sig: int, main_only: bool, spread: float, hang: float, rng) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="mhw-stop-race-"))
    env = {**os.environ, "MHW_PROGRESS": "0"}
    env.pop("MHW_WORKERS", None)
    proc = subprocess.Popen([sys.executable, "-m", "mhw", "eigen", str(mesh), "-k", str(k), "-o", "t.npz",
                             "--no-cache"], cwd=folder, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    main = psutil.Process(proc.pid)
    while proc.poll() is None:
        busy = [c for c in main.children() if c.is_running() and c.cpu_times().user > 0.1]
        if len(busy) >= 2:
            break
        time.sleep(0.02)
    time.sleep(rng.uniform(0.0, spread))
    tree = [main] + (main.children(recursive=True) if proc.poll() is None else [])
    sent = time.perf_counter()
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, sig) if main_only else os.killpg(proc.pid, sig)
    hung = False
    try:  # the main process, not its pipe: an orphaned worker holds the pipe open
        proc.wait(timeout=hang)
    except subprocess.TimeoutExpired:
        hung = True
        main.kill()
        proc.wait()
    ended = time.perf_counter() - sent
    _, alive = psutil.wait_procs(tree[1:], timeout=OUTLIVE)
    alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    for p in alive:
        p.kill()
    gone = time.perf_counter() - sent
    stderr = proc.stderr.read()
    left = [p.name for p in folder.iterdir() if ".tmp" in p.name]
    for p in folder.iterdir():
        p.unlink()
    folder.rmdir()
    return {"hung": hung, "orphans": len(alive), "leftovers": len(left), "status": proc.returncode,
            "ended": ended, "gone": gone, "workers": len(tree) - 1, "traceback": "Traceback" in stderr}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--mesh", default=None, help="default: nefertiti.obj of the shared meshes")
    ap.add_argument("-k", type=int, default=600)
    ap.add_argument("--signal", default="INT", choices=("INT", "TERM", "HUP"))
    ap.add_argument("--main-only", action="store_true", help="to the main process alone, not its group")
    ap.add_argument("--spread", type=float, default=3.0, help="seconds of random delay after the workers start")
    ap.add_argument("--hang", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=34)
    args = ap.parse_args()
    import mhw

    for s in (signal.SIGINT, signal.SIGHUP):  # started in a shell's background (or nohup): the commands
        if signal.getsignal(s) is signal.SIG_IGN:  # would inherit the signal ignored, and keep it so
            signal.signal(s, signal.SIG_DFL)

    mesh = Path(args.mesh) if args.mesh else mhw.data.data_dir() / "nefertiti.obj"
    sig = getattr(signal, f"SIG{args.signal}")
    rng = random.Random(args.seed)
    rows = []
    for i in range(args.runs):
        r = one_run(mesh, args.k, sig, args.main_only, args.spread, args.hang, rng)
        rows.append(r)
        print(f"{i + 1:3d}: status {r['status']}, ended {r['ended']:.2f} s after the signal, all gone "
              f"{r['gone']:.2f} s, workers {r['workers']}, orphans {r['orphans']}, leftovers {r['leftovers']}"
              f"{', HUNG' if r['hung'] else ''}{', traceback' if r['traceback'] else ''}", flush=True)
    wrong = sum(r["status"] not in (128 + sig, 0) for r in rows)
    print(f"{args.runs} runs, SIG{args.signal} to the {'main process' if args.main_only else 'group'}: "
          f"{sum(r['hung'] for r in rows)} hangs, {sum(r['orphans'] > 0 for r in rows)} runs with orphans, "
          f"{sum(r['leftovers'] > 0 for r in rows)} with leftovers, {wrong} wrong statuses, "
          f"{sum(r['traceback'] for r in rows)} tracebacks, {sum(r['status'] == 0 for r in rows)} finished first; "
          f"command ended at most {max(r['ended'] for r in rows):.2f} s after the signal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
