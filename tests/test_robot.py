"""Robot studies: the robot file (srcdob.robot), and ``srcdob run``/``tune``/``report`` on one."""

from __future__ import annotations

import json
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from srcdob.cli import main
from srcdob.errors import InputError
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.tables import from_json
from srcdob.params import default_study
from srcdob.reports.gain_tables import to_c_header
from srcdob.robot import (
    MAX_BINS,
    Robot,
    example_path,
    is_robot_file,
    load_config,
    load_robot,
    parse_robot,
)

KNEE_FILE = Path(__file__).resolve().parents[1] / "srcdob" / "data" / "knee.toml"
KNEE = """\
[joint.plant]
J_M = 4e-5
B_M = 1e-5
J_L = 0.1
B_L = 10.0
K = 1.05
n = 120
"""

# small tuning settings: the three joints tuned in seconds (the shipped example keeps defaults)
SMALL = f"""\
name = "testleg"
[implementation]
sample_time = 1e-4
delay_samples = 1
[tuning]
multistart = 1
grid_points = 3
bins = 2

[[joint]]
name = "hip"
[joint.plant]
J_M = 1e-4
B_M = 2e-5
J_L = 0.4
B_L = 20.0
K = 4.0
n = 100
[joint.posture]
angle_deg = [0, 60, 120]
J_L = [0.6, 0.45, 0.25]

[[joint]]
name = "knee"
{KNEE}[joint.uncertainty]
J_L = [0.05, 0.3]

[[joint]]
name = "ankle-1"
[joint.plant]
J_M = 2e-5
B_M = 5e-6
J_L = 0.02
B_L = 2.0
K = 0.5
n = 100
[joint.uncertainty]
J_L = [0.015, 0.04]
[joint.tuning]
bins = 1
"""


def _robot(text: str) -> Robot:
    return parse_robot(tomllib.loads(text))


