//! The classic CAN frame every backend carries, with Linux's id-word flags so that capture and
//! replay lose nothing (extended ids, remote requests and error frames survive a round trip).

use thiserror::Error;

/// Extended (29-bit) frame format flag in the Linux `can_id` word.
pub const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// Remote transmission request flag in the Linux `can_id` word.
pub const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// Error frame flag in the Linux `can_id` word.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// The 11 bits of a standard id.
pub const CAN_SFF_MASK: u32 = 0x0000_07FF;
/// The 29 bits of an extended id (also the error class bits of an error frame).
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
/// Classic CAN carries at most 8 data bytes.
pub const CAN_MAX_LEN: usize = 8;

/// Why a frame could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum FrameError {
    #[error("standard CAN id 0x{0:X} does not fit in 11 bits (max 0x7FF)")]
    StandardIdTooLarge(u32),
    #[error("extended CAN id 0x{0:X} does not fit in 29 bits (max 0x1FFFFFFF)")]
    ExtendedIdTooLarge(u32),
    #[error("{0} data bytes given; classic CAN carries at most 8")]
    TooLong(usize),
    #[error("error frame class 0x{0:X} does not fit in 29 bits")]
    ErrorClassTooLarge(u32),
    #[error("can_id word 0x{0:08X} sets both the RTR and the error flag")]
    ConflictingFlags(u32),
}

/// What kind of frame this is; exactly one applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    Data,
    Remote,
    Error,
}

/// A classic CAN frame. Invariants (kept by the constructors): the id fits its format, `len <= 8`,
/// data bytes past `len` are zero, a remote frame's `len` is its requested DLC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanFrame {
    /// The Linux `can_id` word: id bits plus the EFF/RTR/ERR flags.
    id_word: u32,
    len: u8,
    data: [u8; CAN_MAX_LEN],
}

impl CanFrame {
    /// A data frame with an 11-bit id.
    pub fn new(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        if id > CAN_SFF_MASK {
            return Err(FrameError::StandardIdTooLarge(id));
        }
        Self::with_word(id, data)
    }

    /// A data frame with a 29-bit id.
    pub fn new_extended(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        if id > CAN_EFF_MASK {
            return Err(FrameError::ExtendedIdTooLarge(id));
        }
        Self::with_word(id | CAN_EFF_FLAG, data)
    }

    /// A remote request (no data) for `dlc` bytes.
    pub fn new_remote(id: u32, extended: bool, dlc: usize) -> Result<Self, FrameError> {
        let base = if extended {
            Self::new_extended(id, &[])?
        } else {
            Self::new(id, &[])?
        };
        if dlc > CAN_MAX_LEN {
            return Err(FrameError::TooLong(dlc));
        }
        Ok(Self {
            id_word: base.id_word | CAN_RTR_FLAG,
            len: dlc as u8,
            data: [0; CAN_MAX_LEN],
        })
    }

    /// An error frame as the Linux CAN stack reports it: class bits in the id, details in data.
    pub fn new_error(class: u32, data: &[u8]) -> Result<Self, FrameError> {
        if class > CAN_EFF_MASK {
            return Err(FrameError::ErrorClassTooLarge(class));
        }
        Self::with_word(class | CAN_ERR_FLAG, data)
    }

    /// From a raw Linux `can_id` word, length and data (as read from a socket or shared memory).
    pub fn from_raw(
        id_word: u32,
        len: usize,
        data: &[u8; CAN_MAX_LEN],
    ) -> Result<Self, FrameError> {
        if len > CAN_MAX_LEN {
            return Err(FrameError::TooLong(len));
        }
        let bits = id_word & CAN_EFF_MASK;
        if id_word & CAN_ERR_FLAG != 0 {
            if id_word & CAN_RTR_FLAG != 0 {
                return Err(FrameError::ConflictingFlags(id_word));
            }
            return Self::new_error(bits, &data[..len]);
        }
        let extended = id_word & CAN_EFF_FLAG != 0;
        if id_word & CAN_RTR_FLAG != 0 {
            return Self::new_remote(bits, extended, len);
        }
        if extended {
            Self::new_extended(bits, &data[..len])
        } else {
            Self::new(bits, &data[..len])
        }
    }

