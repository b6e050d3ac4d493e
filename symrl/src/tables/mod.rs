//! Symmetries given as data: the action of a group on flat vectors and on discrete actions,
//! as tables rather than as `GroupAction` implementations.
//!
//! An environment written outside Rust (a Gymnasium environment, a simulator) has no types
//! to derive an action on; its symmetry arrives as tables, in the form rsl_rl's mirror
//! functions and IsaacLab's symmetry configurations take:
//!
//! - a flat observation (or a continuous action) moves by a **signed permutation** in
//!   *gather* form, `(L_g o)[i] = signs[i] * o[indices[i]]` ([`signed_from_gather`]);
//! - a discrete action moves by a **permutation**, action `a` becoming `images[a]`
//!   ([`Permutation::from_images`]);
//! - an image observation (`rows x cols x channels`, row-major) turns as a
//!   [`Grid`] does under the grid groups ([`image_tables`]).
//!
//! Tables are given per **generator** of the group ([`Generated::generators`]: the
//! mirror's reflection, `C4`'s quarter turn, `S_n`'s adjacent swaps) and extended to every
//! element by composition ([`GroupTables::from_generators`]). They are **checked** when
//! given: the extension is an action only if `L_{g∘h} = L_g L_h` for every pair (for the
//! mirror: applying its table twice gives the identity); a table that fails is refused with
//! the first failing pair and index.
//!
//! ```
//! use symrl::group::Mirror;
//! use symrl::tables::{signed_from_gather, GroupTables};
//!
//! // CartPole: x, x_dot, theta, theta_dot all change sign under the mirror.
//! let mirror = signed_from_gather(&[0, 1, 2, 3], &[-1.0, -1.0, -1.0, -1.0])?;
//! let obs = GroupTables::<Mirror, _>::from_generators(vec![mirror])?;
//! assert_eq!(obs.apply(Mirror::Reflect, &[1.0, 2.0, 3.0, 4.0]), [-1.0, -2.0, -3.0, -4.0]);
//!
//! // A table that swaps two entries and negates one of them is not a mirror: twice is
//! // not the identity.
//! let wrong = signed_from_gather(&[1, 0], &[1.0, -1.0])?;
//! let err = GroupTables::<Mirror, _>::from_generators(vec![wrong]).unwrap_err();
//! assert!(err.to_string().contains("Reflect"), "{err}");
//! # Ok::<(), symrl::tables::TableError>(())
//! ```

mod closure;
mod names;

pub use closure::{Closure, ClosureError, Representation, TableKind};
pub use names::{table_from_names, NamesError};

use crate::action::{Permutation, PermutationError, SignedPermutation};
use crate::grid::{Grid, GridLike, GridShape};
use crate::group::{
    Element, FlipDiagonal, FlipX, FlipY, GridSymmetry, Group, GroupSlot, Mirror, Sym, Trivial, C2,
    C4, D4,
};
use std::fmt::Debug;
use std::marker::PhantomData;

