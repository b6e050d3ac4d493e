//! Continuous actions: signed permutations read off the derive, Gaussian ensembles that
//! are exactly equivariant (a plain network is not), mixture log-densities against a
//! direct computation, and finite-difference checks of the gradient of every loss with
//! respect to the network outputs, discrete and continuous.

mod common;

use common::thrust::Thrust;

use dfdx::prelude::*;
use proptest::prelude::*;
use symrl::action::{NotSignedPermutation, SignedPermutation};
use symrl::ensemble::{read_log_probs, Ensemble, GaussianMixture, GaussianTarget, Readout};
use symrl::nn::{GaussianHead, Mlp, MlpConfig, MlpIo, Nonlinearity};
use symrl::ppo::{ActorCritic, AgentKind, CriticLoss, PolicyFamily, PpoConfig, Targets};
use symrl::prelude::*;
use symrl::regularize::{self, Divergence};
use symrl::space::{Continuous, Discrete};
use symrl::tensor::{Tensor0, Tensor2};
use symrl_envs::cartpole::Push;
use symrl_envs::pendulum::{PendulumObs, Torque};

/// Three objects, two features each, plus the time.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Objects {
    #[act(permute)]
    objects: [[f32; 2]; 3],
    time: f32,
}

/// A left and a right joint that swap under the mirror, and a yaw that changes sign.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
struct Legs {
    #[act(swap = right)]
    left: f32,
    right: f32,
    #[act(negate)]
    yaw: f32,
}

impl BoxAction for Legs {
    fn dim() -> usize {
        3
    }
    fn low() -> Vec<f32> {
        vec![-1.0, -1.0, -0.5]
    }
    fn high() -> Vec<f32> {
        vec![1.0, 1.0, 0.5]
    }
    fn to_vec(&self) -> Vec<f32> {
        vec![self.left, self.right, self.yaw]
    }
    fn from_slice(v: &[f32]) -> Option<Self> {
        let [left, right, yaw] = v.try_into().ok()?;
        Some(Legs { left, right, yaw })
    }
}
symrl::continuous_action!(Legs);

/// A "continuous action" the mirror scales: not a signed permutation.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Scaled([f32; 1]);

impl GroupAction<Mirror> for Scaled {
    fn act(&self, g: Mirror) -> Self {
        Scaled(if g == Mirror::Reflect {
            [2.0 * self.0[0]]
        } else {
            self.0
        })
    }
}

impl BoxAction for Scaled {
    fn dim() -> usize {
        1
    }
    fn low() -> Vec<f32> {
        vec![-1.0]
    }
    fn high() -> Vec<f32> {
        vec![1.0]
    }
    fn to_vec(&self) -> Vec<f32> {
        self.0.to_vec()
    }
    fn from_slice(v: &[f32]) -> Option<Self> {
        Some(Scaled(v.try_into().ok()?))
    }
}

/// A torque-like action whose bounds the mirror does not keep.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
struct Lopsided {
    #[act(negate)]
    u: [f32; 1],
}

impl BoxAction for Lopsided {
    fn dim() -> usize {
        1
    }
    fn low() -> Vec<f32> {
        vec![-1.0]
    }
    fn high() -> Vec<f32> {
        vec![2.0]
    }
    fn to_vec(&self) -> Vec<f32> {
        self.u.to_vec()
    }
    fn from_slice(v: &[f32]) -> Option<Self> {
        Some(Lopsided {
            u: v.try_into().ok()?,
        })
    }
}

