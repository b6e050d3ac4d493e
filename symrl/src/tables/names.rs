//! Tables from names: a mirror's signed permutation built from the names of the entries
//! it moves and a few rules, instead of hand-numbered indices.
//!
//! Hand-numbered tables are where users of symmetry go wrong: an index off by one in a
//! table of hundreds of entries. Entries usually have names (a MuJoCo model's joints and
//! bodies, an observation manager's terms), and a mirror is a rule on names: `left` and
//! `right` trade places, lateral components change sign.
//!
//! ```
//! use symrl::tables::{signed_to_gather, table_from_names};
//!
//! let names = ["torso_y", "left_hip", "right_hip", "left_knee", "right_knee"];
//! let table = table_from_names(&names, &[("left", "right")], &["*_y", "*_hip"])?;
//! let (indices, signs) = signed_to_gather(&table);
//! assert_eq!(indices, [0, 2, 1, 4, 3]);
//! assert_eq!(signs, [-1.0, -1.0, -1.0, 1.0, 1.0]);
//! # Ok::<(), symrl::tables::NamesError>(())
//! ```

use super::signed_from_gather;
use crate::action::SignedPermutation;
use std::collections::HashMap;

/// Why names and rules do not make a table.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NamesError {
    /// Two entries of one name.
    #[error("the name {name:?} is given twice (entries {first} and {second})")]
    Duplicate {
        /// The name.
        name: String,
        /// Its first entry.
        first: usize,
        /// Its second.
        second: usize,
    },
    /// An entry whose partner under the swaps is not among the names.
    #[error("entry {index} ({name:?}) has no partner: the swaps make {partner:?}, which is not among the names")]
    NoPartner {
        /// The entry.
        index: usize,
        /// Its name.
        name: String,
        /// The name its partner would have.
        partner: String,
    },
    /// A swap whose tokens occur in no name.
    #[error("the swap ({0:?}, {1:?}) matches no name")]
    UnusedSwap(String, String),
    /// A negation pattern that matches no name.
    #[error("the negation pattern {0:?} matches no name")]
    UnusedNegation(String),
    /// A swap of an empty token, or of a token with itself.
    #[error("the swap ({0:?}, {1:?}) is not a swap of two different, non-empty words")]
    BadSwap(String, String),
}

/// Whether `c` separates words in a name.
fn separates(c: char) -> bool {
    !c.is_alphabetic()
}

/// `name` with every occurrence of a swap's token, as a word (between non-letters or the
/// name's ends), replaced by its partner token; and whether any token occurred.
fn swapped(name: &str, swaps: &[(&str, &str)], used: &mut [bool]) -> String {
    let mut out = String::with_capacity(name.len());
    let mut rest = name;
    let mut at_boundary = true;
    'scan: while !rest.is_empty() {
        if at_boundary {
            for (k, &(a, b)) in swaps.iter().enumerate() {
                for (token, partner) in [(a, b), (b, a)] {
                    if let Some(after) = rest.strip_prefix(token) {
                        if after.chars().next().is_none_or(separates) {
                            out.push_str(partner);
                            used[k] = true;
                            rest = after;
                            at_boundary = false;
                            continue 'scan;
                        }
                    }
                }
            }
        }
        let c = rest.chars().next().expect("not empty");
        out.push(c);
        at_boundary = separates(c);
        rest = &rest[c.len_utf8()..];
    }
    out
}

