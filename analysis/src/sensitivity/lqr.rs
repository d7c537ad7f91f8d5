//! The LQR problem of thesis section 3.1.2 as the parametric program (3.5) with the reward
//! (3.6), and model-predictive control from its sensitivities (fig. 3.4).

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::{KktPoint, ParametricProgram, Sensitivity, SensitivityError, sensitivity};

/// A linear point mass `s_(i+1) = (I + A) s_i + B a_i` with state `s = [x xdot]` and a
/// scalar force `a`, driven to the goal `s_g` by the reward (3.6)
/// `r_c(s, a) = -(s - s_g)^T Q (s - s_g) - a^T R a`.
///
/// The thesis gives no numbers; [`Lqr::thesis_like`] chooses them (see its docs). The
/// decision variables of (3.5) are `theta = [a_0 .. a_(N-1) s_1 .. s_N]` (the last action
/// `a_N` of the thesis only adds `-a_N^T R a_N` and is 0 at the optimum, so it is left out),
/// the context is `c = [s_0 s_g]`, and the objective is `-sum_(i=0)^N gamma^i r_c(s_i, a_i)`
/// with `a_N = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    /// The drift `A` of `s_(i+1) = (I + A) s_i + B a_i`.
    pub a: Matrix2<f64>,
    /// The input matrix `B`.
    pub b: Vector2<f64>,
    /// The state cost `Q` of (3.6).
    pub q: Matrix2<f64>,
    /// The action cost `R` of (3.6).
    pub r: f64,
    /// The discount `gamma` of (3.5).
    pub gamma: f64,
    /// The horizon `N` (number of actions).
    pub horizon: usize,
}

/// The optimum of (3.5) for one context.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// The KKT point (`theta` and the dynamics multipliers `mu`).
    pub point: KktPoint,
    /// The context `[s_0 s_g]` it was solved for.
    pub context: DVector<f64>,
}

impl LqrSolution {
    /// The optimal actions `a*_(0:N-1)`.
    pub fn actions(&self, horizon: usize) -> DVector<f64> {
        self.point.theta.rows(0, horizon).into_owned()
    }
}

impl Lqr {
    /// The system of the figures: time step 0.1 s, `x'' = 0.5 x + a` (a destabilising
    /// spring, so the uncontrolled system diverges along the eigenvector of `I + A` with
    /// eigenvalue `1 + 0.1 sqrt(0.5) = 1.071`), so `A = [0 0.1; 0.05 0]`, `B = [0 0.1]^T`,
    /// `Q = diag(1, 0.1)`, `R = 0.01`, `gamma = 1` and `N = 60` steps (6 s).
    pub fn thesis_like() -> Self {
        Self {
            a: Matrix2::new(0.0, 0.1, 0.05, 0.0),
            b: Vector2::new(0.0, 0.1),
            q: Matrix2::new(1.0, 0.0, 0.0, 0.1),
            r: 0.01,
            gamma: 1.0,
            horizon: 60,
        }
    }

    /// `(I + A) s + B a`.
    pub fn step(&self, s: &Vector2<f64>, a: f64) -> Vector2<f64> {
        (Matrix2::identity() + self.a) * s + self.b * a
    }

    fn state_index(&self, i: usize) -> usize {
        // Index of s_i (i >= 1) in theta.
        self.horizon + 2 * (i - 1)
    }

    fn dynamics_jacobian(&self) -> DMatrix<f64> {
        let n = self.horizon;
        let mut j = DMatrix::zeros(2 * n, 3 * n);
        let ia = Matrix2::identity() + self.a;
        for i in 0..n {
            // h_i = s_(i+1) - (I + A) s_i - B a_i
            j[(2 * i, i)] = -self.b[0];
            j[(2 * i + 1, i)] = -self.b[1];
            let k = self.state_index(i + 1);
            j[(2 * i, k)] = 1.0;
            j[(2 * i + 1, k + 1)] = 1.0;
            if i >= 1 {
                let k = self.state_index(i);
                j.view_mut((2 * i, k), (2, 2)).copy_from(&(-ia));
            }
        }
        j
    }

    fn goal(c: &DVector<f64>) -> Vector2<f64> {
        Vector2::new(c[2], c[3])
    }

