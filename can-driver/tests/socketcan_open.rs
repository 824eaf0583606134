//! Opening a SocketCAN bus on this machine: a kernel without AF_CAN gives a clear "no CAN
//! support" error (never a panic); with AF_CAN, a missing interface is named.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
#![cfg(target_os = "linux")]

use can_driver::socketcan_bus::kernel_has_can;
use can_driver::{BusError, open_bus};

#[test]
fn opening_a_socketcan_bus_without_kernel_support_says_so() {
    let result = open_bus("vcan0");
    match kernel_has_can() {
        Err(_) => {
            let Err(e) = result else {
                panic!("vcan0 opened on a kernel without AF_CAN");
            };
            assert!(matches!(e, BusError::NoCanSupport(_)), "{e:?}");
            assert!(
                e.to_string().contains("no CAN support in this kernel"),
                "{e}"
            );
        }
        Ok(()) => eprintln!("this kernel has AF_CAN; the missing-interface test covers it"),
    }
}

#[test]
fn a_missing_interface_is_reported_by_name() {
    let Err(e) = open_bus("hopper-none9") else {
        panic!("a nonexistent interface opened");
    };
    match kernel_has_can() {
        Err(_) => assert!(matches!(e, BusError::NoCanSupport(_)), "{e:?}"),
        Ok(()) => {
            assert!(matches!(e, BusError::NoSuchInterface { .. }), "{e:?}");
            assert!(e.to_string().contains("hopper-none9"), "{e}");
        }
    }
}
