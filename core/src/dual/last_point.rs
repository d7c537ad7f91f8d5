//! The last point a dual was evaluated at without its Hessian, kept with what the Hessian
//! needs: Newton ([`crate::optim::minimize_natural`]) asks for the Hessian at the point its
//! line search has just accepted, and recomputing the terms there (the exponentials, the
//! products with the features) would repeat that evaluation. The Hessian made from the kept
//! terms is the one a fresh evaluation gives, bit for bit: the same function of the same
//! inputs.

use std::cell::RefCell;

use nalgebra::DVector;

/// One kept evaluation: its point, bit for bit, and what was computed there.
#[derive(Debug)]
pub(super) struct LastPoint<T>(RefCell<Option<(DVector<f64>, T)>>);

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
    /// What was kept at `x`, if the kept point is `x` bit for bit; the cache is empty after.
    pub(super) fn take_at(&self, x: &DVector<f64>) -> Option<T> {
        let kept = self.0.borrow_mut().take()?;
        same_point(&kept.0, x).then_some(kept.1)
    }

    /// Keeps `value`, computed at `x`, in place of what was kept.
    pub(super) fn keep(&self, x: &DVector<f64>, value: T) {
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

    #[test]
    fn a_kept_value_comes_back_once_and_only_at_its_own_point() {
        let cache = LastPoint::default();
        let x = DVector::from_vec(vec![1.0, 0.0]);
        cache.keep(&x, "terms at x");
        assert_eq!(cache.take_at(&x), Some("terms at x"));
        assert_eq!(cache.take_at(&x), None, "taken once");
        cache.keep(&x, "again");
        assert_eq!(cache.take_at(&DVector::from_vec(vec![1.0, -0.0])), None);
        assert_eq!(cache.take_at(&x), None, "a miss empties the cache");
        cache.keep(&x, "kept");
        assert_eq!(cache.clone().take_at(&x), None, "a clone keeps nothing");
    }
}