/// Why tables are not an action of a group.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TableError {
    /// Another number of tables than the group has generators.
    #[error("{group} has {expected} generator(s) ({generators}), but {found} table(s) were given")]
    GeneratorCount {
        /// The group.
        group: &'static str,
        /// Its generators, in order.
        generators: String,
        /// How many it has.
        expected: usize,
        /// How many tables were given.
        found: usize,
    },
    /// A table of another length than the first.
    #[error("the table of {element} has {found} entries, the first table has {expected}")]
    Length {
        /// The element whose table it is.
        element: String,
        /// The first table's length.
        expected: usize,
        /// This table's length.
        found: usize,
    },
    /// The indices are not a permutation.
    #[error("the table of {element} is not a permutation: {source}")]
    NotPermutation {
        /// The element (or `"table"` before it is attached to one).
        element: String,
        /// Why.
        source: PermutationError,
    },
    /// Indices and signs of different lengths.
    #[error("{indices} indices but {signs} signs: give one sign per index")]
    SignCount {
        /// Number of indices.
        indices: usize,
        /// Number of signs.
        signs: usize,
    },
    /// A sign that is not `1` or `-1`.
    #[error("sign {index} is {value}; signs must be 1 or -1")]
    Sign {
        /// Its index.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// The identity's table moves something.
    #[error("the identity's table moves entry {index}; it must be the identity")]
    Identity {
        /// The first entry it moves.
        index: usize,
    },
    /// The tables do not compose as the group does.
    #[error(
        "the tables are not an action of {group}: L({g} ∘ {h}) differs from L({g}) L({h}) \
         at entry {index}"
    )]
    NotHomomorphism {
        /// The group.
        group: &'static str,
        /// The first element of the failing pair.
        g: String,
        /// The second.
        h: String,
        /// The first entry where they differ.
        index: usize,
    },
    /// An image whose shape the group does not keep.
    #[error(
        "a {rows}x{cols} image changes shape under {element} (a quarter turn or a diagonal \
         flip); use a square image or a group that keeps the shape (mirror flips)"
    )]
    ImageShape {
        /// The element.
        element: String,
        /// Rows of the image.
        rows: usize,
        /// Columns of the image.
        cols: usize,
    },
}

/// A finite group with a list of generators: every element is a product of them.
pub trait Generated: Group {
    /// The generators, in the order tables are given for them.
    fn generators() -> Vec<Self>;
}

impl<S: GroupSlot> Generated for Element<S> {
    /// The generators the installed group was built from.
    fn generators() -> Vec<Self> {
        let elements = Self::elements();
        Self::group().generators().map(|g| elements[g]).collect()
    }
}

impl Generated for Trivial {
    fn generators() -> Vec<Self> {
        Vec::new()
    }
}

impl Generated for Mirror {
    fn generators() -> Vec<Self> {
        vec![Mirror::Reflect]
    }
}

impl Generated for C4 {
    /// The quarter turn counter-clockwise.
    fn generators() -> Vec<Self> {
        vec![C4::new(1)]
    }
}

impl Generated for D4 {
    /// The quarter turn counter-clockwise, then the left-right flip.
    fn generators() -> Vec<Self> {
        vec![D4::rotation(1), D4::FLIP_X]
    }
}

macro_rules! involution_generators {
    ($($t:ty),*) => {$(
        impl Generated for $t {
            /// The involution.
            fn generators() -> Vec<Self> {
                vec![<$t>::GENERATOR]
            }
        }
    )*};
}

involution_generators!(C2, FlipX, FlipY, FlipDiagonal);

impl<const N: usize> Generated for Sym<N>
where
    Sym<N>: Group,
{
    /// The adjacent transpositions `(0 1), (1 2), …, (N-2 N-1)`.
    fn generators() -> Vec<Self> {
        (1..N).map(|i| Sym::swap(i - 1, i)).collect()
    }
}

/// What a group element does to a flat vector or to the indices of actions: a
/// [`Permutation`] or a [`SignedPermutation`].
pub trait Transform: Clone + Debug + PartialEq + Send + Sync + 'static {
    /// The identity on `len` entries.
    fn identity(len: usize) -> Self;

    /// Number of entries acted on.
    fn len(&self) -> usize;

    /// Whether it acts on no entries.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `self ∘ other`: `other` first.
    fn compose(&self, other: &Self) -> Self;

    /// The first entry on which `self` and `other` differ.
    fn first_difference(&self, other: &Self) -> Option<usize>;
}

impl Transform for Permutation {
    fn identity(len: usize) -> Self {
        Permutation::identity(len)
    }

    fn len(&self) -> usize {
        Permutation::len(self)
    }

    fn compose(&self, other: &Self) -> Self {
        Permutation::compose(self, other)
    }

    fn first_difference(&self, other: &Self) -> Option<usize> {
        (0..self.len()).find(|&i| self.apply(i) != other.apply(i))
    }
}

