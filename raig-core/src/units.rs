//! The IEEE Std 952 units and their conversions, in one place: noise terms are reported in
//! deg/sqrt(h), deg/h and deg/h/sqrt(h), while filters, the simulator and the Allan kernels work
//! in deg/s, deg/s/sqrt(Hz) and deg/s/sqrt(s). Every conversion between them in raig is one of
//! these functions, each one floating-point operation (or the two of a chain) in a fixed order.

/// Seconds in an hour: deg/s to deg/h.
pub const SECONDS_PER_HOUR: f64 = 3600.0;

/// Root seconds in a root hour (sqrt(3600)): deg/s/sqrt(Hz) (= deg/sqrt(s)) to deg/sqrt(h).
pub const SQRT_SECONDS_PER_SQRT_HOUR: f64 = 60.0;

/// deg/h/sqrt(h) per deg/s/sqrt(s) (3600 x 60): the rate random walk's factor.
pub const RRW_FACTOR: f64 = SECONDS_PER_HOUR * SQRT_SECONDS_PER_SQRT_HOUR;

/// sqrt(2 ln 2 / pi): the flat floor of a bias-instability (flicker) term, sigma = 0.664 B.
pub const FLICKER_FLOOR: f64 = 0.664_282_470_267_960_1;

/// A rate in deg/s as deg/h.
pub fn deg_per_h(rate_dps: f64) -> f64 {
    rate_dps * SECONDS_PER_HOUR
}

/// A rate in deg/h as deg/s.
pub fn dps_from_deg_per_h(rate_deg_per_h: f64) -> f64 {
    rate_deg_per_h / SECONDS_PER_HOUR
}

/// An angle random walk N in deg/sqrt(h) as the white-noise density, deg/s/sqrt(Hz) (= the
/// Allan deviation at tau = 1 s, deg/s).
pub fn arw_density_dps_per_sqrt_hz(arw_deg_per_sqrt_h: f64) -> f64 {
    arw_deg_per_sqrt_h / SQRT_SECONDS_PER_SQRT_HOUR
}

/// A white-noise density in deg/s/sqrt(Hz) as the angle random walk, deg/sqrt(h).
pub fn arw_deg_per_sqrt_h(density_dps_per_sqrt_hz: f64) -> f64 {
    density_dps_per_sqrt_hz * SQRT_SECONDS_PER_SQRT_HOUR
}

/// A rate random walk K in deg/h/sqrt(h) as deg/s/sqrt(s).
pub fn rrw_dps_per_sqrt_s(rrw_deg_per_h_per_sqrt_h: f64) -> f64 {
    rrw_deg_per_h_per_sqrt_h / RRW_FACTOR
}

/// A rate random walk in deg/s/sqrt(s) as deg/h/sqrt(h) (to deg/h first, then per root hour).
pub fn rrw_deg_per_h_per_sqrt_h(rrw_dps_per_sqrt_s: f64) -> f64 {
    deg_per_h(rrw_dps_per_sqrt_s) * SQRT_SECONDS_PER_SQRT_HOUR
}

/// The bias instability B, deg/h, of an Allan-deviation floor in deg/s (floor = 0.664 B).
pub fn bias_instability_deg_per_h(floor_dps: f64) -> f64 {
    deg_per_h(floor_dps / FLICKER_FLOOR)
}

/// The Allan-deviation floor, deg/s, of a bias instability B in deg/h.
pub fn flicker_floor_dps(bias_instability_deg_per_h: f64) -> f64 {
    dps_from_deg_per_h(FLICKER_FLOOR * bias_instability_deg_per_h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_invert_each_other_and_match_ieee_952() {
        // sqrt(2 ln 2 / pi), to the last digit of the constant.
        let exact = (2.0 * std::f64::consts::LN_2 / std::f64::consts::PI).sqrt();
        assert!((FLICKER_FLOOR - exact).abs() < 1e-16);
        assert_eq!(RRW_FACTOR, 216_000.0);
        for x in [1e-6, 0.0123, 0.25, 3.0, 240.0] {
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
            assert!(close(dps_from_deg_per_h(deg_per_h(x)), x));
            assert!(close(arw_deg_per_sqrt_h(arw_density_dps_per_sqrt_hz(x)), x));
            assert!(close(rrw_deg_per_h_per_sqrt_h(rrw_dps_per_sqrt_s(x)), x));
            assert!(close(bias_instability_deg_per_h(flicker_floor_dps(x)), x));
        }
        // The MPU-6000-class figures the simulator's preset quotes: ARW 0.3 deg/sqrt(h) is a
        // density of 0.005 deg/s/sqrt(Hz); RRW 24 deg/h/sqrt(h) is 1/9000 deg/s/sqrt(s).
        assert!((arw_density_dps_per_sqrt_hz(0.3) - 0.005).abs() < 1e-18);
        assert!((rrw_dps_per_sqrt_s(24.0) - 1.0 / 9000.0).abs() < 1e-18);
    }
}
