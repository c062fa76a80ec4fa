//! Safetensors checkpoints: round trips are bit-identical; malformed, mismatched and
//! non-finite files are errors, never panics.

mod nn_support;

use gem_learn::nn::{
    bias_name, weight_name, EdgeBatch, EdgeMlp, EdgeMlpConfig, Float, NnError, Workspace,
};
use nn_support::{bits, dense_pairs, random_net, random_observations, rng};
use safetensors::tensor::TensorView;
use safetensors::Dtype;

fn rewards<T: Float>(net: &EdgeMlp<T>, batch: &EdgeBatch<T>) -> Vec<T> {
    let mut out = vec![T::ZERO; batch.num_states()];
    net.forward(batch, &mut Workspace::new(), &mut out);
    out
}

fn batch<T: Float>() -> EdgeBatch<T> {
    let observations = random_observations(&mut rng(5), 20, 4);
    EdgeBatch::from_states(&observations, 4, &dense_pairs(4))
}

fn round_trip<T: Float>(config: EdgeMlpConfig) {
    let net = random_net::<T>(3, config);
    let bytes = net.to_safetensors().expect("serialises");
    let loaded = EdgeMlp::<T>::from_safetensors(&bytes).expect("loads");
    assert_eq!(loaded.config(), config);
    assert_eq!(bits(loaded.params()), bits(net.params()));
    let batch = batch::<T>();
    assert_eq!(
        bits(&rewards(&loaded, &batch)),
        bits(&rewards(&net, &batch))
    );
}

#[test]
fn round_trip_is_bit_identical() {
    round_trip::<f32>(EdgeMlpConfig::default());
    round_trip::<f64>(EdgeMlpConfig::default());
    round_trip::<f32>(EdgeMlpConfig {
        width: 24,
        hidden_layers: 2,
        input: gem_learn::nn::EdgeInput::Absolute,
    });
    // The first layer's reading is in the metadata.
    round_trip::<f32>(EdgeMlpConfig::with_input(
        gem_learn::nn::EdgeInput::BoundedOffset,
    ));
}

#[test]
fn the_same_network_is_the_same_bytes() {
    // The metadata passes through a HashMap, whose order differs between maps.
    let net = random_net::<f32>(6, EdgeMlpConfig::default());
    let first = net.to_safetensors().expect("serialises");
    for _ in 0..8 {
        assert!(net.to_safetensors().expect("serialises") == first);
    }
    let header_length = u64::from_le_bytes(first[..8].try_into().expect("8 bytes"));
    assert_eq!(header_length % 8, 0, "the data stays 8-byte aligned");
}

#[test]
fn an_f64_checkpoint_loads_into_f32_rounded() {
    let net = random_net::<f64>(4, EdgeMlpConfig::default());
    let bytes = net.to_safetensors().expect("serialises");
    let loaded = EdgeMlp::<f32>::from_safetensors(&bytes).expect("loads");
    assert_eq!(bits(loaded.params()), bits(net.cast::<f32>().params()));
}

/// One tensor of a hand-made file.
struct Tensor {
    name: String,
    dtype: Dtype,
    shape: Vec<usize>,
    data: Vec<u8>,
}

/// The tensors of a valid default-size f32 checkpoint, to be spoiled by each test.
fn valid_tensors() -> Vec<Tensor> {
    let net = random_net::<f32>(9, EdgeMlpConfig::default());
    let config = net.config();
    let le = |values: &[f32]| values.iter().flat_map(|v| v.to_le_bytes()).collect();
    (0..config.num_linear_layers())
        .flat_map(|l| {
            let (outputs, inputs) = config.layer_shape(l);
            [
                Tensor {
                    name: weight_name(l),
                    dtype: Dtype::F32,
                    shape: vec![outputs, inputs],
                    data: le(net.weight(l)),
                },
                Tensor {
                    name: bias_name(l),
                    dtype: Dtype::F32,
                    shape: vec![outputs],
                    data: le(net.bias(l)),
                },
            ]
        })
        .collect()
}

