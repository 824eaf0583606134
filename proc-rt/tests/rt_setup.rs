//! RT setup: refused requests name what is wrong; as root here, enter_rt really yields SCHED_FIFO
//! at the requested priority on the requested core; check_rt_rights agrees with the kernel.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use proc_rt::rt::setup::{
    MissingRight, RtError, RtFacts, RtRequest, allowed_cores, check_rt_rights, enter_rt,
    missing_rights,
};

fn request(core: usize, priority: u8) -> RtRequest {
    RtRequest {
        core,
        priority,
        lock_memory: false,
        prefault_stack_bytes: 0,
    }
}

/// Runs `f` on a fresh thread so RT settings never leak into the harness thread.
fn on_thread<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::spawn(f).join().unwrap()
}

#[test]
fn priority_0_and_100_are_refused_with_the_range() {
    for p in [0, 100, 255] {
        let err = on_thread(move || enter_rt(&request(0, p))).unwrap_err();
        assert_eq!(err, RtError::BadPriority(p));
        assert!(err.to_string().contains("1..=99"), "{err}");
    }
}

#[test]
fn a_core_outside_the_affinity_mask_is_refused_naming_it() {
    let allowed = allowed_cores().unwrap();
    let absent = allowed.iter().max().unwrap() + 1;
    let err = on_thread(move || enter_rt(&request(absent, 10))).unwrap_err();
    assert_eq!(
        err,
        RtError::CoreNotPresent {
            core: absent,
            allowed
        }
    );
    assert!(err.to_string().contains(&format!("core {absent}")), "{err}");
}

#[test]
fn a_prefault_larger_than_the_stack_is_refused() {
    let handle = std::thread::Builder::new()
        .stack_size(256 * 1024)
        .spawn(|| {
            enter_rt(&RtRequest {
                prefault_stack_bytes: 1 << 20,
                ..request(0, 10)
            })
        });
    let err = handle.unwrap().join().unwrap().unwrap_err();
    assert!(
        matches!(err, RtError::StackTooSmall { requested: 1_048_576, available } if available < 256 * 1024)
    );
}

/// (policy, priority) of the calling thread as the kernel reports them.
fn kernel_policy_and_priority() -> (libc::c_int, libc::c_int) {
    // SAFETY: plain queries of the calling thread; out-pointers are valid locals.
    unsafe {
        let policy_syscall = libc::sched_getscheduler(0);
        let mut policy = 0;
        let mut param: libc::sched_param = std::mem::zeroed();
        assert_eq!(
            libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param),
            0
        );
        assert_eq!(policy, policy_syscall);
        (policy, param.sched_priority)
    }
}

/// The CPUs the calling thread may run on, from sched_getaffinity.
fn kernel_affinity() -> Vec<usize> {
    // SAFETY: `set` is a valid cpu_set_t for the calls.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        assert_eq!(
            libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set),
            0
        );
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

fn locked_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmLck:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn as_root_enter_rt_gives_fifo_at_the_priority_on_the_core_with_memory_locked() {
    let core = *allowed_cores().unwrap().last().unwrap();
    let req = RtRequest {
        core,
        priority: 7,
        lock_memory: true,
        prefault_stack_bytes: 512 * 1024,
    };
    assert!(
        check_rt_rights(&req).sufficient(),
        "{}",
        check_rt_rights(&req)
    );
    let (grant, policy, affinity, locked) = on_thread(move || {
        let grant = enter_rt(&req);
        let (policy, prio) = kernel_policy_and_priority();
        (grant, (policy, prio), kernel_affinity(), locked_kib())
    });
    // SAFETY: undo the process-wide lock so the rest of this test binary is unaffected.
    unsafe { libc::munlockall() };
    let grant = grant.unwrap();
    assert_eq!(
        (grant.core, grant.priority, grant.memory_locked),
        (core, 7, true)
    );
    assert_eq!(policy, (libc::SCHED_FIFO, 7));
    assert_eq!(affinity, vec![core]);
    // Locked memory covers at least the pre-faulted stack.
    assert!(locked >= 512, "VmLck {locked} kB");
}

/// The effective capability set from the capget system call (independent of /proc parsing).
fn capget_effective() -> u64 {
    #[repr(C)]
    struct Header {
        version: u32,
        pid: i32,
    }
    #[repr(C)]
    #[derive(Clone, Copy, Default)]
    struct Data {
        effective: u32,
        permitted: u32,
        inheritable: u32,
    }
    let mut header = Header {
        version: 0x2008_0522,
        pid: 0,
    };
    let mut data = [Data::default(); 2];
    // SAFETY: header and a two-element data array as _LINUX_CAPABILITY_VERSION_3 requires.
    let rc = unsafe { libc::syscall(libc::SYS_capget, &mut header, data.as_mut_ptr()) };
    assert_eq!(rc, 0);
    u64::from(data[0].effective) | u64::from(data[1].effective) << 32
}

