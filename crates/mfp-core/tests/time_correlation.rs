//! `time_correlation` (docs/model-format.md): the fixture `small_k3_uni_rotate_cv2_tcorr` is
//! checked against torch's dense 2T-dimensional density in parity.rs; here what the parity
//! numbers cannot show. The per-step marginals do not depend on R, R = I is the independent
//! model exactly, samples move together as R says while keeping every step's Gaussian, and a
//! malformed R is refused naming the field; and `TimeCorrelation` itself against dense algebra.

mod common;

use common::{small_config, walking, Case};
use mfp_core::{MfpError, Model, ModelConfig, PointOfView, Rollout, Scene, TimeCorrelation};
use nalgebra::{DMatrix, Vector2};

/// The same network and scene without and with R (make_fixtures.py: same seed).
#[test]
fn marginals_are_unchanged_and_the_path_density_is_not() {
    let plain = Case::load("small_k3_uni_rotate_cv2");
    let corr = Case::load("small_k3_uni_rotate_cv2_tcorr");
    assert!(plain.model().time_correlation().is_none());
    let model = corr.model();
    assert_eq!(
        model.time_correlation().map(|r| r.steps()),
        Some(model.fut_steps())
    );
    for r in ["independent", "interactive", "causal"] {
        let (m0, m1) = (
            plain.f64s(&format!("{r}.marginal")),
            corr.f64s(&format!("{r}.marginal")),
        );
        assert!(m0.iter().zip(&m1).all(|(a, b)| (a - b).abs() < 1e-9), "{r}");
        let (t0, t1) = (
            plain.f64s(&format!("{r}.traj_loglik")),
            corr.f64s(&format!("{r}.traj_loglik")),
        );
        assert!(
            t0.iter().zip(&t1).all(|(a, b)| (a - b).abs() > 1.0),
            "{r}: {t0:?} vs {t1:?}"
        );
    }
}

fn ar1(t: usize, phi: f64) -> Vec<Vec<f64>> {
    (0..t)
        .map(|i| {
            (0..t)
                .map(|j| phi.powi((i as i32 - j as i32).abs()))
                .collect()
        })
        .collect()
}

fn with_r(r: Option<Vec<Vec<f64>>>) -> Result<Model, MfpError> {
    let mut c: ModelConfig = small_config(3, PointOfView::Rotate);
    c.time_correlation = r;
    Model::random(&c, 17)
}

fn scene() -> Scene {
    walking([3.0, -1.0], 4, 6)
}

