//! Arbitrary bytes as a JSON planner instance: refused with an error or accepted, never a
//! panic or an allocation beyond the instance limits; an accepted one round-trips.
#![no_main]

use libfuzzer_sys::fuzz_target;
use planner_proc::instance::{Format, parse, to_json};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(problem) = parse(text, Format::Json) {
        let again = parse(&to_json(&problem).to_string(), Format::Json);
        assert_eq!(again.ok().as_ref(), Some(&problem));
    }
});