def _write(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# the file


def test_example_leg_has_the_papers_knee() -> None:
    robot = load_robot(example_path())
    assert robot.name == "leg"
    assert [name for name, _ in robot.joints] == ["hip", "knee", "ankle"]
    knee, paper = robot.study("knee"), default_study()
    assert knee.plant == paper.plant
    assert dict(knee.uncertainty) == dict(paper.uncertainty)
    assert knee.implementation == paper.implementation
    assert dict(knee.tuning) == {}  # the shipped example keeps the tuner's defaults
    text = example_path().read_text(encoding="utf-8")
    assert text.count("EXAMPLE values (not from the paper)") == 2  # hip and ankle labelled
    assert "hip" in robot.postures
    assert is_robot_file(tomllib.loads(text))
    assert not is_robot_file(tomllib.loads(KNEE_FILE.read_text(encoding="utf-8")))


def test_load_config_tells_studies_from_robots(tmp_path: Path) -> None:
    assert isinstance(load_config(example_path()), Robot)
    assert load_config(KNEE_FILE) == default_study()
    assert load_config(None) == default_study()


def test_overrides_apply_key_by_key() -> None:
    robot = _robot(
        """
[implementation]
sample_time = 1e-4
delay_samples = 1
observer = "matched"
[tuning]
max_Ms = 1.8
bins = 3
[[joint]]
name = "a"
"""
        + KNEE
        + """[joint.uncertainty]
J_L = [0.05, 0.3]
[joint.implementation]
delay_samples = 2
[joint.tuning]
bins = 1
[[joint]]
name = "b"
"""
        + KNEE
    )
    a, b = robot.study("a"), robot.study("b")
    assert (a.implementation.delay_samples, a.implementation.observer) == (2, "matched")
    assert (b.implementation.delay_samples, b.implementation.observer) == (1, "matched")
    assert a.implementation.sample_time == b.implementation.sample_time == 1e-4
    assert dict(a.tuning) == {"max_Ms": 1.8, "bins": 1}
    assert dict(b.tuning) == {"max_Ms": 1.8, "bins": 3}
    assert a.name == "a"
    assert b.name == "b"
    assert dict(b.uncertainty) == {}


def test_posture_table_gives_range_and_bins() -> None:
    text = (
        '[[joint]]\nname = "hip"\n'
        + KNEE
        + "[joint.posture]\nangle_deg = [-30, 0, 45, 90, 120]\nJ_L = [0.2, 0.08, 0.08, 0.12, 0.3]\n"
    )
    robot = _robot(text)
    study = robot.study("hip")
    assert study.uncertainty["J_L"] == (0.08, 0.3)
    # four posture intervals, but 0.08 twice: three intervals between distinct J_L values
    assert study.tuning["bins"] == 3
    assert robot.postures["hip"].J_L_range == (0.08, 0.3)
    assert any("bins = 3 from the posture table" in n for n in robot.notes["hip"])
    # a given bins wins, shared or the joint's own
    shared = _robot("[tuning]\nbins = 2\n" + text)
    assert shared.study("hip").tuning["bins"] == 2
    # capped at the limit of [tuning] bins
    many = [f"{0.05 + 0.001 * k:.3f}" for k in range(80)]
    capped = _robot(
        '[[joint]]\nname = "hip"\n'
        + KNEE
        + f"[joint.posture]\nangle_deg = {list(range(80))}\nJ_L = [{', '.join(many)}]\n"
    )
    assert capped.study("hip").tuning["bins"] == MAX_BINS == 64
    TuningSpec.from_study(capped.study("hip"))  # the tuner accepts it
    with pytest.raises(InputError, match="bins"):
        TuningSpec.from_mapping({"bins": MAX_BINS + 1})


_GOOD = '[[joint]]\nname = "knee"\n' + KNEE + "[joint.uncertainty]\nJ_L = [0.05, 0.3]\n"
BAD = {
    "bad_plant_value": (_GOOD.replace("K = 1.05", "K = -1.0"), "joint[knee].plant.K = -1.0"),
    "unknown_joint_key": (
        _GOOD.replace("[joint.plant]", "[joint.plnt]"),
        "joint[knee].plnt = '{…}': unknown key; did you mean 'plant'?",
    ),
    "unknown_plant_key": (_GOOD.replace("K = 1.05", "k = 1.05"), "joint[knee].plant.k = 1.05"),
    "unknown_top_key": ("nmae = 'x'\n" + _GOOD, "nmae = 'x': unknown key; did you mean 'name'?"),
    "duplicate_name": (_GOOD + _GOOD, "joint[1].name = 'knee': duplicate joint name"),
    "duplicate_as_c_name": (
        _GOOD.replace('"knee"', '"left-knee"') + _GOOD.replace('"knee"', '"Left_knee"'),
        "joint[1].name = 'Left_knee': duplicate joint name",
    ),
    "no_joints": ("name = 'x'\njoint = []\n", "joint = '0 entries': must have 1 to 64 joints"),
    "too_many_joints": (
        "".join(_GOOD.replace('"knee"', f'"j{k}"') for k in range(65)),
        "joint = '65 entries': must have 1 to 64 joints",
    ),
    "bad_joint_name": (_GOOD.replace('"knee"', '"../knee"'), "joint[0].name = '../knee'"),
    "reserved_joint_name": (_GOOD.replace('"knee"', '"report"'), "joint[0].name = 'report'"),
    "missing_name": (_GOOD.replace('name = "knee"\n', ""), "joint[0].name = None: missing"),
    "missing_plant": ('[[joint]]\nname = "knee"\n', "joint[knee].plant = None: missing"),
    "joint_not_array": ("[joint]\nname = 'knee'\n", "joint = '{…}': must be an array of tables"),
    "posture_lengths": (
        _GOOD.replace("[joint.uncertainty]\nJ_L = [0.05, 0.3]\n", "")
        + "[joint.posture]\nangle_deg = [0, 10, 20]\nJ_L = [0.1, 0.2]\n",
        "joint[knee].posture.J_L = [0.1, 0.2]: must have as many values as angle_deg (3)",
    ),
    "posture_and_range": (
        _GOOD + "[joint.posture]\nangle_deg = [0, 10]\nJ_L = [0.1, 0.2]\n",
        "joint[knee].uncertainty.J_L = [0.05, 0.3]: not with [joint.posture]",
    ),
    "posture_angles": (
        _GOOD.replace("[joint.uncertainty]\nJ_L = [0.05, 0.3]\n", "")
        + "[joint.posture]\nangle_deg = [0, 0]\nJ_L = [0.1, 0.2]\n",
        "joint[knee].posture.angle_deg = [0.0, 0.0]: must increase strictly",
    ),
    "posture_value": (
        _GOOD.replace("[joint.uncertainty]\nJ_L = [0.05, 0.3]\n", "")
        + "[joint.posture]\nangle_deg = [0, 10]\nJ_L = [0.1, -0.2]\n",
        "joint[knee].posture.J_L[1] = -0.2: must be > 0",
    ),
    "posture_key": (
        _GOOD.replace("[joint.uncertainty]\nJ_L = [0.05, 0.3]\n", "")
        + "[joint.posture]\nangle = [0, 10]\nJ_L = [0.1, 0.2]\n",
        "joint[knee].posture.angle = [0, 10]: unknown key; did you mean 'angle_deg'?",
    ),
    "shared_implementation": (
        "[implementation]\nsample_time = -1.0\n" + _GOOD,
        "implementation.sample_time = -1.0: must be > 0",
    ),
    "joint_implementation": (
        _GOOD + "[joint.implementation]\ndelay_samples = 1000\n",
        "joint[knee].implementation.delay_samples = 1000",
    ),
    "joint_sampling": (
        _GOOD + "[joint.implementation]\nsample_time = 1e-9\n",
        "joint[knee].implementation.sample_time = 1e-09: the plant's anti-resonance",
    ),
    "shared_tuning": ("[tuning]\nmax_ms = 2.0\n" + _GOOD, "tuning.max_ms = 2.0: unknown key"),
    "joint_tuning": (
        _GOOD + "[joint.tuning]\nmax_Ms = 0.5\n",
        "joint[knee].tuning.max_Ms = 0.5",
    ),
    "not_toml": ("[[joint]\n", "--config = "),
}


# every case through tune; a few through run and report
CASES = [("tune", case) for case in sorted(BAD)] + [
    (command, case)
    for command in ("run", "report")
    for case in ("bad_plant_value", "shared_tuning", "joint_tuning")
]


@pytest.mark.parametrize(("command", "case"), CASES)
def test_bad_robot_files_exit_2_naming_the_field(
    command: str, case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text, expected = BAD[case]
    config = _write(tmp_path, text)
    out = tmp_path / "out"
    quiet = ["--quiet"] if command != "tune" else []
    assert main([command, "--config", str(config), "--out", str(out), *quiet]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"srcdob {command}: error: ")
    assert expected in err
    assert "Traceback" not in err
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# the outputs


@pytest.fixture(scope="module")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``srcdob tune`` on the small three-joint robot (its joints in 2 local processes)."""
    root = tmp_path_factory.mktemp("robot")
    config = _write(root, SMALL)
    out = root / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--workers", "2"]) == 0
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.mark.slow
def test_joints_in_parallel_equal_one_after_another(tuned: Path, tmp_path: Path) -> None:
    """The fixture ran the joints in 2 local processes (the default on 2 cores); one after
    another in this process gives the same files, byte for byte."""
    out = tmp_path / "serial"
    config = _write(tmp_path, SMALL)
    assert main(["tune", "--config", str(config), "--out", str(out), "--workers", "1"]) == 0
    assert _files(out) == _files(tuned)


def test_workers_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = tmp_path / "study.toml"
    study.write_text(KNEE_FILE.read_text(encoding="utf-8"), encoding="utf-8")
    assert (
        main(["tune", "--config", str(study), "--out", str(tmp_path / "o"), "--workers", "2"]) == 2
    )
    assert "only for a robot file" in capsys.readouterr().err
    robot = _write(tmp_path, SMALL)
    assert (
        main(["tune", "--config", str(robot), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    )
    assert "--workers = 0" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow  # the three-joint tune (about 20 s)
def test_three_joints_tuned(tuned: Path) -> None:
    summary = json.loads((tuned / "robot.json").read_text(encoding="utf-8"))
    assert summary["robot"] == "testleg"
    assert summary["exit_code"] == 0
    assert [j["name"] for j in summary["joints"]] == ["hip", "knee", "ankle-1"]
    for joint in summary["joints"]:
        table = from_json((tuned / joint["name"] / "gains.json").read_text(encoding="utf-8"))
        robust = table.rows[0]
        assert (joint["omega_C"], joint["omega_Q"]) == (robust.omega_C, robust.omega_Q)
        assert joint["worst_Ms"] == robust.worst_Ms
        assert joint["worst_disk_margin"] == robust.worst_disk_margin
        assert joint["J_L_range"] == list(table.uncertainty["J_L"])
        assert joint["certificates"] is None  # tune does not certify
        assert joint["exit_code"] == 0
        assert robust.stable
    hip, knee, _ankle = summary["joints"]
    assert hip["J_L_range"] == [0.25, 0.6]
    assert hip["J_L_from_posture"]
    # bins from the shared [tuning] (2), the ankle's own override (1): robust row + bins
    assert [len(from_json((tuned / j / "gains.json").read_text()).rows) for j in
            ("hip", "knee", "ankle-1")] == [3, 3, 2]  # fmt: skip
    assert 60 < knee["resonance_Hz"] < 70  # the knee of Table I: 67 Hz
    assert "| knee |" in (tuned / "robot.md").read_text(encoding="utf-8")


@pytest.mark.slow  # the three-joint tune (about 20 s)
def test_combined_header_reuses_the_writer_and_compiles(tuned: Path, tmp_path: Path) -> None:
    header = (tuned / "gains.h").read_text(encoding="utf-8")
    tables = {
        j: from_json((tuned / j / "gains.json").read_text(encoding="utf-8"))
        for j in ("hip", "knee", "ankle-1")
    }
    for joint, table in tables.items():  # each joint's table exactly as the single writer prints it
        assert to_c_header(table, prefix=f"srcdob_joint_{joint.replace('-', '_')}") in header
    assert "struct srcdob_joint_ankle_1_gains {" in header
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    shutil.copy(tuned / "gains.h", tmp_path / "gains.h")
    program = tmp_path / "main.c"
    program.write_text(
        '#include <stdio.h>\n#include "gains.h"\n#include "gains.h"\n'
        "int main(void) {\n"
        "    int k;\n"
        "    for (k = 0; k < srcdob_joint_knee.rows; ++k)\n"
        '        printf("knee %.17g %.17g\\n", srcdob_joint_knee.omega_C[k], '
        "srcdob_joint_knee.Q_a[k][1]);\n"
        '    printf("%s %d %d\\n", srcdob_joint_ankle_1.joint, srcdob_joint_ankle_1.rows, '
        "SRCDOB_ROBOT_JOINTS);\n"
        '    printf("%.17g\\n", srcdob_joint_hip.sample_time);\n'
        "    return 0;\n}\n",
        encoding="utf-8",
    )
    flags = ["-std=c99", "-Wall", "-Werror", "-Wextra", "-pedantic"]
    subprocess.run([cc, *flags, "-c", str(program), "-o", str(tmp_path / "main.o")], check=True)
    subprocess.run([cc, str(tmp_path / "main.o"), "-o", str(tmp_path / "main")], check=True)
    lines = subprocess.run(
        [str(tmp_path / "main")], check=True, capture_output=True, text=True
    ).stdout.splitlines()
    knee = tables["knee"]
    assert lines[: len(knee.rows)] == [
        f"knee {row.omega_C:.17g} {row.difference_equations['Q'].a[1]:.17g}" for row in knee.rows
    ]
    assert [float(x) for x in lines[len(knee.rows) + 1].split()] == [1e-4]
    assert lines[len(knee.rows)] == "ankle-1 2 3"


@pytest.mark.slow  # three joints tuned (about 10 s)
def test_an_infeasible_joint_exits_1_and_the_others_are_written(tmp_path: Path) -> None:
    text = SMALL.replace("[joint.tuning]\nbins = 1\n", "[joint.tuning]\nbins = 1\nmax_Ms = 1.01\n")
    out = tmp_path / "out"
    assert main(["tune", "--config", str(_write(tmp_path, text)), "--out", str(out)]) == 1
    summary = json.loads((out / "robot.json").read_text(encoding="utf-8"))
    assert [j["exit_code"] for j in summary["joints"]] == [0, 0, 1]
    assert summary["exit_code"] == 1
    assert "tune" in summary["joints"][2]["failures"]
    assert summary["joints"][2]["omega_C"] is None
    assert not (out / "ankle-1").exists()
    header = (out / "gains.h").read_text(encoding="utf-8")
    assert "not tuned (see robot.md): ankle-1" in header
    assert "srcdob_joint_ankle_1" not in header
    assert "srcdob_joint_knee =" in header


@pytest.mark.slow  # the three-joint tune (about 20 s)
def test_outputs_are_all_or_nothing(
    tuned: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import srcdob.pipeline

    out = tmp_path / "out"
    shutil.copytree(tuned, out)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    real = srcdob.pipeline.tune_study
    calls: list[str] = []

    def interrupted(study, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(study.name)
        if study.name == "ankle-1":  # the last joint: the first two are done, in memory only
            raise KeyboardInterrupt
        return real(study, *args, **kwargs)

    monkeypatch.setattr(srcdob.pipeline, "tune_study", interrupted)
    config = str(_write(tmp_path, SMALL))
    # one after another in this process (the patched tuner is this process's)
    assert main(["tune", "--config", config, "--out", str(out), "--workers", "1"]) == 130
    assert calls == ["hip", "knee", "ankle-1"]
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before


@pytest.mark.slow
def test_run_and_report_on_a_robot(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``srcdob run`` on two joints (the slow stages skipped): each joint's run layout, the
    robot files, and one report with the summary first; ``report --from`` rebuilds it."""
    import html5lib

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    text = SMALL.split('[[joint]]\nname = "ankle-1"', maxsplit=1)[0]
    config = _write(tmp_path, text)
    out = tmp_path / "run"
    skips = [f"--skip={stage}" for stage in ("verify", "derive", "analyse", "simulate")]
    assert main(["run", "--config", str(config), "--out", str(out), "--quiet", *skips]) == 0
    for joint in ("hip", "knee"):
        names = {p.name for p in (out / joint).iterdir()}
        assert {"tuning", "certificates", "report.html", "report.pdf"} <= names
        assert (out / joint / "tuning" / "gains.h").is_file()
    assert {p.name for p in out.iterdir()} >= {
        "hip", "knee", "gains.h", "robot.json", "robot.md", "report.html", "report.pdf", "report"
    }  # fmt: skip
    summary = json.loads((out / "robot.json").read_text(encoding="utf-8"))
    assert [j["certificates"] for j in summary["joints"]] == ["all 6 proven"] * 2
    page = (out / "report.html").read_text(encoding="utf-8")
    html5lib.HTMLParser(strict=True).parse(page)
    ids = [part.split('"', 1)[0] for part in page.split(' id="')[1:]]
    assert len(ids) == len(set(ids))  # the joints' sections and figures do not collide
    summary_at = page.index("Summary across joints")
    assert summary_at < page.index("hip: ") < page.index("knee: ")
    assert (out / "report.pdf").read_bytes().startswith(b"%PDF")
    # rebuilt from the saved data: the same bytes
    rebuilt = tmp_path / "again"
    assert main(["report", "--from", str(out), "--out", str(rebuilt)]) == 0
    assert (rebuilt / "report.html").read_bytes() == (out / "report.html").read_bytes()
