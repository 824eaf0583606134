//! What the diagnostic commands (`tap`, `log`, `replay`, `cmd`, `foxglove`) share: attaching to
//! hopper's iceoryx2 channels without ever creating or reconfiguring them ([`ipc`]), the JSON
//! form of every payload used by `tap --json`, the MCAP recordings and the Foxglove live view
//! ([`json`]), receiving and encoding the channels as the recordings carry them ([`feed`]), and
//! reading a recording back ([`recording`]).

pub mod daemon_config;
pub mod feed;
pub mod ipc;
pub mod json;
pub mod recording;
pub mod timeline;
