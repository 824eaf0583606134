//! The wake-up accounting path (Periodic::wait + histogram record/summary) allocates nothing per
//! cycle: a counting global allocator sees zero allocations over many cycles after warm-up.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use daemon::rt::clock::{Periodic, now_ns};
use daemon::rt::histogram::LatencyHistogram;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_accounting_loop_allocates_nothing_after_warm_up() {
    let period_ns = 100_000;
    let mut p = Periodic::starting_at(period_ns, now_ns().unwrap() + period_ns).unwrap();
    let mut hist = LatencyHistogram::new();
    let mut total = LatencyHistogram::new();
    let cycle = |p: &mut Periodic, hist: &mut LatencyHistogram, total: &mut LatencyHistogram| {
        let w = p.wait().unwrap();
        hist.record(w.latency_ns);
        if p.cycles().is_multiple_of(100) {
            // The per-second publish step: merge, summarise, clear.
            total.merge(hist);
            std::hint::black_box(total.summary());
            hist.clear();
        }
    };
    for _ in 0..100 {
        cycle(&mut p, &mut hist, &mut total);
    }
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..2_000 {
        cycle(&mut p, &mut hist, &mut total);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations in 2000 cycles");
    // The loop really ran: every cycle was recorded.
    assert_eq!(total.count(), 2_100);
    assert_eq!(total.count() + hist.count(), p.cycles());
}
