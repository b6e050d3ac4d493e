//! Types that only these tests use get their group actions from the derive alone; the
//! action laws hold for every grid group over random values.

mod common;

use proptest::prelude::*;
use symrl::laws;
use symrl::prelude::*;

/// An observation of a made-up warehouse robot: every kind of field.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct WarehouseObs {
    #[rotate(grid)]
    shelves: Grid<i32>,
    #[rotate(point(in = shelves))]
    robot: Pos,
    #[rotate(point)]
    parcels: Vec<Pos>,
    #[rotate(vector)]
    heading: Dir,
    #[rotate(nested)]
    last: Option<Lift>,
    #[rotate(nested)]
    mask: ActionMask<Lift>,
    charge: f32,
    #[rotate(invariant)]
    tag: String,
}

/// Actions of the robot: four moves and two fixed ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, GroupAction, DiscreteAction)]
#[permute(actions)]
enum Lift {
    #[dir(east)]
    East,
    #[dir(north)]
    North,
    #[dir(west)]
    West,
    #[dir(south)]
    South,
    #[action(name = "pick")]
    PickUp,
    Drop,
}

/// A generic tuple struct.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct Layers<T>(#[rotate(grid)] Grid<T>, #[rotate(point)] Option<Pos>, T);

/// A generic struct nesting another derived type.
#[derive(Clone, Debug, PartialEq, GroupAction)]
struct Wrapped<T: Clone + std::fmt::Debug> {
    #[rotate(nested)]
    inner: Layers<T>,
    #[rotate(vector)]
    wind: Vec2,
}

