//! argmin's view of a tuning: the points of the optimiser's unbounded space and the cost
//! function that runs the filter at the parameters they map to.

use std::sync::atomic::Ordering;

use argmin::core::CostFunction;

use super::Tuning;

/// A point of the optimiser's unbounded space (the vector arithmetic Nelder-Mead needs,
/// without argmin-math's `vec` feature and the second `rand` it brings).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Point(pub(super) Vec<f64>);

impl argmin_math::ArgminAdd<Point, Point> for Point {
    fn add(&self, other: &Point) -> Point {
        Point(self.0.iter().zip(&other.0).map(|(a, b)| a + b).collect())
    }
}

impl argmin_math::ArgminSub<Point, Point> for Point {
    fn sub(&self, other: &Point) -> Point {
        Point(self.0.iter().zip(&other.0).map(|(a, b)| a - b).collect())
    }
}

impl argmin_math::ArgminMul<f64, Point> for Point {
    fn mul(&self, factor: &f64) -> Point {
        Point(self.0.iter().map(|a| a * factor).collect())
    }
}

/// argmin's view: the training objective of the parameters mapped from `u`.
pub(super) struct Problem<'t, 'a> {
    pub(super) tuning: &'t Tuning<'a>,
}

impl CostFunction for Problem<'_, '_> {
    type Param = Point;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> Result<f64, argmin::core::Error> {
        let t = self.tuning;
        let values: Vec<f64> =
            u.0.iter()
                .zip(&t.bounds)
                .map(|(u, b)| b.value(*u))
                .collect();
        let config = t
            .config(&values)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        let cost = t
            .objective(config.as_ref(), false)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        let k = t.evaluations.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(bar) = &t.progress {
            bar.set_position(k as u64);
            bar.set_message(format!("objective {cost:.6}"));
        }
        Ok(if cost.is_finite() {
            cost
        } else {
            f64::INFINITY
        })
    }
}
