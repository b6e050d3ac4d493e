//! Checks of the group axioms and the action laws, for any group and any value.
//!
//! Each check returns `Ok(())` or the first [`LawViolation`] it finds, with the elements
//! involved, so that a property test of a user's own type is one line:
//!
//! ```
//! use symrl_core::prelude::*;
//! use symrl_core::laws;
//!
//! laws::check_group::<D4>().unwrap();
//! let grid = Grid::from_fn(GridShape::new(2, 3), 1, |p, _| p.x + 10 * p.y);
//! laws::check_action::<D4, _>(&grid).unwrap();
//! ```

use crate::action::{GroupAction, Permutation};
use crate::group::{GridSymmetry, Group, Permuting, Reflection};
use crate::space::DiscreteAction;
use std::fmt::Debug;

/// A law that does not hold, with the elements and values that show it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{law} fails: {detail}")]
pub struct LawViolation {
    /// Which law fails.
    pub law: &'static str,
    /// The counterexample, in words.
    pub detail: String,
}

fn violation(law: &'static str, detail: String) -> Result<(), LawViolation> {
    Err(LawViolation { law, detail })
}

/// Checks that `G` is a group: `elements` lists distinct elements with the identity first,
/// composition is closed and associative, the identity is neutral and inverses are
/// two-sided.
pub fn check_group<G: Group>() -> Result<(), LawViolation> {
    let elements = G::elements();
    let e = G::identity();
    if elements.first() != Some(&e) {
        return violation(
            "identity first",
            format!("elements() starts with {:?}, not {e:?}", elements.first()),
        );
    }
    for (i, a) in elements.iter().enumerate() {
        if elements[..i].contains(a) {
            return violation("distinct elements", format!("{a:?} is listed twice"));
        }
    }
    for &a in elements {
        if a.compose(e) != a || e.compose(a) != a {
            return violation(
                "identity",
                format!("{a:?} ∘ id or id ∘ {a:?} differs from {a:?}"),
            );
        }
        let inv = a.inverse();
        if !elements.contains(&inv) {
            return violation(
                "closure",
                format!("the inverse {inv:?} of {a:?} is not in elements()"),
            );
        }
        if a.compose(inv) != e || inv.compose(a) != e {
            return violation("inverse", format!("{a:?} ∘ {inv:?} is not the identity"));
        }
        for &b in elements {
            let ab = a.compose(b);
            if !elements.contains(&ab) {
                return violation(
                    "closure",
                    format!("{a:?} ∘ {b:?} = {ab:?} is not in elements()"),
                );
            }
            for &c in elements {
                if ab.compose(c) != a.compose(b.compose(c)) {
                    return violation(
                        "associativity",
                        format!("({a:?} ∘ {b:?}) ∘ {c:?} ≠ {a:?} ∘ ({b:?} ∘ {c:?})"),
                    );
                }
            }
        }
    }
    Ok(())
}

/// Checks that `G::to_d4` is an injective homomorphism into `D4`, so that grid types act
/// consistently for `G`, and that [`Group::grid_symmetry`] names the same element (or
/// none).
pub fn check_grid_symmetry<G: GridSymmetry>() -> Result<(), LawViolation> {
    check_group::<G>()?;
    for (i, &a) in G::elements().iter().enumerate() {
        for &b in &G::elements()[..i] {
            if a.to_d4() == b.to_d4() {
                return violation(
                    "injective embedding",
                    format!("{a:?} and {b:?} both embed as {:?}", a.to_d4()),
                );
            }
        }
        if a.grid_symmetry().is_some_and(|d4| d4 != a.to_d4()) {
            return violation(
                "grid symmetry",
                format!(
                    "{a:?}.grid_symmetry() is {:?}, but it embeds as {:?}",
                    a.grid_symmetry(),
                    a.to_d4()
                ),
            );
        }
        for &b in G::elements() {
            let lhs = a.compose(b).to_d4();
            let rhs = crate::group::D4::compose(a.to_d4(), b.to_d4());
            if lhs != rhs {
                return violation(
                    "homomorphism",
                    format!(
                        "to_d4({a:?} ∘ {b:?}) = {lhs:?}, but to_d4({a:?}) ∘ to_d4({b:?}) = {rhs:?}"
                    ),
                );
            }
        }
    }
    Ok(())
}