    /// Solves (3.5) for the context `c = [s_0 s_g]` from its (linear) KKT system.
    pub fn solve(&self, c: &DVector<f64>) -> Result<LqrSolution, SensitivityError> {
        let nt = 3 * self.horizon;
        let nh = 2 * self.horizon;
        let zero = DVector::zeros(0);
        let theta0 = DVector::zeros(nt);
        let hess = self.lagrangian_hessian(&theta0, &zero, &zero, c);
        // grad f(theta) = hess theta + q with q the gradient at theta = 0.
        let q = self.objective_gradient(&theta0, c);
        let jac = self.dynamics_jacobian();
        // h(theta) = jac theta - b, b = h(0) negated.
        let b = -ParametricProgram::eq(self, &theta0, c);
        let mut m = DMatrix::zeros(nt + nh, nt + nh);
        m.view_mut((0, 0), (nt, nt)).copy_from(&hess);
        m.view_mut((0, nt), (nt, nh)).copy_from(&jac.transpose());
        m.view_mut((nt, 0), (nh, nt)).copy_from(&jac);
        let mut rhs = DVector::zeros(nt + nh);
        rhs.rows_mut(0, nt).copy_from(&(-q));
        rhs.rows_mut(nt, nh).copy_from(&b);
        let x = m
            .lu()
            .solve(&rhs)
            .ok_or(SensitivityError::SingularKkt { size: nt + nh })?;
        Ok(LqrSolution {
            point: KktPoint {
                theta: x.rows(0, nt).into_owned(),
                lambda: DVector::zeros(0),
                mu: x.rows(nt, nh).into_owned(),
            },
            context: c.clone(),
        })
    }

    /// The sensitivity (3.2) of the optimal actions and states to `c = [s_0 s_g]`.
    pub fn sensitivity(&self, solution: &LqrSolution) -> Result<Sensitivity, SensitivityError> {
        sensitivity(self, &solution.point, &solution.context)
    }

    /// The states `s_0 .. s_N` reached by applying `actions` from `s0` without noise.
    pub fn rollout(&self, s0: &Vector2<f64>, actions: &[f64]) -> Vec<Vector2<f64>> {
        let mut states = vec![*s0];
        for &a in actions {
            let s = self.step(states.last().expect("non-empty"), a);
            states.push(s);
        }
        states
    }
}

impl ParametricProgram for Lqr {
    fn n_theta(&self) -> usize {
        3 * self.horizon
    }
    fn n_c(&self) -> usize {
        4
    }
    fn n_eq(&self) -> usize {
        2 * self.horizon
    }

    /// The objective of (3.5), `-sum_i gamma^i r_c(s_i, a_i)` with (3.6).
    fn objective(&self, theta: &DVector<f64>, c: &DVector<f64>) -> f64 {
        let g = Self::goal(c);
        let s0 = Vector2::new(c[0], c[1]);
        let mut total = ((s0 - g).transpose() * self.q * (s0 - g))[0];
        for i in 0..self.horizon {
            let w = self.gamma.powi(i as i32);
            total += w * self.r * theta[i] * theta[i];
            let k = self.state_index(i + 1);
            let e = Vector2::new(theta[k], theta[k + 1]) - g;
            total += self.gamma.powi(i as i32 + 1) * (e.transpose() * self.q * e)[0];
        }
        total
    }

    fn objective_gradient(&self, theta: &DVector<f64>, c: &DVector<f64>) -> DVector<f64> {
        let g = Self::goal(c);
        let mut grad = DVector::zeros(self.n_theta());
        for i in 0..self.horizon {
            grad[i] = 2.0 * self.gamma.powi(i as i32) * self.r * theta[i];
            let k = self.state_index(i + 1);
            let e = Vector2::new(theta[k], theta[k + 1]) - g;
            let d = self.q * e * (2.0 * self.gamma.powi(i as i32 + 1));
            grad[k] = d[0];
            grad[k + 1] = d[1];
        }
        grad
    }

    fn lagrangian_hessian(
        &self,
        _theta: &DVector<f64>,
        _lambda: &DVector<f64>,
        _mu: &DVector<f64>,
        _c: &DVector<f64>,
    ) -> DMatrix<f64> {
        let mut h = DMatrix::zeros(self.n_theta(), self.n_theta());
        for i in 0..self.horizon {
            h[(i, i)] = 2.0 * self.gamma.powi(i as i32) * self.r;
            let k = self.state_index(i + 1);
            h.view_mut((k, k), (2, 2))
                .copy_from(&(self.q * (2.0 * self.gamma.powi(i as i32 + 1))));
        }
        h
    }

