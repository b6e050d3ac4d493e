//! The group that generator tables generate: one group acting on several things at once.
//!
//! A symmetry given as data has one table per generator for each thing the group moves:
//! the observation, the action, perhaps the simulator's state. They are three
//! representations of one abstract group, so [`Closure::new`] closes the *tuples* of
//! tables together, breadth first over words in the generators, and keys each element by
//! its observation table (the first representation). A tuple whose observation table is
//! already known but whose other tables differ is a relation that holds among the
//! observation tables and fails among the others: the tables are not one group, and the
//! error names the relation (`g0^2 = e`, `g0*g1 = g1*g0`) and the representation that
//! breaks it.
//!
//! ```
//! use symrl::tables::{signed_from_gather, Closure, Representation};
//!
//! // A quadruped's two mirrors. Observation: the heights of its four legs (front-left,
//! // front-right, hind-left, hind-right), a lateral and a longitudinal velocity; action: a
//! // lateral and a longitudinal force.
//! let obs = vec![
//!     signed_from_gather(&[1, 0, 3, 2, 4, 5], &[1.0, 1.0, 1.0, 1.0, -1.0, 1.0])?, // left-right
//!     signed_from_gather(&[2, 3, 0, 1, 4, 5], &[1.0, 1.0, 1.0, 1.0, 1.0, -1.0])?, // front-back
//! ];
//! let act = vec![
//!     signed_from_gather(&[0, 1], &[-1.0, 1.0])?,
//!     signed_from_gather(&[0, 1], &[1.0, -1.0])?,
//! ];
//! let closure = Closure::new(
//!     None,
//!     vec![Representation::signed("observation", obs), Representation::signed("action", act)],
//! )?;
//! assert_eq!(closure.group().order(), 4);
//! assert_eq!(closure.group().names(), ["e", "g0", "g1", "g0*g1"]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::{Generated, GroupTables, TableError, Transform};
use crate::action::{Permutation, SignedPermutation};
use crate::group::{
    check_generator_names, word_name, FiniteGroup, FiniteGroupError, Group, MAX_ORDER,
};
use std::collections::{HashMap, VecDeque};
use std::fmt::Write;
use std::marker::PhantomData;

/// What a representation's tables are: signed permutations of a vector, or permutations
/// of discrete actions (signed permutations with every sign `+1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableKind {
    /// Signed permutations of a vector's entries.
    Signed,
    /// Permutations of indices.
    Permutation,
}

/// One thing the group moves, with one table per generator.
#[derive(Clone, Debug, PartialEq)]
pub struct Representation {
    name: String,
    kind: TableKind,
    generators: Vec<SignedPermutation>,
}

impl Representation {
    /// Signed permutations of a vector (an observation, a state, a continuous action).
    pub fn signed(name: impl Into<String>, generators: Vec<SignedPermutation>) -> Self {
        Representation {
            name: name.into(),
            kind: TableKind::Signed,
            generators,
        }
    }

    /// Permutations of discrete actions.
    pub fn permutations(name: impl Into<String>, generators: Vec<Permutation>) -> Self {
        let generators = generators
            .into_iter()
            .map(|p| {
                let n = p.len();
                SignedPermutation::new(p, vec![1.0; n])
            })
            .collect();
        Representation {
            name: name.into(),
            kind: TableKind::Permutation,
            generators,
        }
    }

    /// The representation's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What its tables are.
    pub fn kind(&self) -> TableKind {
        self.kind
    }

    /// Number of entries its tables move.
    pub fn len(&self) -> usize {
        self.generators.first().map_or(0, SignedPermutation::len)
    }

    /// Whether its tables move no entry.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Why generator tables do not make a group.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClosureError {
    /// No representation was given.
    #[error("no tables were given: the first representation (the observation) defines the group")]
    NoRepresentation,
    /// A representation with another number of tables than the first.
    #[error("the {representation} has {found} generator table(s), the {first} has {expected}")]
    GeneratorCount {
        /// The representation.
        representation: String,
        /// The first representation.
        first: String,
        /// The first one's number of tables.
        expected: usize,
        /// This one's.
        found: usize,
    },
    /// A table of another length than its representation's first.
    #[error(
        "the {representation} table of generator {generator} has {found} entries, its first \
         has {expected}"
    )]
    Length {
        /// The representation.
        representation: String,
        /// The generator.
        generator: String,
        /// The first table's length.
        expected: usize,
        /// This one's.
        found: usize,
    },
    /// Bad generator names or a group too large.
    #[error(transparent)]
    Group(#[from] FiniteGroupError),
    /// A representation's tables are not an action of a compiled group.
    #[error("the {representation} tables: {source}")]
    Table {
        /// The representation.
        representation: String,
        /// Why.
        source: TableError,
    },
    /// A relation among the first representation's tables that another's break.
    #[error(
        "the tables are not one group: {relation} holds for the {holds} tables but not for \
         the {fails} tables (they differ at entry {index})"
    )]
    Relation {
        /// The relation, as an equation of words (`g0^2 = e`).
        relation: String,
        /// The representation it holds for (the first).
        holds: String,
        /// The first representation it fails for.
        fails: String,
        /// The first entry where the two sides differ there.
        index: usize,
    },
}

