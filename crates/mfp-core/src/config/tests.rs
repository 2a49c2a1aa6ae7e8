//! `ModelConfig`'s tests: JSON round trips, which fields are written when, and validation.

use super::*;

#[test]
fn reference_round_trips_through_json() {
    let c = ModelConfig::reference(3);
    let back = ModelConfig::from_json(&c.to_json()).unwrap();
    assert_eq!(c, back);
    assert_eq!(c.dec_input_size(), 122);
    assert_eq!(c.enc_size(), 112);
    let mut c = ModelConfig::reference(3);
    c.use_context = true;
    let back = ModelConfig::from_json(&c.to_json()).unwrap();
    assert_eq!(back.enc_size(), 176);
    assert_eq!(back.dec_input_size(), 186);
    assert_eq!(back.context_shape().unwrap().flat_size(), 960);
}

#[test]
fn context_crop_sizes_are_checked() {
    let mut c = ModelConfig::reference(2);
    c.use_context = true;
    c.context_height = 20;
    assert!(c.validate().unwrap_err().to_string().contains("too small"));
    c.context_height = 100_000;
    assert!(c.validate().unwrap_err().to_string().contains("too large"));
    // Without context the crop size is not looked at.
    c.use_context = false;
    assert!(c.validate().is_ok());
}

#[test]
fn absurd_sizes_are_refused() {
    let mut c = ModelConfig::reference(3);
    c.decoder_size = 1 << 40;
    let err = ModelConfig::from_json(&c.to_json()).unwrap_err();
    assert!(err.to_string().contains("decoder_size"), "{err}");
    let mut c = ModelConfig::reference(0);
    c.name = "x".into();
    assert!(c.validate().unwrap_err().to_string().contains("modes"));
}