#[test]
fn identity_is_the_independent_model() {
    let t = small_config(3, PointOfView::Rotate).fut_steps;
    let eye: Vec<Vec<f64>> = (0..t)
        .map(|i| (0..t).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    let (plain, ident) = (with_r(None).unwrap(), with_r(Some(eye)).unwrap());
    let s = scene();
    let futures: Vec<Vec<[f64; 2]>> = (0..s.len())
        .map(|n| {
            (0..t)
                .map(|k| [n as f64 + 0.3 * k as f64, 1.0 - 0.2 * k as f64])
                .collect()
        })
        .collect();
    let a = plain
        .predict(&s, Rollout::Interactive)
        .unwrap()
        .likelihood(&futures);
    let b = ident
        .predict(&s, Rollout::Interactive)
        .unwrap()
        .likelihood(&futures);
    for (x, y) in a.trajectory.iter().zip(&b.trajectory) {
        assert!((x - y).abs() < 1e-9 * x.abs().max(1.0), "{x} vs {y}");
    }
    assert_eq!(a.marginal, b.marginal);
}

/// 20 000 paths of one agent in one mode: each step keeps its Gaussian (sample mean and
/// covariance), and the whitened errors of two steps correlate as R says.
#[test]
fn samples_move_together_as_r_says() {
    let t_n = small_config(3, PointOfView::Rotate).fut_steps;
    let model = with_r(Some(ar1(t_n, 0.8))).unwrap();
    let pred = model.predict(&scene(), Rollout::Interactive).unwrap();
    let (n, k, draws) = (2, 1, 20_000);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
    let mut path = Vec::new();
    let mut white = vec![Vec::with_capacity(draws); t_n];
    let mut sum = vec![nalgebra::Vector2::zeros(); t_n];
    for _ in 0..draws {
        pred.sample_path(n, k, &mut rng, &mut path);
        for (t, p) in path.iter().enumerate() {
            let g = pred.local(n, k, t);
            white[t].push(g.whiten(*p));
            sum[t] += p - g.mean;
        }
    }
    let corr = |a: usize, b: usize| {
        let dot: f64 = white[a].iter().zip(&white[b]).map(|(x, y)| x.dot(y)).sum();
        dot / (2 * draws) as f64
    };
    for t in 0..t_n {
        // Unit variance per axis and mean error ~0 (in units of σ: 4 standard errors).
        assert!((corr(t, t) - 1.0).abs() < 0.04, "step {t}: {}", corr(t, t));
        let g = pred.local(n, k, t);
        let (sx, sy) = g.sigma();
        let m = sum[t] / draws as f64;
        assert!(m.x.abs() < 4.0 * sx / (draws as f64).sqrt(), "step {t}");
        assert!(m.y.abs() < 4.0 * sy / (draws as f64).sqrt(), "step {t}");
    }
    for (a, b) in [(0, 1), (2, 3), (0, 4), (1, t_n - 1)] {
        let want = 0.8f64.powi((b - a) as i32);
        assert!(
            (corr(a, b) - want).abs() < 0.03,
            "steps {a},{b}: {} vs {want}",
            corr(a, b)
        );
    }
    // The same seed, the same draws.
    assert_eq!(pred.sample(3, 9), pred.sample(3, 9));
}

#[test]
fn a_malformed_correlation_is_refused_naming_the_field() {
    let t = small_config(3, PointOfView::Rotate).fut_steps;
    let mut bad = ar1(t, 0.5);
    bad[1][2] = 0.9;
    for (r, why) in [
        (ar1(t - 1, 0.5), "must be"),
        (bad, "not symmetric"),
        (vec![vec![1.0; t]; t], "not positive definite"),
    ] {
        let msg = with_r(Some(r)).unwrap_err().to_string();
        assert!(
            msg.contains("time_correlation") && msg.contains(why),
            "{msg}"
        );
    }
}

/// The ego's plan log-likelihood of `score_plans` with R: log Σ_k π_k N(plan; μ_k, C_k) for the
/// dense 2T-dimensional C_k[(t,a),(s,b)] = R_ts (S_t S_s)_ab, S_t the eigen-decomposed root of
/// the ego's step-t covariance in the plan's hypothetical rollout.
#[test]
fn a_plans_likelihood_is_the_correlated_path_density() {
    use nalgebra::{DVector, Matrix2};
    let t_n = small_config(3, PointOfView::Rotate).fut_steps;
    let r = ar1(t_n, 0.85);
    let model = with_r(Some(r.clone())).unwrap();
    let s = scene();
    let last = s.agents[0].position();
    let plan: Vec<[f64; 2]> = (1..=t_n)
        .map(|k| [last.x + 0.5 * k as f64, last.y + 0.05 * (k * k) as f64])
        .collect();
    let score = &model
        .score_plans(
            &s,
            0,
            std::slice::from_ref(&plan),
            &mfp_core::PlanOptions::default(),
        )
        .unwrap()[0];
    let pred = &score.prediction;
    let root = |c: Matrix2<f64>| {
        let e = c.symmetric_eigen();
        e.eigenvectors
            * Matrix2::from_diagonal(&e.eigenvalues.map(f64::sqrt))
            * e.eigenvectors.transpose()
    };
    let frame = pred.frame(0);
    let terms: Vec<f64> = (0..pred.modes())
        .map(|k| {
            let roots: Vec<Matrix2<f64>> = (0..t_n)
                .map(|t| root(pred.local(0, k, t).covariance()))
                .collect();
            let big = DMatrix::from_fn(2 * t_n, 2 * t_n, |i, j| {
                r[i / 2][j / 2] * (roots[i / 2] * roots[j / 2])[(i % 2, j % 2)]
            });
            let d = DVector::from_fn(2 * t_n, |i, _| {
                let y = frame.to_local(Vector2::new(plan[i / 2][0], plan[i / 2][1]));
                (y - pred.local(0, k, i / 2).mean)[i % 2]
            });
            let chol = big.cholesky().unwrap();
            let quad = d.dot(&chol.solve(&d));
            let logdet = 2.0 * chol.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
            pred.log_mode_probs(0)[k]
                - t_n as f64 * (2.0 * std::f64::consts::PI).ln()
                - 0.5 * logdet
                - 0.5 * quad
        })
        .collect();
    let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let want = m + terms.iter().map(|x| (x - m).exp()).sum::<f64>().ln();
    assert!(
        (score.log_likelihood - want).abs() < 1e-8 * want.abs().max(1.0),
        "{} vs {want}",
        score.log_likelihood
    );
}

/// Against nalgebra's own inverse and determinant.
#[test]
fn quad_form_and_log_det_match_the_dense_inverse() {
    let rows = ar1(6, 0.8);
    let tc = TimeCorrelation::new(&rows, 6).unwrap();
    let r = DMatrix::from_fn(6, 6, |i, j| rows[i][j]);
    assert!((tc.log_det() - r.determinant().ln()).abs() < 1e-12);
    let e: Vec<Vector2<f64>> = (0..6)
        .map(|t| Vector2::new(0.3 * t as f64 - 1.0, (t as f64).sin()))
        .collect();
    let inv = r.clone().try_inverse().unwrap();
    let want: f64 = (0..2)
        .map(|a| {
            let v = DMatrix::from_fn(6, 1, |i, _| e[i][a]);
            (v.transpose() * &inv * &v)[0]
        })
        .sum();
    let got = tc.quad_form(&e, &mut Vec::new());
    assert!((got - want).abs() < 1e-10, "{got} vs {want}");
    // L (L⁻¹ e) = e: correlate undoes the forward substitution.
    let mut w = Vec::new();
    tc.quad_form(&e, &mut w);
    tc.correlate(&mut w);
    for (a, b) in w.iter().zip(&e) {
        assert!((a - b).norm() < 1e-12);
    }
}

#[test]
fn the_identity_factors_to_zero_log_det_and_plain_squares() {
    let eye: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    let tc = TimeCorrelation::new(&eye, 4).unwrap();
    assert_eq!(tc.log_det(), 0.0);
    let e = [
        Vector2::new(1.0, 2.0),
        Vector2::new(-0.5, 0.0),
        Vector2::new(0.0, 3.0),
    ];
    assert_eq!(tc.quad_form(&e, &mut Vec::new()), 1.0 + 4.0 + 0.25 + 9.0);
}

#[test]
fn malformed_matrices_are_refused_with_the_reason() {
    let msg = |rows: Vec<Vec<f64>>, t| TimeCorrelation::new(&rows, t).unwrap_err().to_string();
    assert!(msg(ar1(3, 0.5), 4).contains("must be 4 x 4"));
    let mut asym = ar1(3, 0.5);
    asym[0][1] = 0.4;
    assert!(msg(asym, 3).contains("not symmetric at [0][1]"));
    let mut diag = ar1(3, 0.5);
    diag[2][2] = 0.9;
    assert!(msg(diag, 3).contains("diagonal entry [2][2]"));
    let mut nan = ar1(3, 0.5);
    nan[1][0] = f64::NAN;
    assert!(msg(nan, 3).contains("is not a correlation"));
    // Rows 0 and 1 identical: singular.
    let singular = vec![
        vec![1.0, 1.0, 0.5],
        vec![1.0, 1.0, 0.5],
        vec![0.5, 0.5, 1.0],
    ];
    assert!(msg(singular, 3).contains("not positive definite"));
    // Pairwise valid correlations that are jointly impossible.
    let s = -0.6;
    let indefinite = vec![vec![1.0, s, s], vec![s, 1.0, s], vec![s, s, 1.0]];
    assert!(msg(indefinite, 3).contains("not positive definite"));
}