/// Whether `name` matches the glob `pattern` (`*`: any run of characters, `?`: one).
fn matches(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    let (mut i, mut j, mut star, mut mark) = (0, 0, None, 0);
    while j < n.len() {
        if i < p.len() && (p[i] == '?' || p[i] == n[j]) {
            i += 1;
            j += 1;
        } else if i < p.len() && p[i] == '*' {
            star = Some(i);
            mark = j;
            i += 1;
        } else if let Some(s) = star {
            i = s + 1;
            mark += 1;
            j = mark;
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == '*')
}

/// The signed permutation that moves each entry to its partner's place: entry `i` of the
/// image reads the entry whose name is `names[i]` with the tokens of `swap` exchanged (as
/// words: `left` swaps in `left_hip` and `hip.left`, not in `leftover`), negated when
/// `names[i]` matches one of the `negate` globs (`*` any run of characters, `?` one).
/// Entries whose names hold no token stay in place.
///
/// # Errors
/// When a name is given twice, an entry's partner is not among the names, or a rule
/// matches no name.
pub fn table_from_names<S: AsRef<str>>(
    names: &[S],
    swap: &[(S, S)],
    negate: &[S],
) -> Result<SignedPermutation, NamesError> {
    let swaps: Vec<(&str, &str)> = swap.iter().map(|(a, b)| (a.as_ref(), b.as_ref())).collect();
    if let Some(&(a, b)) = swaps
        .iter()
        .find(|(a, b)| a.is_empty() || b.is_empty() || a == b)
    {
        return Err(NamesError::BadSwap(a.into(), b.into()));
    }
    let mut index: HashMap<&str, usize> = HashMap::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        if let Some(first) = index.insert(name.as_ref(), i) {
            return Err(NamesError::Duplicate {
                name: name.as_ref().into(),
                first,
                second: i,
            });
        }
    }
    let mut used_swaps = vec![false; swaps.len()];
    let mut used_negations = vec![false; negate.len()];
    let mut indices = Vec::with_capacity(names.len());
    let mut signs = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        let name = name.as_ref();
        let partner = swapped(name, &swaps, &mut used_swaps);
        let j = *index
            .get(partner.as_str())
            .ok_or_else(|| NamesError::NoPartner {
                index: i,
                name: name.into(),
                partner: partner.clone(),
            })?;
        indices.push(j);
        let mut sign = 1.0;
        for (k, pattern) in negate.iter().enumerate() {
            if matches(pattern.as_ref(), name) {
                used_negations[k] = true;
                sign = -1.0;
            }
        }
        signs.push(sign);
    }
    if let Some(k) = used_swaps.iter().position(|u| !u) {
        return Err(NamesError::UnusedSwap(swaps[k].0.into(), swaps[k].1.into()));
    }
    if let Some(k) = used_negations.iter().position(|u| !u) {
        return Err(NamesError::UnusedNegation(negate[k].as_ref().into()));
    }
    Ok(signed_from_gather(&indices, &signs).expect("partners under swaps are a permutation"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::signed_to_gather;

    #[test]
    fn tokens_swap_as_words_only() {
        let mut used = [false];
        assert_eq!(
            swapped("left_hip", &[("left", "right")], &mut used),
            "right_hip"
        );
        assert_eq!(
            swapped("hip.right2", &[("left", "right")], &mut used),
            "hip.left2"
        );
        assert_eq!(
            swapped("leftover", &[("left", "right")], &mut used),
            "leftover"
        );
        assert_eq!(
            swapped("rightleft", &[("left", "right")], &mut used),
            "rightleft"
        );
        assert!(used[0]);
    }

    #[test]
    fn globs_match_whole_names() {
        assert!(matches("*_y", "torso_y"));
        assert!(!matches("*_y", "torso_yaw"));
        assert!(matches("qvel:*hip_?", "qvel:left_hip_x"));
        assert!(matches("*", ""));
        assert!(!matches("a?", "a"));
    }

    #[test]
    fn partners_and_signs_follow_the_names() {
        let names = ["x", "y", "left_foot_y", "right_foot_y"];
        let table = table_from_names(&names, &[("left", "right")], &["*y"]).unwrap();
        assert_eq!(
            signed_to_gather(&table),
            (vec![0, 1, 3, 2], vec![1.0, -1.0, -1.0, -1.0])
        );
    }

    #[test]
    fn names_without_partners_and_unused_rules_are_refused() {
        let err = table_from_names(&["left_a", "right_b"], &[("left", "right")], &[]).unwrap_err();
        assert!(err.to_string().contains("\"right_a\""), "{err}");
        let err = table_from_names(&["a", "b"], &[("left", "right")], &[]).unwrap_err();
        assert_eq!(err, NamesError::UnusedSwap("left".into(), "right".into()));
        let err = table_from_names(&["a", "b"], &[], &["c*"]).unwrap_err();
        assert_eq!(err, NamesError::UnusedNegation("c*".into()));
        let err = table_from_names(&["a", "a"], &[], &[]).unwrap_err();
        assert!(matches!(
            err,
            NamesError::Duplicate {
                first: 0,
                second: 1,
                ..
            }
        ));
        let err = table_from_names(&["a"], &[("a", "a")], &[]).unwrap_err();
        assert!(matches!(err, NamesError::BadSwap(..)));
    }
}
