//! The engine against the PyTorch reference module, number for number, on every committed
//! fixture (`training/make_fixtures.py`; regenerating needs torch, these tests do not).

mod common;

use common::{
    case_names, gaussian2d, given_futures, max_abs_diff, rollout_named, rows, world, Case,
};
use mfp_core::{HistoryInput, Model, Prior, Rollout};

const ENC_TOL: f64 = 1e-5;
const MEAN_TOL: f64 = 1e-4;

fn to64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn check(case: &Case, what: &str, ours: &[f64], theirs: &[f64], tol: f64) -> f64 {
    let (d, i) = max_abs_diff(ours, theirs);
    assert!(
        d <= tol,
        "{}: {what}: max |diff| {d:.3e} at {i} (ours {}, reference {}) > {tol:e}",
        case.name,
        ours[i],
        theirs[i]
    );
    println!("{:<28} {what:<28} max|diff| {d:.2e}", case.name);
    d
}

fn check_rollout(case: &Case, model: &Model, r: &str) {
    let scene = case.scene();
    let fut = case.futures();
    let given = given_futures(case, &fut);
    let rollout = rollout_named(r, &fut, &given).expect("a rollout name of the fixtures");
    let pred = model.predict(&scene, rollout).expect("predict");
    let n = case.n_agents();
    check(
        case,
        &format!("{r}.params"),
        &gaussian2d(pred.raw()),
        &case.f64s(&format!("{r}.params")),
        MEAN_TOL,
    );
    if let (Some(p), true) = (pred.pos_enc(), case.has(&format!("{r}.pos_enc"))) {
        check(
            case,
            &format!("{r}.pos_enc"),
            &to64(p),
            &case.f64s(&format!("{r}.pos_enc")),
            MEAN_TOL,
        );
    }
    let free: Vec<usize> = (0..n).filter(|a| !pred.is_fixed(*a)).collect();
    let (m, c) = world(&pred, &free);
    check(
        case,
        &format!("{r}.mean"),
        &m,
        &rows(&case.f64s(&format!("{r}.mean")), n, &free),
        MEAN_TOL,
    );
    check(
        case,
        &format!("{r}.cov"),
        &c,
        &rows(&case.f64s(&format!("{r}.cov")), n, &free),
        1e-3,
    );
    // Likelihoods of the true futures under this rollout, against torch.distributions.
    let lik = pred.likelihood(&fut);
    let tol = |v: &[f64]| 1e-3 + 1e-5 * v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let want = rows(&case.f64s(&format!("{r}.traj_loglik")), n, &free);
    check(
        case,
        &format!("{r}.traj_loglik"),
        &rows(&lik.trajectory, n, &free),
        &want,
        tol(&want),
    );
    let want = rows(&case.f64s(&format!("{r}.marginal")), n, &free);
    check(
        case,
        &format!("{r}.marginal"),
        &rows(&lik.marginal, n, &free),
        &want,
        tol(&want),
    );
    let want = rows(&case.f64s(&format!("{r}.posterior")), n, &free);
    check(
        case,
        &format!("{r}.posterior"),
        &rows(&lik.posterior, n, &free),
        &want,
        1e-4,
    );
}

#[test]
fn fixtures_are_present() {
    let names = case_names();
    assert!(
        names.len() >= 6,
        "expected the committed parity fixtures, found {names:?}"
    );
}

/// The prior cases (issue 12; the turn rate and its decay after) run through every check of this
/// file; here their presence and the fitted velocities and turn rates (`base = y_mean +
/// Σ_{s≤t+1} Rot(a_s) v`, `a_s = w (1 + γ + … + γ^{s−1})`, in the point of view; `w = 0` at
/// constant velocity).
#[test]
fn prior_cases_are_present_and_their_velocities_match() {
    let names = case_names();
    for (want, prior, decay) in [
        ("small_k3_uni_rotate_cv2", Prior::ConstantVelocity, 1.0),
        ("small_k2_bi_translate_cv4", Prior::ConstantVelocity, 1.0),
        ("small_k3_bi_rotate_ctr2", Prior::ConstantTurnRate, 1.0),
        (
            "small_k3_bi_rotate_ctr5_decay",
            Prior::ConstantTurnRate,
            0.9,
        ),
    ] {
        assert!(names.iter().any(|n| n == want), "missing fixture {want}");
        let case = Case::load(want);
        let model = case.model();
        assert_eq!(model.config().prior, prior);
        assert_eq!(model.config().prior_turn_decay(), decay);
        let enc = model.encode(&case.scene()).expect("encode");
        let v: Vec<f64> = enc.prior_velocity.iter().flatten().copied().collect();
        check(
            &case,
            "prior_velocity",
            &v,
            &case.f64s("prior_velocity"),
            ENC_TOL,
        );
        if prior == Prior::ConstantTurnRate {
            check(
                &case,
                "prior_turn_rate",
                &enc.prior_turn_rate,
                &case.f64s("prior_turn_rate"),
                ENC_TOL,
            );
        } else {
            assert!(enc.prior_turn_rate.iter().all(|w| *w == 0.0));
        }
    }
}

