//! The group axioms for every grid group, and the facts the conventions promise.

mod common;

use symrl::laws;
use symrl::prelude::*;

#[test]
fn every_grid_group_satisfies_the_axioms_and_embeds_into_d4() {
    for_each_group!(G => {
        laws::check_grid_symmetry::<G>()
            .unwrap_or_else(|e| panic!("{}: {e}", std::any::type_name::<G>()));
    });
}

#[test]
fn group_orders() {
    assert_eq!(Trivial::order(), 1);
    assert_eq!(C2::order(), 2);
    assert_eq!(FlipX::order(), 2);
    assert_eq!(FlipY::order(), 2);
    assert_eq!(FlipDiagonal::order(), 2);
    assert_eq!(C4::order(), 4);
    assert_eq!(Klein4::order(), 4);
    assert_eq!(D4::order(), 8);
}

#[test]
fn d4_is_not_abelian_and_mirrors_invert_rotations() {
    let r = D4::rotation(1);
    let f = D4::FLIP_X;
    assert_ne!(r.compose(f), f.compose(r));
    // f r f = r^-1
    assert_eq!(f.compose(r).compose(f), r.inverse());
    assert_eq!(r.compose(r).compose(r).compose(r), D4::IDENTITY);
}

#[test]
fn only_groups_without_quarter_turns_preserve_shapes() {
    assert!(Trivial::preserves_shape());
    assert!(C2::preserves_shape());
    assert!(FlipX::preserves_shape());
    assert!(FlipY::preserves_shape());
    assert!(Klein4::preserves_shape());
    assert!(!C4::preserves_shape());
    assert!(!FlipDiagonal::preserves_shape());
    assert!(!D4::preserves_shape());
}

#[test]
fn a_broken_group_is_reported() {
    /// Claims to be Z/3 but composes like Z/2 on three elements.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    struct Broken(u8);
    impl Group for Broken {
        const ELEMENTS: &'static [Self] = &[Broken(0), Broken(1), Broken(2)];
        fn identity() -> Self {
            Broken(0)
        }
        fn compose(self, other: Self) -> Self {
            Broken((self.0 + other.0) % 2)
        }
        fn inverse(self) -> Self {
            self
        }
    }
    let err = laws::check_group::<Broken>().unwrap_err();
    assert_eq!(err.law, "identity");
}