#[test]
fn rho_is_read_off_the_derived_group_action() {
    let m = SignedPermutation::of_actions::<Mirror, Torque>(Mirror::Reflect).unwrap();
    assert_eq!(m.apply(&[1.5]), vec![-1.5]);
    let legs = SignedPermutation::of_actions::<Mirror, Legs>(Mirror::Reflect).unwrap();
    assert_eq!(legs.apply(&[0.1, 0.2, 0.3]), vec![0.2, 0.1, -0.3]);
    assert_eq!(
        legs.apply_inverse(&legs.apply(&[0.1, 0.2, 0.3])),
        vec![0.1, 0.2, 0.3]
    );
    for &g in Sym::<3>::elements() {
        let rho = SignedPermutation::of_actions::<Sym<3>, Thrust>(g).unwrap();
        let v = [0.5, -0.25, 1.0];
        let moved = Thrust { forces: v }.act(g).to_vec();
        assert_eq!(rho.apply(&v), moved, "{g:?}");
    }
    assert!(matches!(
        SignedPermutation::of_actions::<Mirror, Scaled>(Mirror::Reflect),
        Err(NotSignedPermutation::NotUnit { index: 0, .. })
    ));
    let err = SignedPermutation::of_actions::<Mirror, Lopsided>(Mirror::Reflect).unwrap_err();
    assert!(matches!(err, NotSignedPermutation::Bounds { .. }), "{err}");
    assert!(err.to_string().contains("Lopsided"), "{err}");
}

fn config(hidden: usize) -> MlpConfig {
    MlpConfig {
        hidden: vec![hidden, hidden],
        nonlinearity: Nonlinearity::Relu,
    }
}

/// A Gaussian actor (state-independent log-stds, drawn at random) and a critic.
fn gaussian_nets(
    seed: u64,
    inputs: usize,
    dim: usize,
    kind: AgentKind,
) -> ActorCritic<GaussianHead<Mlp>, Mlp> {
    let dev = Cpu::seed_from_u64(seed);
    let io = |outputs| MlpIo { inputs, outputs };
    let mut actor = GaussianHead::new(&dev, Mlp::new(&dev, &config(16), io(dim)), dim);
    actor.log_std = dev.sample_uniform_like(actor.log_std.shape()) * 0.5 - 0.25;
    ActorCritic {
        actor,
        critic: Mlp::new(&dev, &config(16), io(1)),
        kind,
    }
}

/// A Gaussian actor with state-dependent log-stds: a network with `2 D` outputs.
fn state_dependent_nets(seed: u64, inputs: usize, dim: usize, kind: AgentKind) -> ActorCritic<Mlp> {
    let dev = Cpu::seed_from_u64(seed);
    let io = |outputs| MlpIo { inputs, outputs };
    ActorCritic {
        actor: Mlp::new(&dev, &config(16), io(2 * dim)),
        critic: Mlp::new(&dev, &config(16), io(1)),
        kind,
    }
}

/// `|a - b| <= 1e-5 * max(|a|, |b|, 1)`.
fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(1.0)
}

/// The policies and values of `obs` under `nets`' behaviour (continuous actions `A`).
fn behaviour<G, N, C, O, A>(nets: &ActorCritic<N, C>, obs: &[O]) -> (Vec<GaussianMixture>, Vec<f32>)
where
    G: Group,
    N: Network,
    C: Network<Input = N::Input>,
    O: Observation<Input = N::Input> + GroupAction<G>,
    A: BoxAction + ActionSpace<Mask = symrl::space::Unmasked> + GroupAction<G>,
{
    let masks = vec![symrl::space::Unmasked; obs.len()];
    let acting = nets.acting_ensemble::<G>();
    nets.behaviour::<G, O, Continuous<A>>(&Cpu::default(), &acting, obs, &masks)
        .expect("the observations fit")
}

