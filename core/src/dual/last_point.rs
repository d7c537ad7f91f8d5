//! The last point a dual was evaluated at without its Hessian, kept with what the Hessian
//! needs: Newton ([`crate::optim::minimize_natural`]) asks for the Hessian at the point its
//! line search has just accepted, and recomputing the terms there (the exponentials, the
//! products with the features) would repeat that evaluation. The Hessian made from the kept
//! terms is the one a fresh evaluation gives, bit for bit: the same function of the same
//! inputs.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector};

use crate::optim::Evaluation;

/// What an evaluation without Hessian computed: the dual's value and gradient, and the terms
/// its Hessian is made from.
#[derive(Debug)]
pub(super) struct Kept<T> {
    pub(super) terms: T,
    pub(super) value: f64,
    pub(super) grad: DVector<f64>,
}

/// One kept evaluation: its point, bit for bit, and what was computed there.
#[derive(Debug)]
pub(super) struct LastPoint<T>(RefCell<Option<(DVector<f64>, Kept<T>)>>);

impl<T> Default for LastPoint<T> {
    fn default() -> Self {
        Self(RefCell::new(None))
    }
}

impl<T> Clone for LastPoint<T> {
    /// A clone keeps nothing: it is a cache.
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl<T> LastPoint<T> {
    /// The evaluation at `x`: value and gradient from `evaluate`, or from the kept
    /// evaluation when `x` is its point; with `hess`, the Hessian that `hessian` makes from
    /// the terms. Without `hess` the evaluation is kept, for a Hessian at `x` next.
    pub(super) fn evaluation(
        &self,
        x: &DVector<f64>,
        hess: bool,
        evaluate: impl FnOnce() -> Kept<T>,
        hessian: impl FnOnce(&T) -> DMatrix<f64>,
    ) -> Evaluation {
        let kept = self.take_at(x).unwrap_or_else(evaluate);
        if hess {
            return Evaluation {
                value: kept.value,
                hess: Some(hessian(&kept.terms)),
                grad: kept.grad,
            };
        }
        let out = Evaluation {
            value: kept.value,
            grad: kept.grad.clone(),
            hess: None,
        };
        self.keep(x, kept);
        out
    }

    /// What was kept at `x`, if the kept point is `x` bit for bit; the cache is empty after.
    fn take_at(&self, x: &DVector<f64>) -> Option<Kept<T>> {
        let kept = self.0.borrow_mut().take()?;
        same_point(&kept.0, x).then_some(kept.1)
    }

    /// Keeps `value`, computed at `x`, in place of what was kept.
    fn keep(&self, x: &DVector<f64>, value: Kept<T>) {
        *self.0.borrow_mut() = Some((x.clone(), value));
    }
}

/// Whether two points are the same bit for bit (`-0.0` and `0.0` differ).
fn same_point(a: &DVector<f64>, b: &DVector<f64>) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kept(terms: &'static str) -> Kept<&'static str> {
        Kept {
            terms,
            value: 1.0,
            grad: DVector::zeros(1),
        }
    }

    #[test]
    fn a_kept_value_comes_back_once_and_only_at_its_own_point() {
        let cache = LastPoint::default();
        let x = DVector::from_vec(vec![1.0, 0.0]);
        let terms = |k: Option<Kept<&'static str>>| k.map(|k| k.terms);
        cache.keep(&x, kept("terms at x"));
        assert_eq!(terms(cache.take_at(&x)), Some("terms at x"));
        assert_eq!(terms(cache.take_at(&x)), None, "taken once");
        cache.keep(&x, kept("again"));
        assert_eq!(
            terms(cache.take_at(&DVector::from_vec(vec![1.0, -0.0]))),
            None
        );
        assert_eq!(terms(cache.take_at(&x)), None, "a miss empties the cache");
        cache.keep(&x, kept("kept"));
        assert_eq!(
            terms(cache.clone().take_at(&x)),
            None,
            "a clone keeps nothing"
        );
    }

    #[test]
    fn the_hessian_after_an_evaluation_at_the_same_point_evaluates_nothing_again() {
        let cache = LastPoint::default();
        let (x, y) = (DVector::from_vec(vec![1.0]), DVector::from_vec(vec![2.0]));
        let evaluations = std::cell::Cell::new(0);
        let evaluate = || {
            evaluations.set(evaluations.get() + 1);
            kept("terms")
        };
        let hessian = |t: &&str| DMatrix::from_element(1, 1, t.len() as f64);
        assert!(
            cache
                .evaluation(&x, false, evaluate, hessian)
                .hess
                .is_none()
        );
        let e = cache.evaluation(&x, true, evaluate, hessian);
        assert_eq!(e.hess, Some(DMatrix::from_element(1, 1, 5.0)));
        assert_eq!(evaluations.get(), 1, "the Hessian came from the kept terms");
        cache.evaluation(&x, false, evaluate, hessian);
        cache.evaluation(&y, true, evaluate, hessian);
        assert_eq!(evaluations.get(), 3, "another point evaluates");
    }
}
