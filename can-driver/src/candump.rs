//! can-utils' candump log format, `(1699999999.123456) vcan0 123#DEADBEEF`, both ways, so captures
//! move between this project and `candump -l` / `canplayer`.
//!
//! Frame syntax (can-utils `lib.c`): 3 hex digits for a standard id, 8 for an extended one or for
//! an error frame (the 8 digits then include the 0x20000000 error flag), `#`, then the data as hex
//! byte pairs (`.` between bytes is accepted on input), or `R` with an optional DLC digit for a
//! remote request. Anything after the frame, separated by whitespace, is a comment (`--decode`
//! writes `; …` there); canplayer ignores it too.

use crate::frame::{CAN_EFF_MASK, CAN_ERR_FLAG, CAN_MAX_LEN, CanFrame};
use std::fmt::Write as _;
use thiserror::Error;

/// One line of a capture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// Receive time, microseconds since the Unix epoch.
    pub t_us: u64,
    pub iface: String,
    pub frame: CanFrame,
}

/// A bad line in a capture file.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("line {line}: {reason}")]
pub struct LogParseError {
    pub line: usize,
    pub reason: String,
}

/// `123#DEADBEEF`, `12345678#R`, `20000040#0000000000000000`.
pub fn format_frame(frame: &CanFrame) -> String {
    let mut s = String::with_capacity(3 + 1 + 2 * CAN_MAX_LEN + 8);
    if frame.is_error() {
        let _ = write!(s, "{:08X}#", frame.id() | CAN_ERR_FLAG);
    } else if frame.is_extended() {
        let _ = write!(s, "{:08X}#", frame.id());
    } else {
        let _ = write!(s, "{:03X}#", frame.id());
    }
    if frame.is_remote() {
        s.push('R');
        if !frame.is_empty() {
            let _ = write!(s, "{:X}", frame.len());
        }
    } else {
        for b in frame.data() {
            let _ = write!(s, "{b:02X}");
        }
    }
    s
}

/// A whole log line, without the newline.
pub fn format_line(line: &LogLine) -> String {
    format!(
        "({:010}.{:06}) {} {}",
        line.t_us / 1_000_000,
        line.t_us % 1_000_000,
        line.iface,
        format_frame(&line.frame)
    )
}

/// Parses `123#DEADBEEF` and friends.
pub fn parse_frame(text: &str) -> Result<CanFrame, String> {
    if text.contains("##") {
        return Err(format!(
            "{text:?} is a CAN FD frame; only classic CAN is supported"
        ));
    }
    let Some((id_hex, rest)) = text.split_once('#') else {
        return Err(format!("{text:?} has no '#' between id and data"));
    };
    if !id_hex.chars().all(|c| c.is_ascii_hexdigit()) || !(id_hex.len() == 3 || id_hex.len() == 8) {
        return Err(format!(
            "id {id_hex:?} must be 3 (standard) or 8 (extended/error) hex digits"
        ));
    }
    let id = u32::from_str_radix(id_hex, 16).map_err(|e| format!("id {id_hex:?}: {e}"))?;
    if let Some(dlc) = rest.strip_prefix('R') {
        return parse_remote(id_hex.len(), id, dlc);
    }
    let data = parse_data(rest)?;
    if id_hex.len() == 3 {
        CanFrame::new(id, &data).map_err(|e| e.to_string())
    } else if id & CAN_ERR_FLAG != 0 {
        if id & !(CAN_ERR_FLAG | CAN_EFF_MASK) != 0 {
            return Err(format!(
                "error frame id {id_hex} sets flags other than 0x20000000"
            ));
        }
        CanFrame::new_error(id & CAN_EFF_MASK, &data).map_err(|e| e.to_string())
    } else {
        CanFrame::new_extended(id, &data).map_err(|e| e.to_string())
    }
}

fn parse_remote(id_digits: usize, id: u32, dlc: &str) -> Result<CanFrame, String> {
    let len = match dlc {
        "" => 0,
        d if d.len() == 1 && d.as_bytes()[0].is_ascii_digit() => {
            usize::from(d.as_bytes()[0] - b'0')
        }
        d => return Err(format!("remote frame DLC {d:?} must be one digit 0..8")),
    };
    if id_digits == 8 && id & CAN_ERR_FLAG != 0 {
        return Err("an error frame cannot be a remote request".into());
    }
    CanFrame::new_remote(id, id_digits == 8, len).map_err(|e| e.to_string())
}

fn parse_data(text: &str) -> Result<Vec<u8>, String> {
    if text.contains('_') {
        return Err("a DLC suffix '_' (len8_dlc) is not supported".into());
    }
    let digits: String = text.chars().filter(|&c| c != '.').collect();
    if let Some(bad) = digits.chars().find(|c| !c.is_ascii_hexdigit()) {
        return Err(format!(
            "data {text:?} holds {bad:?}, which is not a hex digit"
        ));
    }
    if !digits.len().is_multiple_of(2) {
        return Err(format!("data {text:?} has an odd number of hex digits"));
    }
    if digits.len() / 2 > CAN_MAX_LEN {
        return Err(format!("data {text:?} is longer than 8 bytes"));
    }
    (0..digits.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&digits[i..i + 2], 16).map_err(|e| e.to_string()))
        .collect()
}

