"""The matrix of studies that `srcdob run` must handle (issue 9, item 1): sample times from
100 Hz to 20 kHz, delays of 0 to 3 samples, gear ratios 1 to 200, resonances from 2 Hz to
1 kHz and an undamped plant. Each is the knee of Table I changed in one or two ways, with its
J_L range [0.5, 3]·J_Ln. ``python tests/matrix_studies.py DIR`` writes them as study files."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

KNEE = {"J_M": 4e-5, "B_M": 1e-5, "J_L": 0.1, "B_L": 10.0, "K": 1.05, "n": 120.0}
KNEE_RESONANCE_HZ = math.sqrt(KNEE["K"] / KNEE["J_M"] + KNEE["n"] ** 2 * KNEE["K"] / KNEE["J_L"])
KNEE_RESONANCE_HZ /= 2 * math.pi


def _resonance_at(hz: float) -> dict[str, float]:
    """The knee with its resonance moved to ``hz`` at the same damping ratios: stiffness scaled
    by the square of the frequency ratio, the dampings by the ratio."""
    r = hz / KNEE_RESONANCE_HZ
    return {"K": KNEE["K"] * r**2, "B_M": KNEE["B_M"] * r, "B_L": KNEE["B_L"] * r}


# name -> (plant changes, sample time s, delay samples)
MATRIX: dict[str, tuple[dict[str, float], float, int]] = {
    "knee-1kHz": ({}, 1e-3, 1),
    "knee-100Hz": ({}, 1e-2, 1),
    "knee-20kHz-no-delay": ({}, 5e-5, 0),
    "knee-delay-3": ({}, 1e-4, 3),
    # a direct drive: no gear, load 4× the motor, resonance near 100 Hz, ζ about 0.05
    "direct-drive-n1": (
        {"J_M": 1e-3, "J_L": 4e-3, "K": 316.0, "B_M": 1e-3, "B_L": 0.4, "n": 1.0},
        1e-4,
        1,
    ),
    "undamped": ({"B_M": 0.0, "B_L": 0.0}, 1e-4, 1),
    "resonance-2Hz": (_resonance_at(2.0), 1e-3, 1),
    "resonance-500Hz": (_resonance_at(500.0), 5e-5, 1),
    "resonance-1kHz-at-1kHz": (_resonance_at(1000.0), 1e-3, 1),
    "gear-200": ({"n": 200.0, "K": KNEE["K"] * (120.0 / 200.0) ** 2}, 1e-4, 2),
}


def study_text(name: str) -> str:
    changes, sample_time, delay = MATRIX[name]
    plant = KNEE | changes
    lines = [f'name = "{name}"', "[plant]"]
    lines += [f"{key} = {value!r}" for key, value in plant.items()]
    lo, hi = 0.5 * plant["J_L"], 3.0 * plant["J_L"]
    lines += ["[uncertainty]", f"J_L = [{lo!r}, {hi!r}]"]
    lines += ["[implementation]", f"sample_time = {sample_time!r}", f"delay_samples = {delay}"]
    return "\n".join(lines) + "\n"


CLI = "import sys; from srcdob.cli import main; sys.exit(main(sys.argv[1:]))"

# the fast suite's runs, started by tests/conftest.py when collection ends (a key of this
# module, imported once, so that the conftest and the test file see the same one)
EARLY_RUNS = pytest.StashKey[list["Run"]]()


@dataclass
class Run:
    """`srcdob run --quiet` of a matrix study in its own process, its output in ``folder``
    (``out/``, and its stdout and stderr as files: a pipe that nobody reads could fill)."""

    name: str
    folder: Path
    process: subprocess.Popen[bytes]

    @classmethod
    def start(cls, name: str, root: Path) -> Run:
        folder = root / name
        folder.mkdir(parents=True)
        config = folder / "study.toml"
        config.write_text(study_text(name), encoding="utf-8")
        argv = ["run", "--config", str(config), "--out", str(folder / "out"), "--quiet"]
        with (folder / "stdout").open("wb") as out, (folder / "stderr").open("wb") as err:
            process = subprocess.Popen([sys.executable, "-c", CLI, *argv], stdout=out, stderr=err)
        return cls(name, folder, process)

    def result(self) -> tuple[int, str, str, Path]:
        """Wait for it: (exit code, stdout, stderr, output folder)."""
        code = self.process.wait()
        stdout, stderr = (
            (self.folder / n).read_text(encoding="utf-8") for n in ("stdout", "stderr")
        )
        return code, stdout, stderr, self.folder / "out"


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for study in MATRIX:
        (out / f"{study}.toml").write_text(study_text(study), encoding="utf-8")
