//! `fsync` off the recording loop: a flush hands the file to the page cache at once and asks
//! this thread to make it durable, so a slow disk (an SD card) never stalls the WaitSet loop.
//!
//! A request while a sync is still running is merged into it; the loss on a power cut is
//! therefore bounded by about two flush intervals plus one sync, not by the loop's patience.
//! A failed sync is reported at the next flush.

use std::fs::File;
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The background syncer of one open file.
#[derive(Debug)]
pub(crate) struct Syncer {
    tx: Option<SyncSender<()>>,
    handle: Option<JoinHandle<()>>,
    error: Arc<Mutex<Option<String>>>,
}

impl Syncer {
    /// Starts the thread that syncs `file` (a handle on the recording) on request.
    pub(crate) fn spawn(file: File) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel::<()>(1);
        let error = Arc::new(Mutex::new(None));
        let slot = Arc::clone(&error);
        let handle = std::thread::Builder::new()
            .name("mcap-fsync".into())
            .spawn(move || {
                while rx.recv().is_ok() {
                    if let Err(e) = file.sync_data() {
                        let mut s = slot
                            .lock()
                            .unwrap_or_else(std::sync::PoisonError::into_inner);
                        s.get_or_insert_with(|| format!("fsync failed: {e}"));
                    }
                }
            })?;
        Ok(Self {
            tx: Some(tx),
            handle: Some(handle),
            error,
        })
    }

    /// Asks for a sync; merged with one already pending.
    pub(crate) fn request(&self) {
        if let Some(tx) = &self.tx {
            match tx.try_send(()) {
                Ok(()) | Err(TrySendError::Full(())) => {}
                Err(TrySendError::Disconnected(())) => {
                    let mut s = self
                        .error
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner);
                    s.get_or_insert_with(|| "the fsync thread stopped".to_string());
                }
            }
        }
    }

    /// The first sync error since the last call, if any.
    pub(crate) fn take_error(&self) -> Option<String> {
        self.error
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take()
    }

    /// Waits for a pending sync and stops the thread.
    pub(crate) fn stop(mut self) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Syncer {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
