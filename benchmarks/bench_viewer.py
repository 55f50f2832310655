"""How fast the viewer redraws with a cached spectrum: a slider move, a click, a mode change.

    python benchmarks/bench_viewer.py [--mesh nefertiti.obj] [--k 300] [--steps 40] [--window]

The viewer is made off-screen on the mesh with the spectrum computed once (``mhw.spectrum(mesh,
k)``, through the spectral cache) and driven by the callbacks the desktop widgets call: the
slider's ``set_log_t`` across its whole range, forth and back (``--steps`` positions), a click
(``pick``) at random vertices, and ``set_mode``/``set_kernel``. Each redraw is timed from the
call to the end of its render (the frame drawn off-screen by the same OpenGL as the window's;
software rendering on a machine without a GPU), as the window would show it: the refinement that follows when the
hand stops (the hybrid at small t) is timed apart, as is the spectral product alone (Φ (g ⊙ φ_c),
what one kernel row costs). The last line is ``redraw median N ms`` (the slider's, the goal is
N ≤ 100).

``--window`` also opens the real window (``mhw -v view``) on a virtual display (Xvfb, xdotool) and
drags the slider's knob as a hand does, one mouse move every 0.1 s, and reads the viewer's log
lines of the new states as they arrive. VTK draws the newest position when it is free, so one
frame may answer several moves: for each frame, the time since the oldest move it answers. That
includes X's delivery of the events and VTK's slider widget; it is printed as ``window: move to
redraw``, with the number of frames drawn for the 30 moves.
"""

from __future__ import annotations

import argparse
import math
import os
import queue
import subprocess
import sys
import threading
import time

import numpy as np

import mhw
from mhw.ui.camera import AZIMUTHS, ELEVATIONS, default_centre, default_view
from mhw.ui.saliency import vertex_saliency
from mhw.ui.viewer import Viewer
from mhw.ui.viewer.refine import REFINE_SECONDS


def timed(call) -> float:
    start = time.perf_counter()
    call()
    return 1e3 * (time.perf_counter() - start)


def summary(name: str, ms: list[float]) -> str:
    a = np.asarray(ms)
    return (f"{name:<34s} median {np.median(a):7.1f} ms   90 % {np.percentile(a, 90):7.1f} ms   "
            f"max {a.max():7.1f} ms")