/// The key of a signed permutation: its images and the bits of its signs.
fn key(table: &SignedPermutation) -> (Vec<usize>, Vec<bool>) {
    (
        table.perm().images().to_vec(),
        table.signs().iter().map(|s| s.is_sign_negative()).collect(),
    )
}

/// A 64-bit FNV-1a digest of the generator tables (for the group's signature).
fn digest(representation: &Representation) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: u64| {
        for b in x.to_le_bytes() {
            hash = (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for table in &representation.generators {
        eat(table.len() as u64);
        for (&i, &s) in table.perm().images().iter().zip(table.signs()) {
            eat(i as u64);
            eat(u64::from(s.is_sign_negative()));
        }
    }
    hash
}

/// The signature of a group acting by `representations`: `group` and a digest of each
/// representation's generator tables.
fn signature(group: &str, representations: &[Representation]) -> String {
    let mut signature = format!("{group}:");
    for rep in representations {
        write!(signature, " {} {:016x},", rep.name, digest(rep)).expect("a String");
    }
    signature.pop();
    signature
}

/// The group generator tables generate, with every element's table in each
/// representation.
#[derive(Clone, Debug, PartialEq)]
pub struct Closure {
    group: FiniteGroup,
    representations: Vec<(Representation, Vec<SignedPermutation>)>,
}

impl Closure {
    /// Closes the generator tables of `representations` (the first one, the observation,
    /// keys the elements). `generator_names` name the generators (`g0`, `g1`, ... when
    /// `None`); the elements are named by their shortest words.
    ///
    /// # Errors
    /// When the representations have other numbers of tables, a table another length than
    /// its representation's first, the names are bad, more than [`MAX_ORDER`] elements
    /// arise, or a relation of the first representation fails in another.
    pub fn new(
        generator_names: Option<Vec<String>>,
        representations: Vec<Representation>,
    ) -> Result<Self, ClosureError> {
        let first = representations
            .first()
            .ok_or(ClosureError::NoRepresentation)?;
        let k = first.generators.len();
        let names = generator_names.unwrap_or_else(|| (0..k).map(|j| format!("g{j}")).collect());
        check_generator_names(&names, k)?;
        for rep in &representations {
            if rep.generators.len() != k {
                return Err(ClosureError::GeneratorCount {
                    representation: rep.name.clone(),
                    first: first.name.clone(),
                    expected: k,
                    found: rep.generators.len(),
                });
            }
            for (j, table) in rep.generators.iter().enumerate() {
                if table.len() != rep.len() {
                    return Err(ClosureError::Length {
                        representation: rep.name.clone(),
                        generator: names[j].clone(),
                        expected: rep.len(),
                        found: table.len(),
                    });
                }
            }
        }
        let identity: Vec<SignedPermutation> = representations
            .iter()
            .map(|r| SignedPermutation::identity(r.len()))
            .collect();
        let mut elements: Vec<Vec<SignedPermutation>> = vec![identity];
        let mut words: Vec<Vec<u16>> = vec![Vec::new()];
        let mut index: HashMap<(Vec<usize>, Vec<bool>), usize> =
            HashMap::from([(key(&elements[0][0]), 0)]);
        let mut right: Vec<Vec<u16>> = Vec::new();
        let mut queue = VecDeque::from([0usize]);
        while let Some(x) = queue.pop_front() {
            let mut row = Vec::with_capacity(k);
            for j in 0..k {
                // x ∘ g_j: g_j acts first.
                let first_table = elements[x][0].compose(&representations[0].generators[j]);
                let mut word = words[x].clone();
                word.push(j as u16);
                let y = match index.get(&key(&first_table)) {
                    Some(&z) => {
                        check_relation(
                            &representations,
                            &names,
                            &elements,
                            x,
                            j,
                            z,
                            &word,
                            &words[z],
                        )?;
                        z
                    }
                    None => {
                        if elements.len() == MAX_ORDER {
                            return Err(FiniteGroupError::TooLarge { max: MAX_ORDER }.into());
                        }
                        let tables = representations
                            .iter()
                            .zip(&elements[x])
                            .map(|(r, t)| t.compose(&r.generators[j]))
                            .collect();
                        index.insert(key(&first_table), elements.len());
                        elements.push(tables);
                        words.push(word);
                        queue.push_back(elements.len() - 1);
                        elements.len() - 1
                    }
                };
                row.push(y as u16);
            }
            right.push(row);
        }
        let signature = signature(
            &format!("generated by {}", names.join(", ")),
            &representations,
        );
        let group = FiniteGroup::from_right_multiplication(names, &right, words, None, signature);
        let mut per_rep: Vec<Vec<SignedPermutation>> =
            vec![Vec::with_capacity(elements.len()); representations.len()];
        for tables in elements {
            for (r, t) in tables.into_iter().enumerate() {
                per_rep[r].push(t);
            }
        }
        Ok(Closure {
            group,
            representations: representations.into_iter().zip(per_rep).collect(),
        })
    }

    /// The tables of a compiled group `G`: each representation's generator tables (one per
    /// [`Generated::generators`], in order) extended over `G` and checked to be an action
    /// of it ([`GroupTables::from_generators`]); the elements in `G`'s order, named as `G`
    /// names them.
    ///
    /// # Errors
    /// When a representation's tables are not an action of `G` (the representation, the
    /// failing pair and entry are named).
    pub fn of_group<G: Generated>(
        representations: Vec<Representation>,
    ) -> Result<Self, ClosureError> {
        let group = FiniteGroup::of(&G::generators())?;
        let signature = signature(group.signature(), &representations);
        let representations = representations
            .into_iter()
            .map(|rep| {
                let tables =
                    GroupTables::<G, SignedPermutation>::from_generators(rep.generators.clone())
                        .map_err(|source| ClosureError::Table {
                            representation: rep.name.clone(),
                            source,
                        })?;
                Ok((rep, tables.tables().to_vec()))
            })
            .collect::<Result<_, ClosureError>>()?;
        Ok(Closure {
            group: group.with_signature(signature),
            representations,
        })
    }

    /// The group.
    pub fn group(&self) -> &FiniteGroup {
        &self.group
    }

    /// The representations, in the order given.
    pub fn representations(&self) -> impl Iterator<Item = &Representation> {
        self.representations.iter().map(|(r, _)| r)
    }

    /// The position of the representation named `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.representations
            .iter()
            .position(|(r, _)| r.name == name)
    }

    /// Every element's table in representation `r`, in the group's order.
    ///
    /// # Panics
    /// When there is no representation `r`.
    pub fn signed(&self, r: usize) -> &[SignedPermutation] {
        &self.representations[r].1
    }

    /// Every element's permutation in representation `r` (a [`TableKind::Permutation`]
    /// one), in the group's order.
    ///
    /// # Panics
    /// When there is no representation `r`.
    pub fn permutations(&self, r: usize) -> Vec<Permutation> {
        self.signed(r).iter().map(|t| t.perm().clone()).collect()
    }

    /// Representation `r`'s tables for the group `G` the closure's group is installed as
    /// (an [`Element`](crate::group::Element) type whose slot holds [`group`](Self::group)).
    ///
    /// # Panics
    /// When `G` is another group (its signature differs) or there is no representation `r`.
    pub fn tables<G: Group>(&self, r: usize) -> GroupTables<G, SignedPermutation> {
        assert_eq!(
            G::signature(),
            self.group.signature(),
            "the tables of a closure are for the group it built"
        );
        GroupTables {
            tables: self.signed(r).to_vec(),
            group: PhantomData,
        }
    }
}

/// With `x ∘ g_j` and `z` equal in the first representation, checks that they are equal in
/// every other one; the error names the relation `word = word_z`.
#[allow(clippy::too_many_arguments)]
fn check_relation(
    representations: &[Representation],
    names: &[String],
    elements: &[Vec<SignedPermutation>],
    x: usize,
    j: usize,
    z: usize,
    word: &[u16],
    word_z: &[u16],
) -> Result<(), ClosureError> {
    for (r, rep) in representations.iter().enumerate().skip(1) {
        let table = elements[x][r].compose(&rep.generators[j]);
        if let Some(index) = table.first_difference(&elements[z][r]) {
            return Err(ClosureError::Relation {
                relation: format!("{} = {}", word_name(word, names), word_name(word_z, names)),
                holds: representations[0].name.clone(),
                fails: rep.name.clone(),
                index,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::group::{Element, GroupSlot, D4};
    use crate::laws::check_group;
    use crate::tables::{image_tables, signed_from_gather};

    fn gather(indices: &[usize], signs: &[f32]) -> SignedPermutation {
        signed_from_gather(indices, signs).unwrap()
    }

    #[test]
    fn images_under_d4_close_to_eight_elements_with_the_grid_tables() {
        // The quarter turn and the flip of a 3x3 image.
        let all = image_tables::<D4>(3, 3, 1).unwrap();
        let gens = vec![
            all.get(D4::rotation(1)).clone(),
            all.get(D4::FLIP_X).clone(),
        ];
        let closure = Closure::new(
            Some(vec!["r".into(), "f".into()]),
            vec![Representation::signed("observation", gens)],
        )
        .unwrap();
        let group = closure.group();
        assert_eq!(group.order(), 8);
        assert_eq!(group.element_order(group.find("r").unwrap()), 4);
        for t in all.tables() {
            assert!(closure.signed(0).contains(t));
        }
        crate::group_slot!(Square);
        Square::install(group).unwrap();
        check_group::<Element<Square>>().unwrap();
        let tables = closure.tables::<Element<Square>>(0);
        for &g in Element::<Square>::elements() {
            for &h in Element::<Square>::elements() {
                let composed = tables.get(g).compose(tables.get(h));
                assert_eq!(tables.get(g.compose(h)), &composed);
            }
        }
    }

    #[test]
    fn an_order_mismatch_names_the_relation() {
        // The mirror is an involution on the observation, a quarter turn on the action.
        let err = Closure::new(
            None,
            vec![
                Representation::signed("observation", vec![gather(&[1, 0], &[1.0, 1.0])]),
                Representation::signed("action", vec![gather(&[1, 0], &[-1.0, 1.0])]),
            ],
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "the tables are not one group: g0^2 = e holds for the observation tables but not \
             for the action tables (they differ at entry 0)"
        );
    }

    #[test]
    fn commuting_observations_with_non_commuting_actions_are_refused() {
        let swap01 = Permutation::from_images(vec![1, 0, 2]).unwrap();
        let swap12 = Permutation::from_images(vec![0, 2, 1]).unwrap();
        let err = Closure::new(
            Some(vec!["a".into(), "b".into()]),
            vec![
                Representation::signed(
                    "observation",
                    vec![
                        gather(&[1, 0, 2, 3], &[1.0; 4]),
                        gather(&[0, 1, 3, 2], &[1.0; 4]),
                    ],
                ),
                Representation::permutations("action", vec![swap01, swap12]),
            ],
        )
        .unwrap_err();
        let ClosureError::Relation {
            relation, fails, ..
        } = &err
        else {
            panic!("{err}")
        };
        assert_eq!(fails, "action");
        assert!(
            relation == "b*a = a*b" || relation == "a*b = b*a",
            "{relation}"
        );
    }

    #[test]
    fn an_action_may_ignore_what_the_observation_sees() {
        // C4 on a four-cycle of entries; the action only sees the half turn's parity.
        let turn = gather(&[3, 0, 1, 2], &[1.0; 4]);
        let closure = Closure::new(
            None,
            vec![
                Representation::signed("observation", vec![turn]),
                Representation::permutations(
                    "action",
                    vec![Permutation::from_images(vec![1, 0]).unwrap()],
                ),
            ],
        )
        .unwrap();
        assert_eq!(closure.group().order(), 4);
        assert_eq!(closure.permutations(1)[2], Permutation::identity(2));
    }

    #[test]
    fn shapes_and_counts_are_checked_before_closing() {
        let obs = Representation::signed("observation", vec![gather(&[1, 0], &[1.0; 2])]);
        let err = Closure::new(
            None,
            vec![obs.clone(), Representation::signed("action", vec![])],
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("the action has 0 generator table(s)"),
            "{err}"
        );
        let two = Representation::signed(
            "observation",
            vec![gather(&[1, 0], &[1.0; 2]), gather(&[0, 1, 2], &[1.0; 3])],
        );
        let err = Closure::new(None, vec![two]).unwrap_err();
        assert!(
            err.to_string().contains("generator g1 has 3 entries"),
            "{err}"
        );
        assert_eq!(
            Closure::new(None, vec![]).unwrap_err(),
            ClosureError::NoRepresentation
        );
    }

    #[test]
    fn a_group_beyond_the_limit_is_refused() {
        // S_8 (40320 elements) from a transposition and an 8-cycle.
        let err = Closure::new(
            None,
            vec![Representation::signed(
                "observation",
                vec![
                    gather(&[1, 0, 2, 3, 4, 5, 6, 7], &[1.0; 8]),
                    gather(&[7, 0, 1, 2, 3, 4, 5, 6], &[1.0; 8]),
                ],
            )],
        )
        .unwrap_err();
        assert!(err.to_string().contains("more than 4096"), "{err}");
    }
}