/// Checks `pi_E(rho(h) a | L_h s) = pi_E(a | s)`, `mean(L_h s) = rho(h) mean(s)` and
/// `V(L_h s) = V(s)` for every `h` and the given actions (one per observation).
fn check_equivariance<G, N, C, O, A>(
    nets: &ActorCritic<N, C>,
    obs: &[O],
    actions: &[Vec<f32>],
) -> Result<(), String>
where
    G: Group,
    N: Network,
    C: Network<Input = N::Input>,
    O: Observation<Input = N::Input> + GroupAction<G>,
    A: BoxAction + ActionSpace<Mask = symrl::space::Unmasked> + GroupAction<G>,
{
    let (base, values) = behaviour::<G, N, C, O, A>(nets, obs);
    for &h in G::elements() {
        let rho = SignedPermutation::of_actions::<G, A>(h).unwrap();
        let moved_obs: Vec<O> = obs.iter().map(|o| o.act(h)).collect();
        let (moved, moved_values) = behaviour::<G, N, C, O, A>(nets, &moved_obs);
        for b in 0..obs.len() {
            let (p, q) = (
                base[b].log_prob(&actions[b]),
                moved[b].log_prob(&rho.apply(&actions[b])),
            );
            if !close(p, q) {
                return Err(format!("{h:?}, sample {b}: log pi_E {p} vs {q}"));
            }
            let (m, n) = (rho.apply(&base[b].mean()), moved[b].mean());
            if !m.iter().zip(&n).all(|(x, y)| close(*x, *y)) {
                return Err(format!("{h:?}, sample {b}: rho mean {m:?} vs {n:?}"));
            }
            if !close(values[b], moved_values[b]) {
                return Err(format!(
                    "{h:?}, sample {b}: V {} vs {}",
                    values[b], moved_values[b]
                ));
            }
        }
    }
    Ok(())
}

fn pendulum_obs(n: usize) -> impl Strategy<Value = Vec<PendulumObs>> {
    proptest::collection::vec((-3.0f32..3.0, -8.0f32..8.0), n).prop_map(|v| {
        v.into_iter()
            .map(|(theta, theta_dot)| PendulumObs {
                cos: theta.cos(),
                sin: theta.sin(),
                theta_dot,
            })
            .collect()
    })
}

fn objects(n: usize) -> impl Strategy<Value = Vec<Objects>> {
    let one = (
        proptest::array::uniform3(proptest::array::uniform2(-2.0f32..2.0)),
        0.0f32..1.0,
    )
        .prop_map(|(objects, time)| Objects { objects, time });
    proptest::collection::vec(one, n)
}

proptest! {
    #![proptest_config(common::config("continuous", 24))]

    #[test]
    fn gaussian_ensembles_are_equivariant_under_the_mirror(
        seed in any::<u64>(),
        obs in pendulum_obs(5),
        actions in proptest::collection::vec(proptest::collection::vec(-3.0f32..3.0, 1), 5),
    ) {
        for kind in [AgentKind::Ensemble, AgentKind::EnsReg] {
            check_equivariance::<Mirror, _, _, _, Torque>(&gaussian_nets(seed, 3, 1, kind), &obs, &actions)
                .map_err(TestCaseError::fail)?;
            check_equivariance::<Mirror, _, _, _, Torque>(&state_dependent_nets(seed, 3, 1, kind), &obs, &actions)
                .map_err(TestCaseError::fail)?;
        }
    }

    #[test]
    fn gaussian_ensembles_are_equivariant_under_s3(
        seed in any::<u64>(),
        obs in objects(4),
        actions in proptest::collection::vec(proptest::collection::vec(-2.0f32..2.0, 3), 4),
    ) {
        check_equivariance::<Sym<3>, _, _, _, Thrust>(&gaussian_nets(seed, 7, 3, AgentKind::Ensemble), &obs, &actions)
            .map_err(TestCaseError::fail)?;
        check_equivariance::<Sym<3>, _, _, _, Thrust>(&state_dependent_nets(seed, 7, 3, AgentKind::Ensemble), &obs, &actions)
            .map_err(TestCaseError::fail)?;
    }

    /// The tensor path's mixture log-densities against a direct `f64` computation of
    /// `log (1/M) sum_g N(rho(g) a; mu(L_g s), sigma(L_g s))` from the raw outputs.
    #[test]
    fn mixture_log_densities_match_a_direct_computation(
        outputs in proptest::collection::vec(-1.5f32..1.5, 4 * 6 * 6),
        actions in proptest::collection::vec(-2.0f32..2.0, 4 * 3),
    ) {
        let dev = Cpu::default();
        let ensemble = Ensemble::<Sym<3>>::full();
        let (batch, m, d) = (4, 6, 3);
        let out: Tensor2 = dev.tensor_from_vec(outputs.clone(), (batch * m, 2 * d));
        let a: Tensor2 = dev.tensor_from_vec(actions.clone(), (batch, d));
        let members = ensemble.gaussians::<Thrust, _>(out.clone());
        let mixtures = members.mixtures(Readout::Ensemble);
        let tensor = read_log_probs(members.log_probs(&a), Readout::Ensemble).as_vec();
        for b in 0..batch {
            let action = &actions[b * d..(b + 1) * d];
            let logs: Vec<f64> = ensemble.elements().iter().enumerate().map(|(k, &g)| {
                let row = &outputs[(b * m + k) * 2 * d..(b * m + k + 1) * 2 * d];
                let moved = SignedPermutation::of_actions::<Sym<3>, Thrust>(g).unwrap().apply(action);
                (0..d).map(|i| {
                    let (mu, ls) = (f64::from(row[i]), f64::from(row[d + i]));
                    let z = (f64::from(moved[i]) - mu) / ls.exp();
                    -0.5 * z * z - ls - 0.5 * (2.0 * std::f64::consts::PI).ln()
                }).sum()
            }).collect();
            let direct = (logs.iter().map(|l| l.exp()).sum::<f64>() / m as f64).ln();
            prop_assert!((f64::from(tensor[b]) - direct).abs() < 1e-4 * direct.abs().max(1.0), "{} vs {direct}", tensor[b]);
            prop_assert!((f64::from(mixtures[b].log_prob(action)) - direct).abs() < 1e-5 * direct.abs().max(1.0));
        }
    }
}

