"""Parameter sets and the study file: validation names the field and the value."""

from __future__ import annotations

import math

import pytest

from srcdob.errors import InputError
from srcdob.params import (
    Implementation,
    Study,
    TwoInertiaParams,
    default_study,
    knee_params,
    load_study,
    parse_study,
)

KNEE = {"J_M": 4e-5, "B_M": 1e-5, "J_L": 0.1, "B_L": 10.0, "K": 1.05, "n": 120}


def _study(**sections: object) -> dict[str, object]:
    data: dict[str, object] = {"name": "t", "plant": dict(KNEE)}
    data.update(sections)
    return data


def test_knee_is_table_one() -> None:
    p = knee_params()
    assert p.as_dict() == {k: float(v) for k, v in KNEE.items()}
    assert math.isclose(p.rigid_inertia, 4e-5 + 0.1 / 120**2)
    assert math.isclose(p.rigid_damping, 1e-5 + 10 / 120**2)


def test_default_study() -> None:
    study = default_study()
    assert study.name == "knee"
    assert study.plant == knee_params()
    assert study.uncertainty == {"J_L": (0.05, 0.3)}
    assert study.implementation == Implementation(sample_time=1e-4, delay_samples=1)
    assert study.warnings == ()


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("J_M", 0.0, "J_M = 0.0: must be > 0"),
        ("J_L", -0.1, "J_L = -0.1: must be > 0"),
        ("K", 0, "K = 0: must be > 0"),
        ("n", -120, "n = -120: must be > 0"),
        ("B_M", -1e-5, "B_M = -1e-05: must be >= 0"),
        ("B_L", math.nan, "B_L = nan: must be finite"),
        ("K", math.inf, "K = inf: must be finite"),
        ("J_M", True, "J_M = True: must be a number"),
        ("J_M", "4e-5", "J_M = '4e-5': must be a number"),
    ],
    ids=str,
)
def test_bad_plant_values(field: str, value: object, message: str) -> None:
    with pytest.raises(InputError, match="^" + message.replace("(", r"\(")):
        TwoInertiaParams(**{**KNEE, field: value})  # type: ignore[arg-type]
    with pytest.raises(InputError) as err:
        parse_study(_study(plant={**KNEE, field: value}))
    assert err.value.field == f"plant.{field}"


def test_zero_damping_is_allowed() -> None:
    assert TwoInertiaParams(**{**KNEE, "B_M": 0.0, "B_L": 0.0}).B_L == 0.0


@pytest.mark.parametrize(
    ("data", "field", "fragment"),
    [
        (_study(plant={**KNEE, "J_l": 0.1}), "plant.J_l", "did you mean 'J_L'"),
        (_study(uncertainty={"Jl": [0.1, 0.2]}), "uncertainty.Jl", "did you mean 'J_L'"),
        (_study(implementation={"sample_tim": 1e-4}), "implementation.sample_tim", "sample_time"),
        (_study(extra=1), "extra", "unknown key"),
        (_study(uncertainty={"J_L": [0.3, 0.05]}), "uncertainty.J_L", "low end exceeds high end"),
        (_study(uncertainty={"J_L": [0.0, 0.3]}), "uncertainty.J_L", "must be > 0"),
        (_study(uncertainty={"J_L": [0.1]}), "uncertainty.J_L", "range [low, high]"),
        (_study(uncertainty={"J_L": []}), "uncertainty.J_L", "range [low, high]"),
        (_study(uncertainty={"J_L": [0.1, math.nan]}), "uncertainty.J_L", "finite"),
        (_study(implementation={"sample_time": 0.0}), "implementation.sample_time", "> 0"),
        (_study(implementation={"delay_samples": -1}), "implementation.delay_samples", ">= 0"),
        (_study(implementation={"delay_samples": 1.5}), "implementation.delay_samples", "integer"),
        ({"name": "x"}, "plant", "missing"),
        (_study(plant={k: v for k, v in KNEE.items() if k != "K"}), "plant.K", "missing"),
        (_study(plant=3), "plant", "must be a table"),
    ],
    ids=lambda x: x if isinstance(x, str) else "",
)
def test_bad_study(data: dict[str, object], field: str, fragment: str) -> None:
    with pytest.raises(InputError) as err:
        parse_study(data)
    assert err.value.field == field
    assert fragment in str(err.value)


def test_range_excluding_nominal_warns() -> None:
    study = parse_study(_study(uncertainty={"J_L": [0.2, 0.3]}))
    assert study.warnings == ("uncertainty.J_L = [0.2, 0.3] excludes the nominal value 0.1",)


def test_range_of() -> None:
    study = default_study()
    assert study.range_of("J_L") == (0.05, 0.3)
    assert study.range_of("K") == (1.05, 1.05)


def test_load_study_file(tmp_path: object) -> None:
    from pathlib import Path

    path = Path(str(tmp_path)) / "s.toml"
    path.write_text(
        'name = "hip"\n[plant]\nJ_M = 1e-4\nB_M = 0\nJ_L = 0.5\nB_L = 1\nK = 2\nn = 100\n'
    )
    study = load_study(path)
    assert isinstance(study, Study)
    assert study.plant.J_L == 0.5
    assert study.uncertainty == {}


@pytest.mark.parametrize(
    ("text", "fragment"),
    [("name = \n", "not valid TOML"), (None, "No such file")],
    ids=["bad-toml", "missing-file"],
)
def test_load_study_errors(tmp_path: object, text: str | None, fragment: str) -> None:
    from pathlib import Path

    path = Path(str(tmp_path)) / "s.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(InputError, match=fragment) as err:
        load_study(path)
    assert err.value.field == "path"  # the library names its parameter
    with pytest.raises(InputError, match=fragment) as err:
        load_study(path, field="--config")  # as the command line asks
    assert err.value.field == "--config"


def test_observer_form() -> None:
    impl = Implementation(observer="matched")
    assert impl.observer_gain(1200 * math.pi) == pytest.approx(
        (1 - math.exp(-1200 * math.pi * 1e-4)) / 1e-4, rel=1e-14
    )
    assert Implementation().observer_gain(100.0) == 100.0
    with pytest.raises(InputError, match=r"implementation\.observer = 'fast': must be one of"):
        parse_study(_study(implementation={"observer": "fast"}))
