//! The wake-up accounting path (Periodic::wait + histogram record/summary) allocates nothing per
//! cycle: a counting global allocator sees zero allocations over many cycles after warm-up.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use proc_rt::rt::clock::{Periodic, now_ns};
use proc_rt::rt::histogram::LatencyHistogram;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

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
    let before = ALLOC.thread_allocations();
    for _ in 0..2_000 {
        cycle(&mut p, &mut hist, &mut total);
    }
    let after = ALLOC.thread_allocations();
    assert_eq!(after - before, 0, "allocations in 2000 cycles");
    // The loop really ran: every cycle was recorded.
    assert_eq!(total.count(), 2_100);
    assert_eq!(total.count() + hist.count(), p.cycles());
}
