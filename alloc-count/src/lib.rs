//! A counting global allocator, shared by every test that proves a hot path allocates nothing
//! (the stance solve, the controllers, the plant step, the shm bus, the daemon's cycle).
//!
//! Install it in a test binary and read the counts around the code under test:
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();
//! let (_, counts) = ALLOC.during(|| hot_path());
//! assert_eq!(counts.allocations, 0);
//! ```
//!
//! It counts process-wide and per thread: a test whose binary runs other tests in parallel
//! threads reads the calling thread's counts ([`CountingAllocator::thread_allocations`]), a test of
//! work spread over threads reads the process-wide ones.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

thread_local! {
    // const-initialised: reading it never allocates, so the allocator may use it.
    static THREAD_ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    // Bytes allocated minus bytes freed on this thread (a block freed by another thread than
    // the one that made it counts there).
    static THREAD_LIVE_BYTES: Cell<i64> = const { Cell::new(0) };
}

/// Forwards to the system allocator and counts allocations (alloc and realloc) and live bytes.
pub struct CountingAllocator {
    allocations: AtomicU64,
    live_bytes: AtomicI64,
}

/// What happened between two readings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// Allocations and reallocations, process-wide.
    pub allocations: u64,
    /// Allocations and reallocations on the calling thread.
    pub thread_allocations: u64,
    /// Change of the bytes allocated and not yet freed, process-wide.
    pub live_bytes: i64,
    /// Bytes allocated minus bytes freed on the calling thread (what the test harness's other
    /// threads do at the same time does not show here).
    pub thread_live_bytes: i64,
}

impl CountingAllocator {
    pub const fn new() -> Self {
        CountingAllocator {
            allocations: AtomicU64::new(0),
            live_bytes: AtomicI64::new(0),
        }
    }

    /// Allocations and reallocations so far, process-wide.
    pub fn allocations(&self) -> u64 {
        self.allocations.load(Ordering::SeqCst)
    }

    /// Allocations and reallocations so far on the calling thread.
    pub fn thread_allocations(&self) -> u64 {
        THREAD_ALLOCATIONS.with(Cell::get)
    }

    /// Bytes allocated and not yet freed, process-wide.
    pub fn live_bytes(&self) -> i64 {
        self.live_bytes.load(Ordering::SeqCst)
    }

    /// Bytes allocated minus bytes freed so far on the calling thread.
    pub fn thread_live_bytes(&self) -> i64 {
        THREAD_LIVE_BYTES.with(Cell::get)
    }

    /// Runs `f` and returns its result with the counts it caused.
    pub fn during<R>(&self, f: impl FnOnce() -> R) -> (R, Counts) {
        let (a0, t0, b0, tb0) = (
            self.allocations(),
            self.thread_allocations(),
            self.live_bytes(),
            self.thread_live_bytes(),
        );
        let r = f();
        let counts = Counts {
            allocations: self.allocations() - a0,
            thread_allocations: self.thread_allocations() - t0,
            live_bytes: self.live_bytes() - b0,
            thread_live_bytes: self.thread_live_bytes() - tb0,
        };
        (r, counts)
    }

    fn count(&self, bytes: i64) {
        self.allocations.fetch_add(1, Ordering::SeqCst);
        self.live_bytes.fetch_add(bytes, Ordering::SeqCst);
        // try_with: during thread teardown the slot may be gone; such allocations still count
        // process-wide.
        let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        thread_bytes(bytes);
    }
}

/// Adds `bytes` to the calling thread's live bytes (try_with: see `count`).
fn thread_bytes(bytes: i64) {
    let _ = THREAD_LIVE_BYTES.try_with(|c| c.set(c.get() + bytes));
}

impl Default for CountingAllocator {
    fn default() -> Self {
        Self::new()
    }
}

// SAFETY: every call forwards to the system allocator with the caller's arguments unchanged; the
// counting around it touches only atomics and a const-initialised thread-local, never the heap.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.count(layout.size() as i64);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        self.count(layout.size() as i64);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        self.live_bytes
            .fetch_sub(layout.size() as i64, Ordering::SeqCst);
        thread_bytes(-(layout.size() as i64));
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        self.count(new_size as i64 - layout.size() as i64);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