fn parse_timestamp(text: &str) -> Result<u64, String> {
    let inner = text
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(|| {
            format!("timestamp {text:?} must be in parentheses, e.g. (1699999999.123456)")
        })?;
    let (secs, micros) = inner
        .split_once('.')
        .ok_or_else(|| format!("timestamp {text:?} needs seconds.microseconds"))?;
    let all_digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !all_digits(secs) || !all_digits(micros) || micros.len() != 6 {
        return Err(format!(
            "timestamp {text:?} must be digits with exactly 6 after the point"
        ));
    }
    let secs: u64 = secs
        .parse()
        .map_err(|_| format!("timestamp {text:?} is too large"))?;
    let micros: u64 = micros
        .parse()
        .map_err(|_| format!("timestamp {text:?} is malformed"))?;
    secs.checked_mul(1_000_000)
        .and_then(|s| s.checked_add(micros))
        .ok_or_else(|| format!("timestamp {text:?} is too large"))
}

/// Parses one log line (comments after the frame are allowed and dropped).
pub fn parse_line(text: &str) -> Result<LogLine, String> {
    let mut fields = text.split_whitespace();
    let (Some(ts), Some(iface), Some(frame)) = (fields.next(), fields.next(), fields.next()) else {
        return Err("expected `(seconds.micros) interface frame`".into());
    };
    if !text.starts_with('(') {
        return Err("the line must start with the timestamp's '('".into());
    }
    if let Some(extra) = fields.next()
        && !extra.starts_with(';')
    {
        return Err(format!(
            "unexpected {extra:?} after the frame (comments start with ';')"
        ));
    }
    Ok(LogLine {
        t_us: parse_timestamp(ts)?,
        iface: iface.to_string(),
        frame: parse_frame(frame).map_err(|e| format!("frame {frame:?}: {e}"))?,
    })
}

/// Parses a whole capture; blank lines are skipped, any other bad line is an error naming it.
pub fn parse_log(text: &str) -> Result<Vec<LogLine>, LogParseError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            parse_line(l).map_err(|reason| LogParseError {
                line: i + 1,
                reason,
            })
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn formats_as_candump_does() {
        let line = LogLine {
            t_us: 1_699_999_999_123_456,
            iface: "vcan0".into(),
            frame: CanFrame::new(0x123, &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap(),
        };
        assert_eq!(format_line(&line), "(1699999999.123456) vcan0 123#DEADBEEF");
        let early = LogLine {
            t_us: 5_000_001,
            ..line.clone()
        };
        assert_eq!(
            format_line(&early),
            "(0000000005.000001) vcan0 123#DEADBEEF"
        );
        assert_eq!(format_frame(&CanFrame::new(0x5, &[]).unwrap()), "005#");
        assert_eq!(
            format_frame(&CanFrame::new_extended(0x1234, &[1]).unwrap()),
            "00001234#01"
        );
        assert_eq!(
            format_frame(&CanFrame::new_remote(0x12, false, 5).unwrap()),
            "012#R5"
        );
        assert_eq!(
            format_frame(&CanFrame::new_remote(0x12, true, 0).unwrap()),
            "00000012#R"
        );
        assert_eq!(
            format_frame(&CanFrame::new_error(0x40, &[0; 8]).unwrap()),
            "20000040#0000000000000000"
        );
    }

    #[test]
    fn parse_inverts_format_for_every_kind_of_frame() {
        let frames = [
            CanFrame::new(0x7FF, &[0xFF; 8]).unwrap(),
            CanFrame::new(0, &[]).unwrap(),
            CanFrame::new_extended(0x1FFF_FFFF, &[0x12, 0x34]).unwrap(),
            CanFrame::new_remote(0x100, false, 8).unwrap(),
            CanFrame::new_remote(0x100, true, 0).unwrap(),
            CanFrame::new_error(0x004, &[0, 4, 0, 0, 0, 0, 0, 0]).unwrap(),
        ];
        for (i, frame) in frames.into_iter().enumerate() {
            let line = LogLine {
                t_us: 1_700_000_000_000_000 + i as u64 * 1234,
                iface: "can0".into(),
                frame,
            };
            assert_eq!(parse_line(&format_line(&line)).unwrap(), line);
        }
        let dotted = parse_frame("123#DE.AD.BE.EF").unwrap();
        assert_eq!(dotted.data(), [0xDE, 0xAD, 0xBE, 0xEF]);
        let commented = parse_line("(1.000000) x 001# ; a comment").unwrap();
        assert_eq!(commented.frame, CanFrame::new(1, &[]).unwrap());
    }

    #[test]
    fn bad_lines_name_the_line_and_the_problem() {
        let text = "(1.000000) vcan0 123#00\n\n(2.000000) vcan0 123#0\n";
        let err = parse_log(text).unwrap_err();
        assert_eq!(err.line, 3);
        assert!(err.reason.contains("odd number"), "{}", err.reason);
        for (bad, why) in [
            ("1.000000 vcan0 123#00", "timestamp"),
            ("(1.00) vcan0 123#00", "6 after the point"),
            ("(1.000000) vcan0", "expected"),
            ("(1.000000) vcan0 1234#00", "3 (standard) or 8"),
            ("(1.000000) vcan0 800#00", "11 bits"),
            ("(1.000000) vcan0 123#001122334455667788", "longer than 8"),
            ("(1.000000) vcan0 123#GG", "not a hex digit"),
            ("(1.000000) vcan0 123#aé0", "not a hex digit"),
            ("(1.000000) vcan0 123##100", "CAN FD"),
            ("(1.000000) vcan0 123#R9", "at most 8"),
            ("(1.000000) vcan0 123#00 junk", "comments start with"),
            ("(1.000000) vcan0 123", "no '#'"),
            ("(1.000000) vcan0 60000000#00", "other than"),
        ] {
            let e = parse_line(bad).unwrap_err();
            assert!(e.contains(why), "{bad:?}: {e}");
        }
    }
}
