//! Fuzz the CANSimple decoder and the candump parser with arbitrary bytes: neither may panic.
#![no_main]

use can_driver::candump::parse_line;
use can_driver::cansimple::{Decoder, NodeMap, NodeRole};
use can_driver::frame::CanFrame;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let Ok(map) = NodeMap::new(&[(1, NodeRole::Actuator), (2, NodeRole::LegEncoder), (3, NodeRole::BodyEncoder)]) else {
        return;
    };
    let mut decoder = Decoder::new(map);
    // 13 bytes per frame: id word (4), length (1), data (8).
    for chunk in bytes.chunks_exact(13) {
        let word = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
        let mut data = [0u8; 8];
        data.copy_from_slice(&chunk[5..13]);
        if let Ok(frame) = CanFrame::from_raw(word, usize::from(chunk[4] % 16), &data) {
            let _ = decoder.decode(&frame);
        }
    }
    if let Ok(text) = std::str::from_utf8(bytes) {
        let _ = parse_line(text);
    }
});