def window_latency(path: str, k: int, moves: int = 30) -> list[float]:
    """ms from each xdotool move of the slider's knob to the state line the viewer logs for it."""
    read, write = os.pipe()
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as fh:
        env = {**os.environ, "DISPLAY": f":{fh.readline().strip()}", "MHW_PROGRESS": "0"}
    lines: queue.Queue = queue.Queue()
    viewer = subprocess.Popen([sys.executable, "-m", "mhw", "-v", "view", path, "-k", str(k)], env=env,
                              stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    threading.Thread(target=lambda: [lines.put((time.perf_counter(), line)) for line in viewer.stderr],
                     daemon=True).start()

    def xdotool(*a):
        return subprocess.run(["xdotool", *map(str, a)], env=env, capture_output=True, text=True).stdout

    def states_until(deadline):
        got = []
        while time.perf_counter() < deadline:
            try:
                when, line = lines.get(timeout=max(0.0, deadline - time.perf_counter()))
            except queue.Empty:
                break
            if "viewer: kernel=" in line:
                got.append(when)
        return got

    try:
        end = time.monotonic() + 300
        while not xdotool("search", "--onlyvisible", "--name", ".").split():
            if time.monotonic() > end or viewer.poll() is not None:
                raise SystemExit("the viewer's window did not open")
            time.sleep(0.5)
        end = time.perf_counter() + 30  # the first picture's refinement
        while time.perf_counter() < end:
            try:
                if "viewer: refined" in lines.get(timeout=1.0)[1]:
                    break
            except queue.Empty:
                pass
        wid = xdotool("search", "--onlyvisible", "--name", ".").split()[0]
        geo = dict(x.split("=") for x in xdotool("getwindowgeometry", "--shell", wid).split() if "=" in x)
        x0, y0, w, h = (int(geo[key]) for key in ("X", "Y", "WIDTH", "HEIGHT"))
        states_until(time.perf_counter() + 0.5)
        sy = int(y0 + 0.9 * h)
        shot = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"bench_viewer_{os.getpid()}.png")
        subprocess.run(["import", "-window", "root", shot], env=env, check=True)
        from PIL import Image

        row = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int16)[sy, int(x0 + 0.1 * w):int(x0 + 0.6 * w)]
        os.remove(shot)
        grey = (np.ptp(row, axis=1) < 8) & (row[:, 0] > 60) & (row[:, 0] < 150)  # the knob, as the test finds it
        if not grey.any():
            raise SystemExit("the slider's knob was not found on the screen")
        knob = x0 + 0.1 * w + np.flatnonzero(grey).mean()
        xdotool("mousemove", int(knob), sy, "mousedown", "1")
        sent, drawn = [], []
        for x in np.linspace(knob + 4, x0 + 0.55 * w, moves):
            sent.append(time.perf_counter())
            xdotool("mousemove", int(x), sy)
            drawn += states_until(sent[-1] + 0.1)  # a hand's pace
        drawn += states_until(time.perf_counter() + 1.0)
        xdotool("mouseup", "1")
        # VTK draws the newest position once it is free: each frame answers the moves since the last
        # one, and the oldest of them has waited longest
        latency, last = [], -np.inf
        for when in drawn:
            waiting = [s for s in sent if last < s < when]
            if waiting:
                latency.append(1e3 * (when - waiting[0]))
            last = when
        return latency
    finally:
        viewer.terminate()
        viewer.wait(10)
        xvfb.terminate()
        xvfb.wait(10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="nefertiti.obj")
    ap.add_argument("--k", type=int, default=300)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--window", action="store_true", help="also drag the slider of the real window (Xvfb)")
    args = ap.parse_args()
    import pyvista as pv

    pv.OFF_SCREEN = True
    folder = os.environ.get("MHW_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "shared",
                                                            "meshes")
    mesh = mhw.load_mesh(os.path.join(folder, args.mesh))
    start = time.perf_counter()
    s = mhw.spectrum(mesh, args.k)
    s.values  # noqa: B018 (solved or read from the cache)
    print(f"{args.mesh}: {mesh.n_vertices:,} vertices, {s.k} pairs ({s.meta.get('cache', 'computed')}) "
          f"in {time.perf_counter() - start:.1f} s")
    start = time.perf_counter()
    v = Viewer(mesh, spectrum=s, off_screen=True, refine_delay=REFINE_SECONDS)  # as mhw.view makes it
    v.add_widgets()  # off-screen no timer fires: the refinement is timed apart, by refine()
    v.plotter.show(auto_close=False)  # from now on each render draws (before it, pyvista skips them)
    lo, hi = v.t_range
    ready = time.perf_counter() - start
    print(f"viewer ready in {ready:.1f} s; slider t = {lo:.3g} … {hi:.3g}")
    camera_start = time.perf_counter()  # what the first picture's view and centre cost, alone
    saliency = vertex_saliency(mesh)
    direction, up = default_view(mesh, saliency=saliency)
    default_centre(mesh, direction, up, saliency=saliency)
    camera = time.perf_counter() - camera_start
    print(f"default view and centre ({len(ELEVATIONS) * AZIMUTHS} views) in {1e3 * camera:.0f} ms "
          f"({100 * camera / ready:.0f} % of the viewer's start)")

    frame = [timed(v.plotter.render) for _ in range(10)]  # the picture alone: OpenGL's part
    phi, lam = np.array(s.vectors), s.values
    product = [timed(lambda t=t: phi @ (mhw.mexican_hat(t)(lam).ravel() * phi[123]))
               for t in np.geomspace(*v.t_range, args.steps)]

    lo, hi = (math.log10(x) for x in v.t_range)
    path = np.concatenate([np.linspace(lo, hi, args.steps), np.linspace(hi, lo, args.steps)])
    slider, refine, pending = [], [], 0
    for x in path:
        slider.append(timed(lambda x=x: v.set_log_t(x)))
        pending += v.pending
    for x in np.linspace(lo, hi, 6):  # what the hand's stop costs afterwards
        v.set_log_t(x)
        if v.pending:
            refine.append(timed(v.refine))
    v.set_t(40.0)
    rng = np.random.default_rng(0)
    clicks = [timed(lambda c=int(c): v.pick(c)) for c in rng.integers(0, mesh.n_vertices, 20)]
    modes = []
    for _ in range(3):
        for mode in ("cwt", "curvature", "kernel"):
            modes.append(timed(lambda mode=mode: v.set_mode(mode)))
    kernels = [timed(v.cycle_kernel) for _ in range(6)]
    first_keypoints = timed(lambda: v.set_mode("keypoints"))
    keypoint_slider = [timed(lambda x=x: v.set_log_t(x)) for x in np.linspace(lo, hi, 10)]
    v.plotter.close()

    print(summary("spectral product alone (one row)", product))
    print(summary("a frame alone (the same scene)", frame))
    print(summary("slider, fast view", slider) + f"   ({pending} of {len(slider)} then refined)")
    if refine:
        print(summary("refinement when the hand stops", refine))
    print(summary("click (kernel mode)", clicks))
    print(summary("mode change", modes))
    print(summary("kernel change", kernels))
    print(f"{'first switch to keypoints':<34s} {first_keypoints:7.0f} ms (finds them)")
    print(summary("slider in keypoints mode", keypoint_slider))
    if args.window:
        moved = window_latency(os.path.join(folder, args.mesh), args.k)
        print(summary("window: move to redraw", moved) + f"   ({len(moved)} frames for 30 moves)")
    print(f"redraw median {np.median(slider):.0f} ms")


if __name__ == "__main__":
    main()