#[test]
fn a_plain_gaussian_network_is_not_equivariant() {
    let obs: Vec<PendulumObs> = (0..6)
        .map(|i| PendulumObs {
            cos: (0.5 * i as f32).cos(),
            sin: (0.5 * i as f32).sin(),
            theta_dot: 1.0 - 0.4 * i as f32,
        })
        .collect();
    let actions: Vec<Vec<f32>> = (0..6).map(|i| vec![0.3 * i as f32 - 0.5]).collect();
    for seed in 0..3 {
        let plain = gaussian_nets(seed, 3, 1, AgentKind::Baseline);
        assert!(check_equivariance::<Mirror, _, _, _, Torque>(&plain, &obs, &actions).is_err());
        let ensemble = gaussian_nets(seed, 3, 1, AgentKind::Ensemble);
        check_equivariance::<Mirror, _, _, _, Torque>(&ensemble, &obs, &actions).unwrap();
    }
}

// ---------------------------------------------------------------------------------------
// Gradient checks: the taped gradient of each loss with respect to the network outputs
// against central finite differences.

/// A scalar function of a `[rows, cols]` tensor, for any tape.
trait Scalar {
    fn eval<T: Tape<f32, Cpu>>(&self, x: Tensor2<T>) -> Tensor0<T>;
}

/// The largest disagreement between the taped gradient of `f` at `x` and central
/// differences (step `h`), or the first element that disagrees beyond
/// `tol * max(1, |g|)`.
fn check_gradient(f: &impl Scalar, x: &Tensor2) -> Result<f32, String> {
    let loss = f.eval(x.clone().leaky_traced());
    // An input the tape never reached has no gradient entry: allocate it (zeros).
    let mut grads = loss.backward();
    grads.try_alloc_for(x).unwrap();
    let taped = grads.get(x).as_vec();
    let values = x.as_vec();
    let shape = *x.shape();
    let dev = x.device().clone();
    let at = |v: Vec<f32>| f.eval(dev.tensor_from_vec(v, shape)).array();
    let h = 1e-3;
    let mut worst = 0.0f32;
    for i in 0..values.len() {
        let (mut up, mut down) = (values.clone(), values.clone());
        up[i] += h;
        down[i] -= h;
        let fd = (at(up) - at(down)) / (2.0 * h);
        let gap = (fd - taped[i]).abs();
        worst = worst.max(gap);
        if gap > 2e-3 * taped[i].abs().max(fd.abs()).max(1.0) {
            return Err(format!(
                "element {i}: taped {} vs finite differences {fd}",
                taped[i]
            ));
        }
    }
    Ok(worst)
}

