//! The derive's roles beyond the grid, under the mirror group and the symmetric groups:
//! sign flips, permuted entries, swapped fields, user functions, and actions that swap or
//! follow an entry. The action laws hold over random values for every element, and the
//! images are the promised ones.

mod common;

use proptest::prelude::*;
use symrl::laws;
use symrl::prelude::*;

/// A legged robot's observation: lateral quantities change sign in the mirror, the left and
/// right legs swap, the row of toes (left to right) reverses.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct RobotObs {
    #[act(negate)]
    lateral_velocity: f32,
    #[act(negate)]
    angular: [f64; 3],
    #[act(swap = right_leg)]
    left_leg: [f32; 2],
    right_leg: [f32; 2],
    #[act(permute)]
    toes: [i32; 4],
    #[act(with = flip_side)]
    leading_side: u8,
    height: f32,
}

/// Side 0 is left, 1 right: the mirror exchanges them.
fn flip_side<G: Reflection>(side: &u8, g: G) -> u8 {
    if g.reflects() {
        1 - side
    } else {
        *side
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Stride {
    #[swap(StepRight)]
    StepLeft,
    StepRight,
    Jump,
}

/// Three identical parcels, in no particular order.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct Parcels {
    #[act(permute)]
    weights: Vec<f32>,
    #[act(permute)]
    delivered: [bool; 3],
    clock: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Pick {
    #[entry(0)]
    First,
    #[entry(1)]
    Second,
    #[entry(2)]
    Third,
    Wait,
}

/// A type whose user function serves one group only: listed with `groups(..)`.
#[derive(Clone, Debug, PartialEq, GroupAction)]
#[act(groups(Mirror))]
struct Wind {
    #[act(with = turn_wind)]
    degrees: i32,
}

fn turn_wind(degrees: &i32, g: Mirror) -> i32 {
    match g {
        Mirror::Identity => *degrees,
        Mirror::Reflect => (360 - degrees) % 360,
    }
}

fn robot() -> impl Strategy<Value = RobotObs> {
    (
        -5.0f32..5.0,
        proptest::array::uniform3(-5.0f64..5.0),
        proptest::array::uniform2(-1.0f32..1.0),
        proptest::array::uniform2(-1.0f32..1.0),
        proptest::array::uniform4(any::<i32>()),
        0u8..2,
        0.0f32..2.0,
    )
        .prop_map(
            |(lateral_velocity, angular, left_leg, right_leg, toes, leading_side, height)| {
                RobotObs {
                    lateral_velocity,
                    angular,
                    left_leg,
                    right_leg,
                    toes,
                    leading_side,
                    height,
                }
            },
        )
}

fn parcels() -> impl Strategy<Value = Parcels> {
    (
        proptest::collection::vec(0.0f32..10.0, 3),
        proptest::array::uniform3(any::<bool>()),
        any::<u32>(),
    )
        .prop_map(|(weights, delivered, clock)| Parcels {
            weights,
            delivered,
            clock,
        })
}

proptest! {
    #![proptest_config(common::config("derive_beyond_grid", 64))]

    #[test]
    fn mirrored_values_obey_the_laws_and_flip_swap_and_reverse(obs in robot()) {
        laws::check_action::<Mirror, _>(&obs).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(obs.act(Mirror::Identity), obs.clone());
        let m = obs.act(Mirror::Reflect);
        prop_assert_eq!(m.lateral_velocity, -obs.lateral_velocity);
        prop_assert_eq!(m.angular, obs.angular.map(|a| -a));
        prop_assert_eq!((m.left_leg, m.right_leg), (obs.right_leg, obs.left_leg));
        let mut toes = obs.toes;
        toes.reverse();
        prop_assert_eq!(m.toes, toes);
        prop_assert_eq!(m.leading_side, 1 - obs.leading_side);
        prop_assert_eq!(m.height, obs.height);
        // A grid group acts too: its mirrors flip signs (no entries to move here, so
        // only the groups that permute entries serve this type).
        laws::check_action::<Trivial, _>(&obs).map_err(|e| TestCaseError::fail(e.to_string()))?;
    }

    #[test]
    fn permuted_entries_obey_the_laws_of_s3_and_move_as_the_permutation_says(p in parcels()) {
        laws::check_action::<Sym<3>, _>(&p).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let cycle = Sym::<3>::new([1, 2, 0]).unwrap();
        let moved = p.act(cycle);
        for i in 0..3 {
            prop_assert_eq!(moved.weights[cycle.image(i)], p.weights[i]);
            prop_assert_eq!(moved.delivered[cycle.image(i)], p.delivered[i]);
        }
        prop_assert_eq!(moved.clock, p.clock);
        // Odd permutations of S_3 reflect: the mirror group is not the only sign.
        laws::check_action::<Mirror, _>(&p).map_err(|e| TestCaseError::fail(e.to_string()))?;
    }
}

#[test]
fn actions_swap_under_the_mirror_and_follow_their_entry_under_s3() {
    laws::check_discrete_action::<Mirror, Stride>().unwrap();
    laws::check_discrete_action::<Sym<2>, Stride>().unwrap();
    laws::check_discrete_action::<Sym<3>, Pick>().unwrap();
    laws::check_discrete_action::<Mirror, Pick>().unwrap();
    assert_eq!(
        Permutation::of_actions::<Mirror, Stride>(Mirror::Reflect).images(),
        &[1, 0, 2]
    );
    let cycle = Sym::<3>::new([1, 2, 0]).unwrap();
    assert_eq!(Pick::First.act(cycle), Pick::Second);
    assert_eq!(Pick::Third.act(cycle), Pick::First);
    assert_eq!(Pick::Wait.act(cycle), Pick::Wait);
    // Under the mirror, the entries of three reverse: first and third exchange.
    assert_eq!(
        Permutation::of_actions::<Mirror, Pick>(Mirror::Reflect).images(),
        &[2, 1, 0, 3]
    );
    // Under FlipX (a grid mirror) the swapped variants exchange as well.
    assert_eq!(Stride::StepLeft.act(FlipX::GENERATOR), Stride::StepRight);
    assert_eq!(Stride::StepLeft.act(C2::GENERATOR), Stride::StepLeft);
}

#[test]
fn listed_groups_get_their_own_impl() {
    let w = Wind { degrees: 90 };
    assert_eq!(w.act(Mirror::Reflect), Wind { degrees: 270 });
    laws::check_action::<Mirror, _>(&w).unwrap();
}

#[test]
#[should_panic(expected = "S_3 permutes sequences of 3 entries, not 2")]
fn a_vec_of_the_wrong_length_under_sym_is_refused_with_a_message() {
    let p = Parcels {
        weights: vec![1.0, 2.0],
        delivered: [false; 3],
        clock: 0,
    };
    let _ = p.act(Sym::<3>::swap(0, 1));
}