/// An enum with data.
#[derive(Clone, Debug, PartialEq, GroupAction)]
enum Sensor {
    Camera {
        #[rotate(grid)]
        image: Grid<u8>,
        #[rotate(point(in = image))]
        focus: Pos,
    },
    Compass(#[rotate(vector)] Dir),
    Battery(f32),
    Off,
}

/// Moves in all eight directions, closed under D4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions)]
enum King {
    #[dir(east)]
    E,
    #[dir(north_east)]
    Ne,
    #[dir(north)]
    N,
    #[dir(north_west)]
    Nw,
    #[dir(west)]
    W,
    #[dir(south_west)]
    Sw,
    #[dir(south)]
    S,
    #[dir(south_east)]
    Se,
}

/// Left and right only: closed under the mirrors and the half turn, not under D4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
#[permute(actions, groups(FlipX, FlipY, C2, Klein4))]
enum Slide {
    #[dir(west)]
    Left,
    #[dir(east)]
    Right,
    Wait,
}

fn lift() -> impl Strategy<Value = Lift> {
    (0..Lift::count()).prop_map(|i| Lift::from_index(i).unwrap())
}

fn warehouse() -> impl Strategy<Value = WarehouseObs> {
    common::grid()
        .prop_flat_map(|shelves| {
            let shape = shelves.shape();
            (
                Just(shelves),
                common::pos_in(shape),
                proptest::collection::vec(common::pos_in(shape), 0..4),
                common::dir(),
                proptest::option::of(lift()),
                proptest::collection::vec(any::<bool>(), Lift::count()),
                any::<f32>().prop_filter("comparable", |x| !x.is_nan()),
            )
        })
        .prop_map(
            |(shelves, robot, parcels, heading, last, mask, charge)| WarehouseObs {
                shelves,
                robot,
                parcels,
                heading,
                last,
                mask: ActionMask::from_flags(&mask),
                charge,
                tag: "w1".into(),
            },
        )
}

proptest! {
    #![proptest_config(common::config("derive", 300))]

    #[test]
    fn derived_struct_satisfies_the_action_laws(obs in warehouse()) {
        for_each_group!(G => {
            laws::check_action::<G, _>(&obs).map_err(|e| TestCaseError::fail(e.to_string()))?;
        });
    }

    #[test]
    fn derived_struct_moves_each_field_as_its_attribute_says(obs in warehouse()) {
        let shape = obs.shelves.shape();
        for &g in D4::elements() {
            let t = obs.act(g);
            prop_assert_eq!(&t.shelves, &obs.shelves.act(g));
            prop_assert_eq!(t.robot, obs.robot.act_in(g, shape));
            prop_assert_eq!(&t.parcels, &obs.parcels.act_in(g, shape));
            prop_assert_eq!(t.heading, obs.heading.act(g));
            prop_assert_eq!(t.last, obs.last.map(|a| a.act(g)));
            prop_assert_eq!(t.charge.to_bits(), obs.charge.to_bits());
            prop_assert_eq!(&t.tag, &obs.tag);
            // The value under the robot moves with it.
            prop_assert_eq!(t.shelves.cell(t.robot), obs.shelves.cell(obs.robot));
            for a in Lift::all() {
                prop_assert_eq!(t.mask.allows(a.act(g)), obs.mask.allows(a));
            }
        }
    }

    #[test]
    fn derived_generic_types_satisfy_the_action_laws(
        (grid, pos) in common::grid_and_pos(),
        extra in any::<i32>(),
        wind in common::vec2(),
    ) {
        let layers = Layers(grid, Some(pos), extra);
        let wrapped = Wrapped { inner: layers.clone(), wind };
        for_each_group!(G => {
            laws::check_action::<G, _>(&layers).map_err(|e| TestCaseError::fail(e.to_string()))?;
            laws::check_action::<G, _>(&wrapped).map_err(|e| TestCaseError::fail(e.to_string()))?;
        });
    }

    #[test]
    fn derived_data_enum_satisfies_the_action_laws(
        (grid, pos) in common::grid_and_pos(),
        d in common::dir(),
        level in 0.0f32..1.0,
    ) {
        let image = Grid::from_vec(grid.shape(), grid.channels(), grid.as_slice().iter().map(|&v| v as u8).collect()).unwrap();
        let camera = Sensor::Camera { image: image.clone(), focus: pos };
        for &g in D4::elements() {
            match camera.act(g) {
                Sensor::Camera { image: turned, focus } => {
                    prop_assert_eq!(turned.cell(focus), image.cell(pos));
                }
                other => prop_assert!(false, "variant changed: {:?}", other),
            }
        }
        for sensor in [camera, Sensor::Compass(d), Sensor::Battery(level), Sensor::Off] {
            for_each_group!(G => {
                laws::check_action::<G, _>(&sensor).map_err(|e| TestCaseError::fail(e.to_string()))?;
            });
        }
    }
}

#[test]
fn derived_action_enums_satisfy_the_laws_for_every_group() {
    for_each_group!(G => {
        laws::check_discrete_action::<G, Lift>().unwrap();
        laws::check_discrete_action::<G, King>().unwrap();
    });
    laws::check_discrete_action::<FlipX, Slide>().unwrap();
    laws::check_discrete_action::<FlipY, Slide>().unwrap();
    laws::check_discrete_action::<C2, Slide>().unwrap();
    laws::check_discrete_action::<Klein4, Slide>().unwrap();
}

#[test]
fn derived_action_permutations_follow_the_directions() {
    let dir_of = |a: Lift| a.direction();
    assert_eq!(Lift::North.direction(), Some(Dir::North));
    assert_eq!(Lift::PickUp.direction(), None);
    assert_eq!(King::Sw.direction(), Some(Dir::SouthWest));
    for &g in D4::elements() {
        let k = Permutation::of_actions::<D4, Lift>(g);
        for a in Lift::all() {
            let image = Lift::from_index(k.apply(a.index())).unwrap();
            assert_eq!(
                dir_of(image),
                dir_of(a).map(|d| d.act(g)),
                "{a:?} under {g:?}"
            );
            if dir_of(a).is_none() {
                assert_eq!(image, a);
            }
        }
    }
    assert_eq!(King::E.act(C4::new(1)), King::N);
    assert_eq!(King::Ne.act(FlipX::GENERATOR), King::Nw);
    assert_eq!(Slide::Left.act(C2::GENERATOR), Slide::Right);
    assert_eq!(Slide::Wait.act(FlipY::GENERATOR), Slide::Wait);
}

#[test]
fn derived_discrete_action_indexes_and_names() {
    assert_eq!(Lift::count(), 6);
    assert_eq!(
        Lift::names(),
        &["east", "north", "west", "south", "pick", "drop"]
    );
    assert_eq!(Lift::PickUp.index(), 4);
    assert_eq!(Lift::from_index(5), Some(Lift::Drop));
    assert_eq!(Lift::from_index(6), None);
    assert_eq!(King::Nw.name(), "nw");
    assert_eq!(Lift::all().collect::<Vec<_>>().len(), 6);
}

#[test]
fn non_square_grids_with_points_under_quarter_turns() {
    let obs = Layers(
        Grid::filled(GridShape::new(2, 5), 1, 0u8),
        Some(Pos::new(4, 1)),
        7u8,
    );
    let Layers(grid, pos, _) = obs.act(C4::new(1));
    assert_eq!(grid.shape(), GridShape::new(5, 2));
    assert_eq!(pos, Some(Pos::new(1, 0)));
}
