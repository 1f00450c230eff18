//! Arbitrary bytes as a WTA planner instance: refused with an error or accepted, never a
//! panic or an allocation beyond the instance limits (the header's counts are checked against
//! the limits and the file's content before anything of their size exists).
#![no_main]

use libfuzzer_sys::fuzz_target;
use planner_proc::instance::{Format, parse};

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse(text, Format::Wta);
    }
});