/// The displacement-input cases (issue 12) run through every check of this file; here their
/// presence and the configs they must exercise (one with the prior and a rotating view).
#[test]
fn displacement_cases_are_present() {
    let names = case_names();
    for (want, prior) in [
        ("small_k3_bi_rotate_disp_cv2", Prior::ConstantVelocity),
        ("small_k2_uni_translate_disp", Prior::None),
    ] {
        assert!(names.iter().any(|n| n == want), "missing fixture {want}");
        let c = Case::load(want).model().config().clone();
        assert_eq!(
            (c.history_input, c.prior),
            (HistoryInput::Displacement, prior)
        );
        assert_eq!(c.encoder_steps(), c.hist_steps - 1);
        assert_ne!(c.displacement_stats(), ([0.0, 0.0], [1.0, 1.0]));
    }
}

#[test]
fn encodings_match_the_reference() {
    for name in case_names() {
        let case = Case::load(&name);
        let model = case.model();
        let enc = model.encode(&case.scene()).expect("encode");
        check(
            &case,
            "raw_enc",
            &to64(&enc.raw_enc),
            &case.f64s("raw_enc"),
            ENC_TOL,
        );
        check(
            &case,
            "hist_enc",
            &to64(&enc.hist_enc),
            &case.f64s("hist_enc"),
            ENC_TOL,
        );
        if enc.atten.is_empty() {
            assert_eq!(case.shape("atten").iter().product::<usize>(), 0);
        } else {
            check(
                &case,
                "atten",
                &to64(&enc.atten),
                &case.f64s("atten"),
                ENC_TOL,
            );
        }
        check(
            &case,
            "nbr_atten_enc",
            &to64(&enc.nbr_atten_enc),
            &case.f64s("nbr_atten_enc"),
            ENC_TOL,
        );
        if case.has("context_enc") {
            check(
                &case,
                "context_enc",
                &to64(&enc.context_enc),
                &case.f64s("context_enc"),
                ENC_TOL,
            );
        }
        check(&case, "enc", &to64(&enc.enc), &case.f64s("enc"), ENC_TOL);
        let pred = model.decode(&enc, Rollout::Independent).unwrap();
        let probs: Vec<f64> = (0..case.n_agents())
            .flat_map(|n| (0..model.modes()).map(move |k| (n, k)))
            .map(|(n, k)| pred.mode_prob(n, k))
            .collect();
        check(
            &case,
            "mode_probs",
            &probs,
            &case.f64s("mode_probs"),
            ENC_TOL,
        );
        if case.has("headings_est") {
            check(
                &case,
                "headings_est",
                &enc.headings,
                &case.f64s("headings_est"),
                1e-6,
            );
        }
    }
}

#[test]
fn rollouts_match_the_reference() {
    for name in case_names() {
        let case = Case::load(&name);
        let model = case.model();
        for r in [
            "independent",
            "interactive",
            "teacher",
            "classmates",
            "causal",
            "hypothetical",
        ] {
            if case.has(&format!("{r}.params")) {
                check_rollout(&case, &model, r);
            }
        }
    }
}

#[test]
fn log_likelihood_is_the_causal_rollout_likelihood() {
    for name in case_names() {
        let case = Case::load(&name);
        let model = case.model();
        let lik = model
            .log_likelihood(&case.scene(), &case.futures())
            .unwrap();
        let want = case.f64s("causal.traj_loglik");
        let tol = 1e-3 + 1e-5 * want.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        check(&case, "log_likelihood", &lik.trajectory, &want, tol);
    }
}
