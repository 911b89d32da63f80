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

    /// Connects SIGINT and SIGTERM to this flag. Returns an error if the handlers cannot
    /// be installed.
    pub fn install_signal_handlers(&self) -> std::io::Result<()> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
        let me = self.clone();
        std::thread::Builder::new()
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
        Ok(())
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
