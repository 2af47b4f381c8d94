//! Why shard run folders could not be merged: each error names the file
//! or folder at fault.

use std::io;
use std::path::PathBuf;

use swarm_sim::run_folder::RunFolderError;

/// Why a merge was refused or failed.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// The input is not one deployment's shard run folders: a folder is
    /// missing, a file malformed, or the folders contradict the manifest or
    /// each other.
    #[error("{}: {message}", path.display())]
    BadInput {
        /// The file or folder at fault.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The shard folders named do not match the manifest's shards (one
    /// missing, unknown or named twice).
    #[error("{0}")]
    Shards(String),
    /// Reading a shard's file or writing the merged folder failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder involved.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// The merged folder could not be claimed or committed.
    #[error(transparent)]
    Folder(#[from] RunFolderError),
}

impl MergeError {
    /// Bad input at `path`.
    pub(super) fn bad(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::BadInput { path: path.into(), message: message.into() }
    }

    /// A filesystem error at `path`.
    pub(super) fn io(path: impl Into<PathBuf>) -> impl FnOnce(io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}
