"""What the shift diagnostics cost: a method's run with and without its step trace, side by side.

    .venv/bin/python benchmarks/diagnostics.py [--config configs/paper.yaml] [--methods ...] [--rounds 2]

For each method, alternately: ``run_method(diagnose=False)`` (no trace) and
``run_method(diagnose=True)`` (the trace, then the events, holes, timelines
and excerpt computed from it), ``--rounds`` times each; then, once, the time
to draw the shift pictures. Prints the best time of each and their ratio.
The machine is shared and noisy: the ratio of runs made side by side is the number to read.
"""

from __future__ import annotations

import argparse
import io
import time

from fearfield_skrl.envs.maps import resolve_map
from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.diagnostics.events import find_shifts
from fearfield_skrl.experiment.diagnostics.figures import excerpt_of, plot_band, plot_shift_timeline, write_shift_gif
from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.experiment.running.run import run_method


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/paper.yaml")
    parser.add_argument("--methods", nargs="+")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    config = load_config(args.config, {"methods": args.methods})
    warm = load_config(args.config, {"trials": 1, "episodes": 2})
    for method in config.methods:  # compile every kernel (or load numba's cache)
        run_method(warm, method, progress=False)
    arrays = {}
    for method in config.methods:
        best = {False: float("inf"), True: float("inf")}
        for _ in range(args.rounds):
            for diagnose in (False, True):
                start = time.perf_counter()
                run = run_method(config, method, progress=False, diagnose=diagnose)
                best[diagnose] = min(best[diagnose], time.perf_counter() - start)
        arrays[method] = run.diagnostics.arrays
        print(
            f"{method:10s}: without {best[False]:6.2f} s, with diagnostics {best[True]:6.2f} s, "
            f"ratio {best[True] / best[False]:.3f}"
        )
    desc = resolve_map(config.env["desc"], None)
    shifts = [(s.index, s.episode) for s in find_shifts(EpisodeSchedule(config.env["schedule"]), config.episodes)]
    for name, draw in (
        ("shift_timeline.png", lambda target: plot_shift_timeline(arrays, shifts, target)),
        ("band.png", lambda target: plot_band(desc, *excerpt_of(arrays, 0, "band"), target)),
        ("shift.gif", lambda target: write_shift_gif(desc, *excerpt_of(arrays, 0, "excerpt"), target)),
    ):
        start = time.perf_counter()
        draw(io.BytesIO())
        print(f"{name:18s}: {time.perf_counter() - start:5.2f} s")


if __name__ == "__main__":
    main()
