//! The MCAP file side of a recording: [`McapWriter`], a [`Sink`] writing
//! zstd-compressed chunks, split into several files past a size.
//!
//! What it guarantees:
//!
//! * **At most about a second is lost to a crash.** A chunk is finished and
//!   flushed to the file once it holds a second of log time
//!   ([`FLUSH_INTERVAL_NS`]), and [`McapWriter::flush`] does it on demand
//!   (the recorder calls it on its timer when messages stop), so a reader of
//!   a file cut short by SIGKILL finds every message but the last second's.
//! * **Every file stands alone.** With a split size, a file that has grown
//!   past it is finished (footer, summary) and the next one starts with the
//!   same metadata records, schemas and channels: `run.mcap`,
//!   `run-001.mcap`, `run-002.mcap`, ... The size is checked when a chunk
//!   is flushed, so a file exceeds the split size by at most one chunk.
//! * **No allocation per message**: messages go straight into the current
//!   chunk's compressor.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use mcap::records::MessageHeader;

use crate::channel::{ChannelId, ChannelSpec, Sink, Stamp};
use crate::error::RecordError;

/// Longest stretch of log time one chunk holds before it is flushed (1 s).
pub const FLUSH_INTERVAL_NS: u64 = 1_000_000_000;

/// zstd level of the chunks: 1, zstd's fastest standard level. Recording 64
/// robots at 100 Hz (the lanes scenario of `swarm bench scale`), zstd was a
/// quarter of the recorder's profile at zstd's default level 3 and an eighth
/// at level 1, for a file 1 % larger.
const ZSTD_LEVEL: u32 = 1;

/// MCAP profile written into each file's header.
const PROFILE: &str = "swarm";

/// What [`McapWriter::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrittenFiles {
    /// The files, in order (the first is the path the writer was created with).
    pub files: Vec<PathBuf>,
    /// Their total size in bytes.
    pub bytes: u64,
}

/// An MCAP recording on disk, possibly split into several files.
pub struct McapWriter {
    first: PathBuf,
    files: Vec<PathBuf>,
    writer: mcap::Writer<Counted>,
    /// Size of the current file so far (the furthest byte written).
    size: Arc<AtomicU64>,
    /// Bytes of the files already finished.
    finished_bytes: u64,
    split_size: Option<u64>,
    metadata: Vec<mcap::records::Metadata>,
    /// Every channel declared, in [`ChannelId`] order.
    channels: Vec<ChannelSpec>,
    /// The current file's MCAP channel id of each [`ChannelId`].
    ids: Vec<u16>,
    /// Log time of the first message of the chunk being written.
    chunk_start_ns: Option<u64>,
}

impl std::fmt::Debug for McapWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapWriter")
            .field("files", &self.files)
            .field("channels", &self.channels.len())
            .finish_non_exhaustive()
    }
}

impl McapWriter {
    /// Creates `path` (replacing a file there) with the metadata records
    /// `metadata`; past `split_size` bytes the recording continues in a new
    /// file (see the module docs).
    pub fn create(
        path: &Path,
        metadata: Vec<mcap::records::Metadata>,
        split_size: Option<u64>,
    ) -> Result<Self, RecordError> {
        let (writer, size) = open_file(path, &metadata)?;
        Ok(Self {
            first: path.to_owned(),
            files: vec![path.to_owned()],
            writer,
            size,
            finished_bytes: 0,
            split_size,
            metadata,
            channels: Vec::new(),
            ids: Vec::new(),
            chunk_start_ns: None,
        })
    }

    /// Continues the recording whose first file is `first` after its
    /// recorder died: the files that exist (the last one maybe cut short)
    /// stay as they are, and this writer writes the next split file, then
    /// splits on from there. The written files it reports include the
    /// earlier ones.
    pub fn continue_after(
        first: &Path,
        metadata: Vec<mcap::records::Metadata>,
        split_size: Option<u64>,
    ) -> Result<Self, RecordError> {
        let earlier = existing_files(first);
        let path = split_path(first, earlier.len());
        let mut writer = Self::create(&path, metadata, split_size)?;
        writer.finished_bytes = earlier.iter().map(|f| f.metadata().map_or(0, |m| m.len())).sum();
        writer.first = first.to_owned();
        writer.files = earlier;
        writer.files.push(path);
        Ok(writer)
    }

    /// The recording's files so far, the one being written last.
    pub fn written_files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The file being written.
    pub fn current_path(&self) -> &Path {
        self.files.last().map_or(self.first.as_path(), PathBuf::as_path)
    }

