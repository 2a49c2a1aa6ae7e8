//! Loading model files: every broken file is a typed error naming what is wrong, never a panic;
//! other float dtypes are converted.

use std::collections::HashMap;

use mfp_core::model::random_model_bytes;
use mfp_core::weights::{tensor_layout, CONFIG_KEY};
use mfp_core::{Agent, MfpError, Model, ModelConfig, Rollout, Scene};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

fn config() -> ModelConfig {
    let mut c = ModelConfig::reference(2);
    c.hist_steps = 4;
    c.fut_steps = 3;
    c.encoder_size = 8;
    c.decoder_size = 8;
    c.input_embedding_size = 4;
    c.dyn_embedding_size = 4;
    c.nbr_atten_embedding_size = 6;
    c.dec_nbr_enc_size = 3;
    c
}

/// Rebuild a model file from `bytes`, letting `edit` change tensors (name → (dtype, shape, data))
/// and the metadata.
fn rebuild(
    bytes: &[u8],
    edit: impl FnOnce(&mut HashMap<String, (Dtype, Vec<usize>, Vec<u8>)>, &mut HashMap<String, String>),
) -> Vec<u8> {
    let st = SafeTensors::deserialize(bytes).unwrap();
    let (_, meta) = SafeTensors::read_metadata(bytes).unwrap();
    let mut tensors: HashMap<String, (Dtype, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, (v.dtype(), v.shape().to_vec(), v.data().to_vec())))
        .collect();
    let mut md = meta.metadata().clone().unwrap_or_default();
    edit(&mut tensors, &mut md);
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, (d, s, b))| (n.clone(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    safetensors::serialize(views, Some(md)).unwrap()
}

fn err(bytes: &[u8]) -> MfpError {
    Model::from_bytes(bytes).expect_err("must be refused")
}

#[test]
fn a_valid_file_loads_and_carries_every_layout_tensor() {
    let bytes = random_model_bytes(&config(), 1).unwrap();
    let m = Model::from_bytes(&bytes).unwrap();
    assert_eq!(m.hash().len(), 64);
    let names: Vec<String> = SafeTensors::deserialize(&bytes)
        .unwrap()
        .names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(names.len(), tensor_layout(&config()).len());
}

#[test]
fn truncated_and_garbage_files_are_format_errors() {
    let bytes = random_model_bytes(&config(), 1).unwrap();
    for cut in [0, 3, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            matches!(err(&bytes[..cut]), MfpError::Format(_)),
            "cut at {cut}"
        );
    }
    let mut huge = bytes.clone();
    huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(err(&huge), MfpError::Format(_)));
    assert!(matches!(err(b"not a model at all"), MfpError::Format(_)));
}

#[test]
fn missing_config_and_bad_config_are_named() {
    let bytes = random_model_bytes(&config(), 1).unwrap();
    let no_cfg = rebuild(&bytes, |_, md| {
        md.remove(CONFIG_KEY);
    });
    assert_eq!(err(&no_cfg), MfpError::MissingConfig);
    let bad = rebuild(&bytes, |_, md| {
        md.insert(CONFIG_KEY.into(), "{\"modes\": 3".into());
    });
    assert!(matches!(err(&bad), MfpError::Config(_)));
}

#[test]
fn missing_wrong_shape_extra_and_non_finite_tensors_are_named() {
    let bytes = random_model_bytes(&config(), 1).unwrap();
    let missing = rebuild(&bytes, |t, _| {
        t.remove("dec_lstm.1.weight_hh_l1_reverse");
    });
    assert_eq!(
        err(&missing),
        MfpError::MissingTensor {
            name: "dec_lstm.1.weight_hh_l1_reverse".into()
        }
    );
    let shape = rebuild(&bytes, |t, _| {
        let e = t.get_mut("op_modes.weight").unwrap();
        e.1 = vec![e.1[1], e.1[0]];
    });
    let e = err(&shape);
    assert!(
        e.to_string().contains("op_modes.weight") && e.to_string().contains("expected [2, 10]"),
        "{e}"
    );
    let extra = rebuild(&bytes, |t, _| {
        let e = t["op.0.bias"].clone();
        t.insert("op.2.bias".into(), e);
    });
    assert_eq!(
        err(&extra),
        MfpError::UnexpectedTensor {
            name: "op.2.bias".into()
        }
    );
    let nan = rebuild(&bytes, |t, _| {
        let e = t.get_mut("ip_emb.weight").unwrap();
        e.2[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    assert_eq!(
        err(&nan),
        MfpError::NonFiniteWeight {
            name: "ip_emb.weight".into(),
            index: 1
        }
    );
    let int = rebuild(&bytes, |t, _| {
        let e = t.get_mut("ip_emb.bias").unwrap();
        e.0 = Dtype::I32;
    });
    assert!(matches!(err(&int), MfpError::Dtype { .. }));
}

#[test]
fn f16_bf16_and_f64_tensors_are_converted() {
    let bytes = random_model_bytes(&config(), 2).unwrap();
    let scene = Scene::new(vec![
        Agent::new(&[[0.0, 0.0], [1.0, 0.1], [2.0, 0.1], [3.0, 0.3]]),
        Agent::new(&[[5.0, 0.0], [5.5, 0.5], [6.0, 1.0], [6.5, 1.5]]),
    ]);
    let base = Model::from_bytes(&bytes)
        .unwrap()
        .predict(&scene, Rollout::Interactive)
        .unwrap();
    for (dtype, tol) in [(Dtype::F64, 1e-12), (Dtype::BF16, 0.5), (Dtype::F16, 0.05)] {
        let conv = rebuild(&bytes, |t, _| {
            for (_, (d, _, data)) in t.iter_mut() {
                let vals: Vec<f32> = data
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect();
                *data = match dtype {
                    Dtype::F64 => vals
                        .iter()
                        .flat_map(|v| (*v as f64).to_le_bytes())
                        .collect(),
                    Dtype::F16 => vals
                        .iter()
                        .flat_map(|v| half::f16::from_f32(*v).to_le_bytes())
                        .collect(),
                    _ => vals
                        .iter()
                        .flat_map(|v| half::bf16::from_f32(*v).to_le_bytes())
                        .collect(),
                };
                *d = dtype;
            }
        });
        let p = Model::from_bytes(&conv)
            .unwrap()
            .predict(&scene, Rollout::Interactive)
            .unwrap();
        let d = (p.mean(1, 1, 2) - base.mean(1, 1, 2)).norm();
        assert!(d <= tol, "{dtype:?}: {d}");
    }
}

#[test]
fn load_names_the_file() {
    let e = Model::load("/nonexistent/model.safetensors").unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent/model.safetensors"),
        "{e}"
    );
    let dir = std::env::temp_dir().join(format!("mfp-core-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("broken.safetensors");
    std::fs::write(&p, b"\x10\x00\x00\x00\x00\x00\x00\x00{}").unwrap();
    let e = Model::load(&p).unwrap_err();
    assert!(e.to_string().contains("broken.safetensors"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