fn kernel_soft_limit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: valid out-pointer.
    assert_eq!(unsafe { libc::getrlimit(resource, &mut lim) }, 0);
    (lim.rlim_cur != libc::RLIM_INFINITY).then_some(lim.rlim_cur)
}

#[test]
fn check_rt_rights_reports_this_process_as_the_kernel_sees_it() {
    let rights = check_rt_rights(&request(0, 50));
    let caps = capget_effective();
    assert_eq!(rights.facts.cap_sys_nice, caps >> 23 & 1 == 1);
    assert_eq!(rights.facts.cap_ipc_lock, caps >> 14 & 1 == 1);
    // SAFETY: geteuid has no preconditions.
    assert_eq!(rights.facts.euid, unsafe { libc::geteuid() });
    assert_eq!(
        rights.facts.rlimit_rtprio,
        kernel_soft_limit(libc::RLIMIT_RTPRIO)
    );
    assert_eq!(
        rights.facts.rlimit_memlock_bytes,
        kernel_soft_limit(libc::RLIMIT_MEMLOCK)
    );
    assert_eq!(rights.facts.allowed_cores, Some(kernel_affinity()));
    assert_eq!(
        rights.missing,
        missing_rights(&rights.facts, &request(0, 50))
    );
    // Here we run as root with every capability, so nothing is missing for a present core.
    if rights.facts.cap_sys_nice && rights.facts.cap_ipc_lock {
        assert!(rights.sufficient(), "{rights}");
    }
}

fn unprivileged() -> RtFacts {
    RtFacts {
        euid: 1000,
        cap_sys_nice: false,
        cap_ipc_lock: false,
        rlimit_rtprio: Some(0),
        rlimit_memlock_bytes: Some(8 << 20),
        allowed_cores: Some(vec![0, 1]),
    }
}

#[test]
fn an_unprivileged_process_is_told_every_missing_right() {
    let req = RtRequest {
        core: 3,
        priority: 80,
        lock_memory: true,
        prefault_stack_bytes: 0,
    };
    let missing = missing_rights(&unprivileged(), &req);
    assert_eq!(
        missing,
        vec![
            MissingRight::FifoPriority {
                priority: 80,
                rlimit_rtprio: 0
            },
            MissingRight::MemoryLock {
                rlimit_memlock_bytes: 8 << 20
            },
            MissingRight::Core {
                core: 3,
                allowed: Some(vec![0, 1])
            },
        ]
    );
    let text = proc_rt::rt::setup::RtRights {
        facts: unprivileged(),
        missing,
    }
    .to_string();
    for needle in [
        "CAP_SYS_NICE",
        "RLIMIT_RTPRIO",
        "CAP_IPC_LOCK",
        "RLIMIT_MEMLOCK",
        "core 3",
        "not root",
    ] {
        assert!(text.contains(needle), "{needle} missing from: {text}");
    }
}

#[test]
fn rlimits_alone_are_enough_without_capabilities() {
    let facts = RtFacts {
        rlimit_rtprio: Some(80),
        rlimit_memlock_bytes: None,
        ..unprivileged()
    };
    let at_limit = RtRequest {
        core: 1,
        priority: 80,
        lock_memory: true,
        prefault_stack_bytes: 0,
    };
    assert!(missing_rights(&facts, &at_limit).is_empty());
    let above = RtRequest {
        priority: 81,
        ..at_limit
    };
    assert_eq!(
        missing_rights(&facts, &above),
        vec![MissingRight::FifoPriority {
            priority: 81,
            rlimit_rtprio: 80
        }]
    );
    // Not locking memory needs no memlock right at all.
    let no_lock = RtRequest {
        lock_memory: false,
        ..at_limit
    };
    let finite = RtFacts {
        rlimit_memlock_bytes: Some(1),
        ..facts
    };
    assert!(missing_rights(&finite, &no_lock).is_empty());
    // Capabilities override any limit.
    let caps = RtFacts {
        cap_sys_nice: true,
        cap_ipc_lock: true,
        ..unprivileged()
    };
    assert!(missing_rights(&caps, &RtRequest { core: 0, ..above }).is_empty());
    assert_eq!(
        missing_rights(
            &caps,
            &RtRequest {
                priority: 0,
                core: 0,
                ..above
            }
        ),
        vec![MissingRight::BadPriority(0)]
    );
}
