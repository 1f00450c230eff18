//! Termination requests (SIGTERM, SIGINT) as a wake-up reason: a handler that records the
//! request and bumps a process-local futex word, which every wait set sleeps on, so a request
//! that arrives between a waiter's last check and its sleep still ends the sleep.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};

use crate::futex::{self, Sharing};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static WORD: AtomicU32 = AtomicU32::new(0);
static INSTALLED: std::sync::Once = std::sync::Once::new();
/// Handlers that were installed before ours, by signal (index 0: SIGTERM, 1: SIGINT);
/// 0 means none to call.
static PREVIOUS: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];
static PREVIOUS_SIGINFO: [AtomicBool; 2] = [AtomicBool::new(false), AtomicBool::new(false)];

const SIGNALS: [libc::c_int; 2] = [libc::SIGTERM, libc::SIGINT];

extern "C" fn on_signal(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
    REQUESTED.store(true, Ordering::SeqCst);
    WORD.fetch_add(1, Ordering::SeqCst);
    futex::wake(&WORD, Sharing::Private);
    let Some(k) = SIGNALS.iter().position(|&s| s == sig) else {
        return;
    };
    let previous = PREVIOUS[k].load(Ordering::SeqCst);
    if previous == 0 {
        return;
    }
    // SAFETY: `previous` is the address of the handler that was installed for `sig` before
    // ours, called with the signature its SA_SIGINFO flag declared.
    unsafe {
        if PREVIOUS_SIGINFO[k].load(Ordering::SeqCst) {
            let f: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) =
                std::mem::transmute(previous);
            f(sig, info, ctx);
        } else {
            let f: extern "C" fn(libc::c_int) = std::mem::transmute(previous);
            f(sig);
        }
    }
}

/// Installs the handlers once per process. iceoryx2 installs its own handler lazily, on
/// its first termination check; that check is forced here first, so its handler is the
/// one ours chains to (and iceoryx2's own waits keep seeing the signal) rather than one
/// that would later replace ours.
pub(crate) fn install() {
    INSTALLED.call_once(|| {
        use iceoryx2::prelude::*;
        use iceoryx2::waitset::WaitSetRunResult;
        if let Ok(probe) = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
        {
            // An empty wait set fails right after the termination check; a request that
            // was pending there is kept.
            if let Ok(WaitSetRunResult::TerminationRequest) = probe
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    std::time::Duration::ZERO,
                )
            {
                REQUESTED.store(true, Ordering::SeqCst);
            }
        }
        for (k, &sig) in SIGNALS.iter().enumerate() {
            // SAFETY: zeroed sigaction structs are valid; sigaction is given valid
            // pointers; the handler is async-signal-safe (atomics and a raw futex call).
            unsafe {
                let mut new: libc::sigaction = std::mem::zeroed();
                new.sa_sigaction = on_signal as *const () as usize;
                // No SA_RESTART: a sleep that the signal interrupts returns EINTR.
                new.sa_flags = libc::SA_SIGINFO;
                libc::sigemptyset(&mut new.sa_mask);
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(sig, &new, &mut old) != 0 {
                    continue;
                }
                let handler = old.sa_sigaction;
                let ours = on_signal as *const () as usize;
                if handler != libc::SIG_DFL && handler != libc::SIG_IGN && handler != ours {
                    PREVIOUS_SIGINFO[k]
                        .store(old.sa_flags & libc::SA_SIGINFO != 0, Ordering::SeqCst);
                    PREVIOUS[k].store(handler, Ordering::SeqCst);
                }
            }
        }
    });
}

/// The word the handler bumps; read it before [`take`], sleep on the value read.
pub(crate) fn word() -> &'static AtomicU32 {
    &WORD
}

/// True once per termination request (like iceoryx2's own check, it is consumed).
pub(crate) fn take() -> bool {
    REQUESTED.swap(false, Ordering::SeqCst)
}
