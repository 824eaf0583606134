//! Absolute-deadline clock: the catch-up policy on constructed end times, sleeps that never return
//! early (also when signals interrupt them), and wake-ups on the release grid.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use proc_rt::rt::clock::{ClockError, Periodic, now_ns, sleep_until_ns};

const P: u64 = 1_000_000;

#[test]
fn work_ending_before_the_next_release_is_no_miss() {
    let mut p = Periodic::starting_at(P, 10 * P).unwrap();
    // Work of the cycle released at 10P ends at 10.5P, then exactly at the release 11P + P.
    assert!(!p.end_work_at(10 * P + P / 2));
    assert_eq!(p.next_release_ns(), 11 * P);
    assert!(!p.end_work_at(12 * P));
    assert_eq!(p.next_release_ns(), 12 * P);
    assert_eq!((p.deadline_misses(), p.skipped_releases()), (0, 0));
}

#[test]
fn an_overrun_counts_one_miss_and_skips_the_releases_already_past() {
    for overrun_periods in 1..6_u64 {
        let mut p = Periodic::starting_at(P, 0).unwrap();
        // Released at 0, the work ends a quarter period after release `overrun_periods`.
        let end = overrun_periods * P + P / 4;
        assert!(p.end_work_at(end));
        // Releases 1..=overrun_periods are past: skipped; the next is the first after `end`.
        assert_eq!(p.skipped_releases(), overrun_periods);
        assert_eq!(p.next_release_ns(), (overrun_periods + 1) * P);
        assert!(p.next_release_ns() > end && p.next_release_ns() - end <= P);
        assert_eq!(p.deadline_misses(), 1);
    }
}

#[test]
fn ending_exactly_on_a_later_release_skips_it_too() {
    let mut p = Periodic::starting_at(P, 0).unwrap();
    assert!(p.end_work_at(2 * P));
    assert_eq!(p.next_release_ns(), 3 * P);
    assert_eq!(p.skipped_releases(), 2);
}

#[test]
fn periods_outside_1us_to_1s_are_refused() {
    assert_eq!(
        Periodic::starting_at(999, 0),
        Err(ClockError::BadPeriod(999))
    );
    assert_eq!(Periodic::starting_at(0, 0), Err(ClockError::BadPeriod(0)));
    let too_long = 1_000_000_001;
    assert_eq!(
        Periodic::starting_at(too_long, 0),
        Err(ClockError::BadPeriod(too_long))
    );
    assert!(Periodic::starting_at(1_000, 0).is_ok());
}

#[test]
fn sleep_until_never_returns_before_the_deadline() {
    for delay in [0, 1_000, 50_000, 500_000] {
        let deadline = now_ns().unwrap() + delay;
        sleep_until_ns(deadline).unwrap();
        assert!(now_ns().unwrap() >= deadline);
    }
    // A deadline in the past returns at once without error.
    sleep_until_ns(0).unwrap();
}

extern "C" fn on_sigusr1(_: libc::c_int) {}

#[test]
fn signals_interrupting_the_sleep_do_not_wake_it_early() {
    // SAFETY: installs a no-op handler without SA_RESTART so clock_nanosleep sees EINTR.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_sigusr1 as *const () as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        assert_eq!(libc::sigaction(libc::SIGUSR1, &sa, std::ptr::null_mut()), 0);
    }
    let deadline = now_ns().unwrap() + 300_000_000;
    let (tx, rx) = std::sync::mpsc::channel();
    let tx_raw = tx.clone();
    let sleeper = std::thread::spawn(move || {
        // SAFETY: pthread_self has no preconditions.
        tx.send(unsafe { libc::pthread_self() }).unwrap();
        sleep_until_ns(deadline).map(|()| now_ns().unwrap())
    });
    // Control: the raw call under the same signals, counting how often it returns EINTR, so the
    // test proves the signals really interrupt the sleep that sleep_until_ns retries.
    let raw = std::thread::spawn(move || {
        // SAFETY: pthread_self has no preconditions.
        tx_raw.send(unsafe { libc::pthread_self() }).unwrap();
        let ts = libc::timespec {
            tv_sec: (deadline / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline % 1_000_000_000) as libc::c_long,
        };
        let mut eintr = 0;
        // SAFETY: valid timespec, null remainder with TIMER_ABSTIME.
        while unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        } == libc::EINTR
        {
            eintr += 1;
        }
        eintr
    });
    let tids = [rx.recv().unwrap(), rx.recv().unwrap()];
    while now_ns().unwrap() + 50_000_000 < deadline {
        for tid in tids {
            // SAFETY: both threads are alive until they are joined below.
            assert_eq!(unsafe { libc::pthread_kill(tid, libc::SIGUSR1) }, 0);
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let woke = sleeper.join().unwrap().unwrap();
    assert!(
        raw.join().unwrap() >= 1,
        "the signals must interrupt a raw clock_nanosleep"
    );
    assert!(woke >= deadline, "woke {} ns early", deadline - woke);
}

#[test]
fn wait_wakes_on_the_grid_and_counts_cycles() {
    let period = 200_000;
    let first = now_ns().unwrap() + period;
    let mut p = Periodic::starting_at(period, first).unwrap();
    for k in 0..20 {
        let w = p.wait().unwrap();
        // Releases stay on first + k·period however late each wake-up was (no drift), unless the
        // catch-up policy skipped some, which it accounts for.
        assert_eq!(w.release_ns, first + (k + p.skipped_releases()) * period);
        assert!(w.woke_ns >= w.release_ns);
        assert_eq!(w.latency_ns, w.woke_ns - w.release_ns);
    }
    assert_eq!(p.cycles(), 20);
}

#[test]
fn a_long_cycle_is_seen_as_a_miss_by_the_next_wait() {
    let period = 1_000_000;
    let mut p = Periodic::starting_at(period, now_ns().unwrap()).unwrap();
    let w0 = p.wait().unwrap();
    // Busy past the next release (and the one after), then wait again.
    let end = w0.release_ns + 2 * period + period / 2;
    while now_ns().unwrap() < end {}
    let w1 = p.wait().unwrap();
    assert!(w1.previous_missed);
    assert_eq!(p.deadline_misses(), 1);
    assert!(p.skipped_releases() >= 2);
    assert_eq!(
        w1.release_ns,
        w0.release_ns + (p.skipped_releases() + 1) * period
    );
}
