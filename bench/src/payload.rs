//! The benchmark messages: a fixed [`BenchHeader`] then filler bytes, as
//! `#[repr(C)]` types of the sizes `--payloads` offers, and the dispatch
//! from a size to its type ([`with_payload`]).
//!
//! What it guarantees: every type is exactly its size (checked at compile
//! time), lives in shared memory as it is (zero copy), and its header has a
//! fixed little-endian form for zenoh ([`BenchHeader::to_bytes`]).

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use swarm_runtime::bus::Message;
use swarm_runtime::msg::{ByteChecked, ByteField};

/// Every benchmark message starts with this.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, PlacementDefault)]
#[type_name("swarm.BenchHeader.v1")]
pub struct BenchHeader {
    /// Sequence number; a pong echoes its ping's.
    pub seq: u64,
    /// Wall-clock send time of the ping (ns since the epoch; paced mode).
    pub sent_ns: u64,
    /// Wall-clock time the echoer received the ping (ns; paced mode).
    pub recv_ns: u64,
    /// [`FLAG_PING`], [`FLAG_HELLO`], [`FLAG_SWITCH`] or [`FLAG_STOP`].
    pub flags: u64,
}

/// An ordinary ping: echo it.
pub const FLAG_PING: u64 = 0;
/// A connection probe: echo it.
pub const FLAG_HELLO: u64 = 1;
/// Echo it, then continue on the other variant (runtime <-> raw).
pub const FLAG_SWITCH: u64 = 2;
/// Echo it, then exit.
pub const FLAG_STOP: u64 = 3;

/// How the echoer of the `local-predictive` path waited for a ping, carried
/// back in the upper bits of its pong's flags (the initiator counts hits
/// over exactly the measured pings): bit 8 a hit (taken while spinning in
/// its window), bits 16-39 the width of the window the ping was expected
/// in (µs, at most 2^24 - 1; 0 if none was).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WakeMark {
    /// Taken while spinning in its window.
    pub hit: bool,
    /// The window it was expected in (µs), if any.
    pub window_us: Option<u32>,
}

impl WakeMark {
    const HIT: u64 = 1 << 8;
    const WINDOW_SHIFT: u32 = 16;
    const WINDOW_MAX: u64 = (1 << 24) - 1;

    /// The flag bits of this mark (none of the control flags' bits).
    pub fn bits(self) -> u64 {
        let window = u64::from(self.window_us.unwrap_or(0)).min(Self::WINDOW_MAX);
        (u64::from(self.hit) * Self::HIT) | (window << Self::WINDOW_SHIFT)
    }

    /// The mark in a pong's `flags`.
    pub fn of(flags: u64) -> Self {
        let window = (flags >> Self::WINDOW_SHIFT) & Self::WINDOW_MAX;
        Self { hit: flags & Self::HIT != 0, window_us: (window > 0).then_some(window as u32) }
    }
}

/// A benchmark message type: [`BenchHeader`] plus bytes, `SIZE` bytes in all.
pub trait BenchPayload: Message + PlacementDefault {
    /// Size of the whole message in bytes.
    const SIZE: u32;
    /// The header.
    fn header(&self) -> &BenchHeader;
    /// The header, to write.
    fn header_mut(&mut self) -> &mut BenchHeader;
    /// The bytes after the header.
    fn data(&self) -> &[u8];
    /// The bytes after the header, to write.
    fn data_mut(&mut self) -> &mut [u8];
}

macro_rules! bench_payloads {
    ($($name:ident = $size:literal, $type_name:literal;)*) => {$(
        #[doc = concat!("A benchmark message of ", stringify!($size), " bytes in all.")]
        #[repr(C)]
        #[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
        #[type_name($type_name)]
        pub struct $name {
            /// The header.
            pub header: BenchHeader,
            /// Filler up to the message size (zeroed in place).
            pub data: [u8; $size - std::mem::size_of::<BenchHeader>()],
        }

        // SAFETY: a header of integers and filler bytes: every byte
        // pattern is a value, so there is nothing to check.
        #[allow(unsafe_code)]
        unsafe impl ByteChecked for $name {
            const BYTE_FIELDS: &'static [ByteField] = &[];
        }

        impl Message for $name {
            const KIND: &'static str = $type_name;
            const TYPE_NAME: &'static str = $type_name;
        }

        impl BenchPayload for $name {
            const SIZE: u32 = $size;
            fn header(&self) -> &BenchHeader {
                &self.header
            }
            fn header_mut(&mut self) -> &mut BenchHeader {
                &mut self.header
            }
            fn data(&self) -> &[u8] {
                &self.data
            }
            fn data_mut(&mut self) -> &mut [u8] {
                &mut self.data
            }
        }

        const _: () = assert!(std::mem::size_of::<$name>() == $size);
    )*};
}

