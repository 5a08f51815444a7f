"""Benchmark: ``srcdob run`` on the default study, old version against new, side by side.

Each run is a fresh interpreter (imports included) writing into its own temporary folder;
the variants alternate (interleaved repeats) and the report gives median, min, max and the
ratio of the medians.  Variants:

* ``old``: ``srcdob`` of the previous version (``--old PYTHON``, see ``_compare.py``);
* ``new``: ``srcdob`` of this environment;
* ``new+FigureFiles`` (with ``--figures``): this environment with the analyse and simulate
  stages staging their figures through :class:`srcdob.reports.figures.FigureFiles` (drawn by
  the worker process while the stage computes), as the pipeline would call it — patched in
  for the benchmark because the commands do not call it yet.

Wall time is what the user waits for; the CPU time of the run's processes (the figure worker
included) is reported too, as it is less sensitive to other jobs on a shared machine (but
counts parallel work in full).  Every run's output tree is compared, file by file, with the
first ``old`` run's (``--check`` on by default): a difference is reported and fails the
benchmark.

Run: ``python benchmarks/bench_run.py [--repeats 5] [--figures] [--old PYTHON]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from _compare import add_old_argument, interleave, load, report

# the analyse and simulate stages with deferred figures, as `with staged_output(...) as stage,
# FigureFiles(stage) as figures: figures.add(...)` would do (the wait at the stage's commit)
_WITH_FIGURE_FILES = """
import sys
import srcdob.commands.analyse as analyse
import srcdob.commands.simulate as simulate
import srcdob.io as io
from srcdob.reports.figures import FigureFiles
deferred = {}
def figure_files(stage, stem, fig, formats):
    deferred.setdefault(id(stage), FigureFiles(stage)).add(stem, fig, formats)
commit = io.StagedOutput.commit
def commit_after_figures(self):
    figures = deferred.pop(id(self), None)
    if figures is not None:
        figures.wait()
    return commit(self)
io.StagedOutput.commit = commit_after_figures
analyse.figure_files = simulate.figure_files = figure_files
from srcdob.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_old_argument(parser)
    parser.add_argument("--figures", action="store_true", help="also time new+FigureFiles")
    parser.add_argument("--no-check", dest="check", action="store_false")
    args = parser.parse_args()
    old_bin = Path(args.old).with_name("srcdob")
    new_bin = Path(sys.executable).with_name("srcdob")
    commands = {
        "old": [str(old_bin), "run"],
        "new": [str(new_bin), "run"],
    }
    if args.figures:
        commands["new+FigureFiles"] = [sys.executable, "-c", _WITH_FIGURE_FILES, "run"]
    reference: dict[str, bytes] = {}
    differences: list[str] = []
    cpu: dict[str, list[float]] = {label: [] for label in commands}

    def timed(label: str) -> list[float]:
        with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
            out = Path(tmp) / "results"
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            done = subprocess.run(
                [*commands[label], "--out", str(out)],
                capture_output=True,
                check=False,
                cwd=tmp,
                env={**os.environ, "MPLBACKEND": "Agg"},
            )
            elapsed = time.perf_counter() - start
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[label].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            if done.returncode != 0:
                raise SystemExit(f"{label}: exit {done.returncode}\n{done.stderr.decode()[-3000:]}")
            if args.check:
                tree = _tree(out)
                if not reference:
                    reference.update(tree)
                elif tree != reference:
                    bad = sorted(
                        k for k in reference.keys() | tree.keys() if reference.get(k) != tree.get(k)
                    )
                    differences.append(f"{label}: {len(bad)} files differ, e.g. {bad[:5]}")
        return [elapsed]

    print(f"srcdob run (default study), {args.repeats} interleaved repeats; {load()}")
    variants = {label: partial(timed, label) for label in commands}
    samples = interleave(variants, args.repeats)
    report("wall time of `srcdob run --out DIR` (fresh interpreter each):", samples, "old")
    report("CPU time (user + system, the run's processes together):", cpu, "old")
    print(f"after: {load()}")
    if args.check:
        print("outputs: " + ("; ".join(differences) if differences else "every run byte-identical"))
    return 1 if differences else 0


if __name__ == "__main__":
    raise SystemExit(main())
