//! Caps before work: every size a user can set (runs, duration, gyro count, grid length, bins,
//! columns) is estimated in bytes of memory or disk before anything is allocated or written,
//! and refused beyond a limit with a message that gives the estimate and the way to override
//! it (`--allow-large`, or `allow_large = true` in an experiment file).

/// Default memory a single allocation plan may take: 8 GB.
pub const DEFAULT_MEMORY_LIMIT_BYTES: f64 = 8e9;

/// Default disk an output may take: 10 GB.
pub const DEFAULT_DISK_LIMIT_BYTES: f64 = 10e9;

/// Which resource an estimate is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resource {
    /// Memory (RAM).
    Memory,
    /// Disk space of an output file.
    Disk,
}

/// A plan refused for its size.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{what} would need about {} of {} (the limit is {}); {override_hint}",
    human_bytes(*estimate_bytes),
    match resource { Resource::Memory => "memory", Resource::Disk => "disk" },
    human_bytes(*limit_bytes)
)]
pub struct TooLarge {
    /// What was asked for, with its sizes (`100000 gyros x 6000 frames`).
    pub what: String,
    /// The estimate, bytes.
    pub estimate_bytes: f64,
    /// The limit, bytes.
    pub limit_bytes: f64,
    /// Memory or disk.
    pub resource: Resource,
    /// How to run it anyway.
    pub override_hint: String,
}

/// A byte count for people: `9.6 GB`, `271 GB`, `12 kB` (decimal units, as disks are sold).
pub fn human_bytes(bytes: f64) -> String {
    const UNITS: [&str; 7] = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    if !bytes.is_finite() {
        return "an unbounded amount".into();
    }
    let mut value = bytes.max(0.0);
    let mut unit = 0;
    while value >= 1000.0 && unit + 1 < UNITS.len() {
        value /= 1000.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{value:.0} B")
    } else {
        let number = format!("{value:.3}");
        let number = number.trim_end_matches('0').trim_end_matches('.');
        format!("{number} {}", UNITS[unit])
    }
}

/// Refuse `estimate_bytes` of `resource` beyond its default limit unless `allow_large`.
pub fn check(
    what: impl Into<String>,
    estimate_bytes: f64,
    resource: Resource,
    allow_large: bool,
    override_hint: &str,
) -> Result<(), TooLarge> {
    let limit_bytes = match resource {
        Resource::Memory => DEFAULT_MEMORY_LIMIT_BYTES,
        Resource::Disk => DEFAULT_DISK_LIMIT_BYTES,
    };
    // A NaN or infinite estimate (an overflowing product) is refused too.
    if allow_large && estimate_bytes.is_finite() {
        return Ok(());
    }
    if estimate_bytes <= limit_bytes {
        return Ok(());
    }
    Err(TooLarge {
        what: what.into(),
        estimate_bytes,
        limit_bytes,
        resource,
        override_hint: override_hint.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimates_print_in_decimal_units() {
        assert_eq!(human_bytes(9.6e9), "9.6 GB");
        assert_eq!(human_bytes(2.88e12), "2.88 TB");
        assert_eq!(human_bytes(512.0), "512 B");
        assert_eq!(human_bytes(f64::INFINITY), "an unbounded amount");
    }

    #[test]
    fn refuses_beyond_the_limit_unless_allowed() {
        let err = check("x", 1e12, Resource::Memory, false, "pass --allow-large").unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("1 TB of memory") && text.contains("--allow-large"),
            "{text}"
        );
        assert!(check("x", 1e12, Resource::Memory, true, "").is_ok());
        assert!(check("x", f64::INFINITY, Resource::Disk, true, "").is_err());
        assert!(check("x", 1e6, Resource::Disk, false, "").is_ok());
    }
}
