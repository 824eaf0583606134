//! Putting the calling thread under real-time rules: pinned to one core (core_affinity),
//! SCHED_FIFO at a fixed priority (thread-priority), all memory locked (`mlockall`) and the stack
//! pre-faulted so the loop never takes a page fault. [`check_rt_rights`] says beforehand exactly
//! which right is missing, so hopperd can refuse with that message unless `--allow-non-rt`.

use std::fmt;

use thread_priority::unix::{
    RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
    thread_native_id,
};
use thread_priority::{ThreadPriority, ThreadPriorityValue};

/// Lowest and highest SCHED_FIFO priority on Linux.
pub const FIFO_PRIORITY_MIN: u8 = 1;
pub const FIFO_PRIORITY_MAX: u8 = 99;
/// Stack left untouched below the pre-faulted region, for the frames the loop itself needs
/// beyond what it asked to pre-fault and for the signal frame.
const STACK_MARGIN_BYTES: usize = 64 * 1024;
const PAGE_BYTES: usize = 4096;
/// Linux capability numbers (include/uapi/linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// What the RT thread asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtRequest {
    /// CPU the thread is pinned to (must be in the process's affinity mask).
    pub core: usize,
    /// SCHED_FIFO priority, 1..=99.
    pub priority: u8,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` for the whole process.
    pub lock_memory: bool,
    /// Bytes of stack to touch now so later use does not page-fault.
    pub prefault_stack_bytes: usize,
}

/// What [`enter_rt`] obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtGrant {
    pub core: usize,
    pub priority: u8,
    pub memory_locked: bool,
    pub stack_prefaulted_bytes: usize,
}

/// Why [`enter_rt`] failed. A failure after pinning leaves the thread pinned (and memory locked
/// if that step passed); the caller is expected to refuse to run the loop.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RtError {
    #[error("RT priority {0} is outside SCHED_FIFO's range 1..=99")]
    BadPriority(u8),
    #[error("core {core} is not available to this process (allowed cores: {allowed:?})")]
    CoreNotPresent { core: usize, allowed: Vec<usize> },
    #[error("cannot read this process's CPU affinity (sched_getaffinity failed)")]
    AffinityUnknown,
    #[error("pinning the RT thread to core {core} failed (sched_setaffinity): {errno}")]
    Pin { core: usize, errno: String },
    #[error("mlockall(MCL_CURRENT|MCL_FUTURE) failed: {errno}")]
    LockMemory { errno: String },
    #[error("setting SCHED_FIFO priority {priority} failed: {reason}")]
    Schedule { priority: u8, reason: String },
    #[error(
        "pre-faulting {requested} bytes of stack does not fit: {available} bytes are left on this \
         thread's stack (keeping a {STACK_MARGIN_BYTES}-byte margin)"
    )]
    StackTooSmall { requested: usize, available: usize },
    #[error("cannot read this thread's stack bounds (pthread_getattr_np): {errno}")]
    StackUnknown { errno: String },
    #[error("cannot request zero CPU wake-up latency via /dev/cpu_dma_latency: {errno}")]
    CpuLatency { errno: String },
}

/// Asks the kernel's PM QoS to keep every CPU out of idle states with a non-zero exit latency,
/// as cyclictest does: the request holds while the returned file stays open. Without it, a
/// sleeping loop pays the idle-state exit on every wake-up.
pub fn request_zero_cpu_latency() -> Result<std::fs::File, RtError> {
    use std::io::Write;
    let fail = |e: std::io::Error| RtError::CpuLatency {
        errno: e.to_string(),
    };
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(fail)?;
    file.write_all(&0_i32.to_ne_bytes()).map_err(fail)?;
    Ok(file)
}

/// Puts the calling thread under the RT rules of `req`: validate, pin, lock memory, SCHED_FIFO,
/// pre-fault the stack (after locking, so the touched pages stay resident).
pub fn enter_rt(req: &RtRequest) -> Result<RtGrant, RtError> {
    validate_priority(req.priority)?;
    let allowed = allowed_cores().ok_or(RtError::AffinityUnknown)?;
    if !allowed.contains(&req.core) {
        return Err(RtError::CoreNotPresent {
            core: req.core,
            allowed,
        });
    }
    let available = stack_bytes_left()?.saturating_sub(STACK_MARGIN_BYTES);
    if req.prefault_stack_bytes > available {
        return Err(RtError::StackTooSmall {
            requested: req.prefault_stack_bytes,
            available,
        });
    }
    pin_to(req.core)?;
    if req.lock_memory {
        lock_all_memory()?;
    }
    set_fifo(req.priority)?;
    prefault_stack(req.prefault_stack_bytes);
    Ok(RtGrant {
        core: req.core,
        priority: req.priority,
        memory_locked: req.lock_memory,
        stack_prefaulted_bytes: req.prefault_stack_bytes,
    })
}

fn validate_priority(priority: u8) -> Result<(), RtError> {
    if (FIFO_PRIORITY_MIN..=FIFO_PRIORITY_MAX).contains(&priority) {
        Ok(())
    } else {
        Err(RtError::BadPriority(priority))
    }
}

/// CPUs of the calling thread's affinity mask (cores that exist and that we may use).
pub fn allowed_cores() -> Option<Vec<usize>> {
    core_affinity::get_core_ids().map(|ids| ids.into_iter().map(|c| c.id).collect())
}

fn pin_to(core: usize) -> Result<(), RtError> {
    if core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
        Ok(())
    } else {
        Err(RtError::Pin {
            core,
            errno: last_errno_text(),
        })
    }
}

fn lock_all_memory() -> Result<(), RtError> {
    // SAFETY: mlockall takes flags only and touches no Rust-visible memory.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        Err(RtError::LockMemory {
            errno: last_errno_text(),
        })
    }
}

/// SCHED_FIFO at `priority` for the calling thread (threads it starts later inherit it): the part
/// of [`enter_rt`] a helper process (hopper-planner, hopper-sim) takes without pinning or locking.
pub fn set_fifo(priority: u8) -> Result<(), RtError> {
    validate_priority(priority)?;
    let schedule = |reason: String| RtError::Schedule { priority, reason };
    let value = ThreadPriorityValue::try_from(priority).map_err(schedule)?;
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        policy,
    )
    .map_err(|e| match e {
        thread_priority::Error::OS(errno) => schedule(errno_text(errno)),
        other => schedule(other.to_string()),
    })
}

/// Bytes between the current stack pointer (approximated by a local's address) and the lowest
/// address of this thread's stack.
fn stack_bytes_left() -> Result<usize, RtError> {
    let mut attr = std::mem::MaybeUninit::<libc::pthread_attr_t>::uninit();
    // SAFETY: pthread_getattr_np initialises `attr` on success; we destroy it after reading.
    let rc = unsafe { libc::pthread_getattr_np(libc::pthread_self(), attr.as_mut_ptr()) };
    if rc != 0 {
        return Err(RtError::StackUnknown {
            errno: errno_text(rc),
        });
    }
    let mut low: *mut libc::c_void = std::ptr::null_mut();
    let mut size: libc::size_t = 0;
    // SAFETY: `attr` was initialised above; out-pointers are valid locals.
    let rc = unsafe { libc::pthread_attr_getstack(attr.as_ptr(), &mut low, &mut size) };
    // SAFETY: `attr` is initialised and destroyed exactly once.
    unsafe { libc::pthread_attr_destroy(attr.as_mut_ptr()) };
    if rc != 0 {
        return Err(RtError::StackUnknown {
            errno: errno_text(rc),
        });
    }
    let here = 0_u8;
    let sp = std::ptr::addr_of!(here) as usize;
    Ok(sp.saturating_sub(low as usize))
}

/// Touches `bytes` of stack below the caller, one page per frame, so the kernel maps them now.
fn prefault_stack(bytes: usize) {
    if bytes > 0 {
        touch_pages(bytes.div_ceil(PAGE_BYTES));
    }
}

#[inline(never)]
fn touch_pages(pages: usize) {
    let mut page = [0_u8; PAGE_BYTES];
    // black_box keeps the write (and so the page fault) from being optimised away.
    std::hint::black_box(&mut page);
    if pages > 1 {
        touch_pages(pages - 1);
    }
    std::hint::black_box(&page);
}

fn last_errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

fn errno_text(errno: i32) -> String {
    std::io::Error::from_raw_os_error(errno).to_string()
}

/// The facts about this process that decide whether the RT request can be granted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RtFacts {
    pub euid: u32,
    pub cap_sys_nice: bool,
    pub cap_ipc_lock: bool,
    /// Soft RLIMIT_RTPRIO; `None` is unlimited.
    pub rlimit_rtprio: Option<u64>,
    /// Soft RLIMIT_MEMLOCK in bytes; `None` is unlimited.
    pub rlimit_memlock_bytes: Option<u64>,
    /// Cores in the affinity mask; `None` if it could not be read.
    pub allowed_cores: Option<Vec<usize>>,
}

/// One right the request needs and the process does not have.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MissingRight {
    /// Priority outside 1..=99.
    BadPriority(u8),
    /// Neither CAP_SYS_NICE nor RLIMIT_RTPRIO ≥ priority.
    FifoPriority { priority: u8, rlimit_rtprio: u64 },
    /// Neither CAP_IPC_LOCK nor an unlimited RLIMIT_MEMLOCK (MCL_FUTURE locks every later
    /// mapping, so any finite limit eventually makes allocations or shared memory fail).
    MemoryLock { rlimit_memlock_bytes: u64 },
    /// The core is not in the affinity mask (absent, offline or excluded).
    Core {
        core: usize,
        allowed: Option<Vec<usize>>,
    },
}

/// Result of [`check_rt_rights`]: the facts and what is missing for the request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RtRights {
    pub facts: RtFacts,
    pub missing: Vec<MissingRight>,
}

impl RtRights {
    /// Whether [`enter_rt`] can be expected to succeed.
    pub fn sufficient(&self) -> bool {
        self.missing.is_empty()
    }
}

/// Reads this process's rights and lists what `req` needs that it lacks.
pub fn check_rt_rights(req: &RtRequest) -> RtRights {
    let facts = current_facts();
    let missing = missing_rights(&facts, req);
    RtRights { facts, missing }
}

/// Pure decision from the facts (so every combination can be tested without changing rights).
pub fn missing_rights(facts: &RtFacts, req: &RtRequest) -> Vec<MissingRight> {
    let mut missing = Vec::new();
    if validate_priority(req.priority).is_err() {
        missing.push(MissingRight::BadPriority(req.priority));
    } else if !fifo_granted(facts, req.priority) {
        let rlimit_rtprio = facts.rlimit_rtprio.unwrap_or(0);
        missing.push(MissingRight::FifoPriority {
            priority: req.priority,
            rlimit_rtprio,
        });
    }
    if req.lock_memory
        && !facts.cap_ipc_lock
        && let Some(limit) = facts.rlimit_memlock_bytes
    {
        missing.push(MissingRight::MemoryLock {
            rlimit_memlock_bytes: limit,
        });
    }
    if !facts
        .allowed_cores
        .as_ref()
        .is_some_and(|c| c.contains(&req.core))
    {
        missing.push(MissingRight::Core {
            core: req.core,
            allowed: facts.allowed_cores.clone(),
        });
    }
    missing
}

/// SCHED_FIFO at `priority` is allowed by CAP_SYS_NICE or RLIMIT_RTPRIO ≥ priority.
fn fifo_granted(facts: &RtFacts, priority: u8) -> bool {
    facts.cap_sys_nice || facts.rlimit_rtprio.is_none_or(|l| l >= u64::from(priority))
}

/// Whether this process may take SCHED_FIFO at `priority` (threads and children it starts
/// inherit the right): what a launcher asks before giving its children `--rt-priority`.
pub fn may_use_fifo(priority: u8) -> bool {
    validate_priority(priority).is_ok() && fifo_granted(&current_facts(), priority)
}

fn current_facts() -> RtFacts {
    let (cap_sys_nice, cap_ipc_lock) = effective_caps()
        .map(|caps| (caps >> CAP_SYS_NICE & 1 == 1, caps >> CAP_IPC_LOCK & 1 == 1))
        .unwrap_or((false, false));
    RtFacts {
        // SAFETY: geteuid cannot fail and has no arguments.
        euid: unsafe { libc::geteuid() },
        cap_sys_nice,
        cap_ipc_lock,
        rlimit_rtprio: soft_limit(libc::RLIMIT_RTPRIO),
        rlimit_memlock_bytes: soft_limit(libc::RLIMIT_MEMLOCK),
        allowed_cores: allowed_cores(),
    }
}

/// The effective capability set (CapEff of /proc/self/status); `None` if unreadable.
fn effective_caps() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let hex = status.lines().find_map(|l| l.strip_prefix("CapEff:"))?;
    u64::from_str_radix(hex.trim(), 16).ok()
}

/// Soft limit of `resource`; `None` for RLIM_INFINITY (or if it cannot be read, which for these
/// resources cannot happen, so treating it as "no limit" lets enter_rt report the real error).
fn soft_limit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid out-pointer.
    let rc = unsafe { libc::getrlimit(resource, &mut lim) };
    if rc != 0 || lim.rlim_cur == libc::RLIM_INFINITY {
        None
    } else {
        Some(lim.rlim_cur)
    }
}

impl fmt::Display for MissingRight {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadPriority(p) => {
                write!(f, "RT priority {p} is outside SCHED_FIFO's range 1..=99")
            }
            Self::FifoPriority {
                priority,
                rlimit_rtprio,
            } => write!(
                f,
                "SCHED_FIFO priority {priority} needs CAP_SYS_NICE (not in the effective set) or \
                 RLIMIT_RTPRIO >= {priority} (it is {rlimit_rtprio}; systemd: LimitRTPRIO=)"
            ),
            Self::MemoryLock {
                rlimit_memlock_bytes,
            } => write!(
                f,
                "mlockall(MCL_CURRENT|MCL_FUTURE) needs CAP_IPC_LOCK (not in the effective set) or \
                 an unlimited RLIMIT_MEMLOCK (it is {rlimit_memlock_bytes} bytes; systemd: \
                 LimitMEMLOCK=infinity)"
            ),
            Self::Core {
                core,
                allowed: Some(a),
            } => {
                write!(
                    f,
                    "core {core} is not available to this process (allowed cores: {a:?})"
                )
            }
            Self::Core {
                core,
                allowed: None,
            } => {
                write!(
                    f,
                    "core {core} cannot be checked: the CPU affinity mask is unreadable"
                )
            }
        }
    }
}

impl fmt::Display for RtRights {
    /// One line per missing right, or "all RT rights present".
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.missing.is_empty() {
            return write!(f, "all RT rights present");
        }
        let who = if self.facts.euid == 0 {
            "root"
        } else {
            "not root"
        };
        write!(f, "missing RT rights (euid {}, {who}):", self.facts.euid)?;
        for m in &self.missing {
            write!(f, "\n  - {m}")?;
        }
        Ok(())
    }
}
