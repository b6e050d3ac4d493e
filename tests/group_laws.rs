//! The group axioms for every grid group, and the facts the conventions promise.

mod common;

use symrl::laws;
use symrl::prelude::*;

#[test]
fn every_grid_group_satisfies_the_axioms_and_embeds_into_d4() {
    for_each_group!(G => {
        laws::check_grid_symmetry::<G>()
            .unwrap_or_else(|e| panic!("{}: {e}", std::any::type_name::<G>()));
        // Each says which element of D4 it is to code generic over any group.
        for &g in G::elements() {
            assert_eq!(g.grid_symmetry(), Some(g.to_d4()));
        }
    });
}

#[test]
fn a_grid_group_that_names_another_element_of_d4_is_reported() {
    /// C2 as the half turn, claiming to be a mirror to generic code.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    struct Half(bool);
    impl Group for Half {
        fn elements() -> &'static [Self] {
            &[Half(false), Half(true)]
        }
        fn identity() -> Self {
            Half(false)
        }
        fn compose(self, other: Self) -> Self {
            Half(self.0 != other.0)
        }
        fn inverse(self) -> Self {
            self
        }
        fn grid_symmetry(self) -> Option<D4> {
            Some(if self.0 {
                D4::new(0, true)
            } else {
                D4::IDENTITY
            })
        }
    }
    impl GridSymmetry for Half {
        fn to_d4(self) -> D4 {
            if self.0 {
                D4::new(2, false)
            } else {
                D4::IDENTITY
            }
        }
    }
    let err = laws::check_grid_symmetry::<Half>().unwrap_err();
    assert_eq!(err.law, "grid symmetry");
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
        fn elements() -> &'static [Self] {
            &[Broken(0), Broken(1), Broken(2)]
        }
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

#[test]
fn the_mirror_and_the_symmetric_groups_satisfy_the_axioms_and_their_sign_and_entry_laws() {
    laws::check_reflection::<Mirror>().unwrap();
    for len in 0..6 {
        laws::check_permuting::<Mirror>(len).unwrap();
        laws::check_permuting::<Trivial>(len).unwrap();
    }
    laws::check_reflection::<Sym<1>>().unwrap();
    laws::check_permuting::<Sym<1>>(1).unwrap();
    laws::check_reflection::<Sym<2>>().unwrap();
    laws::check_permuting::<Sym<2>>(2).unwrap();
    laws::check_reflection::<Sym<3>>().unwrap();
    laws::check_permuting::<Sym<3>>(3).unwrap();
    laws::check_reflection::<Sym<4>>().unwrap();
    laws::check_permuting::<Sym<4>>(4).unwrap();
    laws::check_group::<Sym<5>>().unwrap();
    assert_eq!(
        [
            Mirror::order(),
            Sym::<3>::order(),
            Sym::<4>::order(),
            Sym::<5>::order()
        ],
        [2, 6, 24, 120]
    );
    assert_eq!(Sym::<6>::order(), 720);
    // Half of every S_n (n >= 2) is odd; the grid groups reflect exactly their mirrors.
    assert_eq!(
        Sym::<4>::elements().iter().filter(|g| g.reflects()).count(),
        12
    );
    for_each_group!(G => {
        laws::check_reflection::<G>().unwrap();
        for &g in G::elements() {
            assert_eq!(g.reflects(), g.to_d4().is_reflection());
        }
    });
}

#[test]
fn symmetric_group_elements_are_checked_permutations() {
    let cycle = Sym::<3>::new([1, 2, 0]).unwrap();
    assert_eq!((cycle.image(0), cycle.image(2)), (1, 0));
    assert!(!cycle.is_odd());
    assert!(Sym::<3>::swap(0, 2).is_odd());
    assert_eq!(cycle.compose(cycle.inverse()), Sym::IDENTITY);
    assert_eq!(cycle.compose(cycle), Sym::new([2, 0, 1]).unwrap());
    assert_eq!(Sym::<3>::elements()[0], Sym::IDENTITY);
    let err = Sym::<3>::new([0, 0, 1]).unwrap_err();
    assert_eq!(err.to_string(), "[0, 0, 1] is not a permutation of 0..3");
    assert!(Sym::<3>::new([0, 1, 3]).is_err());
}

#[test]
fn a_broken_reflection_and_a_broken_entry_action_are_reported() {
    /// The four rotations, claiming that the quarter turns reflect (not a homomorphism).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    struct Odd(u8);
    impl Group for Odd {
        fn elements() -> &'static [Self] {
            &[Odd(0), Odd(1), Odd(2), Odd(3)]
        }
        fn identity() -> Self {
            Odd(0)
        }
        fn compose(self, other: Self) -> Self {
            Odd((self.0 + other.0) % 4)
        }
        fn inverse(self) -> Self {
            Odd((4 - self.0) % 4)
        }
    }
    impl Reflection for Odd {
        fn reflects(self) -> bool {
            self.0 == 1
        }
    }
    impl Permuting for Odd {
        fn entry(self, index: usize, len: usize) -> usize {
            // Reverses for every non-identity element: not a homomorphism.
            if self.0 == 0 {
                index
            } else {
                len - 1 - index
            }
        }
    }
    let err = laws::check_reflection::<Odd>().unwrap_err();
    assert_eq!(err.law, "sign homomorphism");
    let err = laws::check_permuting::<Odd>(3).unwrap_err();
    assert_eq!(err.law, "entry homomorphism");
    laws::check_group::<Odd>().unwrap();
}
