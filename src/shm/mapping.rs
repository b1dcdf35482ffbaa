//! The one place that calls `shm_open`, `ftruncate`, `mmap` and `munmap`, and the bounds-checked
//! way from a mapping's bytes to typed views of its atomics.

use std::marker::PhantomData;
use std::mem::{align_of, size_of};
use std::num::NonZeroUsize;
use std::os::fd::OwnedFd;
use std::ptr::NonNull;
use std::sync::atomic::Ordering::Relaxed;

use nix::errno::Errno;
use nix::fcntl::{OFlag, posix_fallocate};
use nix::sys::mman::{MapFlags, ProtFlags, mmap, munmap, shm_open, shm_unlink};
use nix::sys::stat::{Mode, fchmod, fstat};
use nix::unistd::ftruncate;

use super::error::{AttachError, CreateError, ReadError};
use super::layout::{BYTE_ORDER_MARK, Prefix, SharedPlain, load_acquire_u32};

/// A `MAP_SHARED` mapping of a whole POSIX shm object, unmapped on drop (never unlinked).
pub(super) struct Mapping {
    base: NonNull<u8>,
    len: usize,
    /// Kept open so readers can `fstat` the object again before trusting its length.
    fd: OwnedFd,
    name: String,
}

// SAFETY: the mapping is plain memory that this type only exposes as `SharedPlain` (atomic)
// views, which are `Sync`; the pointer is not tied to the creating thread, and `munmap` may be
// called from any thread.
unsafe impl Send for Mapping {}
// SAFETY: as above; `&Mapping` hands out only shared references to atomics.
unsafe impl Sync for Mapping {}

fn owner_only() -> Mode {
    Mode::S_IRUSR | Mode::S_IWUSR
}

