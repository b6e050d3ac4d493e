//! A finite group known by its multiplication table, built at run time.

use super::Group;
use std::collections::{HashMap, VecDeque};
use std::fmt;

/// The most elements a group built at run time may have.
pub const MAX_ORDER: usize = 4096;

/// A finite group given by its multiplication (Cayley) table, with a list of generators
/// and, for every element, the shortest word in the generators that reaches it.
///
/// Elements are the indices `0..order()`, the identity `0`. Such a group is built from
/// tables at run time ([`crate::tables::Closure`]) or copied from a compiled group
/// ([`FiniteGroup::of`]); an [`Element`](super::Element) of a [`Slot`](super::Slot) it is
/// installed in is a [`Group`] like the compiled ones.
///
/// Names: the identity is `e`; another element is its word, generators joined by `*` and
/// repeats written as powers (`r^2*f` is `r ∘ r ∘ f`: `f` first); a compiled group's
/// elements keep their `Debug` names.
#[derive(Clone, PartialEq, Eq)]
pub struct FiniteGroup {
    names: Vec<String>,
    generator_names: Vec<String>,
    generators: Vec<u16>,
    words: Vec<Vec<u16>>,
    /// `compose[g * n + h]` is `g ∘ h`.
    compose: Vec<u16>,
    inverse: Vec<u16>,
    signature: String,
}

impl fmt::Debug for FiniteGroup {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FiniteGroup")
            .field("order", &self.order())
            .field("generators", &self.generator_names)
            .field("elements", &self.names)
            .finish()
    }
}

/// Why a table does not make a group.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FiniteGroupError {
    /// The generators generate more than [`MAX_ORDER`] elements.
    #[error(
        "the generators generate more than {max} elements; symrl supports groups of up to {max}"
    )]
    TooLarge {
        /// The limit.
        max: usize,
    },
    /// Another number of generator names than generators.
    #[error("{names} generator name(s) for {generators} generator(s)")]
    GeneratorNames {
        /// Names given.
        names: usize,
        /// Generators given.
        generators: usize,
    },
    /// A generator name that is empty, repeated or holds `*`, `^` or white space.
    #[error("generator name {name:?} is {why}")]
    GeneratorName {
        /// The name.
        name: String,
        /// What is wrong with it.
        why: &'static str,
    },
}

/// Checks generator names: one per generator, distinct, non-empty, without the characters
/// that element names are built with.
pub(crate) fn check_generator_names(
    names: &[String],
    generators: usize,
) -> Result<(), FiniteGroupError> {
    if names.len() != generators {
        return Err(FiniteGroupError::GeneratorNames {
            names: names.len(),
            generators,
        });
    }
    for (k, name) in names.iter().enumerate() {
        let why = if name.is_empty() {
            Some("empty")
        } else if name == "e" {
            Some("the identity's name")
        } else if name.contains(['*', '^']) || name.chars().any(char::is_whitespace) {
            Some("not a word: it holds `*`, `^` or white space")
        } else if names[..k].contains(name) {
            Some("given twice")
        } else {
            None
        };
        if let Some(why) = why {
            return Err(FiniteGroupError::GeneratorName {
                name: name.clone(),
                why,
            });
        }
    }
    Ok(())
}

/// The name of a word: generators joined by `*`, repeats as powers, `e` when empty.
pub(crate) fn word_name(word: &[u16], generator_names: &[String]) -> String {
    if word.is_empty() {
        return "e".to_owned();
    }
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < word.len() {
        let run = word[i..].iter().take_while(|&&j| j == word[i]).count();
        let name = &generator_names[usize::from(word[i])];
        parts.push(if run == 1 {
            name.clone()
        } else {
            format!("{name}^{run}")
        });
        i += run;
    }
    parts.join("*")
}

impl FiniteGroup {
    /// The group from the right multiplication by its generators: `right[x][j]` is the
    /// index of `x ∘ g_j`, where element `x` is reached by `words[x]` (`words[0]` empty: the
    /// identity). The words must be the shortest ones, as a breadth-first search finds
    /// them, and `right` must be the table of a group (as a closure of permutations gives).
    pub(crate) fn from_right_multiplication(
        generator_names: Vec<String>,
        right: &[Vec<u16>],
        words: Vec<Vec<u16>>,
        names: Option<Vec<String>>,
        signature: String,
    ) -> Self {
        let n = words.len();
        // g ∘ h for h = g_{b1} ∘ ... ∘ g_{bm}: multiply g by h's letters on the right.
        let mut compose = vec![0u16; n * n];
        for g in 0..n {
            for (h, word) in words.iter().enumerate() {
                let mut x = g;
                for &j in word {
                    x = usize::from(right[x][usize::from(j)]);
                }
                compose[g * n + h] = x as u16;
            }
        }
        let inverse = (0..n)
            .map(|g| {
                (0..n)
                    .find(|&h| compose[g * n + h] == 0)
                    .expect("a group's table has inverses") as u16
            })
            .collect();
        let generators = (0..generator_names.len())
            .map(|j| right[0][j])
            .collect::<Vec<u16>>();
        let names = names.unwrap_or_else(|| {
            words
                .iter()
                .map(|w| word_name(w, &generator_names))
                .collect()
        });
        FiniteGroup {
            names,
            generator_names,
            generators,
            words,
            compose,
            inverse,
            signature,
        }
    }

