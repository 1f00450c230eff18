//! Arbitrary bytes as a scenario file: refused with an error or accepted, never a panic; and a
//! scenario that is accepted gives a map message that the bus accepts too (values that would
//! overflow or vanish as `f32` are refused at parse time, not by every child at start-up).
#![no_main]

use bus::{Limits, Validate};
use libfuzzer_sys::fuzz_target;
use orchestrator::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scenario) = Scenario::from_toml(text, "fuzz.toml") else {
        return;
    };
    if scenario
        .validate_capacity(&orchestrator::config::bus_capacity())
        .is_err()
    {
        return;
    }
    let mut map = orchestrator::wire::world_map(&scenario);
    map.meta.schema = bus::SCHEMA_VERSION;
    let limits = Limits {
        robots: scenario.fleet().count,
    };
    assert_eq!(map.validate(&limits), Ok(()), "{scenario:?}");
    // Overrides go through the same checks.
    let _ = scenario.with_overrides(Some(scenario.fleet().count / 2), Some(1), Some(u64::MAX));
});
