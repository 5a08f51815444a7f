"""Benchmark: ``srcdob run`` on the default study, old version against new, side by side.

Each run is a fresh interpreter (imports included) writing into its own temporary folder;
the variants alternate (interleaved repeats) and the report gives median, min, max and the
ratio of the medians.  Variants:

* ``old``: ``srcdob`` of the previous version (:mod:`_compare`: ``BASE_PYTHON`` names its
  interpreter, default ``/work/venv-base/bin/python``);
* ``new``: ``srcdob`` of this environment.

Wall time is what the user waits for; the CPU time of the run's processes is reported
too, as it is less sensitive to other jobs on a shared machine (but
counts parallel work in full).  Output trees are compared file by file (but for the report's
files, which hold the date and the ``--out`` folder): the runs of the new
variants with each other (and with ``--reference DIR``, e.g. the outputs of the version this
one must reproduce) — a difference fails the benchmark — and, for information, old with new.

Run: ``python benchmarks/bench_run.py [--repeats 5] [--reference DIR]``.

``--floor``: the run against its import floor (issue 21): in fresh interpreters, interleaved,
``srcdob run`` in-process (CPU of the whole process, imports included, and CPU per stage from
the stage display's start and end) and a fresh ``python`` importing exactly the modules of the
third-party libraries that run loaded (every module in ``sys.modules`` at its end that belongs
to neither the standard library nor srcdob, in the order loaded); median CPU, the ratio
run / floor, and each stage's share.
``python benchmarks/bench_run.py --floor [--repeats 3]``.

``--parts``: where the run's CPU goes by kind of work, this version only (fresh interpreters,
median of ``--repeats``): inside IPOPT (every call of a ``casadi.nlpsol`` solver), inside
Clarabel (cvxpy's ``solve_via_data``), inside matplotlib's ``savefig`` (per format), inside
scipy's FFTs, and the rest; each part timed with ``time.process_time`` where it is entered
from outside every other part. With the import floor, it bounds from below what the run can
cost while it does the same solves and draws the same figures.
``python benchmarks/bench_run.py --parts [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _compare import interpreters, run_worker

# files that record when and with which --out the run was made (the report stage's)
_VARIABLE = ("report.html", "report.pdf", "report/report.json")


def _tree(root: Path) -> dict[str, bytes]:
    files = {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    return {name: data for name, data in files.items() if name not in _VARIABLE}


def _differ(a: dict[str, bytes], b: dict[str, bytes]) -> list[str]:
    return sorted(name for name in a.keys() | b.keys() if a.get(name) != b.get(name))


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def _report(title: str, samples: dict[str, list[float]]) -> None:
    print(title)
    base = statistics.median(samples["old"]) if samples.get("old") else None
    for name, times in samples.items():
        median = statistics.median(times)
        ratio = f"   new/old {median / base:5.2f}" if base else ""
        print(
            f"  {name:<20} median {median:7.2f} s   min {min(times):7.2f}   "
            f"max {max(times):7.2f}   n={len(times)}{ratio}"
        )


def worker_run() -> None:
    """``--worker run``: ``srcdob run`` in this process, its CPU per stage and in all, and the
    third-party libraries it loaded (one JSON line)."""
    import json

    from srcdob.cli import main as cli
    from srcdob.commands import run as run_command

    marks: list[tuple[str, float]] = []
    base = getattr(run_command, "StageDisplay")  # noqa: B009 (the class the command uses)

    class Timed(base):  # type: ignore[misc, valid-type]
        def started(self, stage: str) -> None:
            marks.append((f"start {stage}", time.process_time()))
            super().started(stage)

        def finished(self, stage: str, result: object = None) -> None:
            super().finished(stage, result)
            marks.append((f"end {stage}", time.process_time()))

    setattr(run_command, "StageDisplay", Timed)  # noqa: B010
    start = time.process_time()
    with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
        code = cli(["run", "--out", str(Path(tmp) / "results"), "--quiet"])
    end = time.process_time()
    usage = resource.getrusage(resource.RUSAGE_SELF)
    stages: dict[str, float] = {}
    opened: dict[str, float] = {}
    for mark, at in marks:
        kind, stage = mark.split(" ", 1)
        if kind == "start":
            opened[stage] = at
        elif stage in opened:
            stages[stage] = stages.get(stage, 0.0) + at - opened.pop(stage)
    last = marks[-1][1] if marks else start
    stages["report (after the last stage)"] = end - last
    stages["imports and set-up (before the first stage)"] = (marks[0][1] if marks else end) - 0.0
    # every module of a third-party library the run loaded, in the order it was loaded
    modules = [
        name
        for name in sys.modules
        if not name.startswith("_")
        and name.split(".")[0] not in sys.stdlib_module_names
        and name.split(".")[0] != "srcdob"
    ]
    print(
        json.dumps(
            {
                "code": code,
                "cpu": usage.ru_utime + usage.ru_stime,
                "run_cpu": end - start,
                "stages": stages,
                "modules": modules,
            }
        )
    )


def worker_parts() -> None:
    """``--worker parts``: ``srcdob run`` in this process with the parts of the module
    docstring timed (one JSON line: CPU per part, the whole process's CPU)."""
    import json

    import casadi
    import matplotlib.figure
    import scipy.fft
    from cvxpy.reductions.solvers.conic_solvers import clarabel_conif

    from srcdob.cli import main as cli

    parts: dict[str, float] = {}
    inside: list[str] = []

    def timed(part: str, call: Any, *args: Any, **kwargs: Any) -> Any:
        if inside:  # already counted by the part it is called from
            return call(*args, **kwargs)
        inside.append(part)
        start = time.process_time()
        try:
            return call(*args, **kwargs)
        finally:
            parts[part] = parts.get(part, 0.0) + time.process_time() - start
            inside.pop()

    function_call = casadi.Function.__call__

    def casadi_call(self: Any, *args: Any, **kwargs: Any) -> Any:
        if not self.is_a("Nlpsol"):
            return function_call(self, *args, **kwargs)
        return timed("IPOPT (casadi nlpsol calls)", function_call, self, *args, **kwargs)

    solve_via_data = clarabel_conif.CLARABEL.solve_via_data

    def clarabel(self: Any, *args: Any, **kwargs: Any) -> Any:
        return timed("Clarabel (cvxpy solve_via_data)", solve_via_data, self, *args, **kwargs)

    savefig = matplotlib.figure.Figure.savefig

    def save(self: Any, fname: Any, *args: Any, **kwargs: Any) -> Any:
        fmt = kwargs.get("format", "?")
        return timed(f"matplotlib savefig ({fmt})", savefig, self, fname, *args, **kwargs)

    ffts = {name: getattr(scipy.fft, name) for name in ("rfft", "irfft")}

    def fft_of(name: str) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            return timed("scipy FFT", ffts[name], *args, **kwargs)

        return call

    casadi.Function.__call__ = casadi_call  # type: ignore[method-assign]
    clarabel_conif.CLARABEL.solve_via_data = clarabel  # type: ignore[method-assign]
    matplotlib.figure.Figure.savefig = save  # type: ignore[method-assign]
    for name in ffts:
        setattr(scipy.fft, name, fft_of(name))
    start = time.process_time()
    with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
        code = cli(["run", "--out", str(Path(tmp) / "results"), "--quiet"])
    run_cpu = time.process_time() - start
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(
        json.dumps(
            {
                "code": code,
                "cpu": usage.ru_utime + usage.ru_stime,
                "run_cpu": run_cpu,
                "parts": parts,
            }
        )
    )


def parts(repeats: int) -> int:
    """The run's CPU by kind of work (module docstring), with its import floor."""
    python = sys.executable
    print(f"srcdob run by kind of work, {repeats} rounds; before: {_load()}")
    runs: list[dict[str, Any]] = []
    floors: list[float] = []
    modules: list[str] = []
    for _ in range(repeats):
        for worker in ("parts", "run"):
            result = run_worker(python, __file__, worker)
            if worker == "parts":
                runs.append(result)
            else:
                modules = list(result["modules"])
        floors.append(_floor_cpu(python, modules))
    cpu = statistics.median(float(r["cpu"]) for r in runs)
    base = statistics.median(floors)
    names = sorted({name for r in runs for name in r["parts"]})
    medians = {n: statistics.median(float(r["parts"].get(n, 0.0)) for r in runs) for n in names}
    print(f"  run {cpu:6.2f} s CPU (the process, imports included), import floor {base:5.2f} s")
    for name, t in sorted(medians.items(), key=lambda item: -item[1]):
        print(f"    {name:<40} {t:6.2f} s  {t / cpu:5.1%}")
    rest = cpu - sum(medians.values()) - base
    print(f"    {'import floor':<40} {base:6.2f} s  {base / cpu:5.1%}")
    print(f"    {'everything else (Python, numpy, sympy)':<40} {rest:6.2f} s  {rest / cpu:5.1%}")
    bound = base + sum(medians.values())
    print(
        f"  the floor and the parts alone: {bound:.2f} s = {bound / base:.2f}x the floor "
        f"(8x the floor: {8 * base:.2f} s)"
    )
    print(f"after: {_load()}")
    return 0


_FLOOR = """
import importlib, sys
for name in sys.argv[1:]:
    try:
        importlib.import_module(name)
    except Exception:
        pass
"""


def _floor_cpu(python: str, modules: list[str]) -> float:
    """CPU of a fresh interpreter importing ``modules`` (every one, in the order given; a
    module that cannot be imported on its own is skipped)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(
        [python, "-c", _FLOOR, *modules],
        check=True,
        cwd="/",
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def _libraries(modules: list[str]) -> int:
    return len({str(m).split(".")[0] for m in modules})


def floor(repeats: int) -> int:
    """The run against its import floor, old and new (module docstring)."""

    pythons = interpreters()
    runs: dict[str, list[dict[str, Any]]] = {label: [] for label in pythons}
    floors: dict[str, list[float]] = {label: [] for label in pythons}
    print(f"srcdob run against its import floor, {repeats} interleaved rounds; before: {_load()}")
    labels = list(pythons)
    for k in range(repeats):
        for label in labels if k % 2 == 0 else labels[::-1]:
            result = run_worker(pythons[label], __file__, "run")
            runs[label].append(result)
            cpu = _floor_cpu(pythons[label], list(result["modules"]))
            floors[label].append(cpu)
    for label in labels:
        cpu = statistics.median(float(r["cpu"]) for r in runs[label])
        base = statistics.median(floors[label])
        print(
            f"  {label}: run {cpu:6.2f} s CPU, import floor {base:5.2f} s CPU "
            f"({_libraries(runs[label][0]['modules'])} libraries): {cpu / base:5.2f}x the floor"
        )
        names = list(runs[label][0]["stages"])
        print(f"    stage CPU (median of {repeats}), share of the run:")
        for name in names:
            t = statistics.median(float(r["stages"][name]) for r in runs[label])
            print(f"      {name:<45} {t:6.2f} s  {t / cpu:5.1%}")
    print(f"after: {_load()}")
    top = sorted({str(m).split(".")[0] for m in runs[labels[-1]][0]["modules"]})
    print("libraries (new): " + ", ".join(top))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds (default 5)")
    parser.add_argument("--reference", default=None, metavar="DIR", help="expected outputs")
    parser.add_argument("--floor", action="store_true", help="the run against its import floor")
    parser.add_argument("--parts", action="store_true", help="the run's CPU by kind of work")
    args = parser.parse_args()
    if args.floor:
        return floor(args.repeats)
    if args.parts:
        return parts(args.repeats)
    pythons = interpreters()
    commands = {
        label: [str(Path(python).with_name("srcdob")), "run"] for label, python in pythons.items()
    }
    trees: dict[str, dict[str, bytes]] = {}
    failures: list[str] = []
    reference = _tree(Path(args.reference)) if args.reference else None
    wall: dict[str, list[float]] = {label: [] for label in commands}
    cpu: dict[str, list[float]] = {label: [] for label in commands}

    def timed(label: str) -> None:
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
            wall[label].append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[label].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            if done.returncode != 0:
                raise SystemExit(f"{label}: exit {done.returncode}\n{done.stderr.decode()[-3000:]}")
            tree = _tree(out)
        family = "old" if label == "old" else "new"
        first = trees.setdefault(family, tree)
        if bad := _differ(first, tree):
            failures.append(
                f"{label}: {len(bad)} files differ from the first {family} run: {bad[:4]}"
            )
        if family == "new" and reference is not None and (bad := _differ(reference, tree)):
            failures.append(f"{label}: {len(bad)} files differ from {args.reference}: {bad[:4]}")
        print(f"  {label}: {wall[label][-1]:.2f} s", file=sys.stderr)

    print(f"srcdob run (default study), {args.repeats} interleaved rounds; before: {_load()}")
    labels = list(commands)
    for k in range(args.repeats):
        for label in labels if k % 2 == 0 else labels[::-1]:
            timed(label)
    _report("wall time of `srcdob run --out DIR` (fresh interpreter each):", wall)
    _report("CPU time (user + system, the run's processes together):", cpu)
    print(f"after: {_load()}")
    if "old" in trees:
        bad = _differ(trees["old"], trees["new"])
        print(f"old vs new outputs: {len(bad)} files differ" + (f": {bad}" if bad else ""))
    print(
        "new outputs: "
        + (
            "; ".join(failures)
            if failures
            else "every run byte-identical"
            + (f", and identical to {args.reference}" if reference is not None else "")
        )
    )
    return 1 if failures else 0


if __name__ == "__main__":
    if "--worker" in sys.argv:  # _compare.run_worker: ``--worker run`` or ``--worker parts``
        os.environ["MPLBACKEND"] = "Agg"  # before matplotlib is imported
        {"run": worker_run, "parts": worker_parts}[sys.argv[sys.argv.index("--worker") + 1]]()
        raise SystemExit(0)
    raise SystemExit(main())
