//! Checks of the parsed inputs of the three derives; each error points at the offending
//! tokens and is recorded in the [`Ctxt`], beside those of parsing.

use crate::ast::{show, ActionEnum, Body, Field, Fields, Input, ObservationInput, Variant};
use crate::attr::InputRole;
use crate::attr::{Permute, Role};
use crate::ctxt::Ctxt;
use crate::dirs;
use syn::{Error, Member, Type};

/// Spatial types of symrl that are almost certainly not meant to stay unchanged.
/// Containers that act entry by entry, so that a spatial type inside them is spatial too.
const CONTAINERS: [&str; 4] = ["Vec", "Option", "Box", "Arc"];

const SPATIAL_TYPES: [(&str, &str); 5] = [
    ("Grid", "grid"),
    ("Pos", "point"),
    ("Dir", "vector"),
    ("Vec2", "vector"),
    ("ActionMask", "nested"),
];

/// Checks a `#[derive(GroupAction)]` input.
pub fn group_action(errors: &Ctxt, input: &Input) {
    match &input.body {
        Body::Struct(fields) => check_fields(fields, errors),
        Body::Enum {
            permute: None,
            variants,
        } => {
            for v in variants {
                if let Some((_, span)) = &v.dir {
                    errors.push(Error::new(
                        *span,
                        "`#[dir(..)]` marks an action variant: put `#[permute(actions)]` on the enum",
                    ));
                }
                check_fields(&v.fields, errors);
            }
        }
        Body::Enum {
            permute: Some(permute),
            variants,
        } => check_actions(permute, variants, errors),
    }
}

fn check_fields(fields: &Fields, errors: &Ctxt) {
    let mut swapped: Vec<&Member> = Vec::new();
    for field in &fields.fields {
        match (&field.attr.role, field.attr.span) {
            (Role::Swap { with }, Some(span)) => {
                if let Err(message) = check_swap(fields, field, with, &swapped) {
                    errors.push(Error::new(span, message));
                }
                swapped.extend([&field.member, with]);
            }
            (Role::Point { frame }, Some(span)) => {
                if let Err(message) = fields.frame_of(frame) {
                    errors.push(Error::new(span, message));
                }
            }
            (Role::Invariant, None) => {
                if let Some((name, role)) = spatial_type(field.ty) {
                    errors.push(Error::new_spanned(
                        field.ty,
                        format!(
                            "this `{name}` field has no `#[rotate(..)]` attribute, so the group would leave it unchanged; \
                             mark it `#[rotate({role})]`, or `#[rotate(invariant)]` if it really is invariant"
                        ),
                    ));
                }
            }
            _ => {}
        }
    }
}

/// Why `field` cannot be exchanged with the field `with`, if it cannot.
fn check_swap(
    fields: &Fields,
    field: &Field,
    with: &Member,
    swapped: &[&Member],
) -> std::result::Result<(), String> {
    let name = show(with);
    if with == &field.member {
        return Err(format!("a field cannot swap with itself (`{name}`)"));
    }
    let Some(other) = fields.fields.iter().find(|f| &f.member == with) else {
        return Err(format!("no field `{name}` to swap with"));
    };
    if swapped.contains(&&field.member) || swapped.contains(&with) {
        return Err(format!(
            "`{}` or `{name}` is already in a swapped pair; a field swaps with one other field",
            show(&field.member)
        ));
    }
    if other.attr.span.is_some() {
        return Err(format!(
            "`{name}` has its own `#[act(..)]` attribute; mark only one field of a swapped pair: `#[act(swap = {name})]` exchanges both"
        ));
    }
    Ok(())
}

