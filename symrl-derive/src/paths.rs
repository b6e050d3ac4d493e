//! The paths the generated code names: the crate that holds the core traits and the one
//! that holds the models, as the deriving crate depends on them.
//!
//! `GroupAction` and `DiscreteAction` live in `symrl-core` and are re-exported by
//! `symrl` at the same paths; a crate may depend on either. `Observation` lives in
//! `symrl`. The crate's own `Cargo.toml` says which it has (proc-macro-crate reads it),
//! and inside `symrl-core` and `symrl` themselves their `extern crate self as ..` makes
//! the absolute paths work.

use proc_macro2::{Span, TokenStream};
use proc_macro_crate::{crate_name, FoundCrate};
use quote::quote_spanned;
use syn::Ident;

/// `::name` at `span` for a crate found in the deriving crate's dependencies (or the crate
/// itself): the span of the code that names it, so that an unmet bound is reported there.
fn root(found: Option<FoundCrate>, own: &str, span: Span) -> TokenStream {
    let name = match found {
        Some(FoundCrate::Name(name)) => name,
        Some(FoundCrate::Itself) | None => own.to_owned(),
    };
    let ident = Ident::new(&name, span);
    quote_spanned!(span=> ::#ident)
}

/// The crate of the core traits (`group`, `grid`, `fields`, `GroupAction`,
/// `DiscreteAction`) at `span`: `symrl_core` when the deriving crate depends on it, else
/// `symrl`.
pub fn core_at(span: Span) -> TokenStream {
    match crate_name("symrl-core") {
        Ok(found) => root(Some(found), "symrl_core", span),
        Err(_) => symrl_at(span),
    }
}

/// [`core_at`] the macro's call site.
pub fn core() -> TokenStream {
    core_at(Span::call_site())
}

/// The crate of the models (`model`, `nn`, `tensor`, `dfdx`) at `span`: `symrl`, under the
/// name the deriving crate gives it.
pub fn symrl_at(span: Span) -> TokenStream {
    root(crate_name("symrl").ok(), "symrl", span)
}

/// [`symrl_at`] the macro's call site.
pub fn symrl() -> TokenStream {
    symrl_at(Span::call_site())
}
