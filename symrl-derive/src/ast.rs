//! The parsed model of a derive input: structure plus attributes, nothing checked yet
//! beyond what parsing needs.

use crate::attr::{self, FieldAttr, InputRole, Permute, Role};
use crate::ctxt::Ctxt;
use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{Data, DeriveInput, Error, Generics, Ident, LitStr, Member, Path, Type};

/// A type deriving `GroupAction`.
pub struct Input<'a> {
    pub ident: &'a Ident,
    pub generics: &'a Generics,
    /// The groups listed by `#[act(groups(..))]` on a struct or data enum.
    pub groups: Option<Vec<Path>>,
    pub body: Body<'a>,
}

/// The shape of the type.
pub enum Body<'a> {
    Struct(Fields<'a>),
    Enum {
        permute: Option<Permute>,
        variants: Vec<Variant<'a>>,
    },
}

/// How fields are written.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Named,
    Tuple,
    Unit,
}

/// The fields of a struct or of one enum variant.
pub struct Fields<'a> {
    pub style: Style,
    pub fields: Vec<Field<'a>>,
}

/// One field and its `#[rotate(..)]` attribute.
pub struct Field<'a> {
    pub member: Member,
    pub ty: &'a Type,
    pub attr: FieldAttr,
}

/// One enum variant with its fields and its `#[dir(..)]`, `#[swap(..)]` and `#[entry(..)]`
/// attributes.
pub struct Variant<'a> {
    pub ident: &'a Ident,
    pub fields: Fields<'a>,
    pub dir: Option<(String, Span)>,
    pub swap: Option<Ident>,
    pub entry: Option<(usize, Span)>,
}

impl<'a> Input<'a> {
    /// Parses the input of `#[derive(GroupAction)]`, recording misuse in `cx` and going
    /// on where it can; `None` for a union, which has nothing to go on with.
    pub fn from_syn(cx: &Ctxt, input: &'a DeriveInput) -> Option<Self> {
        let permute = cx.ok(attr::permute(&input.attrs)).flatten();
        let groups = cx.ok(attr::type_groups(&input.attrs)).flatten();
        if let (Some(p), Some(_)) = (&permute, &groups) {
            cx.push(Error::new(
                p.span,
                "list the groups of an action enum in `#[permute(actions, groups(..))]`, not in `#[act(groups(..))]`",
            ));
        }
        let body = match &input.data {
            Data::Struct(data) => {
                if let Some(p) = permute {
                    cx.push(Error::new(
                        p.span,
                        "`#[permute(actions)]` belongs on an enum of actions, not on a struct",
                    ));
                }
                Body::Struct(Fields::from_syn(cx, &data.fields))
            }
            Data::Enum(data) => Body::Enum {
                permute,
                variants: data
                    .variants
                    .iter()
                    .map(|v| Variant {
                        ident: &v.ident,
                        fields: Fields::from_syn(cx, &v.fields),
                        dir: cx.ok(attr::dir(&v.attrs)).flatten(),
                        swap: cx.ok(attr::swap(&v.attrs)).flatten(),
                        entry: cx.ok(attr::entry(&v.attrs)).flatten(),
                    })
                    .collect(),
            },
            Data::Union(data) => {
                cx.push(Error::new_spanned(
                    data.union_token,
                    "`GroupAction` cannot be derived for unions",
                ));
                return None;
            }
        };
        Some(Input {
            ident: &input.ident,
            generics: &input.generics,
            groups,
            body,
        })
    }
}

impl<'a> Fields<'a> {
    /// The fields with their attributes; a field whose attribute does not parse is
    /// recorded in `cx` and taken as invariant, so that it adds no further error.
    fn from_syn(cx: &Ctxt, fields: &'a syn::Fields) -> Self {
        let style = match fields {
            syn::Fields::Named(_) => Style::Named,
            syn::Fields::Unnamed(_) => Style::Tuple,
            syn::Fields::Unit => Style::Unit,
        };
        let fields = fields
            .iter()
            .enumerate()
            .map(|(i, f)| Field {
                member: match &f.ident {
                    Some(ident) => Member::Named(ident.clone()),
                    None => Member::Unnamed(syn::Index {
                        index: i as u32,
                        span: f.ty.span(),
                    }),
                },
                ty: &f.ty,
                attr: cx.ok(attr::field(&f.attrs)).unwrap_or(FieldAttr {
                    role: Role::Invariant,
                    span: Some(f.span()),
                }),
            })
            .collect();
        Fields { style, fields }
    }

    /// The grid field a `#[rotate(point)]` field lives in: the one named by `in = ..`, or
    /// the only grid field. `Err` says why there is none.
    pub fn frame_of(&self, frame: &Option<Member>) -> std::result::Result<&Field<'a>, String> {
        let grids: Vec<&Field> = self
            .fields
            .iter()
            .filter(|f| matches!(f.attr.role, Role::Grid))
            .collect();
        match frame {
            Some(name) => {
                let field = self
                    .fields
                    .iter()
                    .find(|f| &f.member == name)
                    .ok_or_else(|| format!("no field `{}` to take the grid frame from", show(name)))?;
                if matches!(field.attr.role, Role::Grid) {
                    Ok(field)
                } else {
                    Err(format!(
                        "`{}` is not a grid field: mark it `#[rotate(grid)]` to use it as the frame of a point",
                        show(name)
                    ))
                }
            }
            None => match grids.as_slice() {
                [only] => Ok(only),
                [] => Err("`#[rotate(point)]` needs a `#[rotate(grid)]` field to move with".into()),
                _ => Err("several grid fields: name the one the point lives in, `#[rotate(point(in = field))]`".into()),
            },
        }
    }
}

