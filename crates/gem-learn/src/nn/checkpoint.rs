//! Checkpoints in the safetensors format, with PyTorch's `nn.Sequential` state-dict names:
//! linear layer `k` is `{2k}.weight` (`[out, in]`) and `{2k}.bias` (`[out]`), the odd indices
//! being the ReLUs. A state dict saved from the PyTorch reference network loads as is.
//!
//! The crate does no file I/O: these functions work on bytes, and the caller reads or writes
//! the file.

use std::collections::HashMap;

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use super::edges::{EdgeInput, EDGE_FEATURES};
use super::error::NnError;
use super::float::Float;
use super::mlp::{EdgeMlp, EdgeMlpConfig};

/// The same safetensors file with its JSON header's keys sorted (and padded to 8 bytes as the
/// crate pads it). Why: the crate writes the metadata from a `HashMap`, whose order changes
/// from one call to the next, and a checkpoint must be the same bytes for the same network.
fn sorted_header(bytes: Vec<u8>) -> Result<Vec<u8>, NnError> {
    let malformed = |what: &str| NnError::InvalidConfig(format!("safetensors output: {what}"));
    let length_bytes: [u8; 8] = bytes
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| malformed("no header length"))?;
    let header_end = usize::try_from(u64::from_le_bytes(length_bytes))
        .ok()
        .and_then(|n| n.checked_add(8))
        .filter(|&end| end <= bytes.len())
        .ok_or_else(|| malformed("header length past the end"))?;
    // serde_json's map is ordered by key, so a parse and a write sort the header.
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..header_end])
        .map_err(|e| malformed(&format!("header is not JSON ({e})")))?;
    let mut sorted = serde_json::to_vec(&header)
        .map_err(|e| malformed(&format!("header cannot be written ({e})")))?;
    sorted.resize(sorted.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(8 + sorted.len() + bytes.len() - header_end);
    out.extend_from_slice(&(sorted.len() as u64).to_le_bytes());
    out.extend_from_slice(&sorted);
    out.extend_from_slice(&bytes[header_end..]);
    Ok(out)
}

/// State-dict name of linear layer `layer`'s weight.
pub fn weight_name(layer: usize) -> String {
    format!("{}.weight", 2 * layer)
}

/// State-dict name of linear layer `layer`'s bias.
pub fn bias_name(layer: usize) -> String {
    format!("{}.bias", 2 * layer)
}

