"""Shared fixtures: the symmetries of the environments the tests use."""

import pytest

import symrl

CARTPOLE_SIGNS = [-1, -1, -1, -1]
# InvertedDoublePendulum-v5: x, sin(q1), sin(q2), cos(q1), cos(q2), three velocities, the
# slider's constraint force. The mirror negates the positions, sines, velocities and force.
PENDULUM_SIGNS = [-1, -1, -1, 1, 1, -1, -1, -1, -1]


@pytest.fixture
def cartpole_mirror():
    return symrl.Symmetry("Mirror", observation=([0, 1, 2, 3], CARTPOLE_SIGNS), action=[1, 0])


@pytest.fixture
def double_pendulum_mirror():
    return symrl.Symmetry("Mirror", observation=(list(range(9)), PENDULUM_SIGNS), action=([0], [-1]))
