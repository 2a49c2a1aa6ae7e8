//! `predict`, `log_likelihood`, hypothetical rollouts and plan scoring on arbitrary numbers (NaN, ±inf, huge,
//! subnormal, raw bit patterns), arbitrary neighbour lists and plans, under tiny models with
//! every point-of-view / sigma / kernel variant: `Ok` or `Err`, never a panic; an `Ok` holds
//! finite mode probabilities.

use std::sync::OnceLock;

use mfp_core::{
    Agent, Model, NeighborPolicy, PointOfView, RbfKernel, Rollout, Scene, SigmaConvention,
};

const HIST: usize = 3;
const FUT: usize = 3;

fn models() -> &'static [Model] {
    static M: OnceLock<Vec<Model>> = OnceLock::new();
    M.get_or_init(|| {
        let variants = [
            (
                PointOfView::Translate,
                SigmaConvention::InverseStd,
                RbfKernel::L2,
                NeighborPolicy::All,
                false,
            ),
            (
                PointOfView::Rotate,
                SigmaConvention::Std,
                RbfKernel::Squared,
                NeighborPolicy::Radius { radius: 30.0 },
                true,
            ),
            (
                PointOfView::Rotate,
                SigmaConvention::InverseStd,
                RbfKernel::L2,
                NeighborPolicy::None,
                false,
            ),
        ];
        variants
            .into_iter()
            .enumerate()
            .map(|(i, (pov, sigma, kernel, policy, bi))| {
                let mut c = crate::tiny::config(2 + i, HIST, FUT);
                (
                    c.point_of_view,
                    c.sigma,
                    c.rbf_kernel,
                    c.neighbors,
                    c.bidirectional,
                ) = (pov, sigma, kernel, policy, bi);
                c.remove_y_mean = i != 2;
                Model::random(&c, i as u64).expect("tiny model")
            })
            .collect()
    })
}

struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((b, rest)) => {
                self.0 = rest;
                *b
            }
            None => 0,
        }
    }
    /// Mostly interesting values, sometimes a raw bit pattern.
    fn num(&mut self) -> f64 {
        const SPECIAL: [f64; 20] = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e6,
            -1e6,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e-300,
            5e-324,
            1e5,
            0.5,
            3.0e5,
            99_999.9,
            1e-9,
            2.0,
        ];
        let sel = self.byte();
        match sel {
            0..=19 => SPECIAL[sel as usize],
            20..=127 => f64::from(self.byte() as i8) * 0.25 + f64::from(sel),
            _ => {
                let mut b = [0u8; 8];
                for x in &mut b {
                    *x = self.byte();
                }
                f64::from_le_bytes(b)
            }
        }
    }
    fn path(&mut self, len: usize) -> Vec<[f64; 2]> {
        (0..len).map(|_| [self.num(), self.num()]).collect()
    }
}

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let mut b = Bytes(data);
    let models = models();
    let model = &models[b.byte() as usize % models.len()];
    let n = 1 + b.byte() as usize % 6;
    let flags = b.byte();
    let agents: Vec<Agent> = (0..n)
        .map(|_| {
            let len = if flags & 0x80 != 0 {
                b.byte() as usize % 5
            } else {
                HIST
            };
            let a = Agent::new(&b.path(len));
            if b.byte() & 1 == 1 {
                a.with_heading(b.num())
            } else {
                a
            }
        })
        .collect();
    let mut scene = Scene::new(agents);
    if flags & 1 != 0 {
        let lists = (0..n + usize::from(flags & 0x40 != 0))
            .map(|_| {
                (0..b.byte() % 4)
                    .map(|_| b.byte() as usize % (n + 2))
                    .collect()
            })
            .collect();
        scene = scene.with_neighbors(lists);
    }
    let futures: Vec<Vec<[f64; 2]>> = (0..n).map(|_| b.path(FUT)).collect();
    let result = match (flags >> 1) & 3 {
        0 => model.predict(&scene, Rollout::Interactive),
        1 => model.predict(&scene, Rollout::Independent),
        2 => {
            let given: Vec<(usize, Vec<[f64; 2]>)> = (0..b.byte() % 3)
                .map(|_| (b.byte() as usize % (n + 1), b.path(FUT)))
                .collect();
            let _ = model.conditional_log_likelihood(&scene, &given, &futures);
            // Planning: the given paths as candidate plans of one agent, any radius.
            let ego = b.byte() as usize % (n + 1);
            let plans: Vec<Vec<[f64; 2]>> = given.iter().map(|(_, p)| p.clone()).collect();
            let options = mfp_core::PlanOptions {
                radius: b.num(),
                distance_samples: 1 + b.byte() as usize % 8,
                seed: 0,
            };
            if let Ok(scores) = model.score_plans(&scene, ego, &plans, &options) {
                for s in &scores {
                    assert!(
                        (0.0..=1.0).contains(&s.p_within) && s.log_likelihood.is_finite(),
                        "plan {}: p_within {} log-likelihood {}",
                        s.plan,
                        s.p_within,
                        s.log_likelihood
                    );
                }
            }
            model.predict(&scene, Rollout::Hypothetical(&given))
        }
        _ => {
            if let Ok(l) = model.log_likelihood(&scene, &futures) {
                let _ = format!("{l:?}");
            }
            model.predict(&scene, Rollout::Causal(&futures))
        }
    };
    if let Ok(p) = result {
        for a in 0..p.n_agents() {
            let total: f64 = (0..p.modes()).map(|k| p.mode_prob(a, k)).sum();
            assert!(
                (total - 1.0).abs() < 1e-6,
                "mode probabilities of agent {a} sum to {total}"
            );
            for k in 0..p.modes() {
                let _ = p.cov(a, k, FUT - 1);
                let _ = p.mean(a, k, FUT - 1);
            }
        }
        let _ = p.likelihood(&futures);
        let _ = p.sample(2, 0);
    }
}
