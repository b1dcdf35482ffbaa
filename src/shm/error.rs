//! One error enum per failing shared-memory operation; each names the segment it concerns.

use std::fmt;
use std::io;

use nix::errno::Errno;

/// Creating a segment (`ControlSegment::create`, `NodeSegment::create`) failed.
#[derive(Debug)]
pub enum CreateError {
    /// A segment of that name exists: the run id is in use, or an old run was not cleaned up.
    AlreadyExists {
        segment: String,
    },
    PermissionDenied {
        segment: String,
    },
    /// The shared-memory filesystem has no room for the segment (check the size of `/dev/shm`;
    /// containers default to 64 MiB).
    NoSpace {
        segment: String,
        bytes: u64,
    },
    /// The requested layout is empty or its size does not fit in memory sizes.
    InvalidLayout {
        segment: String,
        reason: &'static str,
    },
    /// A system call failed; the half-made segment has been unlinked again.
    Os {
        segment: String,
        call: &'static str,
        errno: Errno,
    },
}

/// Mapping an existing segment for reading (`ControlView::attach`, `NodeView::attach`) failed.
/// Every check of the segment's contents that can fail has its own variant.
#[derive(Debug)]
pub enum AttachError {
    NotFound {
        segment: String,
    },
    PermissionDenied {
        segment: String,
    },
    /// The creator has not stored the layout version yet (or the file is still empty): retry.
    NotReady {
        segment: String,
    },
    /// The file is shorter than the layout needs.
    Truncated {
        segment: String,
        size: u64,
        needed: u64,
    },
    BadMagic {
        segment: String,
        found: u64,
    },
    /// The byte-order marker is not `0x01020304` as read here: written by a machine of the
    /// other byte order (`0x04030201`) or corrupt.
    ByteOrderMismatch {
        segment: String,
        found: u32,
    },
    VersionMismatch {
        segment: String,
        found: u32,
        expected: u32,
    },
    /// A size, offset or index field contradicts the layout or another field.
    Inconsistent {
        segment: String,
        detail: String,
    },
    Os {
        segment: String,
        call: &'static str,
        errno: Errno,
    },
}

/// Reading a node segment's header or snapshot (`NodeView::read_snapshot`,
/// `NodeView::header_info`) failed.
#[derive(Debug)]
pub enum ReadError {
    /// The worker has not completed a first `publish` yet.
    NoSnapshot { segment: String },
    /// The writer kept overwriting the buffer being copied for `tries` attempts.
    Contended { segment: String, tries: u32 },
    /// The file was shrunk after it was attached.
    Truncated {
        segment: String,
        size: u64,
        needed: u64,
    },
    /// A field read at read time (`latest`) is out of range.
    Corrupt { segment: String, detail: String },
    Os {
        segment: String,
        call: &'static str,
        errno: Errno,
    },
}

/// Publishing a snapshot (`NodeSegment::publish`, `NodeSegment::publish_with`) failed; the
/// previous snapshot stays the latest one.
#[derive(Debug)]
pub enum PublishError {
    /// The snapshot did not hold exactly `width * height * values_per_pixel` values.
    LengthMismatch {
        segment: String,
        expected: usize,
        found: usize,
    },
    /// Another thread of this process was publishing to the same segment at that moment.
    ConcurrentPublish { segment: String },
}

/// Removing segments (`unlink`, `unlink_run`) failed.
#[derive(Debug)]
pub enum UnlinkError {
    /// Scanning the shared-memory directory failed.
    List {
        dir: String,
        source: io::Error,
    },
    Unlink {
        segment: String,
        errno: Errno,
    },
}

/// Scanning the shared-memory directory (`list_runs`) failed.
#[derive(Debug)]
pub enum ListError {
    ReadDir { dir: String, source: io::Error },
}

/// A run id was not exactly 12 lowercase hexadecimal characters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ParseRunIdError {
    WrongLength { found: usize },
    NotLowercaseHex { found: char },
}

/// A node segment's state word holds no known `NodeState`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownNodeState(pub u32);

impl fmt::Display for CreateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::AlreadyExists { segment } => write!(
                f,
                "shared-memory segment {segment} already exists (run id in use, or a dead run \
                 not yet removed: see `imphoton inspect --gc`)"
            ),
            Self::PermissionDenied { segment } => {
                write!(f, "no permission to create shared-memory segment {segment}")
            }
            Self::NoSpace { segment, bytes } => write!(
                f,
                "no room for shared-memory segment {segment} of {bytes} bytes in /dev/shm \
                 (is the shm filesystem too small? containers default to 64 MiB)"
            ),
            Self::InvalidLayout { segment, reason } => {
                write!(f, "cannot create shared-memory segment {segment}: {reason}")
            }
            Self::Os {
                segment,
                call,
                errno,
            } => write!(
                f,
                "creating shared-memory segment {segment}: {call} failed: {}",
                errno.desc()
            ),
        }
    }
}