impl Mapping {
    /// Creates `name` exclusively with mode 0600, sizes it to `len` zero bytes, reserves its
    /// memory and maps it read-write. On any failure after `shm_open` the new name is unlinked again, so a failed
    /// create leaves nothing behind.
    pub(super) fn create(name: &str, len: usize) -> Result<Mapping, CreateError> {
        let segment = || name.to_string();
        let Some(nonzero_len) = NonZeroUsize::new(len) else {
            return Err(CreateError::InvalidLayout {
                segment: segment(),
                reason: "segment size is zero",
            });
        };
        let Ok(file_len) = libc::off_t::try_from(len) else {
            return Err(CreateError::InvalidLayout {
                segment: segment(),
                reason: "segment size does not fit in off_t",
            });
        };
        let fd = shm_open(
            name,
            OFlag::O_CREAT | OFlag::O_EXCL | OFlag::O_RDWR,
            owner_only(),
        )
        .map_err(|errno| match errno {
            Errno::EEXIST => CreateError::AlreadyExists { segment: segment() },
            Errno::EACCES | Errno::EPERM => CreateError::PermissionDenied { segment: segment() },
            errno => CreateError::Os {
                segment: segment(),
                call: "shm_open",
                errno,
            },
        })?;
        let unlink_on_failure = |call: &'static str, errno: Errno| {
            // Best effort: the name is ours (O_EXCL), and the original error is the one to report.
            let _ = shm_unlink(name);
            CreateError::Os {
                segment: segment(),
                call,
                errno,
            }
        };
        // The umask may have cleared bits of the requested mode; make it exactly 0600.
        fchmod(&fd, owner_only()).map_err(|e| unlink_on_failure("fchmod", e))?;
        ftruncate(&fd, file_len).map_err(|e| unlink_on_failure("ftruncate", e))?;
        // tmpfs objects are sparse: without reserving the pages now, a full /dev/shm (64 MiB by
        // default in containers) would surface as SIGBUS at the first write to a missing page,
        // mid-render. Reserving them turns that into a clean error here.
        posix_fallocate(&fd, 0, file_len).map_err(|errno| {
            let _ = shm_unlink(name);
            match errno {
                Errno::ENOSPC => CreateError::NoSpace {
                    segment: segment(),
                    bytes: len as u64,
                },
                errno => CreateError::Os {
                    segment: segment(),
                    call: "posix_fallocate",
                    errno,
                },
            }
        })?;
        // The creator writes all of it (a node writes both snapshot buffers): its page tables
        // are filled now rather than fault by fault in its final snapshot, which a node of
        // one CPU copies on the render's longest path (4K, two nodes: 0.1 s sooner).
        // SAFETY: a fresh shared mapping of an object we just sized to `len`; the kernel picks
        // the address, so no existing memory is replaced.
        let base = unsafe {
            mmap(
                None,
                nonzero_len,
                ProtFlags::PROT_READ | ProtFlags::PROT_WRITE,
                MapFlags::MAP_SHARED | MapFlags::MAP_POPULATE,
                &fd,
                0,
            )
        }
        .map_err(|e| unlink_on_failure("mmap", e))?;
        Ok(Mapping {
            base: base.cast(),
            len,
            fd,
            name: name.to_string(),
        })
    }

    /// Opens `name` read-only and maps all of it `PROT_READ`. An empty object is reported as
    /// not ready: that is the state between its creator's `shm_open` and `ftruncate`.
    pub(super) fn open_read_only(name: &str) -> Result<Mapping, AttachError> {
        let segment = || name.to_string();
        let fd = shm_open(name, OFlag::O_RDONLY, Mode::empty()).map_err(|errno| match errno {
            Errno::ENOENT => AttachError::NotFound { segment: segment() },
            Errno::EACCES | Errno::EPERM => AttachError::PermissionDenied { segment: segment() },
            errno => AttachError::Os {
                segment: segment(),
                call: "shm_open",
                errno,
            },
        })?;
        let size = fstat(&fd)
            .map_err(|errno| AttachError::Os {
                segment: segment(),
                call: "fstat",
                errno,
            })?
            .st_size;
        let len = usize::try_from(size).map_err(|_| AttachError::Inconsistent {
            segment: segment(),
            detail: format!("file size {size} is not addressable"),
        })?;
        let Some(nonzero_len) = NonZeroUsize::new(len) else {
            return Err(AttachError::NotReady { segment: segment() });
        };
        // SAFETY: a fresh read-only shared mapping at a kernel-chosen address; its length is the
        // object's current size, so every byte of it is backed when we map.
        let base = unsafe {
            mmap(
                None,
                nonzero_len,
                ProtFlags::PROT_READ,
                MapFlags::MAP_SHARED,
                &fd,
                0,
            )
        }
        .map_err(|errno| AttachError::Os {
            segment: segment(),
            call: "mmap",
            errno,
        })?;
        Ok(Mapping {
            base: base.cast(),
            len,
            fd,
            name: name.to_string(),
        })
    }

    pub(super) fn name(&self) -> &str {
        &self.name
    }

    /// The object's size now, which another process may have changed since we mapped it.
    pub(super) fn current_file_size(&self) -> Result<u64, Errno> {
        let size = fstat(&self.fd)?.st_size;
        // A negative size cannot happen; reading it as 0 makes every later check fail safely.
        Ok(u64::try_from(size).unwrap_or(0))
    }

    /// Before touching mapped bytes at read time: a file shrunk below `needed` would turn
    /// reads of the missing pages into SIGBUS. (Shrinking *during* a read cannot be caught;
    /// only the segment's owner, a process of the same user, could do that.)
    pub(super) fn check_still_covers(&self, needed: u64) -> Result<(), ReadError> {
        let size = self.current_file_size().map_err(|errno| ReadError::Os {
            segment: self.name.clone(),
            call: "fstat",
            errno,
        })?;
        if size < needed {
            return Err(ReadError::Truncated {
                segment: self.name.clone(),
                size,
                needed,
            });
        }
        Ok(())
    }

    /// Checks the common prefix in the order a reader must: length, ready flag (version, read
    /// with acquire so every field the creator wrote before it is visible), magic, byte order,
    /// version, header size, total size. Returns the total size, which is then known to be
    /// at least `header_size` and at most the mapped length.
    pub(super) fn check_prefix(
        &self,
        magic: u64,
        version: u32,
        header_size: usize,
    ) -> Result<u64, AttachError> {
        let segment = || self.name.clone();
        let mapped = self.len as u64;
        let prefix = self.get::<Prefix>(0).ok_or(AttachError::Truncated {
            segment: segment(),
            size: mapped,
            needed: size_of::<Prefix>() as u64,
        })?;
        // SYNC POINT: pairs with the creator's Release store of `version`.
        let found_version = load_acquire_u32(&prefix.version);
        if found_version == 0 {
            return Err(AttachError::NotReady { segment: segment() });
        }
        let found_magic = prefix.magic.load(Relaxed);
        if found_magic != magic {
            return Err(AttachError::BadMagic {
                segment: segment(),
                found: found_magic,
            });
        }
        let found_order = prefix.byte_order.load(Relaxed);
        if found_order != BYTE_ORDER_MARK {
            return Err(AttachError::ByteOrderMismatch {
                segment: segment(),
                found: found_order,
            });
        }
        if found_version != version {
            return Err(AttachError::VersionMismatch {
                segment: segment(),
                found: found_version,
                expected: version,
            });
        }
        if self.len < header_size {
            return Err(AttachError::Truncated {
                segment: segment(),
                size: mapped,
                needed: header_size as u64,
            });
        }
        let found_header_size = prefix.header_size.load(Relaxed);
        if found_header_size as usize != header_size {
            return Err(AttachError::Inconsistent {
                segment: segment(),
                detail: format!("header size {found_header_size}, layout has {header_size}"),
            });
        }
        let total_size = prefix.total_size.load(Relaxed);
        if total_size < header_size as u64 {
            return Err(AttachError::Inconsistent {
                segment: segment(),
                detail: format!("total size {total_size} is smaller than the header"),
            });
        }
        if total_size > mapped {
            return Err(AttachError::Truncated {
                segment: segment(),
                size: mapped,
                needed: total_size,
            });
        }
        Ok(total_size)
    }

    /// A typed view of the bytes at `offset`; `None` if they are out of bounds or misaligned.
    pub(super) fn get<T: SharedPlain>(&self, offset: usize) -> Option<&T> {
        self.slice::<T>(offset, 1).map(|one| &one[0])
    }

    /// `count` consecutive `T` at `offset`; `None` if out of bounds or misaligned.
    pub(super) fn slice<T: SharedPlain>(&self, offset: usize, count: usize) -> Option<&[T]> {
        let bytes = count.checked_mul(size_of::<T>())?;
        let end = offset.checked_add(bytes)?;
        if end > self.len {
            return None;
        }
        // SAFETY: `offset <= end <= len`, so the pointer stays inside the mapping.
        let start = unsafe { self.base.as_ptr().add(offset) };
        if start.align_offset(align_of::<T>()) != 0 {
            return None;
        }
        // SAFETY: the range [offset, end) lies inside our live mapping (checked above) and is
        // aligned for `T`. `T: SharedPlain` is valid for every bit pattern and consists of
        // atomics only, so shared references to it stay sound while other processes (or
        // threads) change the bytes. The borrow of `self` keeps the mapping alive.
        Some(unsafe { std::slice::from_raw_parts(start.cast::<T>(), count) })
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: `base`/`len` are exactly what mmap returned, and every view into the mapping
        // borrows `self`, so none outlives it. A failure cannot be acted on in drop.
        let _ = unsafe { munmap(self.base.cast(), self.len) };
    }
}

