//! Derive macros of [symrl](https://docs.rs/symrl): `#[derive(GroupAction)]` and
//! `#[derive(DiscreteAction)]`. Use them through the `symrl` crate, which re-exports them.
//!
//! Each derive runs in three steps, as serde_derive and thiserror do: [`ast`] parses the
//! input and its attributes into a small model, [`validate`] checks the model and reports
//! misuse at the offending tokens, and [`expand`] generates the impl.
//!
//! # `#[derive(GroupAction)]`
//!
//! Field attributes (on struct fields and on fields of enum variants):
//!
//! | attribute | the field | must implement |
//! |---|---|---|
//! | none, or `#[rotate(invariant)]` | is cloned unchanged (scalars, flags) | `Clone` |
//! | `#[rotate(grid)]` | turns and mirrors as an image | `symrl::grid::GridLike` |
//! | `#[rotate(point(in = map))]` | moves with the grid field `map` (`in` may be left out when there is one grid field) | `symrl::grid::GridPoint` |
//! | `#[rotate(vector)]` | turns as a direction or offset | `symrl::grid::GridVector` |
//! | `#[rotate(nested)]` | acts through its own `GroupAction` | `symrl::GroupAction<G>` |
//!
//! Action enums carry `#[permute(actions)]` and mark the variants that stand for a
//! direction with `#[dir(east)]`, `#[dir(north_west)]`, ...; the others are fixed. The
//! directions must be distinct and closed under the group. The impl is generic over every
//! `G: symrl::group::GridSymmetry` (closure is checked under `D4`), unless
//! `#[permute(actions, groups(C4, FlipX))]` lists the groups to implement (closure is then
//! checked under each of them). Such enums also get `symrl::grid::Directional`, which
//! tells the direction each variant carries.
//!
//! # `#[derive(DiscreteAction)]`
//!
//! For field-less enums: the variants are indexed in declaration order and named in
//! snake case, or by `#[action(name = "...")]`.

mod ast;
mod attr;
mod dirs;
mod expand;
mod validate;

use proc_macro::TokenStream;
use syn::{parse_macro_input, DeriveInput};

/// Derives `symrl::GroupAction<G>` for every grid symmetry group `G`; see the crate docs.
#[proc_macro_derive(GroupAction, attributes(rotate, permute, dir))]
pub fn derive_group_action(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    ast::Input::from_syn(&input)
        .and_then(|model| {
            validate::group_action(&model)?;
            Ok(expand::group_action(&model))
        })
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}

/// Derives `symrl::DiscreteAction` for a field-less enum; see the crate docs.
#[proc_macro_derive(DiscreteAction, attributes(action))]
pub fn derive_discrete_action(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    ast::ActionEnum::from_syn(&input)
        .map(|model| expand::discrete_action(&model))
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}