/// Random-looking but fixed values in `[-scale, scale]`.
fn values(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let x = ((i as u64 * 2_654_435_761 + seed * 97) % 10_007) as f32 / 10_007.0;
            scale * (2.0 * x - 1.0)
        })
        .collect()
}

/// The PPO actor loss of a policy family (plus its regularizer with weight zero, as the
/// trainer adds it: both carry the tape).
struct FamilyLoss<F: PolicyFamily<Mirror>> {
    masks: Vec<<F::Action as ActionSpace>::Mask>,
    actions: Vec<F::Action>,
    old: Vec<f32>,
    advantages: Vec<f32>,
    weights: Vec<f32>,
    readout: Readout,
    config: PpoConfig,
}

impl<F: PolicyFamily<Mirror>> Scalar for FamilyLoss<F> {
    fn eval<T: Tape<f32, Cpu>>(&self, x: Tensor2<T>) -> Tensor0<T> {
        let targets = Targets {
            actions: &self.actions,
            old_log_probs: &self.old,
            advantages: &self.advantages,
            returns: &self.old,
            actor_weights: &self.weights,
        };
        let ensemble = Ensemble::<Mirror>::full();
        let (loss, reg, _) = F::actor_losses(
            &ensemble,
            x,
            &self.masks,
            &targets,
            self.readout,
            &self.config,
        );
        loss + reg * 0.0
    }
}

fn ppo_config() -> PpoConfig {
    PpoConfig {
        entropy_coef: 0.3,
        ..PpoConfig::default()
    }
}

#[test]
fn the_discrete_actor_loss_has_the_taped_gradient() {
    let dev = Cpu::default();
    let x: Tensor2 = dev.tensor_from_vec(values(4 * 2 * 2, 1, 1.0), (8, 2));
    for readout in [Readout::Ensemble, Readout::Member(0)] {
        let f = FamilyLoss::<Discrete<Push>> {
            masks: vec![ActionMask::all_allowed(); 4],
            actions: vec![Push::Left, Push::Right, Push::Right, Push::Left],
            // Ratios inside and outside the clip range, advantages of both signs.
            old: vec![-0.7, -0.6, -1.2, -0.2],
            advantages: vec![1.0, -0.5, 2.0, -1.5],
            weights: vec![1.0, 1.0, 0.0, 1.0],
            readout,
            config: ppo_config(),
        };
        check_gradient(&f, &x).unwrap();
    }
}

#[test]
fn the_gaussian_actor_loss_has_the_taped_gradient() {
    let dev = Cpu::default();
    let x: Tensor2 = dev.tensor_from_vec(values(4 * 2 * 2, 2, 0.8), (8, 2));
    for readout in [Readout::Ensemble, Readout::Member(0)] {
        let f = FamilyLoss::<Continuous<Torque>> {
            masks: vec![symrl::space::Unmasked; 4],
            actions: [0.3, -1.1, 0.8, 2.5].map(Torque::new).to_vec(),
            old: vec![-1.0, -1.6, -0.9, -3.5],
            advantages: vec![1.0, -0.5, 2.0, -1.5],
            weights: vec![1.0; 4],
            readout,
            config: ppo_config(),
        };
        check_gradient(&f, &x).unwrap();
    }
}

/// The categorical regularizer against a fixed target (the stop-gradient).
struct CategoricalReg {
    target: Tensor2,
    divergence: Divergence,
}

impl Scalar for CategoricalReg {
    fn eval<T: Tape<f32, Cpu>>(&self, x: Tensor2<T>) -> Tensor0<T> {
        let members = Ensemble::<Mirror>::full().policies::<Push, _>(x, &[true; 8]);
        regularize::actor(members.into_members(), &self.target, self.divergence)
    }
}

/// The Gaussian regularizer against a fixed target.
struct GaussianReg {
    target: GaussianTarget,
    divergence: Divergence,
}

impl Scalar for GaussianReg {
    fn eval<T: Tape<f32, Cpu>>(&self, x: Tensor2<T>) -> Tensor0<T> {
        let members = Ensemble::<Mirror>::full().gaussians::<Torque, _>(x);
        regularize::gaussian_actor(members, &self.target, self.divergence)
    }
}

