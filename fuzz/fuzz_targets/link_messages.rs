//! Arbitrary bytes as what crosses the Zenoh link between hosts: a batch of robot reports, a
//! frame or an assignment, a host's event, a join request, a key. Decoded and checked as the
//! bridge checks them: rejected or accepted, never a panic; an accepted one is whole.
#![no_main]

use bridge::codec::{decode_checked, read_many};
use bridge::proto::{self, HostEvent, JoinRequest};
use bridge::session::HostName;
use bus::topics::{AssignmentTopic, FrameTopic};
use bus::{Limits, MAX_ROBOT_PROCESSES, RobotReport, Validate};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let [which, r0, r1, rest @ ..] = data else {
        return;
    };
    // Any run a host can join: 1 to MAX_ROBOT_PROCESSES robots.
    let robots = u16::from_le_bytes([*r0, *r1]) as u32 % MAX_ROBOT_PROCESSES as u32 + 1;
    let limits = Limits { robots };
    match which % 6 {
        0 => {
            if let Ok(reports) = read_many::<RobotReport>(rest) {
                assert_eq!(reports.len() * size_of::<RobotReport>(), rest.len());
                for r in reports {
                    if r.validate(&limits).is_ok() {
                        assert!(r.meta.sender < robots);
                    }
                }
            }
        }
        1 => {
            if let Ok((h, entries)) = decode_checked::<FrameTopic>(rest, &limits) {
                assert_eq!(h.robots as usize, entries.len());
                assert!(entries.len() <= robots as usize);
            }
        }
        2 => {
            if let Ok((_, orders)) = decode_checked::<AssignmentTopic>(rest, &limits) {
                assert_eq!(orders.len(), robots as usize);
            }
        }
        3 => {
            let _ = proto::decode::<HostEvent>(rest);
        }
        4 => {
            if let (Some(request), Ok(name)) = (
                proto::decode::<JoinRequest>(rest),
                HostName::new("fuzz-host"),
            ) && bridge::host::check_request(&request, &name).is_ok()
            {
                assert!(!request.seats.is_empty());
                assert!(request.seats.iter().all(|s| s.id < request.robots_total));
            }
        }
        _ => {
            if let Ok(key) = std::str::from_utf8(rest) {
                let _ = proto::parse_up_key(u64::from(robots), key);
            }
        }
    }
});
