//! Property tests of the action laws on every spatial type for every grid group, and of
//! the geometric conventions.

mod common;

use proptest::prelude::*;
use symrl::laws;
use symrl::prelude::*;

proptest! {
    #![proptest_config(common::config("grid_actions", 300))]

    #[test]
    fn grids_satisfy_the_action_laws(grid in common::grid()) {
        for_each_group!(G => {
            laws::check_action::<G, _>(&grid).map_err(|e| TestCaseError::fail(e.to_string()))?;
        });
    }

    #[test]
    fn framed_positions_satisfy_the_action_laws((grid, pos) in common::grid_and_pos()) {
        let framed = Framed::new(pos, grid.shape());
        for_each_group!(G => {
            laws::check_action::<G, _>(&framed).map_err(|e| TestCaseError::fail(e.to_string()))?;
        });
    }

    #[test]
    fn positions_move_with_their_grid((grid, pos) in common::grid_and_pos()) {
        let before = grid.cell(pos).unwrap().to_vec();
        for &g in D4::elements() {
            let turned = grid.act(g);
            prop_assert_eq!(turned.shape(), grid.shape().act(g));
            let moved = pos.act_in(g, grid.shape());
            prop_assert!(turned.shape().contains(moved), "{:?} left the grid under {:?}", moved, g);
            prop_assert_eq!(turned.cell(moved).unwrap(), &before[..]);
        }
    }

    #[test]
    fn shape_preserving_groups_keep_non_square_shapes(grid in common::grid()) {
        for &g in Klein4::elements() {
            prop_assert_eq!(grid.act(g).shape(), grid.shape());
        }
    }

    #[test]
    fn directions_and_offsets_satisfy_the_action_laws(d in common::dir(), v in common::vec2()) {
        for_each_group!(G => {
            laws::check_action::<G, _>(&d).map_err(|e| TestCaseError::fail(e.to_string()))?;
            laws::check_action::<G, _>(&v).map_err(|e| TestCaseError::fail(e.to_string()))?;
        });
        for &g in D4::elements() {
            prop_assert_eq!(d.act(g).offset(), d.offset().act(g));
        }
    }

    #[test]
    fn moving_by_a_direction_commutes_with_the_group((grid, pos) in common::grid_and_pos(), d in common::dir()) {
        let shape = grid.shape();
        let step = d.offset();
        let target = pos.offset(step.dx, step.dy);
        for &g in D4::elements() {
            let turned_step = d.act(g).offset();
            let from = pos.act_in(g, shape);
            prop_assert_eq!(from.offset(turned_step.dx, turned_step.dy), target.act_in(g, shape));
        }
    }

    #[test]
    fn collections_of_points_and_vectors_act_elementwise(
        (grid, pos) in common::grid_and_pos(),
        ds in proptest::collection::vec(common::dir(), 0..5),
    ) {
        let shape = grid.shape();
        let trail = Framed::new(vec![pos, pos, Pos::new(-1, 3)], shape);
        for_each_group!(G => {
            laws::check_action::<G, _>(&trail).map_err(|e| TestCaseError::fail(e.to_string()))?;
            laws::check_action::<G, _>(&ds).map_err(|e| TestCaseError::fail(e.to_string()))?;
        });
    }
}

#[test]
fn a_quarter_turn_is_counter_clockwise_as_displayed() {
    // 2 rows x 3 cols:   a b c        turned:  c f
    //                    d e f                 b e
    //                                          a d
    let grid = Grid::from_vec(GridShape::new(2, 3), 1, vec!['a', 'b', 'c', 'd', 'e', 'f']).unwrap();
    let turned = grid.act(C4::new(1));
    assert_eq!(turned.shape(), GridShape::new(3, 2));
    assert_eq!(turned.as_slice(), &['c', 'f', 'b', 'e', 'a', 'd']);
    assert_eq!(Dir::East.act(C4::new(1)), Dir::North);
    assert_eq!(Dir::South.act(C4::new(1)), Dir::East);
    assert_eq!(
        Pos::new(2, 0).act_in(D4::rotation(1), grid.shape()),
        Pos::new(0, 0)
    );
}

#[test]
fn mirrors_swap_the_expected_directions() {
    assert_eq!(Dir::East.act(FlipX::GENERATOR), Dir::West);
    assert_eq!(Dir::North.act(FlipX::GENERATOR), Dir::North);
    assert_eq!(Dir::North.act(FlipY::GENERATOR), Dir::South);
    assert_eq!(Dir::East.act(FlipDiagonal::GENERATOR), Dir::South);
    assert_eq!(Dir::NorthEast.act(D4::ANTI_TRANSPOSE), Dir::NorthEast);
    let grid = Grid::from_vec(GridShape::new(1, 3), 1, vec![1, 2, 3]).unwrap();
    assert_eq!(grid.act(FlipX::GENERATOR).as_slice(), &[3, 2, 1]);
    assert_eq!(
        grid.act(FlipDiagonal::GENERATOR).shape(),
        GridShape::new(3, 1)
    );
}

#[test]
fn channels_first_layout() {
    let grid = Grid::from_fn(GridShape::new(2, 2), 2, |p, c| {
        (10 * c as i32 + p.y * 2 + p.x) as f32
    });
    let mut out = vec![0.0; 8];
    grid.write_channels_first(&mut out);
    assert_eq!(out, vec![0.0, 1.0, 2.0, 3.0, 10.0, 11.0, 12.0, 13.0]);
}