/// Checks the action laws on one value: the identity acts as the identity, and acting by
/// `h` then by `g` equals acting by `g ∘ h`, for every pair of elements.
pub fn check_action<G: Group, T: GroupAction<G> + PartialEq + Debug>(
    x: &T,
) -> Result<(), LawViolation> {
    let fixed = x.act(G::identity());
    if &fixed != x {
        return violation(
            "identity action",
            format!("acting by the identity changed {x:?} into {fixed:?}"),
        );
    }
    for &h in G::elements() {
        let xh = x.act(h);
        for &g in G::elements() {
            let stepwise = xh.act(g);
            let composed = x.act(g.compose(h));
            if stepwise != composed {
                return violation(
                    "compatibility",
                    format!("acting on {x:?} by {h:?} then {g:?} gives {stepwise:?}, but acting by {g:?} ∘ {h:?} gives {composed:?}"),
                );
            }
        }
    }
    Ok(())
}

/// Checks a discrete action type: indices round-trip, the names match `count()`, every `K_g`
/// is a permutation, and `K_{g∘h} = K_g ∘ K_h` (the action laws on every action).
pub fn check_discrete_action<G: Group, A: DiscreteAction + GroupAction<G>>(
) -> Result<(), LawViolation> {
    if A::names().len() != A::count() {
        return violation(
            "names",
            format!("{} names for {} actions", A::names().len(), A::count()),
        );
    }
    for i in 0..A::count() {
        match A::from_index(i) {
            Some(a) if a.index() == i => {}
            other => return violation("index round trip", format!("from_index({i}) = {other:?}")),
        }
    }
    if A::from_index(A::count()).is_some() {
        return violation(
            "index range",
            format!("from_index({}) is not None", A::count()),
        );
    }
    for &g in G::elements() {
        let images = A::all().map(|a| a.act(g).index()).collect();
        if let Err(e) = Permutation::from_images(images) {
            return violation("permutation", format!("K_{g:?} is not a permutation: {e}"));
        }
    }
    for a in A::all() {
        check_action::<G, A>(&a)?;
    }
    Ok(())
}

/// Checks that `G::reflects` is a homomorphism onto the two-element group: the identity
/// does not reflect, and `g ∘ h` reflects exactly when one of `g`, `h` does.
pub fn check_reflection<G: Reflection>() -> Result<(), LawViolation> {
    check_group::<G>()?;
    if G::identity().reflects() {
        return violation("identity keeps orientation", "the identity reflects".into());
    }
    for &g in G::elements() {
        for &h in G::elements() {
            if g.compose(h).reflects() != (g.reflects() != h.reflects()) {
                return violation(
                    "sign homomorphism",
                    format!(
                        "reflects({g:?} ∘ {h:?}) = {}, but reflects({g:?}) = {} and reflects({h:?}) = {}",
                        g.compose(h).reflects(),
                        g.reflects(),
                        h.reflects()
                    ),
                );
            }
        }
    }
    Ok(())
}

/// Checks that `G::entry` moves the entries of a `len`-entry sequence by a permutation for
/// every element, the identity leaving them in place, and that `entry(g ∘ h, i) ==
/// entry(g, entry(h, i))`.
pub fn check_permuting<G: Permuting>(len: usize) -> Result<(), LawViolation> {
    check_group::<G>()?;
    for &g in G::elements() {
        let images: Vec<usize> = (0..len).map(|i| g.entry(i, len)).collect();
        if let Err(e) = Permutation::from_images(images) {
            return violation(
                "entry permutation",
                format!("{g:?} does not permute {len} entries: {e}"),
            );
        }
        for &h in G::elements() {
            for i in 0..len {
                let (composed, stepwise) =
                    (g.compose(h).entry(i, len), g.entry(h.entry(i, len), len));
                if composed != stepwise {
                    return violation(
                        "entry homomorphism",
                        format!("entry {i} of {len}: {g:?} ∘ {h:?} sends it to {composed}, {h:?} then {g:?} to {stepwise}"),
                    );
                }
            }
        }
    }
    for i in 0..len {
        if G::identity().entry(i, len) != i {
            return violation("identity entries", format!("the identity moves entry {i}"));
        }
    }
    Ok(())
}
