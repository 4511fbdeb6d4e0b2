"""Hypothesis over every parser: whatever arrives, no undocumented exception escapes."""

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.benches.fuzz import TARGETS, mutate, run_fuzz


@pytest.fixture(scope="module", params=sorted(TARGETS))
def target(request):
    return request.param, *TARGETS[request.param]()


@settings(max_examples=150, deadline=None)
@given(data=st.binary(max_size=400), seed=st.integers(0, 2**32 - 1))
def test_parser_survives_noise_and_mutated_frames(target, data, seed):
    name, run, seeds = target
    run(data)
    run(mutate(random.Random(seed), seeds))


def test_fuzz_command_runs_every_parser_without_crashes(capsys):
    assert run_fuzz(300, seed=1) == 0
    out = capsys.readouterr().out
    for name in TARGETS:
        assert name in out
