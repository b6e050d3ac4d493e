//! Derive macros of symrl (work in progress).
use proc_macro::TokenStream;

/// Derives `symrl::GroupAction`.
#[proc_macro_derive(GroupAction, attributes(rotate, permute, dir))]
pub fn derive_group_action(_input: TokenStream) -> TokenStream {
    TokenStream::new()
}

/// Derives `symrl::DiscreteAction`.
#[proc_macro_derive(DiscreteAction, attributes(action))]
pub fn derive_discrete_action(_input: TokenStream) -> TokenStream {
    TokenStream::new()
}
