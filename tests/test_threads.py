"""srcdob._threads: one BLAS thread inside, the caller's limits back afterwards."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import scipy.linalg
import threadpoolctl
from threadpoolctl import threadpool_info, threadpool_limits

import srcdob.optimise.robustness as robustness_module
from srcdob import _threads
from srcdob._threads import one_blas_thread, single_blas_thread
from srcdob.controllers import paper_controllers
from srcdob.optimise.certify import certify
from srcdob.optimise.robustness import robustness
from srcdob.optimise.tune import evaluate, tune_range
from srcdob.params import default_study
from srcdob.simulate import simulate


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def two_threads() -> Iterator[list[int]]:
    """The user's own limit: two BLAS threads (libraries built single-threaded stay at one;
    skips where no BLAS can run two)."""
    scipy.linalg.expm(np.eye(2))  # numpy's and scipy's BLAS are loaded
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        if max(before, default=0) < 2:
            pytest.skip(f"no BLAS library with two threads here: {before}")
        yield before


def test_limit_inside_and_restored_after(two_threads: list[int]) -> None:
    with one_blas_thread():
        assert _blas_threads() == [1] * len(two_threads)
    assert _blas_threads() == two_threads


def test_restored_after_an_exception(two_threads: list[int]) -> None:
    @single_blas_thread
    def fails() -> None:
        assert _blas_threads() == [1] * len(two_threads)
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        fails()
    assert _blas_threads() == two_threads
    with pytest.raises(KeyError), one_blas_thread():
        raise KeyError("x")
    assert _blas_threads() == two_threads


def test_reentrant(two_threads: list[int]) -> None:
    one = [1] * len(two_threads)

    @single_blas_thread
    def inner() -> list[int]:
        return _blas_threads()

    with one_blas_thread():
        assert inner() == one
        with one_blas_thread():
            assert _blas_threads() == one
        assert _blas_threads() == one  # the inner exit leaves the outer limit in place
    assert _blas_threads() == two_threads
    assert inner() == one
    assert _blas_threads() == two_threads


def test_decorator_keeps_the_function() -> None:
    @single_blas_thread
    def add(a: int, b: int = 2) -> int:
        """Adds."""
        return a + b

    assert add(1) == 3
    assert add(1, b=5) == 6
    assert add.__name__ == "add"
    assert add.__doc__ == "Adds."


@pytest.mark.parametrize("func", [tune_range, evaluate, certify, robustness, simulate])
def test_entry_points_are_limited(func: object) -> None:
    assert getattr(func, "__wrapped__", None) is not None


def test_robustness_runs_with_one_thread(
    two_threads: list[int], monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[list[int]] = []
    original = robustness_module.samples_of

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(_blas_threads())
        return original(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(robustness_module, "samples_of", spy)
    study = default_study()
    robustness(paper_controllers(study.plant)["src+srcdob"], study, points=2, refine=False)
    assert seen == [[1] * len(two_threads)]
    assert _blas_threads() == two_threads


def test_libraries_loaded_inside_an_outer_block_are_limited(
    two_threads: list[int], monkeypatch: pytest.MonkeyPatch
) -> None:
    """An outer block entered before the BLAS libraries were loaded (its controller saw none)
    must not stop the entry points from limiting them."""
    none_loaded = threadpoolctl.ThreadpoolController().select(user_api="no-such-api")
    assert len(none_loaded.lib_controllers) == 0
    real = _threads.blas_controller
    monkeypatch.setattr(_threads, "blas_controller", lambda: none_loaded)

    @single_blas_thread
    def inner() -> list[int]:
        return _blas_threads()

    with one_blas_thread():
        assert _blas_threads() == two_threads  # nothing was loaded, nothing limited
        monkeypatch.setattr(_threads, "blas_controller", real)
        assert inner() == [1] * len(two_threads)
    assert _blas_threads() == two_threads