impl Transform for SignedPermutation {
    fn identity(len: usize) -> Self {
        SignedPermutation::identity(len)
    }

    fn len(&self) -> usize {
        SignedPermutation::len(self)
    }

    /// Entry `i` goes to `other`'s place for it, then on with `self`; the signs multiply.
    fn compose(&self, other: &Self) -> Self {
        let perm = self.perm().compose(other.perm());
        let signs = (0..other.len())
            .map(|i| self.signs()[other.perm().apply(i)] * other.signs()[i])
            .collect();
        SignedPermutation::new(perm, signs)
    }

    fn first_difference(&self, other: &Self) -> Option<usize> {
        (0..self.len()).find(|&i| {
            self.perm().apply(i) != other.perm().apply(i) || self.signs()[i] != other.signs()[i]
        })
    }
}

/// The signed permutation `(L o)[i] = signs[i] * o[indices[i]]` (the gather form users
/// write: output entry `i` is read from input entry `indices[i]`).
///
/// # Errors
/// When `indices` is not a permutation of `0..n`, `signs` has another length, or a sign is
/// not `1` or `-1`.
pub fn signed_from_gather(
    indices: &[usize],
    signs: &[f32],
) -> Result<SignedPermutation, TableError> {
    if indices.len() != signs.len() {
        return Err(TableError::SignCount {
            indices: indices.len(),
            signs: signs.len(),
        });
    }
    if let Some((index, &value)) = signs.iter().enumerate().find(|(_, s)| s.abs() != 1.0) {
        return Err(TableError::Sign { index, value });
    }
    let gather = Permutation::from_images(indices.to_vec()).map_err(|source| {
        TableError::NotPermutation {
            element: "table".into(),
            source,
        }
    })?;
    // Input entry `indices[i]` moves to `i` with the sign of `i`.
    let perm = gather.inverse();
    let moved_signs = (0..indices.len()).map(|j| signs[perm.apply(j)]).collect();
    Ok(SignedPermutation::new(perm, moved_signs))
}

/// The gather form `(indices, signs)` of a signed permutation, the inverse of
/// [`signed_from_gather`].
pub fn signed_to_gather(table: &SignedPermutation) -> (Vec<usize>, Vec<f32>) {
    let inverse = table.perm().inverse();
    let indices: Vec<usize> = (0..table.len()).map(|i| inverse.apply(i)).collect();
    let signs = indices.iter().map(|&j| table.signs()[j]).collect();
    (indices, signs)
}

/// One table per element of `G`, in the order of [`Group::elements`], checked to be an
/// action: the identity's table is the identity and `L_{g∘h} = L_g L_h` for every pair.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupTables<G, T> {
    tables: Vec<T>,
    group: PhantomData<fn() -> G>,
}

impl<G: Generated, T: Transform> GroupTables<G, T> {
    /// The tables of every element, from one table per generator (in the order of
    /// [`Generated::generators`]), extended by composition.
    ///
    /// # Errors
    /// When there is not one table per generator, the tables differ in length, or their
    /// extension is not an action of `G` (the first failing pair and entry).
    pub fn from_generators(generators: Vec<T>) -> Result<Self, TableError> {
        let elements = G::generators();
        if generators.len() != elements.len() {
            return Err(TableError::GeneratorCount {
                group: group_name::<G>(),
                generators: format!("{elements:?}"),
                expected: elements.len(),
                found: generators.len(),
            });
        }
        let len = generators.first().map_or(0, Transform::len);
        for (g, table) in elements.iter().zip(&generators) {
            check_length(*g, table, len)?;
        }
        let mut tables: Vec<Option<T>> = vec![None; G::order()];
        tables[G::identity().element_index()] = Some(T::identity(len));
        let mut frontier = vec![G::identity()];
        while let Some(x) = frontier.pop() {
            let tx = tables[x.element_index()].clone().expect("reached");
            for (s, ts) in elements.iter().zip(&generators) {
                let y = s.compose(x);
                let slot = &mut tables[y.element_index()];
                if slot.is_none() {
                    *slot = Some(ts.compose(&tx));
                    frontier.push(y);
                }
            }
        }
        let tables = tables
            .into_iter()
            .map(|t| t.expect("the generators generate the group"))
            .collect();
        Self::checked(tables)
    }

