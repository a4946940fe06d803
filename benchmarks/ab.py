"""A benchmark run on two revisions of the package side by side, interleaved, in one run: before/after ratios.

    .venv/bin/python benchmarks/ab.py --base <git revision> [--rounds 3] -- benchmarks/agent_step.py [args]

The base revision is built as a wheel (``git archive``, ``pip wheel --no-deps``) into a temporary folder
that is put first on ``PYTHONPATH``; its run is the base revision's copy of the benchmark script (which
must take the same arguments), importing the base package, and this tree's run is this tree's script.
Rounds alternate base and this tree, so load on the machine hits both alike. Every output line
``label: number ...`` is collected; the best of the rounds is printed per label, with the ratio this
tree / base (for rates, above 1 is faster; for times, below 1).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
LINE = re.compile(r"^\s*(?P<label>[^:]+?)\s*:\s*(?P<value>[\d,]+(?:\.\d+)?)\s*(?P<unit>[^(]*?)\s*(?:\(|$)")


def build_base(revision: str, folder: pathlib.Path) -> pathlib.Path:
    """The package at ``revision``, installed (no dependencies) into ``folder/site``; its source in
    ``folder/source``."""
    source, wheels, site = folder / "source", folder / "wheels", folder / "site"
    source.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(source)], input=archive.stdout, check=True)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(source)], check=True)
    wheel = next(wheels.glob("*.whl"))
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)], check=True)
    return site


def built(revision: str, folder: pathlib.Path, script: list[str]) -> tuple[list[str], str]:
    """The revision's copy of the benchmark command, and the folder its package is installed in."""
    site = build_base(revision, folder)
    return [str(folder / "source" / script[0]), *script[1:]], str(site)


def run(script: list[str], pythonpath: str | None) -> dict[str, tuple[float, str]]:
    """Run the benchmark once; its ``label: number unit`` lines."""
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [pythonpath, env.get("PYTHONPATH")]))
    output = subprocess.run([sys.executable, *script], env=env, check=True, capture_output=True, text=True).stdout
    print(output, end="", flush=True)
    readings = {}
    for line in output.splitlines():
        match = LINE.match(line)
        if match:
            readings[match["label"]] = (float(match["value"].replace(",", "")), match["unit"])
    return readings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the git revision to compare against")
    parser.add_argument("--new", help="a git revision to run instead of this tree (built like the base)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--lower-is-better", action="store_true", help="the numbers are times, not rates")
    parser.add_argument("script", nargs=argparse.REMAINDER, help="-- the benchmark script and its arguments")
    args = parser.parse_args()
    script = args.script[1:] if args.script[:1] == ["--"] else args.script
    if not script:
        parser.error("give the benchmark script after --")
    best = max if not args.lower_is_better else min
    results: dict[str, dict[str, float]] = {"base": {}, "this tree": {}}
    units: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as base_folder, tempfile.TemporaryDirectory() as new_folder:
        runs = [("base", *built(args.base, pathlib.Path(base_folder), script))]
        runs.append(
            ("this tree", script, None)
            if args.new is None
            else ("this tree", *built(args.new, pathlib.Path(new_folder), script))
        )
        for round_index in range(args.rounds):
            for name, command, pythonpath in runs:
                print(f"--- round {round_index + 1}, {name}", flush=True)
                for label, (value, unit) in run(command, pythonpath).items():
                    previous = results[name].get(label)
                    results[name][label] = value if previous is None else best(previous, value)
                    units[label] = unit
    print(f"\nbest of {args.rounds} rounds, base = {args.base}, this tree = {args.new or 'the work tree'}")
    for label, base_value in results["base"].items():
        value = results["this tree"].get(label)
        if value is not None:
            unit = units[label]
            print(
                f"{label:24s}: base {base_value:12,.2f} {unit}  this tree {value:12,.2f} {unit}  "
                f"ratio {value / base_value:.3f}"
            )


if __name__ == "__main__":
    main()
