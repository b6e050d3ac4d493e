//! Letting dfdx visit modules whose layout is chosen at run time.
//!
//! dfdx finds the parameters of a model through `TensorCollection::iter_tensors`, a static
//! function that declares the fields of a module without the module at hand; its own modules
//! fix their layer counts and strides in their types. The layers of [this crate](crate) take those
//! from a configuration at run time, so they read them through [`probe`].

use dfdx::prelude::*;
use std::cell::RefCell;
use std::fmt::Debug;
use std::ops::Deref;

/// The message of the panic when dfdx's `BuildModule` tries to build one of these layers.
pub(crate) const BUILT_BY_CONSTRUCTORS: &str =
    "symrl::nn layers are built by their constructors, not by dfdx's BuildModule";

/// Reads `read(module)` from the module that `visitor` walks, when the visitor sees one.
///
/// It visits a parameter-free field whose accessors evaluate `read`: every dfdx visitor that
/// looks at a module (through references or mutable references: optimizers, gradients,
/// safetensors, parameter counts, conversions to other devices or dtypes) calls an accessor
/// at once, so the value is known before the remaining fields are declared. A visitor that
/// builds a module from nothing (`BuildModule`) calls none, and the result is `None`.
///
/// # Panics
/// When the visitor walks several modules at once (such as dfdx's `ModelEMA`) and they
/// disagree on the value: their layouts differ.
pub(crate) fn probe<M, E, D, V, R>(
    visitor: &mut V,
    read: impl Fn(&M) -> R,
) -> Result<Option<R>, V::Err>
where
    M: TensorCollection<E, D>,
    E: Dtype,
    D: Device<E>,
    V: ModuleVisitor<M, E, D>,
    R: PartialEq + Debug,
{
    let seen = RefCell::new(None);
    let note = |value: R| {
        let mut seen = seen.borrow_mut();
        match &*seen {
            Some(first) if *first != value => {
                panic!("visited modules differ in layout: {first:?} vs {value:?}")
            }
            _ => *seen = Some(value),
        }
    };
    visitor.visit_module(
        "",
        |m: &M| -> &() {
            note(read(m));
            &()
        },
        // A zero-sized value: leaking it allocates nothing.
        |m: &mut M| -> &mut () {
            note(read(m));
            Box::leak(Box::new(()))
        },
    )?;
    Ok(seen.into_inner())
}

/// A list of layers of one type, its length chosen at run time. dfdx visits the layers as
/// fields named `0`, `1`, ...
#[derive(Clone, Debug, PartialEq)]
pub struct Layers<M> {
    layers: Vec<M>,
}

impl<M> From<Vec<M>> for Layers<M> {
    fn from(layers: Vec<M>) -> Self {
        Layers { layers }
    }
}

impl<M> Deref for Layers<M> {
    type Target = [M];

    fn deref(&self) -> &[M] {
        &self.layers
    }
}

impl<E: Dtype, D: Device<E>, M: TensorCollection<E, D>> TensorCollection<E, D> for Layers<M> {
    type To<E2: Dtype, D2: Device<E2>> = Layers<M::To<E2, D2>>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        let len = probe(visitor, |s: &Self| s.layers.len())?.expect(BUILT_BY_CONSTRUCTORS);
        let names: Vec<String> = (0..len).map(|i| i.to_string()).collect();
        let fields = names
            .iter()
            .enumerate()
            .map(|(i, name)| Self::module(name, move |s| &s.layers[i], move |s| &mut s.layers[i]))
            .collect::<Vec<_>>();
        visitor.visit_fields(fields, |layers| Layers { layers })
    }
}
