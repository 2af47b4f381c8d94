//! Where a recording's channels go: the MCAP file always, and the live
//! view when one is served ([`Outputs`], one [`Sink`] fanning every
//! channel out to both).
//!
//! Every channel is declared on both, and every message written to both,
//! file first: the file holds everything whether or not a viewer is
//! connected, and a viewer that falls behind loses messages in the live
//! server, never in the file.

use crate::channel::{ChannelId, ChannelSpec, Sink, Stamp};
use crate::error::RecordError;
use crate::live::LiveServer;
use crate::writer::{McapWriter, WrittenFiles};

/// The file and the optional live view, as one sink.
#[derive(Debug)]
pub struct Outputs {
    file: McapWriter,
    live: Option<LiveServer>,
    /// The live server's id of each channel, in file channel order.
    live_ids: Vec<ChannelId>,
}

impl Outputs {
    /// The file, and the live view if `live` is given.
    pub fn new(file: McapWriter, live: Option<LiveServer>) -> Self {
        Self { file, live, live_ids: Vec::new() }
    }

    /// Flushes the file (see [`McapWriter::flush`]).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.file.flush()
    }

    /// Finishes the file and stops the live view.
    pub fn finish(self) -> Result<WrittenFiles, RecordError> {
        drop(self.live);
        self.file.finish()
    }
}

impl Sink for Outputs {
    type Error = RecordError;

    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<ChannelId, RecordError> {
        let id = self.file.add_channel(spec)?;
        if let Some(live) = &mut self.live {
            self.live_ids.push(live.add_channel(spec)?);
        }
        Ok(id)
    }

    fn write(&mut self, channel: ChannelId, stamp: Stamp, data: &[u8]) -> Result<(), RecordError> {
        self.file.write(channel, stamp, data)?;
        if let Some(live) = &mut self.live {
            let Some(&live_id) = self.live_ids.get(usize::from(channel.0)) else {
                return Err(RecordError::Invalid(format!("no live channel {}", channel.0)));
            };
            live.write(live_id, stamp, data)?;
        }
        Ok(())
    }
}