impl<T: Float> EdgeMlp<T> {
    /// The network as a safetensors file, in `T`'s precision (loading it back gives a network
    /// with bit-identical outputs).
    pub fn to_safetensors(&self) -> Result<Vec<u8>, NnError> {
        let config = self.config();
        let mut tensors = Vec::with_capacity(2 * config.num_linear_layers());
        for layer in 0..config.num_linear_layers() {
            let (outputs, inputs) = config.layer_shape(layer);
            tensors.push((
                weight_name(layer),
                vec![outputs, inputs],
                self.weight(layer),
            ));
            tensors.push((bias_name(layer), vec![outputs], self.bias(layer)));
        }
        let bytes: Vec<Vec<u8>> = tensors
            .iter()
            .map(|(_, _, values)| {
                let mut out = Vec::with_capacity(std::mem::size_of_val(*values));
                for &v in values.iter() {
                    v.extend_le_bytes(&mut out);
                }
                out
            })
            .collect();
        let views = tensors
            .iter()
            .zip(&bytes)
            .map(|((name, shape, _), data)| {
                TensorView::new(T::DTYPE, shape.clone(), data).map(|view| (name.clone(), view))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let metadata = HashMap::from([
            ("format".to_string(), "gem-edge-mlp".to_string()),
            ("width".to_string(), config.width.to_string()),
            (
                "hidden_layers".to_string(),
                config.hidden_layers.to_string(),
            ),
            ("input".to_string(), config.input.name().to_string()),
        ]);
        sorted_header(safetensors::serialize(views, &Some(metadata))?)
    }

    /// A network from safetensors bytes. The shape is read from the tensors: `0.weight` must
    /// be `[W, 26]`, the hidden weights `[W, W]` and the last `[1, W]`. F32 and F64 tensors are
    /// accepted (rounded to `T`). Wrong or extra names, wrong shapes, other element types and
    /// non-finite values are errors. The metadata entry `input` (an [`EdgeInput::name`]) says
    /// what the first layer reads; a file without it (PyTorch's) is absolute.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self, NnError> {
        let file = SafeTensors::deserialize(bytes)?;
        let (_, header) = SafeTensors::read_metadata(bytes)?;
        let input = match header.metadata().as_ref().and_then(|m| m.get("input")) {
            None => EdgeInput::Absolute,
            Some(name) => EdgeInput::from_name(name).ok_or_else(|| {
                NnError::InvalidConfig(format!(
                    "metadata input = {name:?} (expected one of: {})",
                    EdgeInput::names()
                ))
            })?,
        };
        for name in file.names() {
            if !is_state_dict_name(name) {
                return Err(NnError::UnexpectedTensor(name.clone()));
            }
        }
        let linear_layers = file.len() / 2;
        let first = file
            .tensor(&weight_name(0))
            .map_err(|_| NnError::MissingTensor(weight_name(0)))?;
        let width = first.shape().first().copied().unwrap_or(0);
        if linear_layers < 2 || width == 0 {
            return Err(NnError::InvalidConfig(format!(
                "{} tensors with first layer of shape {:?} describe no edge MLP",
                file.len(),
                first.shape()
            )));
        }
        let config = EdgeMlpConfig {
            width,
            hidden_layers: linear_layers - 1,
            input,
        };
        let mut params = Vec::with_capacity(config.num_params());
        for layer in 0..config.num_linear_layers() {
            let (outputs, inputs) = config.layer_shape(layer);
            read_tensor(&file, &weight_name(layer), &[outputs, inputs], &mut params)?;
            read_tensor(&file, &bias_name(layer), &[outputs], &mut params)?;
        }
        // Every name is well formed and every expected one was read, so more means extras.
        if file.len() != 2 * config.num_linear_layers() {
            return Err(NnError::UnexpectedTensor(format!(
                "{} tensors for {} layers",
                file.len(),
                config.num_linear_layers()
            )));
        }
        debug_assert_eq!(config.layer_shape(0).1, EDGE_FEATURES);
        EdgeMlp::from_params(config, params)
    }
}

/// Whether `name` is spelled `{2k}.weight` or `{2k}.bias` (no sign, no leading zeros).
fn is_state_dict_name(name: &str) -> bool {
    let Some((index_part, kind)) = name.split_once('.') else {
        return false;
    };
    let canonical = index_part
        .parse::<usize>()
        .is_ok_and(|index| index % 2 == 0 && index.to_string() == index_part);
    canonical && (kind == "weight" || kind == "bias")
}

fn read_tensor<T: Float>(
    file: &SafeTensors<'_>,
    name: &str,
    shape: &[usize],
    out: &mut Vec<T>,
) -> Result<(), NnError> {
    let view = file
        .tensor(name)
        .map_err(|_| NnError::MissingTensor(name.to_string()))?;
    if view.shape() != shape {
        return Err(NnError::ShapeMismatch {
            name: name.to_string(),
            expected: shape.to_vec(),
            found: view.shape().to_vec(),
        });
    }
    let start = out.len();
    match view.dtype() {
        Dtype::F32 => out.extend(
            view.data()
                .chunks_exact(4)
                .map(|b| T::from_f64(f32::from_le_bytes(b.try_into().expect("4 bytes")) as f64)),
        ),
        Dtype::F64 => out.extend(
            view.data()
                .chunks_exact(8)
                .map(|b| T::from_f64(f64::from_le_bytes(b.try_into().expect("8 bytes")))),
        ),
        other => {
            return Err(NnError::UnsupportedDtype {
                name: name.to_string(),
                dtype: format!("{other:?}"),
            })
        }
    }
    if !out[start..].iter().all(|v| v.is_finite()) {
        return Err(NnError::NonFiniteParameter {
            name: name.to_string(),
        });
    }
    Ok(())
}
