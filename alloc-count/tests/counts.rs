//! The allocator counts what it should: a test binary with it installed.

use alloc_count::CountingAllocator;
use std::hint::black_box;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator::new();

#[test]
fn a_box_counts_one_allocation_and_its_bytes_until_dropped() {
    let (b, counts) = ALLOC.during(|| black_box(Box::new([0u8; 64])));
    assert_eq!(counts.thread_allocations, 1);
    assert!(counts.allocations >= 1);
    let ((), freed) = ALLOC.during(|| drop(b));
    assert_eq!(freed.thread_allocations, 0);
    // The harness's other threads allocate meanwhile: the process-wide change is theirs too,
    // the thread's own is exactly the box.
    assert_eq!(freed.thread_live_bytes, -64, "{freed:?}");
}

#[test]
fn growing_a_vec_counts_each_reallocation() {
    let (v, counts) = ALLOC.during(|| {
        let mut v: Vec<u64> = Vec::with_capacity(1);
        v.push(1);
        v.reserve_exact(100);
        black_box(v)
    });
    assert_eq!(counts.thread_allocations, 2);
    drop(v);
}

#[test]
fn arithmetic_counts_nothing() {
    let (x, counts) = ALLOC.during(|| (0..1000u64).map(black_box).sum::<u64>());
    assert_eq!(x, 499_500);
    assert_eq!(counts.thread_allocations, 0);
}
