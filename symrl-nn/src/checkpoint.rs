//! Loading weights from safetensors files, with the architecture checked first.
//!
//! Saving is dfdx's own `model.save_safetensors(path)` (trait `SaveToSafetensors`). dfdx's
//! `load_safetensors` fails on a missing or mis-shaped tensor but silently ignores extra
//! ones, so that the weights of a deeper network load into a shallower one without a word;
//! [`load_checked`] compares every name, shape and dtype before it loads anything.

use ::safetensors::tensor::{Dtype as SafeTensorDtype, SafeTensorError, SafeTensors};
use dfdx::nn::tensor_collection::{
    RecursiveWalker, TensorCollection, TensorOptions, TensorVisitor, ViewTensorName, ViewTensorRef,
};
use dfdx::prelude::*;
use dfdx::tensor::safetensors::SafeDtype;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// A parameter's dtype and sizes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamInfo {
    /// The element type, as safetensors names it.
    pub dtype: String,
    /// The sizes of each dimension.
    pub shape: Vec<usize>,
}

impl fmt::Display for ParamInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {:?}", self.dtype, self.shape)
    }
}

/// Why a weights file did not load into a model.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// The file could not be read.
    #[error("cannot read the weights: {0}")]
    Io(#[source] std::io::Error),
    /// The file is not a valid safetensors file, or reading a tensor from it failed.
    #[error("not a valid safetensors file of weights: {0}")]
    Format(String),
    /// The file holds the weights of another architecture: nothing was loaded.
    #[error(
        "the file holds the weights of another architecture:{}",
        architecture_diff(missing, unexpected, mismatched)
    )]
    Architecture {
        /// Parameters of the model that the file lacks.
        missing: Vec<(String, ParamInfo)>,
        /// Tensors of the file that the model lacks.
        unexpected: Vec<(String, ParamInfo)>,
        /// Parameters whose dtype or shape differ: `(name, model's, file's)`.
        mismatched: Vec<(String, ParamInfo, ParamInfo)>,
    },
}

/// One line per difference between a model's parameters and a file's tensors.
fn architecture_diff(
    missing: &[(String, ParamInfo)],
    unexpected: &[(String, ParamInfo)],
    mismatched: &[(String, ParamInfo, ParamInfo)],
) -> String {
    let mut lines = String::new();
    for (name, info) in missing {
        lines += &format!("\n  missing from the file: {name} ({info})");
    }
    for (name, info) in unexpected {
        lines += &format!("\n  not in the model: {name} ({info})");
    }
    for (name, model, file) in mismatched {
        lines += &format!("\n  {name}: the model has {model}, the file {file}");
    }
    lines
}

/// Collects the name, dtype and shape of every parameter.
struct Inventory(BTreeMap<String, ParamInfo>);

impl<E: Dtype + SafeDtype, D: Device<E>> TensorVisitor<E, D> for Inventory {
    type Viewer = (ViewTensorRef, ViewTensorName);
    type Err = D::Err;
    type E2 = E;
    type D2 = D;

    fn visit<S: Shape>(
        &mut self,
        _: TensorOptions<S, E, D>,
        (t, name): (&Tensor<S, E, D>, String),
    ) -> Result<Option<Tensor<S, E, D>>, D::Err> {
        let info = ParamInfo {
            dtype: format!("{:?}", E::safe_dtype()),
            shape: t.shape().concrete().into(),
        };
        self.0.insert(name, info);
        Ok(None)
    }
}

/// The name, dtype and shape of every parameter of `model`, by name (the names its
/// safetensors files use).
pub fn param_infos<E, D, M>(model: &M) -> BTreeMap<String, ParamInfo>
where
    E: Dtype + SafeDtype,
    D: Device<E>,
    M: TensorCollection<E, D>,
{
    let mut inventory = Inventory(BTreeMap::new());
    M::iter_tensors(&mut RecursiveWalker {
        m: (model, String::new()),
        f: &mut inventory,
    })
    .unwrap_or_else(|e| panic!("listing parameters cannot fail: {e:?}"));
    inventory.0
}

fn file_infos(tensors: &SafeTensors) -> BTreeMap<String, ParamInfo> {
    tensors
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let dtype: SafeTensorDtype = view.dtype();
            let info = ParamInfo {
                dtype: format!("{dtype:?}"),
                shape: view.shape().to_vec(),
            };
            (name, info)
        })
        .collect()
}

/// Loads into `model` the weights of the safetensors file at `path` (as written by dfdx's
/// `save_safetensors`), after checking that the file holds exactly the model's parameters,
/// with the same dtypes and shapes.
///
/// # Errors
/// When the file cannot be read or parsed, or holds another architecture (nothing is loaded
/// then; the error lists every difference).
pub fn load_checked<E, D, M>(model: &mut M, path: impl AsRef<Path>) -> Result<(), WeightsError>
where
    E: Dtype + SafeDtype,
    D: Device<E>,
    M: TensorCollection<E, D>,
{
    let bytes = std::fs::read(path).map_err(WeightsError::Io)?;
    let format = |e: SafeTensorError| WeightsError::Format(format!("{e:?}"));
    let mut tensors = SafeTensors::deserialize(&bytes).map_err(format)?;
    let mut ours = param_infos(model);
    let mut theirs = file_infos(&tensors);
    let mut mismatched = Vec::new();
    for (name, info) in &ours {
        if let Some(file) = theirs.get(name) {
            if file != info {
                mismatched.push((name.clone(), info.clone(), file.clone()));
            }
        }
    }
    let both: Vec<String> = ours
        .keys()
        .filter(|name| theirs.contains_key(*name))
        .cloned()
        .collect();
    for name in &both {
        ours.remove(name);
        theirs.remove(name);
    }
    if !(ours.is_empty() && theirs.is_empty() && mismatched.is_empty()) {
        return Err(WeightsError::Architecture {
            missing: ours.into_iter().collect(),
            unexpected: theirs.into_iter().collect(),
            mismatched,
        });
    }
    M::iter_tensors(&mut RecursiveWalker {
        m: (model, String::new()),
        f: &mut tensors,
    })
    .map_err(|e| WeightsError::Format(format!("{e:?}")))?;
    Ok(())
}