impl fmt::Display for AttachError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFound { segment } => write!(f, "shared-memory segment {segment} not found"),
            Self::PermissionDenied { segment } => {
                write!(f, "no permission to open shared-memory segment {segment}")
            }
            Self::NotReady { segment } => write!(
                f,
                "shared-memory segment {segment} is not ready (its creator has not finished)"
            ),
            Self::Truncated {
                segment,
                size,
                needed,
            } => write!(
                f,
                "shared-memory segment {segment} is truncated: {size} bytes, layout needs {needed}"
            ),
            Self::BadMagic { segment, found } => write!(
                f,
                "shared-memory segment {segment} is not an imphoton segment of this kind \
                 (magic {found:#018x})"
            ),
            Self::ByteOrderMismatch { segment, found } => write!(
                f,
                "shared-memory segment {segment} has byte-order marker {found:#010x}, \
                 expected 0x01020304"
            ),
            Self::VersionMismatch {
                segment,
                found,
                expected,
            } => write!(
                f,
                "shared-memory segment {segment} has layout version {found}, this build \
                 reads version {expected}"
            ),
            Self::Inconsistent { segment, detail } => {
                write!(
                    f,
                    "shared-memory segment {segment} is inconsistent: {detail}"
                )
            }
            Self::Os {
                segment,
                call,
                errno,
            } => write!(
                f,
                "attaching shared-memory segment {segment}: {call} failed: {}",
                errno.desc()
            ),
        }
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSnapshot { segment } => {
                write!(f, "shared-memory segment {segment} holds no snapshot yet")
            }
            Self::Contended { segment, tries } => write!(
                f,
                "snapshot in shared-memory segment {segment} was overwritten during each of \
                 {tries} copy attempts"
            ),
            Self::Truncated {
                segment,
                size,
                needed,
            } => write!(
                f,
                "shared-memory segment {segment} was truncated to {size} bytes after attach \
                 (layout needs {needed})"
            ),
            Self::Corrupt { segment, detail } => {
                write!(f, "shared-memory segment {segment} is corrupt: {detail}")
            }
            Self::Os {
                segment,
                call,
                errno,
            } => write!(
                f,
                "reading shared-memory segment {segment}: {call} failed: {}",
                errno.desc()
            ),
        }
    }
}

impl fmt::Display for PublishError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::LengthMismatch {
                segment,
                expected,
                found,
            } => write!(
                f,
                "snapshot for shared-memory segment {segment} has {found} values, the segment \
                 holds {expected}"
            ),
            Self::ConcurrentPublish { segment } => write!(
                f,
                "another thread was already publishing to shared-memory segment {segment}"
            ),
        }
    }
}

impl fmt::Display for UnlinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::List { dir, source } => write!(f, "listing {dir}: {source}"),
            Self::Unlink { segment, errno } => write!(
                f,
                "removing shared-memory segment {segment}: {}",
                errno.desc()
            ),
        }
    }
}

impl fmt::Display for ListError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ReadDir { dir, source } => write!(f, "listing {dir}: {source}"),
        }
    }
}

impl fmt::Display for ParseRunIdError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WrongLength { found } => write!(
                f,
                "run id must be 12 lowercase hexadecimal characters, got {found} characters"
            ),
            Self::NotLowercaseHex { found } => write!(
                f,
                "run id must be 12 lowercase hexadecimal characters, got {found:?}"
            ),
        }
    }
}

impl fmt::Display for UnknownNodeState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown node state {}", self.0)
    }
}

impl std::error::Error for CreateError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Os { errno, .. } => Some(errno),
            _ => None,
        }
    }
}

impl std::error::Error for AttachError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Os { errno, .. } => Some(errno),
            _ => None,
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Os { errno, .. } => Some(errno),
            _ => None,
        }
    }
}

impl std::error::Error for PublishError {}
impl std::error::Error for ParseRunIdError {}
impl std::error::Error for UnknownNodeState {}

impl std::error::Error for UnlinkError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::List { source, .. } => Some(source),
            Self::Unlink { errno, .. } => Some(errno),
        }
    }
}

impl std::error::Error for ListError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::ReadDir { source, .. } => Some(source),
        }
    }
}
