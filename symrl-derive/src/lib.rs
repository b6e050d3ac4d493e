//! Derive macros of [symrl](https://docs.rs/symrl): `#[derive(GroupAction)]`,
//! `#[derive(DiscreteAction)]` and `#[derive(Observation)]`. Use them through the `symrl`
//! crate, which re-exports them.
//!
//! Each derive runs in three steps, as serde_derive and thiserror do: `ast` parses the
//! input and its attributes into a small model, `validate` checks the model and reports
//! misuse at the offending tokens, and `expand` generates the impl. Parsing and
//! validation record their errors in one `ctxt::Ctxt` and go on, so that the compiler
//! reports every misuse of a type at once, attribute syntax and meaning alike.
//!
//! # `#[derive(GroupAction)]`
//!
//! Field attributes (on struct fields and on fields of enum variants), written
//! `#[act(..)]` or, for the grid roles, `#[rotate(..)]`:
//!
//! | attribute | the field | must implement | the group must be |
//! |---|---|---|---|
//! | none, or `#[act(invariant)]` | is cloned unchanged (scalars, flags) | `Clone` | any |
//! | `#[rotate(grid)]` | turns and mirrors as an image | `symrl::grid::GridLike` | `GridSymmetry` |
//! | `#[rotate(point(in = map))]` | moves with the grid field `map` (`in` may be left out when there is one grid field) | `symrl::grid::GridPoint` | `GridSymmetry` |
//! | `#[rotate(vector)]` | turns as a direction or offset | `symrl::grid::GridVector` | `GridSymmetry` |
//! | `#[act(nested)]` | acts through its own `GroupAction` | `symrl::GroupAction<G>` | any |
//! | `#[act(negate)]` | changes sign under reflections | `symrl::fields::Negate` | `Reflection` |
//! | `#[act(permute)]` | has its entries moved (`[T; N]`, `Vec<T>`) | `symrl::fields::Entries` | `Permuting` |
//! | `#[act(swap = other)]` | exchanges its value with field `other` under reflections | `Clone` (same type as `other`) | `Reflection` |
//! | `#[act(with = path)]` | becomes `path(&field, g)` | what `path` takes | what `path` takes |
//! | `#[act(with = path, bound = GridSymmetry)]` | the same, `path` generic over the groups with that bound | what `path` takes | the bound (`Trait + Trait` for several) |
//!
//! The grid roles accept float 2-vectors too: `[f32; 2]` and `[f64; 2]` are
//! `#[rotate(vector)]` (a force, a velocity) and `#[rotate(point)]` (a position in cell
//! coordinates) fields under the library's convention.
//!
//! The impl is generic over every group with the capabilities the fields need (every
//! group, when no field needs one), unless the type lists its groups with
//! `#[act(groups(Mirror, C2))]`: one impl per listed group then (needed with `with = path`
//! functions of one group). A `with` function generic over a group with a bound,
//! `fn turn<G: GridSymmetry>(v: &[f32; 2], g: G) -> [f32; 2]`, needs the bound on the
//! attribute, `#[act(with = turn, bound = GridSymmetry)]`; without it the compiler says
//! that `__SymrlG` (the impl's group) is not a grid group, and names this fix.
//!
//! Action enums carry `#[permute(actions)]` and mark the variants that move:
//! `#[dir(east)]`, `#[dir(north_west)]`, ... for a compass direction (grid groups; the
//! directions must be distinct and closed under `D4`, or under each group listed in
//! `#[permute(actions, groups(C4, FlipX))]`), `#[swap(Right)]` for a variant exchanged
//! with another under reflections, `#[entry(i)]` for variants that refer to entry `i` of
//! a permuted sequence (the entries must be `0..n`). Unmarked variants are fixed. Such
//! enums also get `symrl::grid::Directional`, which tells the direction each variant
//! carries.
//!
//! # `#[derive(Observation)]`
//!
//! For structs: the fields become a network's input. `#[input(map)]` marks the feature
//! grid (a `Grid<f32>`, at most one), `#[input(skip)]` fields that the network does not
//! read (the action mask); every other field is written into the feature vector in
//! declaration order (`symrl::model::Features`). A struct without a map field is itself a
//! feature: a field of such a type (a `Wind { dir: Dir, strength: f32 }` that derives
//! `Observation`) is written into the outer feature vector in place. `#[input(normalize)]` marks a feature
//! field of floating-point numbers that observation normalisation rescales
//! (`Observation::map_normalized`). The input is a `symrl::nn::MapBatch` with
//! a map field and a `symrl::tensor::Tensor2` without.
//!
//! # `#[derive(DiscreteAction)]`
//!
//! For field-less enums: the variants are indexed in declaration order and named in
//! snake case, or by `#[action(name = "...")]`.

mod ast;
mod attr;
mod ctxt;
mod dirs;
mod expand;
mod paths;
mod validate;

use ctxt::Ctxt;
use proc_macro::TokenStream;
use syn::{parse_macro_input, DeriveInput};

/// Parses with `parse`, checks with `validate` and, when neither recorded an error,
/// expands with `expand`; otherwise the recorded errors, all of them.
fn derive<'a, M>(
    input: &'a DeriveInput,
    parse: impl FnOnce(&Ctxt, &'a DeriveInput) -> Option<M>,
    validate: impl FnOnce(&Ctxt, &M),
    expand: impl FnOnce(&M) -> proc_macro2::TokenStream,
) -> TokenStream {
    let cx = Ctxt::default();
    let model = parse(&cx, input);
    if let Some(model) = &model {
        validate(&cx, model);
    }
    match (cx.check(), model) {
        (Ok(()), Some(model)) => expand(&model),
        (Err(errors), _) => errors.into_compile_error(),
        (Ok(()), None) => unreachable!("a parse without a model records why"),
    }
    .into()
}

/// Derives `symrl::GroupAction<G>` for every group `G` that can move the fields or variants
/// as marked (or for the listed groups); see the crate docs.
#[proc_macro_derive(GroupAction, attributes(act, rotate, permute, dir, swap, entry))]
pub fn derive_group_action(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    derive(
        &input,
        ast::Input::from_syn,
        validate::group_action,
        expand::group_action,
    )
}

/// Derives `symrl::DiscreteAction` for a field-less enum; see the crate docs.
#[proc_macro_derive(DiscreteAction, attributes(action))]
pub fn derive_discrete_action(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    derive(
        &input,
        ast::ActionEnum::from_syn,
        validate::discrete_action,
        expand::discrete_action,
    )
}

/// Derives `symrl::model::Observation`: the fields of a struct become a network's input;
/// see the crate docs.
#[proc_macro_derive(Observation, attributes(input))]
pub fn derive_observation(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    derive(
        &input,
        ast::ObservationInput::from_syn,
        validate::observation,
        expand::observation,
    )
}
