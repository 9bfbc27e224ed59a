//! The simulator config's unit tests: every sensor-side preset value names its source.

use super::*;

/// Every sensor-side key of the preset has exactly one source, and every source a key.
#[test]
fn every_sensor_side_preset_value_names_its_source() {
    let preset = toml::Value::try_from(SimConfig::preset("paper-static").unwrap()).unwrap();
    let mut keys: Vec<String> = Vec::new();
    for table in ["sensor", "temperature", "board", "outliers"] {
        for key in preset[table].as_table().unwrap().keys() {
            keys.push(format!("{table}.{key}"));
        }
    }
    let mut listed: Vec<String> = SOURCES.iter().map(|(k, _)| k.to_string()).collect();
    keys.sort();
    listed.sort();
    assert_eq!(keys, listed);
    for p in preset_sources() {
        assert_ne!(p.value, "(missing)", "{}", p.key);
        assert!(!p.source.is_empty(), "{}", p.key);
    }
}
