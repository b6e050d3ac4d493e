//! Code generation for validated inputs.

use crate::ast::{show, ActionEnum, Body, Field, Fields, Input, Style, Variant};
use crate::attr::{Permute, Role};
use crate::dirs;
use proc_macro2::{Ident, Span, TokenStream, TokenTree};
use quote::{format_ident, quote, quote_spanned, ToTokens};
use syn::spanned::Spanned;
use syn::{parse_quote, Generics};

/// The group type parameter of generated impls.
fn group_param() -> Ident {
    Ident::new("__SymrlG", Span::call_site())
}

/// Generates `impl GroupAction<G> for ..`.
pub fn group_action(input: &Input) -> TokenStream {
    match &input.body {
        Body::Struct(fields) => {
            let body = construct(quote!(Self), fields, |f| {
                let member = &f.member;
                quote_spanned!(f.ty.span()=> &self.#member)
            });
            generic_impl(
                input,
                field_bounds(input.generics, fields.fields.iter()),
                body,
            )
        }
        Body::Enum {
            permute: None,
            variants,
        } => {
            let arms = variants.iter().map(data_arm);
            let body = quote! {
                match self {
                    #(#arms)*
                }
            };
            let fields = variants.iter().flat_map(|v| v.fields.fields.iter());
            generic_impl(input, field_bounds(input.generics, fields), body)
        }
        Body::Enum {
            permute: Some(permute),
            variants,
        } => action_impls(input, permute, variants),
    }
}

/// `impl<G: GridSymmetry, ..> GroupAction<G> for Type<..> where .. { fn act(..) { body } }`.
fn generic_impl(input: &Input, bounds: Vec<TokenStream>, body: TokenStream) -> TokenStream {
    let g = group_param();
    let mut generics = input.generics.clone();
    generics
        .params
        .push(parse_quote!(#g: ::symrl::group::GridSymmetry));
    let where_clause = generics.make_where_clause();
    for bound in bounds {
        where_clause.predicates.push(parse_quote!(#bound));
    }
    let (impl_generics, _, where_clause) = generics.split_for_impl();
    let (_, ty_generics, _) = input.generics.split_for_impl();
    let ident = input.ident;
    quote! {
        #[automatically_derived]
        impl #impl_generics ::symrl::GroupAction<#g> for #ident #ty_generics #where_clause {
            #[allow(unused_variables)]
            fn act(&self, __g: #g) -> Self {
                let __d4 = ::symrl::group::GridSymmetry::to_d4(__g);
                #body
            }
        }
    }
}

/// The trait bound each field needs, for the fields whose type mentions a type parameter
/// (the others are checked where they are used, with errors pointing at the field).
fn field_bounds<'a>(
    generics: &Generics,
    fields: impl Iterator<Item = &'a Field<'a>>,
) -> Vec<TokenStream> {
    let params: Vec<&Ident> = generics.type_params().map(|p| &p.ident).collect();
    let g = group_param();
    fields
        .filter(|f| mentions_any(f.ty.to_token_stream(), &params))
        .map(|f| {
            let ty = f.ty;
            let bound = match f.attr.role {
                Role::Invariant => quote!(::core::clone::Clone),
                Role::Grid => quote!(::symrl::grid::GridLike),
                Role::Point { .. } => quote!(::symrl::grid::GridPoint),
                Role::Vector => quote!(::symrl::grid::GridVector),
                Role::Nested => quote!(::symrl::GroupAction<#g>),
            };
            quote!(#ty: #bound)
        })
        .collect()
}

fn mentions_any(tokens: TokenStream, params: &[&Ident]) -> bool {
    tokens.into_iter().any(|t| match t {
        TokenTree::Ident(ident) => params.iter().any(|p| **p == ident),
        TokenTree::Group(group) => mentions_any(group.stream(), params),
        _ => false,
    })
}

/// The image of one field, given an expression `place` that borrows it and a function
/// giving the place of another field (the frame of a point).
fn field_image(
    field: &Field,
    place: &TokenStream,
    frame_place: Option<TokenStream>,
) -> TokenStream {
    let g = group_param();
    let span = field.ty.span();
    match &field.attr.role {
        Role::Invariant => quote_spanned!(span=> ::core::clone::Clone::clone(#place)),
        Role::Grid => quote_spanned!(span=> ::symrl::grid::GridLike::act_grid(#place, __d4)),
        Role::Point { .. } => {
            let frame = frame_place.expect("validated: points have a frame");
            quote_spanned!(span=> ::symrl::grid::GridPoint::act_in(#place, __d4, ::symrl::grid::GridLike::shape(#frame)))
        }
        Role::Vector => quote_spanned!(span=> ::symrl::grid::GridVector::act_vector(#place, __d4)),
        Role::Nested => quote_spanned!(span=> ::symrl::GroupAction::<#g>::act(#place, __g)),
    }
}

/// `path { a: image(a), .. }`, `path(image(0), ..)` or `path`.
fn construct(
    path: TokenStream,
    fields: &Fields,
    place: impl Fn(&Field) -> TokenStream,
) -> TokenStream {
    let images = fields.fields.iter().map(|f| {
        let frame = match &f.attr.role {
            Role::Point { frame } => Some(place(fields.frame_of(frame).expect("validated"))),
            _ => None,
        };
        field_image(f, &place(f), frame)
    });
    match fields.style {
        Style::Named => {
            let members = fields.fields.iter().map(|f| &f.member);
            quote!(#path { #(#members: #images),* })
        }
        Style::Tuple => quote!(#path ( #(#images),* )),
        Style::Unit => path,
    }
}

/// The binding of a field in a match pattern.
fn binding(field: &Field) -> Ident {
    format_ident!("__field_{}", show(&field.member))
}

/// `Self::V { a: __field_a, .. } => Self::V { a: image(__field_a), .. },`
fn data_arm(variant: &Variant) -> TokenStream {
    let ident = variant.ident;
    let bindings = variant.fields.fields.iter().map(|f| {
        let b = binding(f);
        let member = &f.member;
        quote!(#member: #b)
    });
    let pattern = match variant.fields.style {
        Style::Unit => quote!(Self::#ident),
        _ => quote!(Self::#ident { #(#bindings),* }),
    };
    let image = construct(quote!(Self::#ident), &variant.fields, |f| {
        binding(f).into_token_stream()
    });
    quote!(#pattern => #image,)
}

/// The impls for a `#[permute(actions)]` enum: generic over every grid group, or one per
/// listed group.
fn action_impls(input: &Input, permute: &Permute, variants: &[Variant]) -> TokenStream {
    let carried: Vec<(&Ident, &str)> = variants
        .iter()
        .filter_map(|v| v.dir.as_ref().map(|(name, _)| (v.ident, name.as_str())))
        .collect();
    let dir_variant = |name: &str| Ident::new(dirs::variant_of(name), Span::call_site());
    let from_dir = carried.iter().map(|(ident, name)| {
        let dir = dir_variant(name);
        quote!(::symrl::grid::Dir::#dir => Self::#ident,)
    });
    let arms = variants.iter().map(|v| {
        let ident = v.ident;
        match &v.dir {
            Some((name, _)) => {
                let dir = dir_variant(name);
                quote! {
                    Self::#ident => __variant_of(::symrl::grid::GridVector::act_vector(&::symrl::grid::Dir::#dir, __d4)),
                }
            }
            None => quote!(Self::#ident => Self::#ident,),
        }
    });
    let body = quote! {
        #[allow(unreachable_patterns)]
        let __variant_of = |__dir: ::symrl::grid::Dir| -> Self {
            match __dir {
                #(#from_dir)*
                _ => ::core::unreachable!("the direction variants are closed under the group"),
            }
        };
        match self {
            #(#arms)*
        }
    };
    let directional = directional_impl(input, variants);
    let group_action = match &permute.groups {
        None => generic_impl(input, Vec::new(), body),
        Some(groups) => {
            let ident = input.ident;
            let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
            let impls = groups.iter().map(|group| {
                quote! {
                    #[automatically_derived]
                    impl #impl_generics ::symrl::GroupAction<::symrl::group::#group> for #ident #ty_generics #where_clause {
                        #[allow(unused_variables)]
                        fn act(&self, __g: ::symrl::group::#group) -> Self {
                            let __d4 = ::symrl::group::GridSymmetry::to_d4(__g);
                            #body
                        }
                    }
                }
            });
            quote!(#(#impls)*)
        }
    };
    quote!(#group_action #directional)
}

/// `impl Directional for ..`: the direction each variant carries.
fn directional_impl(input: &Input, variants: &[Variant]) -> TokenStream {
    let ident = input.ident;
    let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
    let arms = variants.iter().map(|v| {
        let variant = v.ident;
        match &v.dir {
            Some((name, _)) => {
                let dir = Ident::new(dirs::variant_of(name), Span::call_site());
                quote!(Self::#variant => ::core::option::Option::Some(::symrl::grid::Dir::#dir),)
            }
            None => quote!(Self::#variant => ::core::option::Option::None,),
        }
    });
    quote! {
        #[automatically_derived]
        impl #impl_generics ::symrl::grid::Directional for #ident #ty_generics #where_clause {
            fn direction(&self) -> ::core::option::Option<::symrl::grid::Dir> {
                match self {
                    #(#arms)*
                }
            }
        }
    }
}

/// Generates `impl DiscreteAction for ..`.
pub fn discrete_action(input: &ActionEnum) -> TokenStream {
    let ident = input.ident;
    let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
    let count = input.variants.len();
    let idents: Vec<&Ident> = input.variants.iter().map(|(i, _)| *i).collect();
    let indices = 0..count;
    let indices2 = 0..count;
    let names = input.variants.iter().map(|(_, n)| n);
    quote! {
        #[automatically_derived]
        impl #impl_generics ::symrl::DiscreteAction for #ident #ty_generics #where_clause {
            const COUNT: usize = #count;

            fn index(self) -> usize {
                match self {
                    #(Self::#idents => #indices,)*
                }
            }

            fn from_index(index: usize) -> ::core::option::Option<Self> {
                match index {
                    #(#indices2 => ::core::option::Option::Some(Self::#idents),)*
                    _ => ::core::option::Option::None,
                }
            }

            fn names() -> &'static [&'static str] {
                &[#(#names),*]
            }
        }
    }
}
