//! Parsing of the attributes `#[act(..)]` (alias `#[rotate(..)]`), `#[permute(..)]`,
//! `#[dir(..)]`, `#[swap(..)]`, `#[entry(..)]`, `#[action(..)]` and `#[input(..)]`, each
//! into a value that remembers its span for error messages.

use proc_macro2::Span;
use syn::meta::ParseNestedMeta;
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::{Attribute, Error, Ident, LitInt, LitStr, Member, Path, Result, Token, TypeParamBound};

/// The names of the field attribute: `act`, and `rotate`, its spelling for grid roles.
const FIELD_ATTRS: [&str; 2] = ["act", "rotate"];

/// How a field transforms, from its `#[act(..)]` / `#[rotate(..)]` attribute.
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
    /// `#[act(negate)]`: negated under reflections.
    Negate,
    /// `#[act(permute)]`: entries moved by the group.
    Permute,
    /// `#[act(swap = other)]`: exchanged with `other` under reflections.
    Swap {
        /// The field it is exchanged with.
        with: Member,
    },
    /// `#[act(with = path)]` or `#[act(with = path, bound = Trait + ..)]`: `path(&field, g)`.
    With {
        /// The user's function.
        function: Path,
        /// What the function asks of the group, when it is generic (`bound = GridSymmetry`).
        bound: Option<Bounds>,
    },
}

impl Role {
    /// Whether the role acts through the grid embedding (`GridSymmetry`).
    pub fn is_grid(&self) -> bool {
        matches!(self, Role::Grid | Role::Point { .. } | Role::Vector)
    }

    /// Whether the role needs the group's sign (`Reflection`).
    pub fn is_sign(&self) -> bool {
        matches!(self, Role::Negate | Role::Swap { .. })
    }
}

/// The bounds of `bound = GridSymmetry + Reflection`.
pub type Bounds = Punctuated<TypeParamBound, Token![+]>;

/// A field's role with the span of the option that set it (`None` when unannotated).
pub struct FieldAttr {
    pub role: Role,
    pub span: Option<Span>,
}

const ROLE_NAMES: &str =
    "`grid`, `point`, `vector`, `nested`, `negate`, `permute`, `swap = field`, `with = path` or `invariant`";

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
    find_any(attrs, &[name])
}

/// The one attribute named by any of `names`.
fn find_any<'a>(attrs: &'a [Attribute], names: &[&str]) -> Result<Option<&'a Attribute>> {
    let mut found = attrs
        .iter()
        .filter(|a| names.iter().any(|n| a.path().is_ident(n)));
    let first = found.next();
    if let Some(second) = found.next() {
        let name = names.join("` / `#[");
        return Err(Error::new_spanned(
            second,
            format!("duplicate `#[{name}(..)]` attribute"),
        ));
    }
    Ok(first)
}