    fn with_word(id_word: u32, data: &[u8]) -> Result<Self, FrameError> {
        if data.len() > CAN_MAX_LEN {
            return Err(FrameError::TooLong(data.len()));
        }
        let mut buf = [0u8; CAN_MAX_LEN];
        buf[..data.len()].copy_from_slice(data);
        Ok(Self {
            id_word,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// The identifier (11 or 29 bits), or the error class bits of an error frame.
    pub fn id(&self) -> u32 {
        if self.is_extended() || self.is_error() {
            self.id_word & CAN_EFF_MASK
        } else {
            self.id_word & CAN_SFF_MASK
        }
    }

    /// The raw Linux `can_id` word with its flags.
    pub fn id_word(&self) -> u32 {
        self.id_word
    }

    pub fn is_extended(&self) -> bool {
        self.id_word & CAN_EFF_FLAG != 0 && !self.is_error()
    }

    pub fn is_remote(&self) -> bool {
        self.id_word & CAN_RTR_FLAG != 0
    }

    pub fn is_error(&self) -> bool {
        self.id_word & CAN_ERR_FLAG != 0
    }

    pub fn kind(&self) -> FrameKind {
        if self.is_error() {
            FrameKind::Error
        } else if self.is_remote() {
            FrameKind::Remote
        } else {
            FrameKind::Data
        }
    }

    /// The DLC: number of data bytes, or the requested length of a remote frame.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The payload (empty for a remote frame).
    pub fn data(&self) -> &[u8] {
        if self.is_remote() {
            &[]
        } else {
            &self.data[..self.len()]
        }
    }

    /// All 8 data bytes, zero past the payload (the layout on the wire of SocketCAN and shm).
    pub fn raw_data(&self) -> &[u8; CAN_MAX_LEN] {
        &self.data
    }
}

/// Up to `N` frames in sending order (one control cycle's or one emulator tick's), in a fixed
/// array: building and sending a batch allocates nothing.
#[derive(Debug, Clone, Copy)]
pub struct FrameBatch<const N: usize> {
    frames: [Option<CanFrame>; N],
    len: usize,
}

impl<const N: usize> Default for FrameBatch<N> {
    fn default() -> Self {
        FrameBatch {
            frames: [None; N],
            len: 0,
        }
    }
}

impl<const N: usize> FrameBatch<N> {
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends `f`; false (and `f` not kept) when the batch is full.
    pub fn push(&mut self, f: CanFrame) -> bool {
        let Some(slot) = self.frames.get_mut(self.len) else {
            return false;
        };
        *slot = Some(f);
        self.len += 1;
        true
    }

    pub fn frames(&self) -> impl Iterator<Item = &CanFrame> {
        self.frames[..self.len].iter().flatten()
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn a_frame_batch_keeps_its_order_and_refuses_past_its_capacity() {
        let mut b = FrameBatch::<2>::default();
        assert!(b.is_empty());
        let f = |id| CanFrame::new(id, &[]).unwrap();
        assert!(b.push(f(1)) && b.push(f(2)));
        assert!(!b.push(f(3)), "a third frame in a batch of two");
        let ids: Vec<u32> = b.frames().map(|x| x.id()).collect();
        assert_eq!((ids, b.len()), (vec![1, 2], 2));
        b.clear();
        assert!(b.is_empty() && b.frames().next().is_none());
    }

    #[test]
    fn constructors_enforce_the_id_width_and_length() {
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameError::StandardIdTooLarge(0x800))
        );
        assert_eq!(
            CanFrame::new_extended(0x2000_0000, &[]),
            Err(FrameError::ExtendedIdTooLarge(0x2000_0000))
        );
        assert_eq!(CanFrame::new(1, &[0; 9]), Err(FrameError::TooLong(9)));
        assert_eq!(
            CanFrame::new_remote(1, false, 9),
            Err(FrameError::TooLong(9))
        );
        let f = CanFrame::new(0x7FF, &[1, 2, 3]).unwrap();
        assert_eq!((f.id(), f.len(), f.data()), (0x7FF, 3, &[1u8, 2, 3][..]));
        assert_eq!(f.raw_data()[3..], [0; 5]);
    }

    #[test]
    fn raw_round_trip_keeps_every_flag() {
        let frames = [
            CanFrame::new(0x123, &[0xDE, 0xAD]).unwrap(),
            CanFrame::new_extended(0x1234_5678, &[1; 8]).unwrap(),
            CanFrame::new_remote(0x55, false, 5).unwrap(),
            CanFrame::new_remote(0x1_0000, true, 0).unwrap(),
            CanFrame::new_error(0x40, &[0; 8]).unwrap(),
        ];
        for f in frames {
            let back = CanFrame::from_raw(f.id_word(), f.len(), f.raw_data()).unwrap();
            assert_eq!(back, f);
        }
        assert_eq!(
            CanFrame::from_raw(CAN_ERR_FLAG | CAN_RTR_FLAG, 0, &[0; 8]),
            Err(FrameError::ConflictingFlags(CAN_ERR_FLAG | CAN_RTR_FLAG))
        );
        assert!(CanFrame::from_raw(0x800, 0, &[0; 8]).is_err());
    }
}