    /// The group of a compiled group `G`, its elements in `G`'s order with their `Debug`
    /// names, generated by `generators` (named by their `Debug` names).
    ///
    /// # Errors
    /// When `G` has more than [`MAX_ORDER`] elements.
    ///
    /// # Panics
    /// When `generators` do not generate `G`.
    pub fn of<G: Group>(generators: &[G]) -> Result<Self, FiniteGroupError> {
        let elements = G::elements();
        if elements.len() > MAX_ORDER {
            return Err(FiniteGroupError::TooLarge { max: MAX_ORDER });
        }
        let index: HashMap<G, usize> = elements.iter().enumerate().map(|(i, &g)| (g, i)).collect();
        let right: Vec<Vec<u16>> = elements
            .iter()
            .map(|&x| {
                generators
                    .iter()
                    .map(|&s| index[&x.compose(s)] as u16)
                    .collect()
            })
            .collect();
        let mut words: Vec<Option<Vec<u16>>> = vec![None; elements.len()];
        words[0] = Some(Vec::new());
        let mut queue = VecDeque::from([0usize]);
        while let Some(x) = queue.pop_front() {
            for (j, &y) in right[x].iter().enumerate() {
                let y = usize::from(y);
                if words[y].is_none() {
                    let mut word = words[x].clone().expect("reached");
                    word.push(j as u16);
                    words[y] = Some(word);
                    queue.push_back(y);
                }
            }
        }
        let words = words
            .into_iter()
            .map(|w| w.expect("the generators generate the group"))
            .collect();
        let names: Vec<String> = elements.iter().map(|g| format!("{g:?}")).collect();
        let signature = format!("{}: {:?}", std::any::type_name::<G>(), names);
        Ok(Self::from_right_multiplication(
            generators.iter().map(|g| format!("{g:?}")).collect(),
            &right,
            words,
            Some(names),
            signature,
        ))
    }

    /// The same group, identified by `signature` (the group as it acts on given tables).
    pub(crate) fn with_signature(mut self, signature: String) -> Self {
        self.signature = signature;
        self
    }

    /// Number of elements.
    pub fn order(&self) -> usize {
        self.names.len()
    }

    /// `g ∘ h`.
    ///
    /// # Panics
    /// When an index is not below [`order`](Self::order).
    pub fn compose(&self, g: usize, h: usize) -> usize {
        usize::from(self.compose[g * self.order() + h])
    }

    /// `g⁻¹`.
    pub fn inverse(&self, g: usize) -> usize {
        usize::from(self.inverse[g])
    }

    /// The name of every element, identity first.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The element named `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The generators' names.
    pub fn generator_names(&self) -> &[String] {
        &self.generator_names
    }

    /// The element index of each generator.
    pub fn generators(&self) -> impl Iterator<Item = usize> + '_ {
        self.generators.iter().map(|&g| usize::from(g))
    }

    /// The shortest word in the generators (indices into
    /// [`generator_names`](Self::generator_names)) whose product is `g`: `[a, b]` is
    /// `g_a ∘ g_b`.
    pub fn word(&self, g: usize) -> Vec<usize> {
        self.words[g].iter().map(|&j| usize::from(j)).collect()
    }

    /// The order of the element `g`: the least `k >= 1` with `g^k = e`.
    pub fn element_order(&self, g: usize) -> usize {
        let mut x = g;
        let mut k = 1;
        while x != 0 {
            x = self.compose(g, x);
            k += 1;
        }
        k
    }

    /// What identifies the group and the tables it was built from: equal for groups built
    /// from the same tables (a checkpoint records it, and a run refuses another).
    pub fn signature(&self) -> &str {
        &self.signature
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::group::{Sym, D4};

    #[test]
    fn a_compiled_group_keeps_its_order_names_and_products() {
        let gens = [D4::rotation(1), D4::FLIP_X];
        let group = FiniteGroup::of(&gens).unwrap();
        let elements = D4::elements();
        assert_eq!(group.order(), 8);
        for (i, &g) in elements.iter().enumerate() {
            assert_eq!(group.names()[i], format!("{g:?}"));
            assert_eq!(elements[group.inverse(i)], g.inverse());
            for (j, &h) in elements.iter().enumerate() {
                assert_eq!(elements[group.compose(i, j)], g.compose(h), "{g:?} {h:?}");
            }
            let product = group
                .word(i)
                .into_iter()
                .fold(D4::IDENTITY, |x, j| x.compose(gens[j]));
            assert_eq!(product, g, "the word of {g:?}");
        }
        assert_eq!(group.element_order(1), 4);
        assert_eq!(group.generators().collect::<Vec<_>>(), [1, 4]);
    }

    #[test]
    fn words_are_shortest_and_named_with_powers() {
        let gens = [Sym::<3>::swap(0, 1), Sym::<3>::swap(1, 2)];
        let group = FiniteGroup::of(&gens).unwrap();
        let lengths: Vec<usize> = (0..6).map(|g| group.word(g).len()).collect();
        assert_eq!(
            lengths.iter().filter(|&&l| l == 3).count(),
            1,
            "{lengths:?}"
        );
        assert_eq!(word_name(&[0, 0, 1], &["r".into(), "f".into()]), "r^2*f");
        assert_eq!(word_name(&[], &[]), "e");
    }

    #[test]
    fn generator_names_must_be_words() {
        let ok = |names: &[&str]| {
            check_generator_names(&names.iter().map(|s| s.to_string()).collect::<Vec<_>>(), 2)
        };
        assert!(ok(&["a", "b"]).is_ok());
        assert!(ok(&["a", "a"]).unwrap_err().to_string().contains("twice"));
        assert!(ok(&["a*b", "c"]).is_err());
        assert!(ok(&["e", "c"]).is_err());
        assert!(ok(&["a"])
            .unwrap_err()
            .to_string()
            .contains("1 generator name"));
    }
}
