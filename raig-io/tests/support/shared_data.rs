//! Where the tests find the real recordings: one helper, included by path into the test crates
//! of raig-io and raig-cli (both at the repository root).

use std::path::PathBuf;

/// The shared data folder: `RAIG_SHARED_DATA`, or `../shared/data` beside the repository.
pub fn shared_data() -> PathBuf {
    let dir = std::env::var_os("RAIG_SHARED_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
        PathBuf::from,
    );
    assert!(
        dir.join("README.md").exists(),
        "the real recordings are expected in {} (set RAIG_SHARED_DATA)",
        dir.display()
    );
    dir
}