/// The symrl spatial type a field type names, alone or inside a `Vec`, `Option`, `Box`,
/// `Arc`, array or tuple, with the role it most likely wants.
fn spatial_type(ty: &Type) -> Option<(&'static str, &'static str)> {
    match ty {
        Type::Path(path) => {
            let last = path.path.segments.last()?;
            let name = last.ident.to_string();
            if let Some(found) = SPATIAL_TYPES.iter().find(|(n, _)| *n == name) {
                return Some(*found);
            }
            if !CONTAINERS.contains(&name.as_str()) {
                return None;
            }
            let syn::PathArguments::AngleBracketed(args) = &last.arguments else {
                return None;
            };
            args.args.iter().find_map(|arg| match arg {
                syn::GenericArgument::Type(inner) => spatial_type(inner),
                _ => None,
            })
        }
        Type::Array(array) => spatial_type(&array.elem),
        Type::Slice(slice) => spatial_type(&slice.elem),
        Type::Tuple(tuple) => tuple.elems.iter().find_map(spatial_type),
        Type::Paren(inner) => spatial_type(&inner.elem),
        Type::Group(inner) => spatial_type(&inner.elem),
        _ => None,
    }
}

fn check_actions(permute: &Permute, variants: &[Variant], errors: &Ctxt) {
    for v in variants {
        if !v.fields.fields.is_empty() {
            errors.push(Error::new_spanned(
                v.fields.fields[0].ty,
                format!(
                    "variant `{}` carries a field, but the variants of a `#[permute(actions)]` enum carry none; \
                     derive `GroupAction` without `#[permute(actions)]` for an enum with data",
                    v.ident
                ),
            ));
        }
        let marks = [v.dir.is_some(), v.swap.is_some(), v.entry.is_some()];
        if marks.iter().filter(|&&m| m).count() > 1 {
            errors.push(Error::new_spanned(
                v.ident,
                format!(
                    "variant `{}` carries more than one of `#[dir(..)]`, `#[swap(..)]` and `#[entry(..)]`; \
                     an action moves in one way",
                    v.ident
                ),
            ));
        }
    }
    check_directions(permute, variants, errors);
    check_swaps(variants, errors);
    check_entries(variants, errors);
}

/// The direction variants: distinct, and closed under the grid groups they serve.
fn check_directions(permute: &Permute, variants: &[Variant], errors: &Ctxt) {
    let mut carried: Vec<(&str, &Variant)> = Vec::new();
    for v in variants {
        let Some((name, span)) = &v.dir else { continue };
        if let Some((_, first)) = carried.iter().find(|(n, _)| n == name) {
            errors.push(Error::new(
                *span,
                format!(
                    "duplicate direction: `{name}` is already carried by variant `{}`",
                    first.ident
                ),
            ));
            continue;
        }
        carried.push((name, v));
    }
    if carried.is_empty() {
        return;
    }
    let groups: Vec<(String, &[(u8, bool)])> = match &permute.groups {
        Some(list) => {
            let mut known = Vec::new();
            for path in list {
                let name = path
                    .segments
                    .last()
                    .map(|s| s.ident.to_string())
                    .unwrap_or_default();
                match dirs::group_elements(&name) {
                    Some(elements) => known.push((name, elements)),
                    None => {
                        let names: Vec<_> = dirs::GROUPS.iter().map(|(n, _)| *n).collect();
                        errors.push(Error::new_spanned(
                            path,
                            format!(
                                "`{name}` is not a grid group, but variants carry `#[dir(..)]` directions, \
                                 which only grid groups move; expected one of {}",
                                names.join(", ")
                            ),
                        ));
                    }
                }
            }
            known
        }
        None => vec![(
            "D4".to_string(),
            dirs::group_elements("D4").expect("D4 is known"),
        )],
    };
    for (group, elements) in &groups {
        'dirs: for (name, variant) in &carried {
            for &element in *elements {
                let image =
                    dirs::name_of(dirs::apply(element, dirs::offset_of(name).expect("parsed")));
                if !carried.iter().any(|(n, _)| *n == image) {
                    let span = variant
                        .dir
                        .as_ref()
                        .map_or(variant.ident.span(), |(_, s)| *s);
                    errors.push(Error::new(
                        span,
                        format!(
                            "the direction variants are not closed under {group}: {} maps `{name}` to `{image}`, \
                             which no variant carries{}",
                            describe(element),
                            if permute.groups.is_none() {
                                "; add the missing direction, or restrict the groups with `#[permute(actions, groups(..))]`"
                            } else {
                                ""
                            }
                        ),
                    ));
                    continue 'dirs;
                }
            }
        }
    }
}

