//! Parsing of the attributes `#[rotate(..)]`, `#[permute(..)]`, `#[dir(..)]` and
//! `#[action(..)]`, each into a value that remembers its span for error messages.

use proc_macro2::Span;
use syn::meta::ParseNestedMeta;
use syn::spanned::Spanned;
use syn::{Attribute, Error, Ident, LitStr, Member, Result};

/// How a field transforms, from its `#[rotate(..)]` attribute.
#[derive(Clone)]
pub enum Role {
    /// Cloned unchanged (no attribute, or `#[rotate(invariant)]`).
    Invariant,
    /// `#[rotate(grid)]`.
    Grid,
    /// `#[rotate(point)]` or `#[rotate(point(in = field))]`.
    Point {
        /// The grid field the point lives in, when named.
        frame: Option<Member>,
    },
    /// `#[rotate(vector)]`.
    Vector,
    /// `#[rotate(nested)]`.
    Nested,
}

/// A field's role with the span of the attribute that set it (`None` when unannotated;
/// for points, the span of `point`).
pub struct FieldAttr {
    pub role: Role,
    pub span: Option<Span>,
}

const ROLE_NAMES: &str = "`grid`, `point`, `vector`, `nested` or `invariant`";

fn unknown(meta: &ParseNestedMeta, attr: &str, expected: &str) -> Error {
    let name = meta
        .path
        .get_ident()
        .map(ToString::to_string)
        .unwrap_or_else(|| "this".into());
    meta.error(format!(
        "unknown `{attr}` option `{name}`; expected {expected}"
    ))
}

fn find<'a>(attrs: &'a [Attribute], name: &str) -> Result<Option<&'a Attribute>> {
    let mut found = attrs.iter().filter(|a| a.path().is_ident(name));
    let first = found.next();
    if let Some(second) = found.next() {
        return Err(Error::new_spanned(
            second,
            format!("duplicate `#[{name}(..)]` attribute"),
        ));
    }
    Ok(first)
}

/// Reads the `#[rotate(..)]` attribute of a field.
pub fn field(attrs: &[Attribute]) -> Result<FieldAttr> {
    let Some(attr) = find(attrs, "rotate")? else {
        return Ok(FieldAttr {
            role: Role::Invariant,
            span: None,
        });
    };
    let mut role = None;
    let mut point_span = None;
    attr.parse_nested_meta(|meta| {
        if role.is_some() {
            return Err(meta.error("a field takes exactly one `rotate` option"));
        }
        let parsed = if meta.path.is_ident("grid") {
            Role::Grid
        } else if meta.path.is_ident("vector") {
            Role::Vector
        } else if meta.path.is_ident("nested") {
            Role::Nested
        } else if meta.path.is_ident("invariant") {
            Role::Invariant
        } else if meta.path.is_ident("point") {
            point_span = Some(meta.path.span());
            let mut frame = None;
            if meta.input.peek(syn::token::Paren) {
                meta.parse_nested_meta(|inner| {
                    if inner.path.is_ident("in") {
                        frame = Some(inner.value()?.parse::<Member>()?);
                        Ok(())
                    } else {
                        Err(unknown(&inner, "point", "`in = <grid field>`"))
                    }
                })?;
            }
            Role::Point { frame }
        } else {
            return Err(unknown(&meta, "rotate", ROLE_NAMES));
        };
        role = Some(parsed);
        Ok(())
    })?;
    let role = role.ok_or_else(|| {
        Error::new_spanned(attr, format!("`#[rotate(..)]` needs one of {ROLE_NAMES}"))
    })?;
    Ok(FieldAttr {
        role,
        span: Some(point_span.unwrap_or_else(|| attr.span())),
    })
}

/// The enum-level `#[permute(actions, groups(..))]` attribute.
pub struct Permute {
    pub span: Span,
    /// The groups to implement, when listed; otherwise every grid symmetry group.
    pub groups: Option<Vec<Ident>>,
}

/// Reads `#[permute(..)]` from a type's attributes.
pub fn permute(attrs: &[Attribute]) -> Result<Option<Permute>> {
    let Some(attr) = find(attrs, "permute")? else {
        return Ok(None);
    };
    let mut actions = false;
    let mut groups = None;
    attr.parse_nested_meta(|meta| {
        if meta.path.is_ident("actions") {
            actions = true;
            Ok(())
        } else if meta.path.is_ident("groups") {
            let mut list = Vec::new();
            meta.parse_nested_meta(|g| {
                let ident = g
                    .path
                    .get_ident()
                    .cloned()
                    .ok_or_else(|| g.error("expected a group name such as `C4`"))?;
                if crate::dirs::group_elements(&ident.to_string()).is_none() {
                    let known: Vec<_> = crate::dirs::GROUPS.iter().map(|(n, _)| *n).collect();
                    return Err(g.error(format!(
                        "unknown group `{ident}`; expected one of {}",
                        known.join(", ")
                    )));
                }
                list.push(ident);
                Ok(())
            })?;
            groups = Some(list);
            Ok(())
        } else {
            Err(unknown(&meta, "permute", "`actions` or `groups(..)`"))
        }
    })?;
    if !actions {
        return Err(Error::new_spanned(
            attr,
            "`#[permute(..)]` needs `actions`: `#[permute(actions)]`",
        ));
    }
    Ok(Some(Permute {
        span: attr.span(),
        groups,
    }))
}

/// A variant's `#[dir(name)]` attribute: the direction name and its span.
pub fn dir(attrs: &[Attribute]) -> Result<Option<(String, Span)>> {
    let Some(attr) = find(attrs, "dir")? else {
        return Ok(None);
    };
    let ident: Ident = attr
        .parse_args()
        .map_err(|_| Error::new_spanned(attr, "expected a direction name: `#[dir(east)]`"))?;
    let name = ident.to_string();
    if crate::dirs::offset_of(&name).is_none() {
        let known: Vec<_> = crate::dirs::DIRECTIONS.iter().map(|(n, ..)| *n).collect();
        return Err(Error::new_spanned(
            &ident,
            format!(
                "unknown direction `{name}`; expected one of {}",
                known.join(", ")
            ),
        ));
    }
    Ok(Some((name, ident.span())))
}

/// A variant's `#[action(name = "..")]` attribute.
pub fn action_name(attrs: &[Attribute]) -> Result<Option<LitStr>> {
    let Some(attr) = find(attrs, "action")? else {
        return Ok(None);
    };
    let mut name = None;
    attr.parse_nested_meta(|meta| {
        if meta.path.is_ident("name") {
            name = Some(meta.value()?.parse::<LitStr>()?);
            Ok(())
        } else {
            Err(unknown(&meta, "action", "`name = \"..\"`"))
        }
    })?;
    Ok(name)
}