/// A mapping known to be at least one `H` long, so its header can be borrowed without checks.
pub(super) struct Segment<H: SharedPlain> {
    map: Mapping,
    _header: PhantomData<H>,
}

impl<H: SharedPlain> Segment<H> {
    /// Creates the object `name` of `len` bytes (at least one `H`), all zero.
    pub(super) fn create(name: &str, len: usize) -> Result<Segment<H>, CreateError> {
        if len < size_of::<H>() {
            return Err(CreateError::InvalidLayout {
                segment: name.to_string(),
                reason: "segment is smaller than its header",
            });
        }
        let map = Mapping::create(name, len)?;
        Ok(Segment {
            map,
            _header: PhantomData,
        })
    }

    /// Maps `name` read-only and checks its prefix against `magic` and `version` with a header
    /// of exactly `size_of::<H>()` bytes. Returns the segment and its checked total size.
    pub(super) fn attach(
        name: &str,
        magic: u64,
        version: u32,
    ) -> Result<(Segment<H>, u64), AttachError> {
        let map = Mapping::open_read_only(name)?;
        let total_size = map.check_prefix(magic, version, size_of::<H>())?;
        Ok((
            Segment {
                map,
                _header: PhantomData,
            },
            total_size,
        ))
    }

    pub(super) fn header(&self) -> &H {
        // SAFETY: both constructors ensure the mapping is at least `size_of::<H>()` bytes, and
        // mmap returns page-aligned memory, which satisfies `align_of::<H>()` (8). `H:
        // SharedPlain` makes a shared reference sound while other processes change the bytes;
        // the borrow of `self` keeps the mapping alive.
        unsafe { &*self.map.base.as_ptr().cast::<H>() }
    }

    pub(super) fn mapping(&self) -> &Mapping {
        &self.map
    }

    pub(super) fn name(&self) -> &str {
        self.map.name()
    }
}

/// Removes a segment name; its memory lives on until every mapping of it is gone. A name that
/// is already gone counts as removed.
pub(super) fn unlink_name(name: &str) -> Result<(), Errno> {
    match shm_unlink(name) {
        Ok(()) | Err(Errno::ENOENT) => Ok(()),
        Err(errno) => Err(errno),
    }
}