    fn lagrangian_cross(
        &self,
        _theta: &DVector<f64>,
        _lambda: &DVector<f64>,
        _mu: &DVector<f64>,
        _c: &DVector<f64>,
    ) -> DMatrix<f64> {
        // Only the goal enters the objective's theta-gradient: d/ds_g of 2 gamma^i Q (s_i - s_g).
        let mut m = DMatrix::zeros(self.n_theta(), 4);
        for i in 1..=self.horizon {
            let k = self.state_index(i);
            m.view_mut((k, 2), (2, 2))
                .copy_from(&(self.q * (-2.0 * self.gamma.powi(i as i32))));
        }
        m
    }

    /// The dynamics constraints of (3.5), `s_(i+1) - (I + A) s_i - B a_i = 0`.
    fn eq(&self, theta: &DVector<f64>, c: &DVector<f64>) -> DVector<f64> {
        let mut h = DVector::zeros(self.n_eq());
        let mut s = Vector2::new(c[0], c[1]);
        for i in 0..self.horizon {
            let k = self.state_index(i + 1);
            let next = Vector2::new(theta[k], theta[k + 1]);
            let r = next - self.step(&s, theta[i]);
            h[2 * i] = r[0];
            h[2 * i + 1] = r[1];
            s = next;
        }
        h
    }

    fn eq_jacobian(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DMatrix<f64> {
        self.dynamics_jacobian()
    }

    fn eq_jacobian_c(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.n_eq(), 4);
        m.view_mut((0, 0), (2, 2))
            .copy_from(&(-(Matrix2::identity() + self.a)));
        m
    }
}

/// One noisy run of the open-loop plan and of the model-predictive correction (fig. 3.4).
#[derive(Debug, Clone, PartialEq)]
pub struct MpcRun {
    /// States under the open-loop actions `a*_(0:N-1)([s_0 s_g])`.
    pub open_loop: Vec<Vector2<f64>>,
    /// States when, at every step `k`, the plan is re-targeted to the observed state
    /// `s_k` with the sensitivity, `a*([s_k s_g]) = a*([s_0 s_g]) + grad_s0 a* (s_k - s_0)`,
    /// and its first action is applied (receding horizon).
    pub mpc: Vec<Vector2<f64>>,
    /// The same noise sequence `delta_k` drives both.
    pub noise: Vec<Vector2<f64>>,
}

/// Simulates `s_(k+1) = (I + A) s_k + B a_k + delta_k`, `delta_k ~ N(0, sigma^2 I)`, for
/// `steps` steps from `s0`, once with the open-loop plan (zero force after the horizon) and
/// once with the receding-horizon correction from the sensitivity to the initial state.
pub fn simulate_mpc(
    lqr: &Lqr,
    s0: &Vector2<f64>,
    goal: &Vector2<f64>,
    sigma: f64,
    steps: usize,
    seed: u64,
) -> Result<MpcRun, SensitivityError> {
    let c = DVector::from_column_slice(&[s0[0], s0[1], goal[0], goal[1]]);
    let solution = lqr.solve(&c)?;
    let sens = lqr.sensitivity(&solution)?;
    let plan = solution.actions(lqr.horizon);
    let gain = sens.theta.view((0, 0), (lqr.horizon, 2)).into_owned();
    let normal = Normal::new(0.0, sigma).map_err(|_| SensitivityError::InvalidNoise { sigma })?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise: Vec<Vector2<f64>> = (0..steps)
        .map(|_| Vector2::new(normal.sample(&mut rng), normal.sample(&mut rng)))
        .collect();
    let mut open_loop = vec![*s0];
    let mut mpc = vec![*s0];
    for (k, delta) in noise.iter().enumerate() {
        let s = *open_loop.last().expect("non-empty");
        let a = if k < lqr.horizon { plan[k] } else { 0.0 };
        open_loop.push(lqr.step(&s, a) + delta);
        let s = *mpc.last().expect("non-empty");
        let corrected = &plan + &gain * DVector::from_column_slice(&[s[0] - s0[0], s[1] - s0[1]]);
        mpc.push(lqr.step(&s, corrected[0]) + delta);
    }
    Ok(MpcRun {
        open_loop,
        mpc,
        noise,
    })
}
