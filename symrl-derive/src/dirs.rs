//! The compass directions and grid groups as the macro knows them, to check at compile time
//! that a set of direction variants is closed under a group.
//!
//! This mirrors `symrl::grid::Dir` and `symrl::group` (which the macro crate cannot depend
//! on); the symrl test suite checks that generated impls agree with the library.

/// The direction names `#[dir(...)]` accepts, with their unit offsets `(dx, dy)` in image
/// coordinates (south is `+dy`) and the `symrl::grid::Dir` variant they stand for.
pub const DIRECTIONS: [(&str, (i32, i32), &str); 8] = [
    ("east", (1, 0), "East"),
    ("north_east", (1, -1), "NorthEast"),
    ("north", (0, -1), "North"),
    ("north_west", (-1, -1), "NorthWest"),
    ("west", (-1, 0), "West"),
    ("south_west", (-1, 1), "SouthWest"),
    ("south", (0, 1), "South"),
    ("south_east", (1, 1), "SouthEast"),
];

/// An element of D4 as `(quarter turns counter-clockwise, mirrored first)`.
type Element = (u8, bool);

/// The groups `#[permute(actions, groups(...))]` accepts, by their `symrl::group` names,
/// with their elements embedded in D4.
pub const GROUPS: [(&str, &[Element]); 8] = [
    ("Trivial", &[(0, false)]),
    ("C2", &[(0, false), (2, false)]),
    ("C4", &[(0, false), (1, false), (2, false), (3, false)]),
    ("FlipX", &[(0, false), (0, true)]),
    ("FlipY", &[(0, false), (2, true)]),
    ("FlipDiagonal", &[(0, false), (1, true)]),
    ("Klein4", &[(0, false), (0, true), (2, true), (2, false)]),
    (
        "D4",
        &[
            (0, false),
            (1, false),
            (2, false),
            (3, false),
            (0, true),
            (1, true),
            (2, true),
            (3, true),
        ],
    ),
];

/// The elements of the named group, if the macro knows it.
pub fn group_elements(name: &str) -> Option<&'static [Element]> {
    GROUPS.iter().find(|(n, _)| *n == name).map(|(_, e)| *e)
}

/// The offset of a direction name, if it is one.
pub fn offset_of(name: &str) -> Option<(i32, i32)> {
    DIRECTIONS
        .iter()
        .find(|(n, ..)| *n == name)
        .map(|(_, o, _)| *o)
}

/// The name of the direction with the given offset.
pub fn name_of(offset: (i32, i32)) -> &'static str {
    DIRECTIONS
        .iter()
        .find(|(_, o, _)| *o == offset)
        .map(|(n, ..)| *n)
        .expect("D4 maps unit offsets to unit offsets")
}

/// The `symrl::grid::Dir` variant of a direction name.
pub fn variant_of(name: &str) -> &'static str {
    DIRECTIONS
        .iter()
        .find(|(n, ..)| *n == name)
        .map(|(.., v)| *v)
        .expect("direction names are validated when parsed")
}

/// The image of an offset under an element: mirror left-right first, then turn.
pub fn apply((turns, flip): Element, (dx, dy): (i32, i32)) -> (i32, i32) {
    let u = if flip { -dx } else { dx };
    match turns % 4 {
        0 => (u, dy),
        1 => (dy, -u),
        2 => (-u, -dy),
        _ => (-dy, u),
    }
}