#[test]
fn prior_fields_are_written_only_with_a_prior() {
    let old = ModelConfig::reference(2).to_json();
    assert!(!old.contains("prior"), "{old}");
    let back = ModelConfig::from_json(&old).unwrap();
    assert_eq!(back.prior, Prior::None);
    assert_eq!(back.to_json(), old);
    // Without a prior a fit is ignored and dropped.
    let mut v: serde_json::Value = serde_json::from_str(&old).unwrap();
    v["prior"] = "none".into();
    v["prior_fit_steps"] = 3.into();
    assert_eq!(
        ModelConfig::from_json(&v.to_string()).unwrap().to_json(),
        old
    );
    // With one both are written, the fit filled in when absent.
    v["prior"] = "constant_velocity".into();
    v.as_object_mut().unwrap().remove("prior_fit_steps");
    let c = ModelConfig::from_json(&v.to_string()).unwrap();
    assert_eq!(
        (c.prior, c.prior_fit_steps),
        (Prior::ConstantVelocity, Some(2))
    );
    let json = c.to_json();
    assert!(json.contains(r#""prior":"constant_velocity","prior_fit_steps":2"#));
    assert_eq!(ModelConfig::from_json(&json).unwrap(), c);
    let c = ModelConfig::reference(2).with_constant_velocity(16);
    assert_eq!(ModelConfig::from_json(&c.to_json()).unwrap(), c);
}

#[test]
fn prior_fit_steps_and_kind_are_checked() {
    for fit in [0, 1, 17] {
        let c = ModelConfig::reference(2).with_constant_velocity(fit);
        let err = ModelConfig::from_json(&c.to_json())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("prior_fit_steps") && err.contains("2..=hist_steps (= 16)"),
            "{err}"
        );
    }
    let mut v: serde_json::Value =
        serde_json::from_str(&ModelConfig::reference(2).to_json()).unwrap();
    v["prior"] = "constant_acceleration".into();
    let err = ModelConfig::from_json(&v.to_string())
        .unwrap_err()
        .to_string();
    assert!(err.contains("constant_acceleration"), "{err}");
    v["prior"] = "constant_velocity".into();
    v["prior_fit_steps"] = (-1).into();
    assert!(ModelConfig::from_json(&v.to_string()).is_err());
}

#[test]
fn prior_turn_steps_is_written_only_with_the_turn_rate_prior() {
    let cv = ModelConfig::reference(2).with_constant_velocity(3);
    let mut v: serde_json::Value = serde_json::from_str(&cv.to_json()).unwrap();
    // Other priors: ignored and dropped, the file as before.
    for prior in ["none", "constant_velocity"] {
        v["prior"] = prior.into();
        v["prior_turn_steps"] = 4.into();
        let c = ModelConfig::from_json(&v.to_string()).unwrap();
        assert_eq!(c.prior_turn_steps, None);
        assert!(!c.to_json().contains("prior_turn_steps"));
    }
    assert_eq!(
        ModelConfig::from_json(&v.to_string()).unwrap().to_json(),
        cv.to_json()
    );
    // The turn-rate prior: written, the default filled in when absent.
    v["prior"] = "constant_turn_rate".into();
    v.as_object_mut().unwrap().remove("prior_turn_steps");
    let c = ModelConfig::from_json(&v.to_string()).unwrap();
    assert_eq!(
        (c.prior, c.prior_fit_steps, c.prior_turn_steps),
        (Prior::ConstantTurnRate, Some(3), Some(2))
    );
    let json = c.to_json();
    assert!(
        json.contains(r#""prior":"constant_turn_rate","prior_fit_steps":3,"prior_turn_steps":2"#),
        "{json}"
    );
    assert_eq!(ModelConfig::from_json(&json).unwrap(), c);
    let c = ModelConfig::reference(2).with_constant_turn_rate(2, 14);
    assert_eq!(ModelConfig::from_json(&c.to_json()).unwrap(), c);
    // k + 2 history points are needed: 1..=14 with 16.
    for turn in [0, 15, usize::MAX] {
        let c = ModelConfig::reference(2).with_constant_turn_rate(2, turn);
        let err = c.validate().unwrap_err().to_string();
        assert!(
            err.contains(&format!("prior_turn_steps = {turn}"))
                && err.contains("1..=hist_steps - 2 (= 14)"),
            "{err}"
        );
    }
    let c = ModelConfig::reference(2).with_constant_turn_rate(1, 2);
    assert!(c
        .validate()
        .unwrap_err()
        .to_string()
        .contains("prior_fit_steps"));
}

#[test]
fn prior_turn_decay_is_written_only_with_a_decaying_turn_rate() {
    let ctr = ModelConfig::reference(2).with_constant_turn_rate(3, 2);
    let constant = ctr.to_json();
    assert!(!constant.contains("prior_turn_decay"), "{constant}");
    let mut v: serde_json::Value = serde_json::from_str(&constant).unwrap();
    // 1 spelled out is the constant rate: dropped, the file as before; so is a set `Some(1.0)`.
    v["prior_turn_decay"] = 1.0.into();
    let c = ModelConfig::from_json(&v.to_string()).unwrap();
    assert_eq!((c.prior_turn_decay, c.to_json()), (None, constant.clone()));
    let mut set = ctr.clone();
    set.prior_turn_decay = Some(1.0);
    assert_eq!(set.to_json(), constant);
    assert_eq!(ctr.clone().with_turn_decay(1.0), ctr);
    // Other priors: ignored and dropped.
    for prior in ["none", "constant_velocity"] {
        v["prior"] = prior.into();
        v["prior_turn_decay"] = 0.5.into();
        let c = ModelConfig::from_json(&v.to_string()).unwrap();
        assert_eq!((c.prior_turn_decay, c.prior_turn_decay()), (None, 1.0));
        assert!(!c.to_json().contains("prior_turn_decay"));
    }
    // A decaying turn rate: written after the turn steps, and read back equal.
    for decay in [0.9, 0.0] {
        let c = ctr.clone().with_turn_decay(decay);
        let json = c.to_json();
        let want = format!(r#""prior_turn_steps":2,"prior_turn_decay":{decay:?}"#);
        assert!(json.contains(&want), "{json}");
        assert_eq!(ModelConfig::from_json(&json).unwrap(), c);
        assert_eq!(c.prior_turn_decay(), decay);
    }
    for decay in [-0.1, 1.0 + f64::EPSILON, 7.0, f64::NAN, f64::INFINITY] {
        let err = ctr.clone().with_turn_decay(decay).validate().unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(err, MfpError::Config(_))
                && msg.contains(&format!("prior_turn_decay = {decay} is outside 0..=1")),
            "{msg}"
        );
    }
    // Without the turn-rate prior a bad value is never looked at.
    let cv = ModelConfig::reference(2).with_constant_velocity(3);
    assert!(cv.with_turn_decay(f64::NAN).validate().is_ok());
}

#[test]
fn displacement_fields_are_written_only_with_displacement_inputs() {
    let old = ModelConfig::reference(2).to_json();
    assert!(!old.contains("history_input") && !old.contains("displacement"));
    // Position inputs: the statistics are ignored and dropped.
    let mut v: serde_json::Value = serde_json::from_str(&old).unwrap();
    v["history_input"] = "position".into();
    v["displacement_std"] = serde_json::json!([2.0, 3.0]);
    let c = ModelConfig::from_json(&v.to_string()).unwrap();
    assert_eq!((c.encoder_steps(), c.to_json()), (16, old.clone()));
    // Displacement inputs: both written, the identity filled in when absent.
    v["history_input"] = "displacement".into();
    v.as_object_mut().unwrap().remove("displacement_std");
    let c = ModelConfig::from_json(&v.to_string()).unwrap();
    assert_eq!(c.encoder_steps(), 15);
    assert_eq!(c.displacement_stats(), ([0.0, 0.0], [1.0, 1.0]));
    let json = c.to_json();
    assert!(
        json.contains(r#""history_input":"displacement","displacement_mean":[0.0,0.0],"displacement_std":[1.0,1.0]"#),
        "{json}"
    );
    assert_eq!(ModelConfig::from_json(&json).unwrap(), c);
    let c = ModelConfig::reference(2).with_displacement_inputs([0.25, -0.01], [0.2, 0.07]);
    assert_eq!(ModelConfig::from_json(&c.to_json()).unwrap(), c);
}

#[test]
fn displacement_statistics_and_history_length_are_checked() {
    for (mean, std, what) in [
        ([0.0, f64::NAN], [1.0, 1.0], "displacement_mean"),
        ([0.0, 0.0], [1.0, 0.0], "displacement_std"),
        ([0.0, 0.0], [-1.0, 1.0], "displacement_std"),
        ([0.0, 0.0], [1.0, f64::INFINITY], "displacement_std"),
    ] {
        let c = ModelConfig::reference(2).with_displacement_inputs(mean, std);
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains(what), "{err}");
    }
    let mut c = ModelConfig::reference(2).with_displacement_inputs([0.0; 2], [1.0; 2]);
    c.hist_steps = 1;
    let err = c.validate().unwrap_err().to_string();
    assert!(err.contains("hist_steps >= 2"), "{err}");
    let mut v: serde_json::Value =
        serde_json::from_str(&ModelConfig::reference(2).to_json()).unwrap();
    v["history_input"] = "velocity".into();
    let err = ModelConfig::from_json(&v.to_string())
        .unwrap_err()
        .to_string();
    assert!(err.contains("velocity"), "{err}");
    v["history_input"] = "displacement".into();
    v["displacement_mean"] = serde_json::json!([0.0]);
    assert!(ModelConfig::from_json(&v.to_string()).is_err());
}

#[test]
fn unknown_keys_and_bad_variants_are_refused() {
    let mut v: serde_json::Value =
        serde_json::from_str(&ModelConfig::reference(2).to_json()).unwrap();
    v["rbf_kernel"] = "cosine".into();
    assert!(ModelConfig::from_json(&v.to_string()).is_err());
    let mut v: serde_json::Value =
        serde_json::from_str(&ModelConfig::reference(2).to_json()).unwrap();
    v["bogus"] = 1.into();
    assert!(ModelConfig::from_json(&v.to_string()).is_err());
}

#[test]
fn the_scene_flow_prior_needs_its_parameters_and_only_it_keeps_them() {
    use crate::scene_flow::FlowParams;
    let c = ModelConfig::reference(2).with_scene_flow(2, FlowParams::PEDESTRIANS);
    let json = c.to_json();
    assert!(
        json.contains(r#""prior":"scene_flow","prior_fit_steps":2"#),
        "{json}"
    );
    assert!(json.contains(r#""scene_flow":{"radius":2.0,"relax":0.2,"direction_power":4.0,"confidence":1.0,"min_speed":0.05,"memory_seconds":30.0}"#), "{json}");
    assert_eq!(ModelConfig::from_json(&json).unwrap(), c);
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    // Other priors drop the parameters: the file as before.
    v["prior"] = "constant_velocity".into();
    let cv = ModelConfig::from_json(&v.to_string()).unwrap();
    assert_eq!(cv.scene_flow, None);
    assert_eq!(
        cv.to_json(),
        ModelConfig::reference(2)
            .with_constant_velocity(2)
            .to_json()
    );
    // The prior without them, with a bad one, or with an unknown key is refused by name.
    v["prior"] = "scene_flow".into();
    let mut missing = v.clone();
    missing.as_object_mut().unwrap().remove("scene_flow");
    let err = ModelConfig::from_json(&missing.to_string())
        .unwrap_err()
        .to_string();
    assert!(err.contains("needs its parameters"), "{err}");
    for (key, bad) in [("radius", -1.0), ("relax", 2.0), ("memory_seconds", 0.0)] {
        let mut b = v.clone();
        b["scene_flow"][key] = bad.into();
        let err = ModelConfig::from_json(&b.to_string())
            .unwrap_err()
            .to_string();
        assert!(err.contains(&format!("scene_flow.{key}")), "{err}");
    }
    let mut extra = v.clone();
    extra["scene_flow"]["kappa"] = 1.0.into();
    let err = ModelConfig::from_json(&extra.to_string())
        .unwrap_err()
        .to_string();
    assert!(err.contains("kappa"), "{err}");
}

#[test]
fn modes_without_the_trend_need_a_trend_and_leave_a_mode_with_it() {
    use crate::scene_flow::FlowParams;
    let trend = FlowParams {
        trend_fit: 10,
        trend_steps: 5,
        ..FlowParams::PEDESTRIANS
    };
    let with = |modes: usize, plain_modes: usize, p: FlowParams| {
        let c = ModelConfig::reference(modes).with_scene_flow(2, FlowParams { plain_modes, ..p });
        ModelConfig::from_json(&c.to_json())
    };
    for (modes, plain) in [(2, 1), (3, 1), (3, 2)] {
        let c = with(modes, plain, trend).unwrap();
        assert_eq!(c.scene_flow.unwrap().plain_modes, plain);
        assert!(c.to_json().contains(&format!("\"plain_modes\":{plain}")));
    }
    // Not written when 0: files without it read and write as before.
    assert!(!with(3, 0, trend).unwrap().to_json().contains("plain_modes"));
    for (modes, plain, p, why) in [
        (3, 3, trend, "leaves no mode"),
        (2, 5, trend, "leaves no mode"),
        (3, 1, FlowParams::PEDESTRIANS, "need a speed trend"),
    ] {
        let err = with(modes, plain, p).unwrap_err().to_string();
        assert!(
            err.contains("scene_flow.plain_modes") && err.contains(why),
            "{modes} modes, {plain} plain: {err}"
        );
    }
}
