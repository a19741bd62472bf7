"""The compaction bound's pieces (benchmarks/adaptive_profile.py): the queue replay that gives the
kernel's idle lanes, and the every-step-dt variant of the kernel (whose anchor must stay in it)."""

import numpy as np
import pytest

from benchmarks.adaptive_profile import (
    EVERY_STEP_FINE,
    FINE_CHOICE,
    KERNEL_SOURCE,
    every_step_fine,
    lane_iterations,
    lane_utilization,
)
from pipeline.bench.harness import REPO_ROOT


def _iterations_step_by_step(attempts, width):
    """The queue stepped one block iteration at a time: an independent reading of the kernel's
    rules (lanes in order, a new member steps from the next iteration, empty members skipped)."""
    remaining = [0] * width
    members = list(attempts)
    queue = 0

    def take():
        nonlocal queue
        while queue < len(members):
            steps = members[queue]
            queue += 1
            if steps > 0:
                return steps
        return 0

    for lane in range(width):
        remaining[lane] = take()
    iterations = 0
    while any(remaining):
        iterations += 1
        for lane in range(width):
            if remaining[lane] > 0:
                remaining[lane] -= 1
                if remaining[lane] == 0:
                    remaining[lane] = take()
    return iterations


def test_equal_members_fill_every_lane():
    # 96 members of 10 steps on 32 lanes: three members per lane, 30 iterations, no idle lane
    assert lane_iterations(np.full(96, 10), 32) == 30
    assert lane_utilization(np.full(96, 10), 32) == 1.0


def test_one_long_member_holds_the_block():
    # 31 members of 1 step and one of 100: the block steps 100 times, 131 of 3,200 lane-steps used
    attempts = np.array([1] * 31 + [100])
    assert lane_iterations(attempts, 32) == 100
    assert lane_utilization(attempts, 32) == pytest.approx(131 / 3200)


def test_fewer_members_than_lanes_and_members_that_never_step():
    assert lane_iterations(np.array([5, 0, 7]), 32) == 7
    assert lane_iterations(np.array([0, 0]), 32) == 0
    assert lane_utilization(np.array([0, 0]), 32) == 1.0


def test_the_replay_agrees_with_the_queue_stepped_one_iteration_at_a_time():
    rng = np.random.default_rng(26)
    for _ in range(50):
        n = int(rng.integers(1, 200))
        attempts = rng.integers(0, 60, n) * rng.integers(1, 4, n)  # some lanes far longer
        width = int(rng.choice([1, 3, 8, 32]))
        assert lane_iterations(attempts, width) == _iterations_step_by_step(attempts.tolist(), width)


def test_the_variant_replaces_the_one_fine_step_choice_and_still_parses():
    source = (REPO_ROOT / KERNEL_SOURCE).read_text()
    variant = every_step_fine(source)
    assert FINE_CHOICE not in variant and variant.count(EVERY_STEP_FINE) == 1
    assert len(variant.splitlines()) == len(source.splitlines())
    compile(variant, str(KERNEL_SOURCE), "exec")  # still Python, indentation included


def test_a_kernel_without_the_choice_is_refused_by_name():
    with pytest.raises(ValueError, match="0 copies of 'fine = "):
        every_step_fine("def f():\n    pass\n")