/// A member as written in source.
pub fn show(member: &Member) -> String {
    match member {
        Member::Named(ident) => ident.to_string(),
        Member::Unnamed(index) => index.index.to_string(),
    }
}

/// An enum deriving `DiscreteAction`.
pub struct ActionEnum<'a> {
    pub ident: &'a Ident,
    pub generics: &'a Generics,
    /// The variants in declaration order.
    pub variants: Vec<ActionVariant<'a>>,
}

/// One variant of an [`ActionEnum`] with its action name.
pub struct ActionVariant<'a> {
    pub ident: &'a Ident,
    /// Its fields, which `validate` refuses.
    pub fields: &'a syn::Fields,
    /// `#[action(name = "..")]`, or the variant's name in snake case.
    pub name: LitStr,
}

impl<'a> ActionEnum<'a> {
    /// Parses the input of `#[derive(DiscreteAction)]`, recording misuse in `cx`; `None`
    /// for a struct or union.
    pub fn from_syn(cx: &Ctxt, input: &'a DeriveInput) -> Option<Self> {
        let Data::Enum(data) = &input.data else {
            cx.push(Error::new_spanned(
                &input.ident,
                "`DiscreteAction` can only be derived for enums with field-less variants",
            ));
            return None;
        };
        let variants = data
            .variants
            .iter()
            .map(|v| ActionVariant {
                ident: &v.ident,
                fields: &v.fields,
                name: cx
                    .ok(attr::action_name(&v.attrs))
                    .flatten()
                    .unwrap_or_else(|| {
                        LitStr::new(&snake_case(&v.ident.to_string()), v.ident.span())
                    }),
            })
            .collect();
        Some(ActionEnum {
            ident: &input.ident,
            generics: &input.generics,
            variants,
        })
    }
}

/// A struct deriving `Observation`.
pub struct ObservationInput<'a> {
    pub ident: &'a Ident,
    pub generics: &'a Generics,
    /// The fields in declaration order, with their `#[input(..)]` roles.
    pub fields: Vec<InputField<'a>>,
    /// Whether the (first) map field turns as a grid (`#[rotate(grid)]`, read from the
    /// `GroupAction` derive's attribute), so that ensembles may hold it once.
    pub map_turns: bool,
}

/// One field of an [`ObservationInput`].
pub struct InputField<'a> {
    pub member: Member,
    pub ty: &'a Type,
    pub role: InputRole,
    /// The `#[input(..)]` option, or the field when it has none.
    pub span: Span,
}

impl<'a> ObservationInput<'a> {
    /// Parses the input of `#[derive(Observation)]`, recording misuse in `cx`; `None`
    /// for an enum or union. A field whose attribute does not parse is left out.
    pub fn from_syn(cx: &Ctxt, input: &'a DeriveInput) -> Option<Self> {
        let Data::Struct(data) = &input.data else {
            cx.push(Error::new_spanned(
                &input.ident,
                "`Observation` can only be derived for structs: the fields become the network's input",
            ));
            return None;
        };
        let fields: Vec<InputField> = data
            .fields
            .iter()
            .enumerate()
            .filter_map(|(i, field)| {
                let (role, span) = cx.ok(attr::input(&field.attrs))?;
                Some(InputField {
                    member: match &field.ident {
                        Some(ident) => Member::Named(ident.clone()),
                        None => Member::Unnamed(syn::Index {
                            index: i as u32,
                            span: field.ty.span(),
                        }),
                    },
                    ty: &field.ty,
                    role,
                    span: span.unwrap_or_else(|| field.span()),
                })
            })
            .collect();
        // The map's attribute errors are the `GroupAction` derive's to report. A type
        // whose derived actions are limited to some groups (`#[act(groups(..))]`) may act
        // otherwise for the others, by hand: it is left to the default.
        let limited = input.attrs.iter().any(|a| a.path().is_ident("act"));
        let map_turns = !limited
            && data
                .fields
                .iter()
                .find(|f| matches!(attr::input(&f.attrs), Ok((InputRole::Map, _))))
                .is_some_and(|f| attr::field(&f.attrs).is_ok_and(|a| matches!(a.role, Role::Grid)));
        Some(ObservationInput {
            ident: &input.ident,
            generics: &input.generics,
            fields,
            map_turns,
        })
    }

    /// The `#[input(map)]` field, if any (the first: `validate` refuses a second).
    pub fn map(&self) -> Option<&InputField<'a>> {
        self.fields.iter().find(|f| f.role == InputRole::Map)
    }

    /// The fields written into the feature vector, in declaration order.
    pub fn features(&self) -> impl Iterator<Item = &InputField<'a>> {
        self.fields
            .iter()
            .filter(|f| matches!(f.role, InputRole::Features | InputRole::Normalized))
    }

    /// The feature fields that observation normalisation rescales, in declaration order.
    pub fn normalized(&self) -> impl Iterator<Item = &InputField<'a>> {
        self.fields
            .iter()
            .filter(|f| f.role == InputRole::Normalized)
    }
}

/// `TakeOff` -> `take_off`.
fn snake_case(camel: &str) -> String {
    let mut out = String::new();
    for (i, c) in camel.chars().enumerate() {
        if c.is_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.extend(c.to_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}
