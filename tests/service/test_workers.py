"""What a worker answers for each kind of outcome of a job, without a server."""

from __future__ import annotations

from dataclasses import dataclass

from core.errors import InvalidInputError
from service.workers import _answer


@dataclass(frozen=True)
class Raises:
    error: BaseException

    def run(self, registry: object) -> dict:
        raise self.error


def test_an_unexpected_fault_says_internal_error_and_nothing_more() -> None:
    answer = _answer(Raises(RuntimeError("/secret/path/model.urdf: boom")), None)
    assert answer == ("error", "internal_error", "internal error", None, None)


def test_a_core_error_keeps_its_code_and_field() -> None:
    answer = _answer(Raises(InvalidInputError("must be positive", field="step")), None)
    assert answer == ("error", "invalid_input", "must be positive", "step", None)


def test_running_out_of_memory_is_too_large() -> None:
    assert _answer(Raises(MemoryError()), None)[1] == "too_large"