    /// The tables of every element, in the order of [`Group::elements`].
    ///
    /// # Errors
    /// When there is not one table per element, the tables differ in length, or they are
    /// not an action of `G`.
    pub fn from_elements(tables: Vec<T>) -> Result<Self, TableError> {
        if tables.len() != G::order() {
            return Err(TableError::GeneratorCount {
                group: group_name::<G>(),
                generators: format!("every element: {:?}", G::elements()),
                expected: G::order(),
                found: tables.len(),
            });
        }
        let len = tables.first().map_or(0, Transform::len);
        for (g, table) in G::elements().iter().zip(&tables) {
            check_length(*g, table, len)?;
        }
        Self::checked(tables)
    }

    /// `tables` (one per element, all of one length) if they are an action.
    fn checked(tables: Vec<T>) -> Result<Self, TableError> {
        let len = tables.first().map_or(0, Transform::len);
        if let Some(index) =
            tables[G::identity().element_index()].first_difference(&T::identity(len))
        {
            return Err(TableError::Identity { index });
        }
        for &g in G::elements() {
            for &h in G::elements() {
                let composed = tables[g.element_index()].compose(&tables[h.element_index()]);
                if let Some(index) =
                    tables[g.compose(h).element_index()].first_difference(&composed)
                {
                    return Err(TableError::NotHomomorphism {
                        group: group_name::<G>(),
                        g: format!("{g:?}"),
                        h: format!("{h:?}"),
                        index,
                    });
                }
            }
        }
        Ok(GroupTables {
            tables,
            group: PhantomData,
        })
    }
}

impl<G: Group, T: Transform> GroupTables<G, T> {
    /// The table of `g`.
    pub fn get(&self, g: G) -> &T {
        &self.tables[g.element_index()]
    }

    /// Every element's table, in the order of [`Group::elements`].
    pub fn tables(&self) -> &[T] {
        &self.tables
    }

    /// Number of entries the tables act on.
    pub fn len(&self) -> usize {
        self.tables.first().map_or(0, Transform::len)
    }

    /// Whether the tables act on no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl<G: Group> GroupTables<G, SignedPermutation> {
    /// `L_g v`.
    ///
    /// # Panics
    /// When `v` has another length than the tables.
    pub fn apply(&self, g: G, v: &[f32]) -> Vec<f32> {
        assert_eq!(
            v.len(),
            self.len(),
            "a vector of {} entries for tables of {}",
            v.len(),
            self.len()
        );
        self.get(g).apply(v)
    }
}

