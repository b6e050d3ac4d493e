"""Symmetry tables: extension from generators, the checks, transforms, bad input."""

import numpy as np
import pytest

import symrl


def test_mirror_tables_move_observations_and_actions(cartpole_mirror):
    assert cartpole_mirror.elements == ["Identity", "Reflect"]
    obs = np.array([0.1, -0.2, 0.03, 0.4], dtype=np.float32)
    moved = cartpole_mirror.transform_observation(obs, "Reflect")
    assert moved.dtype == np.float32
    np.testing.assert_array_equal(moved, -obs)
    np.testing.assert_array_equal(cartpole_mirror.transform_observation(obs, 0), obs)
    assert [cartpole_mirror.transform_action(a, 1) for a in (0, 1)] == [1, 0]


def test_the_gather_form_reads_entry_i_from_indices_i():
    sym = symrl.Symmetry("Mirror", observation=([2, 1, 0], [1, -1, 1]), action=[0, 1])
    out = sym.transform_observation(np.array([10.0, 20.0, 30.0]), 1)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [30.0, -20.0, 10.0])
    assert sym.observation_table(1) == ([2, 1, 0], [1.0, -1.0, 1.0])


def test_c4_tables_are_extended_from_the_quarter_turn():
    # Four entries turning in a cycle, four moves permuted alike, a fifth action fixed.
    sym = symrl.Symmetry("C4", observation=([1, 2, 3, 0], [1, 1, 1, 1]), action=[1, 2, 3, 0, 4])
    assert sym.order == 4
    obs = np.arange(4.0)
    twice = sym.transform_observation(sym.transform_observation(obs, 1), 1)
    np.testing.assert_array_equal(sym.transform_observation(obs, 2), twice)
    assert sym.action_table(2) == [2, 3, 0, 1, 4]


def test_sym3_takes_one_table_per_adjacent_swap():
    swap01 = ([1, 0, 2], [1, 1, 1])
    swap12 = ([0, 2, 1], [1, 1, 1])
    sym = symrl.Symmetry("Sym(3)", observation=[swap01, swap12], action=[[1, 0, 2], [0, 2, 1]])
    assert sym.order == 6
    moved = {tuple(sym.transform_observation(np.array([0.0, 1.0, 2.0]), g)) for g in range(6)}
    assert len(moved) == 6


def test_images_turn_as_numpy_rot90():
    image = np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3)
    sym = symrl.Symmetry("C4", image=(2, 2, 3), action=[1, 2, 3, 0])
    np.testing.assert_array_equal(sym.transform_observation(image, 1), np.rot90(image))
    flip = symrl.Symmetry("FlipX", image=(2, 3, 1), action=[1, 0])
    wide = np.arange(6, dtype=np.float32).reshape(2, 3, 1)
    np.testing.assert_array_equal(flip.transform_observation(wide, 1), wide[:, ::-1])


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        # Swapping two entries with one sign: twice is not the identity.
        ({"observation": ([1, 0], [1, -1]), "action": [0, 1]}, ValueError, "Reflect ∘ Reflect"),
        ({"observation": ([0, 0], [1, 1]), "action": [0, 1]}, ValueError, "not a permutation"),
        ({"observation": ([0, 1], [1, 0.5]), "action": [0, 1]}, ValueError, "must be 1 or -1"),
        ({"observation": ([0, 1], [1]), "action": [0, 1]}, ValueError, "one sign per index"),
        ({"observation": ([0, -1], [1, 1]), "action": [0, 1]}, ValueError, "negative"),
        ({"observation": ([0, 1], [1, 1]), "action": [1, 1]}, ValueError, "not a permutation"),
        ({"observation": "abc", "action": [0, 1]}, TypeError, "expected"),
        ({"image": (2, 2, 1), "action": [1, 0]}, ValueError, "not a group of the grid"),
    ],
)
def test_bad_tables_are_refused_with_a_clear_message(kwargs, error, message):
    with pytest.raises(error, match=message):
        symrl.Symmetry("Mirror", **kwargs)


def test_a_table_that_does_not_fit_the_group_names_the_failing_pair():
    # A three-cycle as C4's quarter turn: three turns are the identity, four are not.
    with pytest.raises(ValueError, match=r"not an action of C4: L\(.* ∘ .*\) differs"):
        symrl.Symmetry("C4", observation=([1, 2, 0], [1, 1, 1]), action=[1, 2, 3, 0])
    with pytest.raises(ValueError, match="2 generator"):
        symrl.Symmetry("D4", observation=[([0], [1])], action=[[0]])
    with pytest.raises(ValueError, match="unknown group"):
        symrl.Symmetry("Dihedral", observation=([0], [1]), action=[0])
    with pytest.raises(ValueError, match="changes shape"):
        symrl.Symmetry("C4", image=(2, 3, 1), action=[1, 2, 3, 0])


def test_transforms_refuse_wrong_lengths_and_elements(cartpole_mirror):
    with pytest.raises(ValueError, match="3 entries"):
        cartpole_mirror.transform_observation(np.zeros(3), 1)
    with pytest.raises(ValueError, match="not an element"):
        cartpole_mirror.transform_observation(np.zeros(4), "Rotate")
    with pytest.raises(ValueError, match="element 2"):
        cartpole_mirror.transform_action(0, 2)
    with pytest.raises(ValueError, match="action 5"):
        cartpole_mirror.transform_action(5, 1)


def test_docstrings_reach_help():
    assert "rsl_rl" in symrl.Symmetry.__doc__
    assert "five PPO agents" in symrl.Agent.__doc__
    assert "set_state(qpos, qvel)" in symrl.check_symmetry.__doc__
