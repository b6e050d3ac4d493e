//! `#[derive(Observation)]`: parse, check and expand, for a struct whose fields become a
//! network's input.

use crate::attr::{self, InputRole, Role};
use proc_macro2::TokenStream;
use quote::{quote, quote_spanned};
use syn::spanned::Spanned;
use syn::{Data, DeriveInput, Error, Generics, Ident, Member, Result, Type};

/// A struct deriving `Observation`.
pub struct Model<'a> {
    ident: &'a Ident,
    generics: &'a Generics,
    /// The `#[input(map)]` field, if any.
    map: Option<InputField<'a>>,
    /// Whether the map field turns as a grid (`#[rotate(grid)]`, read from the
    /// `GroupAction` derive's attribute), so that ensembles may hold it once.
    map_turns: bool,
    /// The feature fields, in declaration order.
    features: Vec<InputField<'a>>,
    /// The feature fields that observation normalisation rescales, in declaration order.
    normalized: Vec<InputField<'a>>,
}

/// A field that enters the input.
#[derive(Clone)]
struct InputField<'a> {
    member: Member,
    ty: &'a Type,
}

/// Parses and checks the input of `#[derive(Observation)]`, collecting every error.
pub fn parse(input: &DeriveInput) -> Result<Model<'_>> {
    let Data::Struct(data) = &input.data else {
        return Err(Error::new_spanned(
            &input.ident,
            "`Observation` can only be derived for structs: the fields become the network's input",
        ));
    };
    let mut errors: Option<Error> = None;
    let mut push = |e: Error| match &mut errors {
        Some(all) => all.combine(e),
        None => errors = Some(e),
    };
    let (mut map, mut features, mut normalized) = (None, Vec::new(), Vec::new());
    let mut map_turns = false;
    for (i, field) in data.fields.iter().enumerate() {
        let member = match &field.ident {
            Some(ident) => Member::Named(ident.clone()),
            None => Member::Unnamed(syn::Index {
                index: i as u32,
                span: field.ty.span(),
            }),
        };
        let input_field = InputField {
            member,
            ty: &field.ty,
        };
        match attr::input(&field.attrs) {
            Err(e) => push(e),
            Ok((InputRole::Skip, _)) => {}
            Ok((InputRole::Features, _)) => features.push(input_field),
            Ok((InputRole::Normalized, _)) => {
                normalized.push(input_field.clone());
                features.push(input_field);
            }
            Ok((InputRole::Map, span)) => {
                if map.is_some() {
                    push(Error::new(
                        span.unwrap_or_else(|| field.span()),
                        "a second `#[input(map)]` field: an observation has one feature grid \
                         (stack the channels of several maps in one grid)",
                    ));
                } else {
                    map = Some(input_field);
                    // Its errors are the `GroupAction` derive's to report. A type whose
                    // derived actions are limited to some groups (`#[act(groups(..))]`) may
                    // act otherwise for the others, by hand: it is left to the default.
                    let limited = input.attrs.iter().any(|a| a.path().is_ident("act"));
                    map_turns = !limited
                        && attr::field(&field.attrs).is_ok_and(|a| matches!(a.role, Role::Grid));
                }
            }
        }
    }
    if let Some(e) = errors {
        return Err(e);
    }
    Ok(Model {
        ident: &input.ident,
        generics: &input.generics,
        map,
        map_turns,
        features,
        normalized,
    })
}

/// Generates `impl Observation for ..`.
pub fn expand(model: &Model) -> TokenStream {
    let ident = model.ident;
    let (impl_generics, ty_generics, where_clause) = model.generics.split_for_impl();
    let writes = model.features.iter().map(|f| {
        let member = &f.member;
        quote_spanned!(f.ty.span()=> ::symrl::model::Features::write_features(&__obs.#member, __features);)
    }).collect::<Vec<_>>();
    let (input, push) = match &model.map {
        Some(map) => {
            let member = &map.member;
            let grid =
                quote_spanned!(map.ty.span()=> ::symrl::model::AsMap::as_map(&__obs.#member));
            (
                quote!(::symrl::nn::MapBatch),
                quote!(__batch.push_map(#grid, |__features| { #(#writes)* })?;),
            )
        }
        None => (
            quote!(::symrl::tensor::Tensor2),
            quote!(__batch.push(|__features| { #(#writes)* })?;),
        ),
    };
    let normalized = model.normalized.iter().map(|f| {
        let member = &f.member;
        quote_spanned!(f.ty.span()=> ::symrl::model::Normalize::map_values(&mut self.#member, __f);)
    });
    let map_normalized = (!model.normalized.is_empty()).then(|| {
        quote! {
            fn map_normalized(&mut self, __f: &mut dyn FnMut(f64) -> f64) {
                #(#normalized)*
            }
        }
    });
    // Ensembles hold a map that turns as a grid once, with the members' cell orders.
    let batch_members = match &model.map {
        Some(map) if model.map_turns => {
            let member = &map.member;
            let grid =
                quote_spanned!(map.ty.span()=> ::symrl::model::AsMap::as_map(&__obs.#member));
            Some(quote! {
                fn batch_members<'__a, __G: ::symrl::group::Group>(
                    __dev: &::symrl::dfdx::prelude::Cpu,
                    __observations: impl ::core::iter::IntoIterator<Item = &'__a Self>,
                    __elements: &[__G],
                ) -> ::core::result::Result<Self::Input, ::symrl::model::InputError>
                where
                    Self: ::symrl::action::GroupAction<__G>,
                {
                    ::symrl::model::batch_grid_members(
                        __dev,
                        __observations,
                        __elements,
                        |__obs: &Self| #grid,
                        |__obs: &Self, __features: &mut ::std::vec::Vec<f32>| { #(#writes)* },
                    )
                }
            })
        }
        _ => None,
    };
    // A struct of features alone is itself a feature, written in place where another
    // observation holds it.
    let features = model.map.is_none().then(|| {
        quote! {
            #[automatically_derived]
            impl #impl_generics ::symrl::model::Features for #ident #ty_generics #where_clause {
                fn write_features(&self, __features: &mut ::std::vec::Vec<f32>) {
                    let __obs = self;
                    #(#writes)*
                }
            }
        }
    });
    let builder = match &model.map {
        Some(_) => quote!(::symrl::model::MapBatchBuilder),
        None => quote!(::symrl::model::FeatureBatchBuilder),
    };
    quote! {
        #[automatically_derived]
        impl #impl_generics ::symrl::model::Observation for #ident #ty_generics #where_clause {
            type Input = #input;

            fn batch(
                __dev: &::symrl::dfdx::prelude::Cpu,
                __observations: &[Self],
            ) -> ::core::result::Result<Self::Input, ::symrl::model::InputError> {
                let mut __batch = #builder::with_capacity(__observations.len());
                for __obs in __observations {
                    #push
                }
                __batch.finish(__dev)
            }

            #batch_members

            #map_normalized
        }

        #features
    }
}
