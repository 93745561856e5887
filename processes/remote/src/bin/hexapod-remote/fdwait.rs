//! Lets a WaitSet wake on a file descriptor (a serial port, the terminal): iceoryx2's WaitSet
//! attaches anything that is `SynchronousMultiplexing`, which is a file descriptor underneath.
//! So serial bytes wake the loop the moment they arrive, and nothing polls or sleeps.

use std::os::fd::RawFd;

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// A borrowed file descriptor the WaitSet can wait on (it is not closed on drop: its owner closes it).
#[derive(Debug)]
pub struct Readable(FileDescriptor);

impl Readable {
    /// Wraps `fd`, which must stay open while this value lives (its owner outlives the loop).
    pub fn new(fd: RawFd) -> Option<Self> {
        FileDescriptor::non_owning_new(fd).map(Self)
    }
}

impl FileDescriptorBased for Readable {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.0
    }
}

impl SynchronousMultiplexing for Readable {}