/// Reads the `#[act(..)]` (or `#[rotate(..)]`) attribute of a field.
pub fn field(attrs: &[Attribute]) -> Result<FieldAttr> {
    let Some(attr) = find_any(attrs, &FIELD_ATTRS)? else {
        return Ok(FieldAttr {
            role: Role::Invariant,
            span: None,
        });
    };
    let mut role = None;
    let mut role_span = None;
    attr.parse_nested_meta(|meta| {
        if meta.path.is_ident("bound") {
            let Some(Role::With { bound, .. }) = &mut role else {
                return Err(meta.error(
                    "`bound` follows a `with` function: `#[act(with = path, bound = GridSymmetry)]`",
                ));
            };
            meta.input.parse::<Token![=]>()?;
            *bound = Some(Punctuated::parse_separated_nonempty(meta.input)?);
            return Ok(());
        }
        if role.is_some() {
            return Err(meta.error("a field takes exactly one `act` option"));
        }
        role_span = Some(meta.path.span());
        let parsed = if meta.path.is_ident("grid") {
            Role::Grid
        } else if meta.path.is_ident("vector") {
            Role::Vector
        } else if meta.path.is_ident("nested") {
            Role::Nested
        } else if meta.path.is_ident("invariant") {
            Role::Invariant
        } else if meta.path.is_ident("negate") {
            Role::Negate
        } else if meta.path.is_ident("permute") {
            Role::Permute
        } else if meta.path.is_ident("swap") {
            Role::Swap {
                with: meta.value()?.parse::<Member>()?,
            }
        } else if meta.path.is_ident("with") {
            Role::With {
                function: meta.value()?.parse::<Path>()?,
                bound: None,
            }
        } else if meta.path.is_ident("groups") {
            return Err(meta
                .error("`groups(..)` belongs on the type: `#[act(groups(..))]` above the struct"));
        } else if meta.path.is_ident("point") {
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
        Error::new_spanned(attr, format!("`#[act(..)]` needs one of {ROLE_NAMES}"))
    })?;
    Ok(FieldAttr {
        role,
        span: Some(role_span.unwrap_or_else(|| attr.span())),
    })
}

/// The enum-level `#[permute(actions, groups(..))]` attribute.
pub struct Permute {
    pub span: Span,
    /// The groups to implement, when listed; otherwise every group the variants allow.
    pub groups: Option<Vec<Path>>,
}

/// Reads a list of groups, `groups(C4, my::Group)`.
fn groups(meta: &ParseNestedMeta) -> Result<Vec<Path>> {
    let mut list = Vec::new();
    meta.parse_nested_meta(|g| {
        list.push(g.path.clone());
        Ok(())
    })?;
    if list.is_empty() {
        return Err(meta.error("`groups(..)` needs at least one group"));
    }
    Ok(list)
}

/// The type-level `#[act(groups(..))]` attribute of a struct or data enum: the groups to
/// implement `GroupAction` for, when listed.
pub fn type_groups(attrs: &[Attribute]) -> Result<Option<Vec<Path>>> {
    let Some(attr) = find_any(attrs, &FIELD_ATTRS)? else {
        return Ok(None);
    };
    let mut found = None;
    attr.parse_nested_meta(|meta| {
        if meta.path.is_ident("groups") {
            found = Some(groups(&meta)?);
            Ok(())
        } else {
            Err(unknown(&meta, "act", "`groups(..)` on a type"))
        }
    })?;
    Ok(found)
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
            groups = Some(self::groups(&meta)?);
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

/// A variant's `#[swap(Other)]` attribute: the variant it is exchanged with under
/// reflections.
pub fn swap(attrs: &[Attribute]) -> Result<Option<Ident>> {
    let Some(attr) = find(attrs, "swap")? else {
        return Ok(None);
    };
    attr.parse_args().map(Some).map_err(|_| {
        Error::new_spanned(attr, "expected the variant to swap with: `#[swap(Right)]`")
    })
}

/// A variant's `#[entry(i)]` attribute: the entry of a permuted sequence it refers to.
pub fn entry(attrs: &[Attribute]) -> Result<Option<(usize, Span)>> {
    let Some(attr) = find(attrs, "entry")? else {
        return Ok(None);
    };
    let lit: LitInt = attr
        .parse_args()
        .map_err(|_| Error::new_spanned(attr, "expected an entry index: `#[entry(0)]`"))?;
    Ok(Some((lit.base10_parse()?, lit.span())))
}

/// How a field enters a network's input, from its `#[input(..)]` attribute.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum InputRole {
    /// Written into the feature vector (no attribute, or `#[input(features)]`).
    Features,
    /// A feature that observation normalisation rescales (`#[input(normalize)]`).
    Normalized,
    /// The feature grid (`#[input(map)]`).
    Map,
    /// Not an input (`#[input(skip)]`), e.g. the action mask.
    Skip,
}

/// Reads the `#[input(..)]` attribute of a field, with its span.
pub fn input(attrs: &[Attribute]) -> Result<(InputRole, Option<Span>)> {
    let Some(attr) = find(attrs, "input")? else {
        return Ok((InputRole::Features, None));
    };
    let (mut role, mut span) = (None, None);
    attr.parse_nested_meta(|meta| {
        if role.is_some() {
            return Err(meta.error("a field takes exactly one `input` option"));
        }
        span = Some(meta.path.span());
        role = Some(if meta.path.is_ident("map") {
            InputRole::Map
        } else if meta.path.is_ident("skip") {
            InputRole::Skip
        } else if meta.path.is_ident("features") {
            InputRole::Features
        } else if meta.path.is_ident("normalize") {
            InputRole::Normalized
        } else {
            return Err(unknown(
                &meta,
                "input",
                "`map`, `features`, `normalize` or `skip`",
            ));
        });
        Ok(())
    })?;
    let role = role.ok_or_else(|| {
        Error::new_spanned(
            attr,
            "`#[input(..)]` needs one of `map`, `features`, `normalize` or `skip`",
        )
    })?;
    Ok((role, span))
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
