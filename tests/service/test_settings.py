"""Settings come from the environment, with documented defaults; a bad value names its
variable."""

from __future__ import annotations

import pytest

from core.errors import InvalidInputError
from service.settings import Settings


def test_defaults_serve_on_loopback_port_8000() -> None:
    settings = Settings.from_env({"HOME": "/home/someone"})
    assert (settings.host, settings.port) == ("127.0.0.1", 8000)
    assert 1 <= settings.workers <= 4 and settings.queue_size == 16
    assert settings.data_dir == "/home/someone/.local/share/reachplan"
    assert settings.preload == ("panda",)


def test_values_are_read_and_checked() -> None:
    settings = Settings.from_env({"REACHPLAN_WORKERS": "3", "REACHPLAN_JOB_TIMEOUT_S": "2.5",
                                  "REACHPLAN_PRELOAD": "panda, ur5", "XDG_DATA_HOME": "/x"})
    assert settings.workers == 3 and settings.job_timeout_s == 2.5
    assert settings.preload == ("panda", "ur5") and settings.data_dir == "/x/reachplan"


@pytest.mark.parametrize("name, value", [
    ("REACHPLAN_WORKERS", "0"), ("REACHPLAN_WORKERS", "two"), ("REACHPLAN_PORT", "70000"),
    ("REACHPLAN_JOB_TIMEOUT_S", "nan"), ("REACHPLAN_MAX_BODY_BYTES", "12"),
    ("REACHPLAN_LOG_LEVEL", "loud"),
])
def test_a_bad_value_names_its_variable(name: str, value: str) -> None:
    with pytest.raises(InvalidInputError) as err:
        Settings.from_env({name: value})
    assert err.value.field == name
