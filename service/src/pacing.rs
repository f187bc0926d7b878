//! Waiting without sleeping: the next sample slot of a paced (real-time) loop,
//! and the one step of every busy-poll loop.

use std::time::{Duration, Instant};

/// Below this much time left, [`wait_until`] spins instead of sleeping: a sleep
/// often overshoots by tens of microseconds.
const SPIN_BELOW: Duration = Duration::from_micros(200);

/// Returns at `due` (or at once if it has passed). Sleeps until shortly before
/// it and then spins, or spins all the way with `spin` (a busy-polling loop keeps
/// its core awake, so that neither the slot nor the round trip after it waits
/// for a sleeping CPU to wake).
pub fn wait_until(due: Instant, spin: bool) {
    loop {
        let now = Instant::now();
        if now >= due {
            return;
        }
        let left = due - now;
        if !spin && left > SPIN_BELOW {
            std::thread::sleep(left - SPIN_BELOW / 2);
        } else {
            spin_once();
        }
    }
}

/// One turn of a busy-poll loop: deliberately nothing, not even the PAUSE
/// instruction of [`std::hint::spin_loop`]. Under KVM, a vCPU that executes PAUSE
/// in a tight loop triggers pause-loop exiting (the host takes it for a vCPU
/// waiting on a lock held by a descheduled one and may run something else in its
/// place). Measured on the 2-vCPU development VM, iceoryx2 busy-poll paced at
/// 1 kHz (`service-bench --only iceoryx2 --busy-poll`, two runs each): p99
/// 48.6 / 54.8 µs without PAUSE, 69.1 / 111.6 µs with it. The price: on bare metal
/// a PAUSE-less spin takes more from an SMT sibling; busy-poll is meant for a core
/// of its own.
#[inline(always)]
pub fn spin_once() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_at_or_after_due() {
        for spin in [false, true] {
            let due = Instant::now() + Duration::from_millis(3);
            wait_until(due, spin);
            assert!(Instant::now() >= due);
        }
        let past = Instant::now() - Duration::from_millis(1);
        wait_until(past, false);
    }
}
