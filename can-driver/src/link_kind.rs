//! What kind of network interface a SocketCAN name is, asked of the kernel (rtnetlink
//! RTM_GETLINK → IFLA_LINKINFO → IFLA_INFO_KIND), never guessed from the name.
//!
//! The launcher uses it to tell a virtual bus (`vcan`, where only software listens) from a bus
//! with drives on it: a real controller reports `can` (every driver built on the kernel's
//! `can-dev`: USB adapters, SPI MCP251x, PCIe boards, slcan), a tunnel `vxcan`. An interface
//! without IFLA_LINKINFO (a physical NIC, `lo`) has no kind: `Ok(None)`.
//!
//! One request on a fresh `NETLINK_ROUTE` socket with a 1 s receive timeout; no privilege
//! needed. The reply's parsing is [`kind_from_reply`], pure and unit-tested on byte buffers.

use std::io;

/// linux/netlink.h, linux/rtnetlink.h, linux/if_link.h (stable kernel ABI).
const NLMSG_ERROR: u16 = 2;
const NLM_F_REQUEST: u16 = 1;
const RTM_GETLINK: u16 = 18;
const RTM_NEWLINK: u16 = 16;
const IFLA_LINKINFO: u16 = 18;
const IFLA_INFO_KIND: u16 = 1;
/// The kernel flags nested attributes in the type's top bit; the type is the rest.
const NLA_TYPE_MASK: u16 = 0x3FFF;
const NLMSG_HDR_LEN: usize = 16;
const IFINFOMSG_LEN: usize = 16;
const RTA_HDR_LEN: usize = 4;
/// Sequence number of our one request (the reply echoes it).
const SEQ: u32 = 0x484F_5050;

/// The kernel's kind of interface `iface` (`"vcan"`, `"can"`, `"vxcan"`, …), `Ok(None)` if it
/// has none; `ErrorKind::NotFound` if there is no such interface.
#[cfg(target_os = "linux")]
pub fn link_kind(iface: &str) -> io::Result<Option<String>> {
    let index = if_index(iface)?;
    let reply = netlink_round_trip(&request(index))?;
    kind_from_reply(&reply)
}

#[cfg(not(target_os = "linux"))]
pub fn link_kind(iface: &str) -> io::Result<Option<String>> {
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        format!("{iface}: interface kinds are asked of Linux's rtnetlink"),
    ))
}

#[cfg(target_os = "linux")]
fn if_index(iface: &str) -> io::Result<i32> {
    let name = std::ffi::CString::new(iface)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "NUL in interface name"))?;
    // SAFETY: `name` is a valid NUL-terminated string for the duration of the call.
    let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
    if index == 0 {
        return Err(io::Error::new(
            io::ErrorKind::NotFound,
            format!("no network interface named {iface:?}"),
        ));
    }
    i32::try_from(index).map_err(|_| io::Error::other("interface index out of range"))
}

/// RTM_GETLINK for interface `index`: nlmsghdr + ifinfomsg, native byte order.
fn request(index: i32) -> [u8; NLMSG_HDR_LEN + IFINFOMSG_LEN] {
    let mut m = [0u8; NLMSG_HDR_LEN + IFINFOMSG_LEN];
    m[0..4].copy_from_slice(&((NLMSG_HDR_LEN + IFINFOMSG_LEN) as u32).to_ne_bytes());
    m[4..6].copy_from_slice(&RTM_GETLINK.to_ne_bytes());
    m[6..8].copy_from_slice(&NLM_F_REQUEST.to_ne_bytes());
    m[8..12].copy_from_slice(&SEQ.to_ne_bytes());
    // ifinfomsg: family AF_UNSPEC (0), pad, type 0, then the index.
    m[NLMSG_HDR_LEN + 4..NLMSG_HDR_LEN + 8].copy_from_slice(&index.to_ne_bytes());
    m
}

