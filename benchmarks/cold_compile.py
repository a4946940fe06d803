"""Where a cold compile goes: ``fearfield-compile``'s warm-up into an empty ``NUMBA_CACHE_DIR``, timed per kernel.

    .venv/bin/python benchmarks/cold_compile.py [--config configs/paper.yaml] [--top 25] [--rounds 1] [--passes 10]

Each round runs the warm-up (:func:`fearfield_skrl.cli.compile.warm_up`, what ``make compile`` and a first
``fearfield-reproduce`` run) in a fresh child process whose ``NUMBA_CACHE_DIR`` is a new empty folder, and prints
the round's wall time, how many kernel signatures compiled, the kernels that took the most time of their own
(a caller's time without its callees' compiles), the kernels compiled for more than one signature, and the
time by compiler pass and function (numba's ``numba:run_pass`` events: type inference, lowering to LLVM, and so
on; summed over the functions of one name, and a caller's type inference holds its callees' compiles).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

CHILD = r"""
import io, json, sys, time
from collections import defaultdict
from numba.core import event

class Timer(event.Listener):
    def __init__(self):
        self.stack, self.kernels, self.passes = [], [], defaultdict(float)
    def on_start(self, ev):
        self.stack.append([time.perf_counter(), 0.0])
    def on_end(self, ev):
        start, children = self.stack.pop()
        took = time.perf_counter() - start
        if self.stack:
            self.stack[-1][1] += took
        function = getattr(ev.data.get("dispatcher"), "py_func", None)
        name = f"{getattr(function, '__module__', '?')}.{getattr(function, '__qualname__', '?')}"
        self.kernels.append((name, took, took - children))

class PassTimer(event.Listener):
    def __init__(self, totals):
        self.totals, self.started = totals, {}
    def on_start(self, ev):
        self.started[ev.data["name"]] = time.perf_counter()
    def on_end(self, ev):
        name = ev.data["name"]
        self.totals[name] += time.perf_counter() - self.started.pop(name)

timer = Timer()
event.register("numba:compile", timer)
event.register("numba:run_pass", PassTimer(timer.passes))
start = time.perf_counter()
from fearfield_skrl.cli.compile import warm_up
from fearfield_skrl.experiment.running.config import load_config
imported = time.perf_counter() - start
warm_up(load_config(sys.argv[1]), stream=io.StringIO())  # its progress lines are not timed output
json.dump({"wall": time.perf_counter() - start, "import": imported, "kernels": timer.kernels,
           "passes": timer.passes}, sys.stdout)
"""


def one_round(config: Path) -> dict:
    """The warm-up's timings in a child process on an empty cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, "-c", CHILD, str(config)], env=env, check=True, capture_output=True,
                             text=True).stdout  # fmt: skip
    return json.loads(out)


def report(result: dict, top: int, passes: int) -> None:
    ours = [(name, took, own) for name, took, own in result["kernels"] if name.startswith("fearfield_skrl")]
    own_time: dict[str, float] = defaultdict(float)
    signatures: dict[str, int] = defaultdict(int)
    for name, _, own in ours:
        own_time[name] += own
        signatures[name] += 1
    others = sum(own for name, _, own in result["kernels"] if name not in own_time)
    print(f"wall {result['wall']:.1f} s (imports {result['import']:.1f} s); {len(ours)} signatures of "
          f"{len(own_time)} kernels, own compile time {sum(own_time.values()):.1f} s; "
          f"other packages' compiles {others:.1f} s")  # fmt: skip
    print(f"\nthe {top} kernels with the most compile time of their own:")
    for name, seconds in sorted(own_time.items(), key=lambda item: -item[1])[:top]:
        print(f"  {seconds:6.2f} s  {signatures[name]} sig  {name.removeprefix('fearfield_skrl.')}")
    several = {name: count for name, count in signatures.items() if count > 1}
    print(f"\nkernels compiled for more than one signature: {len(several)}")
    for name, count in sorted(several.items(), key=lambda item: -item[1]):
        print(f"  {count} sig  {own_time[name]:6.2f} s  {name.removeprefix('fearfield_skrl.')}")
    print("\ntime by compiler pass (all packages):")
    for name, seconds in sorted(result["passes"].items(), key=lambda item: -item[1])[:passes]:
        print(f"  {seconds:6.2f} s  {name}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=Path("configs/paper.yaml"))
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--passes", type=int, default=10, help="how many compiler passes to list")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} at {time.strftime('%H:%M:%S')}")
    for round_ in range(args.rounds):
        print(f"\n== round {round_ + 1}")
        report(one_round(args.config), args.top, args.passes)


if __name__ == "__main__":
    main()
