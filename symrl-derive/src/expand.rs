//! Code generation for validated inputs.

use crate::ast::{show, ActionEnum, Body, Field, Fields, Input, ObservationInput, Style, Variant};
use crate::attr::{Permute, Role};
use crate::dirs;
use proc_macro2::{Ident, Span, TokenStream, TokenTree};
use quote::{format_ident, quote, quote_spanned, ToTokens};
use syn::spanned::Spanned;
use syn::{parse_quote, Generics, Path};

/// The group type parameter of generated impls.
fn group_param() -> Ident {
    Ident::new("__SymrlG", Span::call_site())
}

/// What the group of a generated impl must be able to do, from the roles it serves.
#[derive(Clone, Copy, Default)]
struct Needs {
    /// Grid roles and directions: `GridSymmetry`.
    grid: bool,
    /// Sign flips and swaps: `Reflection`.
    sign: bool,
    /// Permuted entries: `Permuting`.
    entries: bool,
}

impl Needs {
    fn of_fields<'a>(fields: impl Iterator<Item = &'a Field<'a>>) -> Self {
        fields.fold(Needs::default(), |n, f| Needs {
            grid: n.grid || f.attr.role.is_grid(),
            sign: n.sign || f.attr.role.is_sign(),
            entries: n.entries || matches!(f.attr.role, Role::Permute),
        })
    }

    fn of_actions(variants: &[Variant]) -> Self {
        Needs {
            grid: variants.iter().any(|v| v.dir.is_some()),
            sign: variants.iter().any(|v| v.swap.is_some()),
            entries: variants.iter().any(|v| v.entry.is_some()),
        }
    }

    /// Whether the impl acts with a bare `Group` (nothing but nested and fixed values).
    fn none(self) -> bool {
        !(self.grid || self.sign || self.entries)
    }

    /// The bounds of the group parameter.
    fn bounds(self) -> TokenStream {
        let core = crate::paths::core();
        let mut bounds = Vec::new();
        if self.grid {
            bounds.push(quote!(#core::group::GridSymmetry));
        }
        if self.sign {
            bounds.push(quote!(#core::group::Reflection));
        }
        if self.entries {
            bounds.push(quote!(#core::group::Permuting));
        }
        if bounds.is_empty() {
            bounds.push(quote!(#core::group::Group));
        }
        quote!(#(#bounds)+*)
    }

    /// The statements every body starts with.
    fn prelude(self, g: &Ident) -> TokenStream {
        let core = crate::paths::core();
        if self.grid {
            quote!(let __d4 = #core::group::GridSymmetry::to_d4(#g);)
        } else {
            TokenStream::new()
        }
    }
}

/// Generates `impl GroupAction<G> for ..`.
pub fn group_action(input: &Input) -> TokenStream {
    match &input.body {
        Body::Struct(fields) => {
            let needs = Needs::of_fields(fields.fields.iter());
            let body = construct(quote!(Self), fields, |f| {
                let member = &f.member;
                quote_spanned!(f.ty.span()=> &self.#member)
            });
            impls(
                input,
                needs,
                field_bounds(input.generics, needs, fields.fields.iter()),
                &input.groups,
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
            let fields = || variants.iter().flat_map(|v| v.fields.fields.iter());
            let needs = Needs::of_fields(fields());
            impls(
                input,
                needs,
                field_bounds(input.generics, needs, fields()),
                &input.groups,
                body,
            )
        }
        Body::Enum {
            permute: Some(permute),
            variants,
        } => action_impls(input, permute, variants),
    }
}

/// The impls: one per listed group, or one generic over every group that has what `needs`
/// asks for.
fn impls(
    input: &Input,
    needs: Needs,
    bounds: Vec<TokenStream>,
    groups: &Option<Vec<Path>>,
    body: TokenStream,
) -> TokenStream {
    let core = crate::paths::core();
    let ident = input.ident;
    let g = group_param();
    let prelude = needs.prelude(&Ident::new("__g", Span::call_site()));
    let act = |group: TokenStream| {
        quote! {
            #[allow(unused_variables)]
            fn act(&self, __g: #group) -> Self {
                #prelude
                #body
            }
        }
    };
    match groups {
        Some(groups) => {
            let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
            let impls = groups.iter().map(|group| {
                let group = group_path(group);
                let act = act(quote!(#group));
                quote! {
                    #[automatically_derived]
                    impl #impl_generics #core::GroupAction<#group> for #ident #ty_generics #where_clause {
                        #act
                    }
                }
            });
            quote!(#(#impls)*)
        }
        None => {
            let mut generics = input.generics.clone();
            let group_bounds = needs.bounds();
            generics.params.push(parse_quote!(#g: #group_bounds));
            let where_clause = generics.make_where_clause();
            for bound in bounds {
                where_clause.predicates.push(parse_quote!(#bound));
            }
            let (impl_generics, _, where_clause) = generics.split_for_impl();
            let (_, ty_generics, _) = input.generics.split_for_impl();
            let act = act(quote!(#g));
            quote! {
                #[automatically_derived]
                impl #impl_generics #core::GroupAction<#g> for #ident #ty_generics #where_clause {
                    #act
                }
            }
        }
    }
}

/// A listed group: the grid groups by their bare names, as `#core::group::C4`; any
/// other path as written.
fn group_path(path: &Path) -> TokenStream {
    let core = crate::paths::core();
    match path.get_ident() {
        Some(ident) if dirs::group_elements(&ident.to_string()).is_some() => {
            quote!(#core::group::#ident)
        }
        _ => path.to_token_stream(),
    }
}

/// The trait bound each field needs, for the fields whose type mentions a type parameter,
/// and for nested fields of a type that serves any group (the others are checked where
/// they are used, with errors pointing at the field).
fn field_bounds<'a>(
    generics: &Generics,
    needs: Needs,
    fields: impl Iterator<Item = &'a Field<'a>>,
) -> Vec<TokenStream> {
    let core = crate::paths::core();
    let params: Vec<&Ident> = generics.type_params().map(|p| &p.ident).collect();
    let g = group_param();
    let fields: Vec<&Field> = fields.collect();
    // What generic `with` functions ask of the group.
    let function_bounds = fields.iter().filter_map(|f| match &f.attr.role {
        Role::With {
            bound: Some(bound), ..
        } => Some(quote_spanned!(bound.span()=> #g: #bound)),
        _ => None,
    });
    let function_bounds: Vec<TokenStream> = function_bounds.collect();
    fields
        .into_iter()
        .filter(|f| {
            mentions_any(f.ty.to_token_stream(), &params)
                || needs.none() && matches!(f.attr.role, Role::Nested)
        })
        .filter_map(|f| {
            let ty = f.ty;
            let bound = match f.attr.role {
                Role::Invariant | Role::Swap { .. } => quote!(::core::clone::Clone),
                Role::Grid => quote!(#core::grid::GridLike),
                Role::Point { .. } => quote!(#core::grid::GridPoint),
                Role::Vector => quote!(#core::grid::GridVector),
                Role::Nested => quote!(#core::GroupAction<#g>),
                Role::Negate => quote!(#core::fields::Negate + ::core::clone::Clone),
                Role::Permute => quote!(#core::fields::Entries),
                Role::With { .. } => return None,
            };
            Some(quote_spanned!(ty.span()=> #ty: #bound))
        })
        .chain(function_bounds)
        .collect()
}

fn mentions_any(tokens: TokenStream, params: &[&Ident]) -> bool {
    tokens.into_iter().any(|t| match t {
        TokenTree::Ident(ident) => params.iter().any(|p| **p == ident),
        TokenTree::Group(group) => mentions_any(group.stream(), params),
        _ => false,
    })
}

/// `if g reflects { then } else { otherwise }`.
fn if_reflects(then: TokenStream, otherwise: TokenStream) -> TokenStream {
    let core = crate::paths::core();
    quote! {
        if #core::group::Reflection::reflects(__g) { #then } else { #otherwise }
    }
}

/// The image of one field, given an expression `place` that borrows it, the place of its
/// frame (for points) and the place of its swap partner (for swapped pairs).
fn field_image(
    field: &Field,
    place: &TokenStream,
    frame_place: Option<TokenStream>,
    partner_place: Option<TokenStream>,
) -> TokenStream {
    let g = group_param();
    let span = field.ty.span();
    let core = crate::paths::core_at(span);
    let clone = quote_spanned!(span=> ::core::clone::Clone::clone(#place));
    if let Some(partner) = partner_place {
        return if_reflects(
            quote_spanned!(span=> ::core::clone::Clone::clone(#partner)),
            clone,
        );
    }
    match &field.attr.role {
        Role::Invariant | Role::Swap { .. } => clone,
        Role::Grid => quote_spanned!(span=> #core::grid::GridLike::act_grid(#place, __d4)),
        Role::Point { .. } => {
            let frame = frame_place.expect("validated: points have a frame");
            quote_spanned!(span=> #core::grid::GridPoint::act_in(#place, __d4, #core::grid::GridLike::shape(#frame)))
        }
        Role::Vector => quote_spanned!(span=> #core::grid::GridVector::act_vector(#place, __d4)),
        Role::Nested => quote_spanned!(span=> #core::GroupAction::<#g>::act(#place, __g)),
        Role::Negate => if_reflects(
            quote_spanned!(span=> #core::fields::Negate::negated(#place)),
            clone,
        ),
        Role::Permute => quote_spanned! {span=>
            {
                let __entries = #place;
                let __len = #core::fields::Entries::len(__entries);
                #core::fields::Entries::moved(__entries, |__i| #core::group::Permuting::entry(__g, __i, __len))
            }
        },
        Role::With { function, .. } => quote_spanned!(span=> #function(#place, __g)),
    }
}

/// The field `field` is exchanged with under reflections, if any.
fn partner<'f>(fields: &'f Fields<'f>, field: &Field) -> Option<&'f Field<'f>> {
    match &field.attr.role {
        Role::Swap { with } => fields.fields.iter().find(|f| &f.member == with),
        _ => fields
            .fields
            .iter()
            .find(|f| matches!(&f.attr.role, Role::Swap { with } if *with == field.member)),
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
        field_image(f, &place(f), frame, partner(fields, f).map(&place))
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

/// The impls for a `#[permute(actions)]` enum: generic over every group that moves its
/// variants as marked, or one per listed group.
fn action_impls(input: &Input, permute: &Permute, variants: &[Variant]) -> TokenStream {
    let core = crate::paths::core();
    let carried: Vec<(&Ident, &str)> = variants
        .iter()
        .filter_map(|v| v.dir.as_ref().map(|(name, _)| (v.ident, name.as_str())))
        .collect();
    let dir_variant = |name: &str| Ident::new(dirs::variant_of(name), Span::call_site());
    let from_dir = carried.iter().map(|(ident, name)| {
        let dir = dir_variant(name);
        quote!(#core::grid::Dir::#dir => Self::#ident,)
    });
    let entries: Vec<(&Ident, usize)> = variants
        .iter()
        .filter_map(|v| v.entry.map(|(i, _)| (v.ident, i)))
        .collect();
    let entry_count = entries.len();
    let arms = variants.iter().map(|v| {
        let ident = v.ident;
        let partner = v.swap.as_ref().or_else(|| {
            variants
                .iter()
                .find(|o| o.swap.as_ref() == Some(ident))
                .map(|o| o.ident)
        });
        if let Some((name, _)) = &v.dir {
            let dir = dir_variant(name);
            quote! {
                Self::#ident => __variant_of(#core::grid::GridVector::act_vector(&#core::grid::Dir::#dir, __d4)),
            }
        } else if let Some(partner) = partner {
            let image = if_reflects(quote!(Self::#partner), quote!(Self::#ident));
            quote!(Self::#ident => #image,)
        } else if let Some((index, _)) = v.entry {
            quote! {
                Self::#ident => __entry_variant(#core::group::Permuting::entry(__g, #index, #entry_count)),
            }
        } else {
            quote!(Self::#ident => Self::#ident,)
        }
    });
    let dir_helper = (!carried.is_empty()).then(|| {
        quote! {
            #[allow(unreachable_patterns)]
            let __variant_of = |__dir: #core::grid::Dir| -> Self {
                match __dir {
                    #(#from_dir)*
                    _ => ::core::unreachable!("the direction variants are closed under the group"),
                }
            };
        }
    });
    let entry_helper = (!entries.is_empty()).then(|| {
        let from_entry = entries.iter().map(|(ident, i)| quote!(#i => Self::#ident,));
        quote! {
            let __entry_variant = |__entry: usize| -> Self {
                match __entry {
                    #(#from_entry)*
                    _ => ::core::unreachable!("Permuting::entry permutes the entries"),
                }
            };
        }
    });
    let body = quote! {
        #dir_helper
        #entry_helper
        match self {
            #(#arms)*
        }
    };
    let directional = directional_impl(input, variants);
    let group_action = impls(
        input,
        Needs::of_actions(variants),
        Vec::new(),
        &permute.groups,
        body,
    );
    quote!(#group_action #directional)
}

/// `impl Directional for ..`: the direction each variant carries.
fn directional_impl(input: &Input, variants: &[Variant]) -> TokenStream {
    let core = crate::paths::core();
    let ident = input.ident;
    let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
    let arms = variants.iter().map(|v| {
        let variant = v.ident;
        match &v.dir {
            Some((name, _)) => {
                let dir = Ident::new(dirs::variant_of(name), Span::call_site());
                quote!(Self::#variant => ::core::option::Option::Some(#core::grid::Dir::#dir),)
            }
            None => quote!(Self::#variant => ::core::option::Option::None,),
        }
    });
    quote! {
        #[automatically_derived]
        impl #impl_generics #core::grid::Directional for #ident #ty_generics #where_clause {
            fn direction(&self) -> ::core::option::Option<#core::grid::Dir> {
                match self {
                    #(#arms)*
                }
            }
        }
    }
}

/// Generates `impl DiscreteAction for ..`.
pub fn discrete_action(input: &ActionEnum) -> TokenStream {
    let core = crate::paths::core();
    let ident = input.ident;
    let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
    let count = input.variants.len();
    let idents: Vec<&Ident> = input.variants.iter().map(|v| v.ident).collect();
    let indices = 0..count;
    let indices2 = 0..count;
    let names = input.variants.iter().map(|v| &v.name);
    quote! {
        #[automatically_derived]
        impl #impl_generics #core::DiscreteAction for #ident #ty_generics #where_clause {
            fn count() -> usize {
                #count
            }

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

/// Generates `impl Observation for ..`.
pub fn observation(model: &ObservationInput) -> TokenStream {
    let root = crate::paths::symrl();
    let ident = model.ident;
    let (impl_generics, ty_generics, where_clause) = model.generics.split_for_impl();
    let writes = model.features().map(|f| {
        let member = &f.member;
        {
            let root = crate::paths::symrl_at(f.ty.span());
            quote_spanned!(f.ty.span()=> #root::model::Features::write_features(&__obs.#member, __features);)
        }
    }).collect::<Vec<_>>();
    let (input, push) = match model.map() {
        Some(map) => {
            let member = &map.member;
            let grid = {
                let root = crate::paths::symrl_at(map.ty.span());
                quote_spanned!(map.ty.span()=> #root::model::AsMap::as_map(&__obs.#member))
            };
            (
                quote!(#root::nn::MapBatch),
                quote!(__batch.push_map(#grid, |__features| { #(#writes)* })?;),
            )
        }
        None => (
            quote!(#root::tensor::Tensor2),
            quote!(__batch.push(|__features| { #(#writes)* })?;),
        ),
    };
    let normalized = model.normalized().map(|f| {
        let member = &f.member;
        {
            let root = crate::paths::symrl_at(f.ty.span());
            quote_spanned!(f.ty.span()=> #root::model::Normalize::map_values(&mut self.#member, __f);)
        }
    });
    let map_normalized = model.normalized().next().is_some().then(|| {
        quote! {
            fn map_normalized(&mut self, __f: &mut dyn FnMut(f64) -> f64) {
                #(#normalized)*
            }
        }
    });
    // Ensembles hold a map that turns as a grid once, with the members' cell orders.
    let batch_members = match model.map() {
        Some(map) if model.map_turns => {
            let member = &map.member;
            let grid = {
                let root = crate::paths::symrl_at(map.ty.span());
                quote_spanned!(map.ty.span()=> #root::model::AsMap::as_map(&__obs.#member))
            };
            Some(quote! {
                fn batch_members<'__a, __G: #root::group::Group>(
                    __dev: &#root::dfdx::prelude::Cpu,
                    __observations: impl ::core::iter::IntoIterator<Item = &'__a Self>,
                    __elements: &[__G],
                ) -> ::core::result::Result<Self::Input, #root::model::InputError>
                where
                    Self: #root::action::GroupAction<__G>,
                {
                    #root::model::batch_grid_members(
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
    let features = model.map().is_none().then(|| {
        quote! {
            #[automatically_derived]
            impl #impl_generics #root::model::Features for #ident #ty_generics #where_clause {
                fn write_features(&self, __features: &mut ::std::vec::Vec<f32>) {
                    let __obs = self;
                    #(#writes)*
                }
            }
        }
    });
    let builder = match model.map() {
        Some(_) => quote!(#root::model::MapBatchBuilder),
        None => quote!(#root::model::FeatureBatchBuilder),
    };
    quote! {
        #[automatically_derived]
        impl #impl_generics #root::model::Observation for #ident #ty_generics #where_clause {
            type Input = #input;

            fn batch(
                __dev: &#root::dfdx::prelude::Cpu,
                __observations: &[Self],
            ) -> ::core::result::Result<Self::Input, #root::model::InputError> {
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
