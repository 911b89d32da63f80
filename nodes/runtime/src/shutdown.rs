//! SIGINT/SIGTERM handling: the first signal asks the node to stop cleanly (leave the DDS
//! graph, close files); a second one exits at once, as rclcpp does.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use event_listener::{Event, Listener};

#[derive(Debug, Default)]
struct Inner {
    requested: AtomicBool,
    event: Event,
}

/// A cloneable stop flag, set by a signal or by [`Shutdown::request`].
#[derive(Clone, Debug, Default)]
pub struct Shutdown {
    inner: Arc<Inner>,
}

impl Shutdown {
    /// A flag not yet connected to signals.
    pub fn new() -> Shutdown {
        Shutdown::default()
    }

    /// Connects SIGINT and SIGTERM to this flag, for as long as the returned hooks live
    /// (a node holds them for its lifetime: dropped, they unhook and their thread ends, so
    /// a later signal in a process that runs several nodes reaches only the live ones).
    /// Returns an error if the handlers cannot be installed.
    pub fn install_signal_handlers(&self) -> std::io::Result<SignalHooks> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
        let handle = signals.handle();
        let me = self.clone();
        let thread = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                for _ in signals.forever() {
                    if me.is_requested() {
                        // A second signal: the user means it.
                        std::process::exit(130);
                    }
                    me.request();
                }
            })?;
        Ok(SignalHooks {
            handle,
            thread: Some(thread),
        })
    }

    /// Asks the node to stop.
    pub fn request(&self) {
        self.inner.requested.store(true, Ordering::SeqCst);
        self.inner.event.notify(usize::MAX);
    }

    /// Whether a stop was asked for.
    pub fn is_requested(&self) -> bool {
        self.inner.requested.load(Ordering::SeqCst)
    }

    /// Resolves once a stop is asked for.
    pub async fn wait(&self) {
        loop {
            let l = self.inner.event.listen();
            if self.is_requested() {
                return;
            }
            l.await;
        }
    }

    /// Blocks up to `timeout`; returns whether a stop was asked for.
    pub fn wait_timeout(&self, timeout: std::time::Duration) -> bool {
        let l = self.inner.event.listen();
        if self.is_requested() {
            return true;
        }
        l.wait_timeout(timeout);
        self.is_requested()
    }
}

/// SIGINT/SIGTERM connected to a [`Shutdown`] ([`Shutdown::install_signal_handlers`]):
/// dropped, the handlers are unhooked and their thread is joined.
#[must_use = "dropping the hooks unhooks the signal handlers at once"]
pub struct SignalHooks {
    handle: signal_hook::iterator::Handle,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for SignalHooks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SignalHooks")
    }
}

impl Drop for SignalHooks {
    fn drop(&mut self) {
        self.handle.close();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_wakes_waiters() {
        let s = Shutdown::new();
        let s2 = s.clone();
        let t = std::thread::spawn(move || smol::block_on(s2.wait()));
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert!(!s.is_requested());
        s.request();
        t.join().unwrap();
        assert!(s.wait_timeout(std::time::Duration::from_millis(1)));
    }
}
