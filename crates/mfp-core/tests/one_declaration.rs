//! The parameter declaration serves loading, the layout and the count alike, and errors carry
//! the agent and the I/O error kind as data.

mod common;

use mfp_core::vars::Kind;
use mfp_core::weights::{layout, parameter_count, tensor_layout, Y_MEAN};
use mfp_core::{MfpError, Model, ModelConfig, PointOfView, Rollout};

/// The reference NGSIM architecture, counted by hand from REFERENCE.md's sizes (K = 3,
/// encoder/decoder GRUs of 64, embeddings 32, 8 slots of key size 8, hidden 32).
#[test]
fn reference_parameter_count_is_the_state_dict_count() {
    let c = ModelConfig::reference(3);
    let count = parameter_count(&c);
    // "1.57 M parameters at K = 3" (REFERENCE.md); y_mean is not part of the state_dict.
    assert!((1_565_000..1_575_000).contains(&count), "{count}");
    let all: usize = tensor_layout(&c)
        .iter()
        .map(|(_, s)| s.iter().product::<usize>())
        .sum();
    assert_eq!(all - count, 2 * c.fut_steps);
    let extras: Vec<_> = layout(&c)
        .entries()
        .iter()
        .filter(|(_, _, k)| *k == Kind::Extra)
        .map(|(n, _, _)| n.clone())
        .collect();
    assert_eq!(extras, [Y_MEAN]);
    let model = Model::random(&common::small_config(2, PointOfView::Translate), 1).unwrap();
    assert_eq!(model.parameter_count(), parameter_count(model.config()));
}

#[test]
fn future_errors_carry_the_agent_index() {
    let model = Model::random(&common::small_config(2, PointOfView::Translate), 1).unwrap();
    let scene = common::walking([0.0, 0.0], 3, model.hist_steps());
    let mut futures = vec![vec![[0.0, 0.0]; model.fut_steps()]; 3];
    futures[2].pop();
    let e = model
        .predict(&scene, Rollout::Causal(&futures))
        .unwrap_err();
    assert!(
        matches!(&e, MfpError::AgentArgument { argument, agent: 2, .. } if argument == "futures"),
        "{e:?}"
    );
    assert!(e.to_string().contains("agent 2: "), "{e}");
}

#[test]
fn io_errors_carry_their_kind() {
    let e = Model::load("no/such/model.safetensors").unwrap_err();
    assert!(
        matches!(
            &e,
            MfpError::Io {
                kind: std::io::ErrorKind::NotFound,
                ..
            }
        ),
        "{e:?}"
    );
}