    /// Finishes the current chunk and flushes it to the file, so a reader
    /// of the file finds every message written so far; then starts the
    /// next file if this one is past the split size.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let path = self.current_path().to_owned();
        self.writer.flush().map_err(|source| RecordError::Mcap { path, source })?;
        self.chunk_start_ns = None;
        if self.split_size.is_some_and(|limit| self.size.load(Ordering::Relaxed) >= limit) {
            self.next_file()?;
        }
        Ok(())
    }

    /// Finishes the last file (footer and summary) and says what was written.
    pub fn finish(mut self) -> Result<WrittenFiles, RecordError> {
        let path = self.current_path().to_owned();
        self.writer.finish().map_err(|source| RecordError::Mcap { path: path.clone(), source })?;
        let bytes = self.finished_bytes + self.size.load(Ordering::Relaxed);
        Ok(WrittenFiles { files: self.files, bytes })
    }

    /// Finishes the current file and continues in the next one, with the
    /// same metadata and channels.
    fn next_file(&mut self) -> Result<(), RecordError> {
        let path = split_path(&self.first, self.files.len());
        let (writer, size) = open_file(&path, &self.metadata)?;
        let mut old = std::mem::replace(&mut self.writer, writer);
        let old_path = self.current_path().to_owned();
        old.finish().map_err(|source| RecordError::Mcap { path: old_path, source })?;
        drop(old);
        self.finished_bytes += self.size.load(Ordering::Relaxed);
        self.size = size;
        let mut ids = Vec::with_capacity(self.channels.len());
        for spec in &self.channels {
            ids.push(add_to(&mut self.writer, spec, &path)?);
        }
        self.ids = ids;
        self.files.push(path);
        Ok(())
    }
}

impl Sink for McapWriter {
    type Error = RecordError;

    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<ChannelId, RecordError> {
        let index = u16::try_from(self.channels.len())
            .map_err(|_| RecordError::Invalid("more than 65535 channels".into()))?;
        let path = self.current_path().to_owned();
        let id = add_to(&mut self.writer, spec, &path)?;
        self.channels.push(spec.clone());
        self.ids.push(id);
        Ok(ChannelId(index))
    }

    fn write(&mut self, channel: ChannelId, stamp: Stamp, data: &[u8]) -> Result<(), RecordError> {
        let Some(&channel_id) = self.ids.get(usize::from(channel.0)) else {
            return Err(RecordError::Invalid(format!("no channel {}", channel.0)));
        };
        let header = MessageHeader {
            channel_id,
            sequence: stamp.sequence,
            log_time: stamp.log_time_ns,
            publish_time: stamp.publish_time_ns,
        };
        if let Err(source) = self.writer.write_to_known_channel(&header, data) {
            return Err(RecordError::Mcap { path: self.current_path().to_owned(), source });
        }
        let start = *self.chunk_start_ns.get_or_insert(stamp.log_time_ns);
        if stamp.log_time_ns.saturating_sub(start) >= FLUSH_INTERVAL_NS {
            self.flush()?;
        }
        Ok(())
    }
}

/// Declares `spec`'s schema and channel in `writer`.
fn add_to(
    writer: &mut mcap::Writer<Counted>,
    spec: &ChannelSpec,
    path: &Path,
) -> Result<u16, RecordError> {
    let mcap_error = |source| RecordError::Mcap { path: path.to_owned(), source };
    let schema = writer
        .add_schema(&spec.schema.name, spec.schema.encoding, &spec.schema.data)
        .map_err(mcap_error)?;
    writer
        .add_channel(schema, &spec.topic, spec.message_encoding, &BTreeMap::new())
        .map_err(mcap_error)
}

/// The files of the recording whose first file is `first` that exist, in
/// order: `first` and each split file after it, up to the first missing.
pub fn existing_files(first: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    while let Some(next) = Some(split_path(first, files.len())).filter(|p| p.exists()) {
        files.push(next);
    }
    files
}

/// The `index`-th file of a recording whose first file is `first`:
/// `run.mcap`, `run-001.mcap`, `run-002.mcap`, ...
pub fn split_path(first: &Path, index: usize) -> PathBuf {
    if index == 0 {
        return first.to_owned();
    }
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match first.extension() {
        Some(ext) => format!("{stem}-{index:03}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{index:03}"),
    };
    first.with_file_name(name)
}

/// Creates the MCAP file `path` with its metadata records.
fn open_file(
    path: &Path,
    metadata: &[mcap::records::Metadata],
) -> Result<(mcap::Writer<Counted>, Arc<AtomicU64>), RecordError> {
    let file =
        File::create(path).map_err(|source| RecordError::Io { path: path.to_owned(), source })?;
    let size = Arc::new(AtomicU64::new(0));
    let counted =
        Counted { inner: BufWriter::with_capacity(1 << 16, file), pos: 0, size: size.clone() };
    let mcap_error = |source| RecordError::Mcap { path: path.to_owned(), source };
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(ZSTD_LEVEL)
        .compression_threads(0)
        .profile(PROFILE)
        .create(counted)
        .map_err(mcap_error)?;
    for record in metadata {
        writer.write_metadata(record).map_err(mcap_error)?;
    }
    Ok((writer, size))
}

/// A buffered file that remembers how far it has been written (the MCAP
/// writer seeks back to fill in chunk headers, so the furthest position,
/// not the current one, is the file's size).
struct Counted {
    inner: BufWriter<File>,
    pos: u64,
    size: Arc<AtomicU64>,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.size.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for Counted {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(to)?;
        Ok(self.pos)
    }
}