#[cfg(target_os = "linux")]
fn netlink_round_trip(req: &[u8]) -> io::Result<Vec<u8>> {
    use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
    // SAFETY: plain socket(2); the descriptor is owned by `fd` from here on.
    let raw = unsafe {
        libc::socket(
            libc::AF_NETLINK,
            libc::SOCK_RAW | libc::SOCK_CLOEXEC,
            libc::NETLINK_ROUTE,
        )
    };
    if raw < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `raw` is a fresh descriptor nobody else owns.
    let fd = unsafe { OwnedFd::from_raw_fd(raw) };
    let timeout = libc::timeval {
        tv_sec: 1,
        tv_usec: 0,
    };
    // SAFETY: `timeout` outlives the call and its size is passed.
    let rc = unsafe {
        libc::setsockopt(
            fd.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVTIMEO,
            (&timeout as *const libc::timeval).cast(),
            std::mem::size_of::<libc::timeval>() as libc::socklen_t,
        )
    };
    if rc < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `req` is valid for its length; send(2) to the kernel (the socket's default peer).
    let sent = unsafe { libc::send(fd.as_raw_fd(), req.as_ptr().cast(), req.len(), 0) };
    if sent < 0 {
        return Err(io::Error::last_os_error());
    }
    let mut buf = vec![0u8; 32 * 1024];
    // SAFETY: `buf` is valid for writes of its length.
    let got = unsafe { libc::recv(fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len(), 0) };
    if got < 0 {
        return Err(io::Error::last_os_error());
    }
    buf.truncate(got as usize);
    Ok(buf)
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_ne_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_ne_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn bad(what: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("rtnetlink reply: {what}"),
    )
}

/// The attributes in `b` as (type without the nested flag, payload); stops at a malformed one.
fn attrs(mut b: &[u8]) -> impl Iterator<Item = (u16, &[u8])> {
    std::iter::from_fn(move || {
        let len = usize::from(u16_at(b, 0)?);
        let ty = u16_at(b, 2)? & NLA_TYPE_MASK;
        if len < RTA_HDR_LEN || len > b.len() {
            return None;
        }
        let payload = &b[RTA_HDR_LEN..len];
        b = b.get(len.next_multiple_of(4)..).unwrap_or(&[]);
        Some((ty, payload))
    })
}

/// IFLA_INFO_KIND out of the reply to RTM_GETLINK: `Ok(None)` for an interface with no
/// IFLA_LINKINFO or no kind in it; an error for an NLMSG_ERROR reply (with the kernel's errno)
/// or a reply that is not a well-formed RTM_NEWLINK.
pub fn kind_from_reply(reply: &[u8]) -> io::Result<Option<String>> {
    let len = u32_at(reply, 0).ok_or_else(|| bad("shorter than a header"))? as usize;
    let ty = u16_at(reply, 4).ok_or_else(|| bad("shorter than a header"))?;
    if len < NLMSG_HDR_LEN || len > reply.len() {
        return Err(bad("length field out of range"));
    }
    if ty == NLMSG_ERROR {
        let errno = u32_at(reply, NLMSG_HDR_LEN).ok_or_else(|| bad("error without errno"))?;
        // The kernel sends −errno.
        return Err(io::Error::from_raw_os_error(
            (errno as i32).saturating_neg(),
        ));
    }
    if ty != RTM_NEWLINK {
        return Err(bad(&format!("message type {ty}, expected RTM_NEWLINK")));
    }
    let body = reply
        .get(NLMSG_HDR_LEN + IFINFOMSG_LEN..len)
        .ok_or_else(|| bad("no ifinfomsg"))?;
    let Some((_, info)) = attrs(body).find(|(t, _)| *t == IFLA_LINKINFO) else {
        return Ok(None);
    };
    Ok(attrs(info)
        .find(|(t, _)| *t == IFLA_INFO_KIND)
        .map(|(_, k)| {
            let k = k.split(|c| *c == 0).next().unwrap_or(k);
            String::from_utf8_lossy(k).into_owned()
        }))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    fn attr(ty: u16, payload: &[u8]) -> Vec<u8> {
        let mut a = Vec::new();
        a.extend_from_slice(&((RTA_HDR_LEN + payload.len()) as u16).to_ne_bytes());
        a.extend_from_slice(&ty.to_ne_bytes());
        a.extend_from_slice(payload);
        a.resize(a.len().next_multiple_of(4), 0);
        a
    }

    fn message(ty: u16, body: &[u8]) -> Vec<u8> {
        let mut m = vec![0u8; NLMSG_HDR_LEN];
        m[0..4].copy_from_slice(&((NLMSG_HDR_LEN + body.len()) as u32).to_ne_bytes());
        m[4..6].copy_from_slice(&ty.to_ne_bytes());
        m.extend_from_slice(body);
        m
    }

    /// An RTM_NEWLINK with an IFLA_IFNAME, then IFLA_LINKINFO { IFLA_INFO_KIND = kind }.
    fn newlink(kind: Option<&str>) -> Vec<u8> {
        let mut body = vec![0u8; IFINFOMSG_LEN];
        body.extend(attr(3, b"can0\0")); // IFLA_IFNAME
        if let Some(k) = kind {
            let mut kind = k.as_bytes().to_vec();
            kind.push(0);
            // Nested, as the kernel flags it (NLA_F_NESTED).
            body.extend(attr(IFLA_LINKINFO | 0x8000, &attr(IFLA_INFO_KIND, &kind)));
        }
        message(RTM_NEWLINK, &body)
    }

    #[test]
    fn the_kind_is_read_from_the_nested_link_info() {
        for k in ["vcan", "can", "vxcan"] {
            assert_eq!(
                kind_from_reply(&newlink(Some(k))).unwrap().as_deref(),
                Some(k)
            );
        }
        assert_eq!(kind_from_reply(&newlink(None)).unwrap(), None);
    }

    #[test]
    fn an_error_reply_gives_the_kernels_errno_and_garbage_is_refused() {
        let errno = (-libc::ENODEV).to_ne_bytes();
        let e = kind_from_reply(&message(NLMSG_ERROR, &errno)).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::ENODEV));
        assert!(kind_from_reply(&[1, 2, 3]).is_err());
        let mut short = newlink(Some("can"));
        short.truncate(20);
        assert!(kind_from_reply(&short).is_err());
        assert!(kind_from_reply(&message(RTM_GETLINK, &[0; 16])).is_err());
    }

    #[test]
    fn the_kernel_answers_for_loopback_and_refuses_a_missing_interface() {
        // `lo` exists on every Linux machine and has no link kind.
        assert_eq!(link_kind("lo").unwrap(), None);
        let e = link_kind("nosuchcan9").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        // Where an interface with a kind exists (this project's machines have ifb0; the VM has
        // vcan0), the kernel names it.
        for (iface, kind) in [("ifb0", "ifb"), ("vcan0", "vcan")] {
            if std::path::Path::new("/sys/class/net").join(iface).exists() {
                assert_eq!(link_kind(iface).unwrap().as_deref(), Some(kind), "{iface}");
            }
        }
    }
}