bench_payloads! {
    Bench64 = 64, "swarm.Bench64.v1";
    Bench1K = 1024, "swarm.Bench1K.v1";
    Bench64K = 65536, "swarm.Bench64K.v1";
    Bench1M = 1048576, "swarm.Bench1M.v1";
    BenchState = 88, "swarm.BenchState.v1";
}

/// Size of [`BenchHeader`] on the wire.
pub const HEADER_BYTES: usize = 32;

impl BenchHeader {
    /// The header as it travels over zenoh: four little-endian `u64`s.
    pub fn to_bytes(&self) -> [u8; HEADER_BYTES] {
        let mut b = [0u8; HEADER_BYTES];
        for (i, v) in [self.seq, self.sent_ns, self.recv_ns, self.flags].into_iter().enumerate() {
            b[i * 8..i * 8 + 8].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// The inverse of [`BenchHeader::to_bytes`], from the start of `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let word =
            |i: usize| Some(u64::from_le_bytes(bytes.get(i * 8..i * 8 + 8)?.try_into().ok()?));
        Some(Self { seq: word(0)?, sent_ns: word(1)?, recv_ns: word(2)?, flags: word(3)? })
    }
}

/// The payload sizes `--payloads` accepts.
pub const PAYLOAD_SIZES: [u32; 4] = [64, 1024, 65536, 1048576];

/// Calls `$f::<P>($args)` with the payload type of size `$size`.
macro_rules! with_payload {
    ($size:expr, $f:ident($($args:expr),*)) => {
        match $size {
            64 => $f::<$crate::payload::Bench64>($($args),*),
            1024 => $f::<$crate::payload::Bench1K>($($args),*),
            65536 => $f::<$crate::payload::Bench64K>($($args),*),
            1048576 => $f::<$crate::payload::Bench1M>($($args),*),
            other => Err($crate::error::BenchError::BadInput(format!(
                "payload size {other}: supported sizes are 64, 1024, 65536, 1048576"
            ))),
        }
    };
}
pub(crate) use with_payload;

/// `1048576` -> `1 MiB`, `64` -> `64 B`.
pub fn human_size(bytes: u32) -> String {
    match bytes {
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        b if b >= 1 << 10 && b % (1 << 10) == 0 => format!("{} KiB", b >> 10),
        b => format!("{b} B"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wake_mark_survives_its_bits_and_leaves_the_control_flags_alone() {
        for mark in [
            WakeMark::default(),
            WakeMark { hit: true, window_us: Some(37) },
            WakeMark { hit: false, window_us: Some((1 << 24) - 1) },
        ] {
            for control in [FLAG_PING, FLAG_HELLO, FLAG_SWITCH, FLAG_STOP] {
                let flags = control | mark.bits();
                assert_eq!(WakeMark::of(flags), mark);
                assert_eq!(flags & 0xff, control);
            }
        }
        let wide = WakeMark { hit: true, window_us: Some(u32::MAX) };
        assert_eq!(WakeMark::of(wide.bits()).window_us, Some((1 << 24) - 1));
    }

    #[test]
    fn payload_sizes_are_exact() {
        assert_eq!(std::mem::size_of::<BenchHeader>(), 32);
        assert_eq!(std::mem::size_of::<Bench64>() as u32, Bench64::SIZE);
        assert_eq!(std::mem::size_of::<Bench1M>() as u32, Bench1M::SIZE);
        assert_eq!(human_size(1048576), "1 MiB");
        assert_eq!(human_size(65536), "64 KiB");
        assert_eq!(human_size(64), "64 B");
        let h = BenchHeader { seq: 1, sent_ns: 2, recv_ns: 3, flags: u64::MAX };
        assert_eq!(BenchHeader::from_bytes(&h.to_bytes()), Some(h));
        assert_eq!(BenchHeader::from_bytes(&[0; 31]), None);
    }
}
