//! What the diagnostic commands (`tap`, `log`, `replay`, `cmd`) share: attaching to hopper's
//! iceoryx2 channels without ever creating or reconfiguring them ([`ipc`]), the JSON form of
//! every payload used by `tap --json` and the MCAP recordings ([`json`]), and reading a
//! recording back ([`recording`]).

pub mod daemon_config;
pub mod ipc;
pub mod json;
pub mod recording;
pub mod timeline;
