//! The process launcher: each [`NodeRun`] its own process (its binary named as the node),
//! stdout and stderr to a log file, stopped with SIGINT (then SIGKILL) when dropped.

use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::nav::NodeRun;

/// A started node process.
pub struct Process {
    child: Child,
}

impl Process {
    /// Starts `run` from `bin_dir` on `ROS_DOMAIN_ID` `domain`, logging to `log`.
    pub fn spawn(bin_dir: &Path, run: &NodeRun, log: &Path, domain: &str) -> Result<Process> {
        let bin = bin_dir.join(run.node);
        let file = std::fs::File::create(log).with_context(|| format!("{}", log.display()))?;
        let child = Command::new(&bin)
            .args(&run.argv)
            .env("ROS_DOMAIN_ID", domain)
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            .spawn()
            .with_context(|| format!("spawn {}", bin.display()))?;
        Ok(Process { child })
    }

    /// Asks it to stop (SIGINT); `Drop` then waits for it.
    pub fn interrupt(&self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .stderr(Stdio::null())
            .status();
    }

    /// Its exit status, if it has ended.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>> {
        Ok(self.child.try_wait()?)
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.interrupt();
        let end = Instant::now() + Duration::from_secs(5);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