const DIVERGENCES: [Divergence; 3] = [
    Divergence::KlMemberToEnsemble,
    Divergence::KlEnsembleToMember,
    Divergence::SymmetricKl,
];

#[test]
fn every_regularizer_divergence_has_the_taped_gradient() {
    let dev = Cpu::default();
    let ensemble = Ensemble::<Mirror>::full();
    let logits: Tensor2 = dev.tensor_from_vec(values(16, 3, 1.5), (8, 2));
    let target = ensemble
        .policies::<Push, _>(logits.clone() * 0.5, &[true; 8])
        .ensemble_detached();
    let gauss: Tensor2 = dev.tensor_from_vec(values(16, 4, 0.7), (8, 2));
    let gauss_target = ensemble
        .gaussians::<Torque, _>(gauss.clone() * 0.5 + 0.1)
        .moment_matched();
    for divergence in DIVERGENCES {
        let f = CategoricalReg {
            target: target.clone(),
            divergence,
        };
        check_gradient(&f, &logits).unwrap_or_else(|e| panic!("{divergence:?}: {e}"));
        let f = GaussianReg {
            target: gauss_target.clone(),
            divergence,
        };
        check_gradient(&f, &gauss).unwrap_or_else(|e| panic!("Gaussian {divergence:?}: {e}"));
        // Members that agree with the target have a zero regularizer.
        let agreeing = ensemble
            .gaussians::<Torque, _>(dev.tensor_from_vec(vec![0.4, -0.3, -0.4, -0.3], (2, 2)));
        let reg =
            regularize::gaussian_actor(agreeing.clone(), &agreeing.moment_matched(), divergence);
        assert!(reg.array().abs() < 1e-6, "{divergence:?}: {}", reg.array());
    }
}

/// The critic's loss of the ensemble value, plus the critic regularizer against a fixed
/// target, weighted as the trainer does.
struct Critic {
    returns: Vec<f32>,
    loss: CriticLoss,
    target: symrl::tensor::Tensor1,
    reg_weight: f32,
    readout: Readout,
}

impl Scalar for Critic {
    fn eval<T: Tape<f32, Cpu>>(&self, x: Tensor2<T>) -> Tensor0<T> {
        let values = Ensemble::<Mirror>::full().values(x);
        let (value, members) = values.into_readout_and_members(self.readout);
        symrl::ppo::critic_loss(value, &self.returns, self.loss)
            + regularize::critic(members, &self.target) * self.reg_weight
    }
}

#[test]
fn the_critic_losses_and_regularizer_have_the_taped_gradient() {
    let dev = Cpu::default();
    let x: Tensor2 = dev.tensor_from_vec(values(8, 5, 2.0), (8, 1));
    let target = dev.tensor_from_vec(vec![0.1, -0.4, 0.9, 0.0], (4,));
    for loss in [CriticLoss::Mse, CriticLoss::Huber { delta: 1.0 }] {
        for (reg_weight, readout) in [
            (0.0, Readout::Ensemble),
            (1.0, Readout::Member(0)),
            (0.7, Readout::Ensemble),
        ] {
            let f = Critic {
                returns: vec![1.5, -2.0, 0.3, 4.0],
                loss,
                target: target.clone(),
                reg_weight,
                readout,
            };
            check_gradient(&f, &x).unwrap_or_else(|e| panic!("{loss:?} {reg_weight}: {e}"));
        }
    }
}

/// A loss that keeps the twin of an intermediate tensor and drops the original, with the
/// tape that leads back to the input: `sum((2 x)^2)` with the `2 x` detached.
struct Detached;

impl Scalar for Detached {
    fn eval<T: Tape<f32, Cpu>>(&self, x: Tensor2<T>) -> Tensor0<T> {
        let y = x * 2.0;
        let twin = y.with_empty_tape();
        drop(y);
        twin.square().sum()
    }
}

#[test]
fn the_gradient_check_catches_a_detached_term() {
    let dev = Cpu::default();
    let x: Tensor2 = dev.tensor_from_vec(values(6, 6, 1.0), (3, 2));
    assert!(check_gradient(&Detached, &x).is_err());
}
