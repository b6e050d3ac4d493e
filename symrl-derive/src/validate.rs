//! Checks of a parsed [`Input`]; each error points at the offending tokens.

use crate::ast::{Body, Fields, Input, Variant};
use crate::attr::{Permute, Role};
use crate::dirs;
use syn::{Error, Result, Type};

/// Spatial types of symrl that are almost certainly not meant to stay unchanged.
const SPATIAL_TYPES: [(&str, &str); 5] = [
    ("Grid", "grid"),
    ("Pos", "point"),
    ("Dir", "vector"),
    ("Vec2", "vector"),
    ("ActionMask", "nested"),
];

/// Collects errors so that one run of the compiler reports all of them.
#[derive(Default)]
struct Errors(Option<Error>);

impl Errors {
    fn push(&mut self, error: Error) {
        match &mut self.0 {
            Some(all) => all.combine(error),
            None => self.0 = Some(error),
        }
    }

    fn finish(self) -> Result<()> {
        self.0.map_or(Ok(()), Err)
    }
}

/// Checks a `#[derive(GroupAction)]` input.
pub fn group_action(input: &Input) -> Result<()> {
    let mut errors = Errors::default();
    match &input.body {
        Body::Struct(fields) => check_fields(fields, &mut errors),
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
                check_fields(&v.fields, &mut errors);
            }
        }
        Body::Enum {
            permute: Some(permute),
            variants,
        } => check_actions(permute, variants, &mut errors),
    }
    errors.finish()
}

fn check_fields(fields: &Fields, errors: &mut Errors) {
    for field in &fields.fields {
        match (&field.attr.role, field.attr.span) {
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

/// The symrl spatial type a field type names, with the role it most likely wants.
fn spatial_type(ty: &Type) -> Option<(&'static str, &'static str)> {
    let Type::Path(path) = ty else { return None };
    let last = path.path.segments.last()?.ident.to_string();
    SPATIAL_TYPES.iter().find(|(n, _)| *n == last).copied()
}

fn check_actions(permute: &Permute, variants: &[Variant], errors: &mut Errors) {
    let mut carried: Vec<(&str, &Variant)> = Vec::new();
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
    let groups: Vec<String> = match &permute.groups {
        Some(list) => list.iter().map(ToString::to_string).collect(),
        None => vec!["D4".to_string()],
    };
    for group in &groups {
        let elements = dirs::group_elements(group).expect("group names are validated when parsed");
        'dirs: for (name, variant) in &carried {
            for &element in elements {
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
