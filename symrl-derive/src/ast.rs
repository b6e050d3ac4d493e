//! The parsed model of a derive input: structure plus attributes, nothing checked yet
//! beyond what parsing needs.

use crate::attr::{self, FieldAttr, Permute, Role};
use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{Data, DeriveInput, Error, Generics, Ident, LitStr, Member, Path, Result, Type};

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
    /// Parses the input of `#[derive(GroupAction)]`.
    pub fn from_syn(input: &'a DeriveInput) -> Result<Self> {
        let permute = attr::permute(&input.attrs)?;
        let groups = attr::type_groups(&input.attrs)?;
        if let (Some(p), Some(_)) = (&permute, &groups) {
            return Err(Error::new(
                p.span,
                "list the groups of an action enum in `#[permute(actions, groups(..))]`, not in `#[act(groups(..))]`",
            ));
        }
        let body = match &input.data {
            Data::Struct(data) => {
                if let Some(p) = permute {
                    return Err(Error::new(
                        p.span,
                        "`#[permute(actions)]` belongs on an enum of actions, not on a struct",
                    ));
                }
                Body::Struct(Fields::from_syn(&data.fields)?)
            }
            Data::Enum(data) => Body::Enum {
                permute,
                variants: data
                    .variants
                    .iter()
                    .map(|v| {
                        Ok(Variant {
                            ident: &v.ident,
                            fields: Fields::from_syn(&v.fields)?,
                            dir: attr::dir(&v.attrs)?,
                            swap: attr::swap(&v.attrs)?,
                            entry: attr::entry(&v.attrs)?,
                        })
                    })
                    .collect::<Result<_>>()?,
            },
            Data::Union(data) => {
                return Err(Error::new_spanned(
                    data.union_token,
                    "`GroupAction` cannot be derived for unions",
                ))
            }
        };
        Ok(Input {
            ident: &input.ident,
            generics: &input.generics,
            groups,
            body,
        })
    }
}

impl<'a> Fields<'a> {
    fn from_syn(fields: &'a syn::Fields) -> Result<Self> {
        let style = match fields {
            syn::Fields::Named(_) => Style::Named,
            syn::Fields::Unnamed(_) => Style::Tuple,
            syn::Fields::Unit => Style::Unit,
        };
        let fields = fields
            .iter()
            .enumerate()
            .map(|(i, f)| {
                Ok(Field {
                    member: match &f.ident {
                        Some(ident) => Member::Named(ident.clone()),
                        None => Member::Unnamed(syn::Index {
                            index: i as u32,
                            span: f.ty.span(),
                        }),
                    },
                    ty: &f.ty,
                    attr: attr::field(&f.attrs)?,
                })
            })
            .collect::<Result<_>>()?;
        Ok(Fields { style, fields })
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

/// A field-less enum deriving `DiscreteAction`.
pub struct ActionEnum<'a> {
    pub ident: &'a Ident,
    pub generics: &'a Generics,
    /// The variants in declaration order, with their action names.
    pub variants: Vec<(&'a Ident, LitStr)>,
}

impl<'a> ActionEnum<'a> {
    /// Parses (and checks) the input of `#[derive(DiscreteAction)]`.
    pub fn from_syn(input: &'a DeriveInput) -> Result<Self> {
        let Data::Enum(data) = &input.data else {
            return Err(Error::new_spanned(
                &input.ident,
                "`DiscreteAction` can only be derived for enums with field-less variants",
            ));
        };
        if data.variants.is_empty() {
            return Err(Error::new_spanned(
                &input.ident,
                "`DiscreteAction` needs at least one variant",
            ));
        }
        let mut variants = Vec::new();
        for v in &data.variants {
            if !matches!(v.fields, syn::Fields::Unit) {
                return Err(Error::new_spanned(
                    &v.fields,
                    "`DiscreteAction` variants carry no fields",
                ));
            }
            let name = attr::action_name(&v.attrs)?
                .unwrap_or_else(|| LitStr::new(&snake_case(&v.ident.to_string()), v.ident.span()));
            if let Some((other, _)) = variants
                .iter()
                .find(|(_, n): &&(&Ident, LitStr)| n.value() == name.value())
            {
                return Err(Error::new_spanned(
                    &v.ident,
                    format!(
                        "action name \"{}\" is already used by `{other}`",
                        name.value()
                    ),
                ));
            }
            variants.push((&v.ident, name));
        }
        Ok(ActionEnum {
            ident: &input.ident,
            generics: &input.generics,
            variants,
        })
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
