"""The memory check ``bha sample`` and ``bha trajectory --study`` make before building a design:
it reads the machine through psutil, so it refuses an oversized design on Linux as it is and on
macOS or Windows (a patched psutil stands in for their memory report here), and it lets a design
that fits go on; the refusal names the key to lower and the numbers behind it."""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path

import psutil
import pytest

from pipeline.cli.commands import main
from pipeline.model.params import ConfigError
from pipeline.study.load import (
    BASE_BYTES,
    DESIGN_BYTES_PER_REALIZATION,
    available_memory,
    check_design_memory,
    design_size,
    load_study,
)
from tests.helpers import edit_study, one_line_error

STUDY = "configs/study-tiny.yaml"
GiB = 2 ** 30
#: psutil's report, as its virtual_memory() returns it on every platform (only ``available`` is read)
Memory = namedtuple("Memory", "total available percent used free")


def report_of(available: int):
    return lambda: Memory(total=4 * available, available=available, percent=75.0, used=3 * available, free=available)


def test_a_design_too_large_for_the_memory_is_refused_before_it_is_built(project, capsys):
    """2^21 Sobol base points of 3 parameters, 2 replicates: 20,971,520 realizations, about 59 GB
    to build at the measured 2.8 kB each; refused with 24 GiB available, naming the numbers, and
    let through with that much and a gigabyte to spare."""
    edit_study(STUDY, lambda t: t["sensitivity"].update(n=2 ** 21))
    study = load_study(STUDY)
    scenarios, sobol = design_size(study)
    assert (scenarios, sobol) == (24, 2 ** 21 * 5 * 2)  # N (D + 2) R with D = 3, R = 2
    with pytest.raises(ConfigError) as caught:
        check_design_memory(study, STUDY, available=24 * GiB)
    assert caught.value.key == "sensitivity.n" and "20,971,544 realizations" in str(caught.value)
    check_design_memory(study, STUDY, available=(scenarios + sobol) * DESIGN_BYTES_PER_REALIZATION + BASE_BYTES)


@pytest.mark.skipif(not Path("/proc/meminfo").exists(), reason="Linux: psutil reads /proc/meminfo")
def test_on_linux_the_check_reads_what_the_kernel_reports(project, capsys):
    """No patch: psutil's figure is the kernel's MemAvailable (within what changes between two
    reads), and a design of 2^28 base points (about 7.5 TB to build) is refused by ``bha sample``
    on this machine as it is, before design.parquet exists."""
    kernel = next(int(line.split()[1]) * 1024 for line in open("/proc/meminfo") if line.startswith("MemAvailable:"))
    assert abs(available_memory() - kernel) < 0.1 * kernel
    edit_study(STUDY, lambda t: t["sensitivity"].update(n=2 ** 28))
    assert main(["sample", "--study", STUDY]) == 2
    error = one_line_error(capsys)
    assert "sensitivity.n" in error and "GiB this machine has available" in error, error
    assert not Path("data/tiny/design.parquet").exists()


@pytest.mark.parametrize("platform", ["darwin", "win32", "linux"])
def test_every_platform_is_checked_through_psutil(project, capsys, monkeypatch, platform):
    """With psutil reporting 8 GiB (as it would on that platform), ``bha sample`` refuses the
    59 GB design, and the tiny study's own design (24 scenario + 80 Sobol realizations) is built."""
    monkeypatch.setattr("sys.platform", platform)
    monkeypatch.setattr(psutil, "virtual_memory", report_of(8 * GiB))
    assert available_memory() == 8 * GiB
    edit_study(STUDY, lambda t: t["sensitivity"].update(n=2 ** 21))
    assert main(["sample", "--study", STUDY]) == 2
    assert "more than the 8.0 GiB this machine has available" in one_line_error(capsys)
    assert not Path("data/tiny/design.parquet").exists()
    edit_study(STUDY, lambda t: t["sensitivity"].update(n=8))
    assert main(["sample", "--study", STUDY]) == 0
    assert Path("data/tiny/design.parquet").exists()


def test_a_machine_with_too_little_left_refuses_even_the_tiny_study(project, capsys, monkeypatch):
    """The check is not a formality: with 100 MiB available (less than the interpreter and its
    libraries take, BASE_BYTES) even the smallest design is refused."""
    monkeypatch.setattr(psutil, "virtual_memory", report_of(100 * 2 ** 20))
    assert main(["sample", "--study", STUDY]) == 2
    assert "0.1 GiB this machine has available" in one_line_error(capsys)


@pytest.mark.parametrize("failure", [OSError(2, "No such file or directory: '/proc/meminfo'"), psutil.AccessDenied()])
def test_memory_that_cannot_be_read_is_said_and_the_design_is_built(project, capsys, monkeypatch, failure):
    """A sandbox that hides /proc: the check cannot run, says so on stderr with the design's size
    (104 realizations, the tiny study's), and the design is built, not refused for want of a number."""
    def unreadable():
        raise failure

    monkeypatch.setattr(psutil, "virtual_memory", unreadable)
    assert available_memory() is None
    capsys.readouterr()
    assert main(["sample", "--study", STUDY]) == 0
    err = capsys.readouterr().err
    assert "the memory available could not be read; the design (104 realizations" in err, err
    assert Path("data/tiny/design.parquet").exists()