/// The tables of a grid group on images of `rows x cols x channels` values, row-major
/// (channels last, as NumPy holds an `H x W x C` array): the permutations by which
/// [`Grid`] turns, so that an image and a `Grid` of the same values agree under every
/// element (all signs `+1`).
///
/// # Errors
/// When an element changes the shape of a non-square image.
pub fn image_tables<G: GridSymmetry>(
    rows: usize,
    cols: usize,
    channels: usize,
) -> Result<GroupTables<G, SignedPermutation>, TableError> {
    let shape = GridShape::new(rows, cols);
    let indices = Grid::from_fn(shape, channels, |pos, c| {
        (pos.y as usize * cols + pos.x as usize) * channels + c
    });
    let tables = G::elements()
        .iter()
        .map(|&g| {
            let moved = indices.act_grid(g.to_d4());
            if moved.shape() != shape {
                return Err(TableError::ImageShape {
                    element: format!("{g:?}"),
                    rows,
                    cols,
                });
            }
            let n = moved.as_slice().len();
            signed_from_gather(moved.as_slice(), &vec![1.0; n])
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(GroupTables {
        tables,
        group: PhantomData,
    })
}

/// The table of `element` if its length is `len`.
fn check_length<G: Group, T: Transform>(
    element: G,
    table: &T,
    len: usize,
) -> Result<(), TableError> {
    if table.len() == len {
        Ok(())
    } else {
        Err(TableError::Length {
            element: format!("{element:?}"),
            expected: len,
            found: table.len(),
        })
    }
}

/// The group's type name without its path.
fn group_name<G>() -> &'static str {
    let name = std::any::type_name::<G>();
    let base = name.split('<').next().unwrap_or(name);
    let start = base.rfind("::").map_or(0, |i| i + 2);
    &name[start..]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::GroupAction;
    use proptest::prelude::*;

    /// A signed permutation of `n` entries from a shuffle and sign bits.
    fn signed(n: usize) -> impl Strategy<Value = SignedPermutation> {
        (
            Just((0..n).collect::<Vec<usize>>()).prop_shuffle(),
            proptest::collection::vec(any::<bool>(), n),
        )
            .prop_map(|(indices, negate)| {
                let signs: Vec<f32> = negate.iter().map(|&m| if m { -1.0 } else { 1.0 }).collect();
                signed_from_gather(&indices, &signs).unwrap()
            })
    }

    fn values(n: usize) -> impl Strategy<Value = Vec<f32>> {
        proptest::collection::vec(-10.0f32..10.0, n)
    }

    proptest! {
        #[test]
        fn the_gather_form_reads_output_entries_from_the_indices(
            (table, v) in (1usize..9).prop_flat_map(|n| (signed(n), values(n)))
        ) {
            let (indices, signs) = signed_to_gather(&table);
            let out = table.apply(&v);
            for i in 0..v.len() {
                prop_assert_eq!(out[i], signs[i] * v[indices[i]]);
            }
            prop_assert_eq!(signed_from_gather(&indices, &signs).unwrap(), table);
        }

        #[test]
        fn a_mirror_table_is_accepted_exactly_when_it_is_an_involution(
            (table, v) in (1usize..7).prop_flat_map(|n| (signed(n), values(n)))
        ) {
            let twice = table.compose(&table);
            let result = GroupTables::<Mirror, _>::from_generators(vec![table.clone()]);
            if twice == SignedPermutation::identity(table.len()) {
                let tables = result.unwrap();
                prop_assert_eq!(tables.apply(Mirror::Reflect, &v), table.apply(&v));
                prop_assert_eq!(tables.apply(Mirror::Identity, &v), v);
            } else {
                let err = result.unwrap_err();
                let is_homomorphism_error = matches!(err, TableError::NotHomomorphism { .. });
                prop_assert!(is_homomorphism_error, "{}", err);
            }
        }

        #[test]
        fn tables_of_sym_from_its_adjacent_swaps_are_its_action_on_entries(v in values(4)) {
            let swaps = Sym::<4>::generators()
                .into_iter()
                .map(|s| {
                    let mut indices: Vec<usize> = (0..4).collect();
                    let (a, b) = (0..4).map(|i| (i, s.image(i))).find(|(i, j)| i != j).unwrap();
                    indices.swap(a, b);
                    signed_from_gather(&indices, &[1.0; 4]).unwrap()
                })
                .collect();
            let tables = GroupTables::<Sym<4>, _>::from_generators(swaps).unwrap();
            for &g in Sym::<4>::elements() {
                let moved = tables.apply(g, &v);
                for (i, x) in v.iter().enumerate() {
                    prop_assert_eq!(moved[g.image(i)], *x);
                }
                for &h in Sym::<4>::elements() {
                    prop_assert_eq!(tables.apply(g.compose(h), &v), tables.apply(g, &tables.apply(h, &v)));
                }
            }
        }

        #[test]
        fn image_tables_turn_images_as_grids_turn(
            (n, channels) in (1usize..6, 1usize..4),
            seed in any::<u64>(),
        ) {
            let data: Vec<f32> = (0..n * n * channels).map(|i| (seed.wrapping_mul(i as u64 + 1) % 97) as f32).collect();
            let grid = Grid::from_vec(GridShape::square(n), channels, data.clone()).unwrap();
            let tables = image_tables::<D4>(n, n, channels).unwrap();
            for &g in D4::elements() {
                prop_assert_eq!(tables.apply(g, &data), grid.act(g).as_slice().to_vec());
            }
        }
    }

    #[test]
    fn a_c4_table_whose_fourth_power_is_not_the_identity_names_the_failing_pair() {
        // Negating entry 0 at each quarter turn: four turns negate it four times (fine),
        // but a cycle of three entries returns after three turns, not four.
        let turn = signed_from_gather(&[1, 2, 0], &[1.0; 3]).unwrap();
        let err = GroupTables::<C4, _>::from_generators(vec![turn]).unwrap_err();
        assert!(
            matches!(&err, TableError::NotHomomorphism { group: "C4", .. }),
            "{err}"
        );
        let cycle = signed_from_gather(&[1, 2, 3, 0], &[1.0; 4]).unwrap();
        assert!(GroupTables::<C4, _>::from_generators(vec![cycle]).is_ok());
    }

    #[test]
    fn bad_tables_are_refused_with_what_is_wrong() {
        let mirror = || signed_from_gather(&[0, 1], &[1.0, -1.0]).unwrap();
        let count = GroupTables::<D4, _>::from_generators(vec![mirror()]).unwrap_err();
        assert!(count.to_string().contains("2 generator(s)"), "{count}");
        let other = signed_from_gather(&[0, 1, 2], &[1.0; 3]).unwrap();
        let length = GroupTables::<D4, _>::from_generators(vec![mirror(), other]).unwrap_err();
        assert_eq!(
            length,
            TableError::Length {
                element: format!("{:?}", D4::FLIP_X),
                expected: 2,
                found: 3
            }
        );
        assert!(matches!(
            signed_from_gather(&[0, 0], &[1.0, 1.0]),
            Err(TableError::NotPermutation { .. })
        ));
        assert_eq!(
            signed_from_gather(&[1, 0], &[1.0, 0.5]),
            Err(TableError::Sign {
                index: 1,
                value: 0.5
            })
        );
        assert_eq!(
            signed_from_gather(&[1, 0], &[1.0]),
            Err(TableError::SignCount {
                indices: 2,
                signs: 1
            })
        );
        let moved = Permutation::from_images(vec![1, 0]).unwrap();
        let identity_moves =
            GroupTables::<Mirror, _>::from_elements(vec![moved.clone(), moved]).unwrap_err();
        assert_eq!(identity_moves, TableError::Identity { index: 0 });
        let turn = image_tables::<C4>(2, 3, 1).unwrap_err();
        assert!(
            matches!(
                turn,
                TableError::ImageShape {
                    rows: 2,
                    cols: 3,
                    ..
                }
            ),
            "{turn}"
        );
        assert!(image_tables::<FlipX>(2, 3, 1).is_ok());
    }

    #[test]
    fn discrete_action_tables_compose_like_the_group() {
        let swap = Permutation::from_images(vec![1, 0]).unwrap();
        let tables = GroupTables::<Mirror, _>::from_generators(vec![swap.clone()]).unwrap();
        assert_eq!(tables.get(Mirror::Reflect), &swap);
        let turn = Permutation::from_images(vec![1, 2, 3, 0, 4]).unwrap();
        let c4 = GroupTables::<C4, _>::from_generators(vec![turn]).unwrap();
        assert_eq!(c4.get(C4::new(2)).images(), &[2, 3, 0, 1, 4]);
    }
}