/// The swapped pairs: each names another, unmarked or pointing back, variant, and a
/// variant is in one pair at most.
fn check_swaps(variants: &[Variant], errors: &Ctxt) {
    let mut paired: Vec<&syn::Ident> = Vec::new();
    for v in variants {
        let Some(with) = &v.swap else { continue };
        let Some(other) = variants.iter().find(|o| o.ident == with) else {
            errors.push(Error::new_spanned(
                with,
                format!("no variant `{with}` to swap `{}` with", v.ident),
            ));
            continue;
        };
        if other.ident == v.ident {
            errors.push(Error::new_spanned(
                with,
                "a variant cannot swap with itself",
            ));
            continue;
        }
        let points_back = other.swap.as_ref() == Some(v.ident);
        if other.swap.is_some() && !points_back || other.dir.is_some() || other.entry.is_some() {
            errors.push(Error::new_spanned(
                with,
                format!(
                    "`{with}` moves in another way; the partner of `#[swap({with})]` carries no attribute \
                     or `#[swap({})]`",
                    v.ident
                ),
            ));
            continue;
        }
        if points_back && paired.contains(&other.ident) {
            continue; // the same pair, written on both sides
        }
        if paired.contains(&v.ident) || paired.contains(&other.ident) {
            errors.push(Error::new_spanned(
                with,
                format!("`{}` or `{with}` is already in a swapped pair", v.ident),
            ));
            continue;
        }
        paired.extend([v.ident, other.ident]);
    }
}

/// The entry variants: their indices are `0..n`, each once.
fn check_entries(variants: &[Variant], errors: &Ctxt) {
    let entries: Vec<(usize, proc_macro2::Span, &syn::Ident)> = variants
        .iter()
        .filter_map(|v| v.entry.map(|(i, span)| (i, span, v.ident)))
        .collect();
    let n = entries.len();
    for (k, (index, span, ident)) in entries.iter().enumerate() {
        if *index >= n {
            errors.push(Error::new(
                *span,
                format!(
                    "entry {index} of `{ident}` is out of range: the {n} `#[entry(..)]` variants carry the entries 0..{n}"
                ),
            ));
        } else if let Some((_, _, first)) = entries[..k].iter().find(|(i, ..)| i == index) {
            errors.push(Error::new(
                *span,
                format!("duplicate entry: {index} is already carried by variant `{first}`"),
            ));
        }
    }
}

/// An element of D4 in words.
fn describe((turns, flip): (u8, bool)) -> String {
    match (turns, flip) {
        (0, true) => "the left-right mirror".into(),
        (2, true) => "the top-bottom mirror".into(),
        (1, true) => "the transpose".into(),
        (3, true) => "the anti-transpose".into(),
        (k, _) => format!("the rotation by {} degrees", 90 * k as u32),
    }
}

/// Checks a `#[derive(DiscreteAction)]` input: at least one variant, none with fields,
/// distinct action names.
pub fn discrete_action(errors: &Ctxt, input: &ActionEnum) {
    if input.variants.is_empty() {
        errors.push(Error::new_spanned(
            input.ident,
            "`DiscreteAction` needs at least one variant",
        ));
    }
    for (i, v) in input.variants.iter().enumerate() {
        if !matches!(v.fields, syn::Fields::Unit) {
            errors.push(Error::new_spanned(
                v.fields,
                "`DiscreteAction` variants carry no fields",
            ));
        }
        if let Some(other) = input.variants[..i]
            .iter()
            .find(|o| o.name.value() == v.name.value())
        {
            errors.push(Error::new_spanned(
                v.ident,
                format!(
                    "action name \"{}\" is already used by `{}`",
                    v.name.value(),
                    other.ident
                ),
            ));
        }
    }
}

/// Checks a `#[derive(Observation)]` input: at most one map field.
pub fn observation(errors: &Ctxt, input: &ObservationInput) {
    let maps = input.fields.iter().filter(|f| f.role == InputRole::Map);
    for second in maps.skip(1) {
        errors.push(Error::new(
            second.span,
            "a second `#[input(map)]` field: an observation has one feature grid \
             (stack the channels of several maps in one grid)",
        ));
    }
}