fn serialise(tensors: &[Tensor]) -> Vec<u8> {
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|t| {
            let view = TensorView::new(t.dtype, t.shape.clone(), &t.data).expect("consistent");
            (t.name.clone(), view)
        })
        .collect();
    safetensors::serialize(views, &None).expect("serialises")
}

fn load(tensors: &[Tensor]) -> Result<EdgeMlp<f32>, NnError> {
    EdgeMlp::<f32>::from_safetensors(&serialise(tensors))
}

#[test]
fn hand_made_valid_file_loads() {
    let net = load(&valid_tensors()).expect("a PyTorch-style state dict loads");
    assert_eq!(
        bits(net.params()),
        bits(random_net::<f32>(9, EdgeMlpConfig::default()).params())
    );
}

#[test]
fn garbage_and_truncated_bytes_are_rejected() {
    let good = serialise(&valid_tensors());
    for bytes in [
        Vec::new(),
        vec![0u8; 7],
        b"not a safetensors file at all".to_vec(),
        good[..good.len() - 1].to_vec(),
        good[..good.len() / 2].to_vec(),
    ] {
        assert!(matches!(
            EdgeMlp::<f32>::from_safetensors(&bytes),
            Err(NnError::Safetensors(_))
        ));
    }
}

#[test]
fn wrong_names_are_rejected() {
    let mut renamed = valid_tensors();
    renamed[3].name = "2.bais".into();
    assert!(matches!(load(&renamed), Err(NnError::UnexpectedTensor(n)) if n == "2.bais"));

    let mut odd_index = valid_tensors();
    odd_index[2].name = "1.weight".into();
    assert!(matches!(
        load(&odd_index),
        Err(NnError::UnexpectedTensor(_))
    ));

    let mut missing = valid_tensors();
    missing.pop();
    assert!(load(&missing).is_err());

    let mut gap = valid_tensors();
    gap.retain(|t| !t.name.starts_with("4."));
    assert!(
        matches!(load(&gap), Err(NnError::MissingTensor(n)) if n == "4.weight" || n == "4.bias")
    );

    let mut extra = valid_tensors();
    extra.push(Tensor {
        name: "model.bias".into(),
        dtype: Dtype::F32,
        shape: vec![1],
        data: 0f32.to_le_bytes().to_vec(),
    });
    assert!(matches!(load(&extra), Err(NnError::UnexpectedTensor(_))));
}

#[test]
fn wrong_shapes_are_rejected() {
    // Input layer not 26 wide.
    let mut tensors = valid_tensors();
    tensors[0].shape = vec![26, 32];
    assert!(matches!(load(&tensors), Err(NnError::ShapeMismatch { .. })));

    // A hidden layer narrower than the others.
    let mut tensors = valid_tensors();
    tensors[4].shape = vec![16, 64];
    assert!(matches!(
        load(&tensors),
        Err(NnError::ShapeMismatch { name, .. }) if name == "4.weight"
    ));

    // Bias of the wrong length.
    let mut tensors = valid_tensors();
    tensors[1].shape = vec![2, 16];
    assert!(matches!(load(&tensors), Err(NnError::ShapeMismatch { .. })));

    // Output layer with two outputs.
    let mut tensors = valid_tensors();
    let last = tensors.len() - 2;
    tensors[last].shape = vec![2, 16];
    assert!(matches!(load(&tensors), Err(NnError::ShapeMismatch { .. })));
}

#[test]
fn non_finite_values_and_other_dtypes_are_rejected() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut tensors = valid_tensors();
        tensors[2].data[40..44].copy_from_slice(&bad.to_le_bytes());
        assert!(matches!(
            load(&tensors),
            Err(NnError::NonFiniteParameter { name }) if name == "2.weight"
        ));
    }
    let mut tensors = valid_tensors();
    tensors[1].dtype = Dtype::I32;
    assert!(matches!(
        load(&tensors),
        Err(NnError::UnsupportedDtype { .. })
    ));
}

#[test]
fn single_layer_or_empty_files_are_rejected() {
    let tensors = valid_tensors();
    assert!(load(&tensors[..2]).is_err());
    assert!(load(&[]).is_err());
}
