//! The runs `chrono experiment` has running, as child processes, and how a stop reaches them.
//!
//! Each run is started in a process group of its own, so a Ctrl-C at the terminal reaches the
//! experiment only, which forwards it once to every running child ([`Children::stop_all`]):
//! each saves its state and exits 130/143, the experiment waits for all of them and exits with
//! the same code, and a re-run resumes every stopped run. A run also gets SIGTERM from the
//! kernel if the experiment dies first (`PR_SET_PDEATHSIG`, Linux), so none is left running
//! beside a re-run (which its run lock would refuse anyway).

use std::collections::BTreeSet;
use std::process::{Child, Command};
use std::sync::Mutex;

use crate::signals;

/// Running children and the signal that stops them.
#[derive(Default)]
pub struct Children {
    inner: Mutex<Inner>,
}

#[derive(Default)]
struct Inner {
    pids: BTreeSet<u32>,
    /// The signal forwarded to every child (0: none yet).
    stop: i32,
}

#[cfg(target_os = "linux")]
mod sys {
    use std::os::raw::{c_int, c_ulong};
    /// `PR_SET_PDEATHSIG` (linux/prctl.h).
    pub const PR_SET_PDEATHSIG: c_int = 1;
    extern "C" {
        pub fn prctl(option: c_int, arg2: c_ulong, ...) -> c_int;
    }
}

impl Children {
    /// Prepare `cmd` as a run of the experiment (see the module docs).
    pub fn configure(cmd: &mut Command) {
        cmd.env(signals::UNDER_EXPERIMENT, "1");
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
            #[cfg(target_os = "linux")]
            // SAFETY: prctl is async-signal-safe and touches no memory of the parent. The
            // death signal is tied to the spawning thread, which waits for this child.
            unsafe {
                cmd.pre_exec(|| {
                    sys::prctl(sys::PR_SET_PDEATHSIG, signals::SIGTERM as std::os::raw::c_ulong);
                    Ok(())
                });
            }
        }
    }

    /// Start `cmd` and record it; a child started after a stop was sent gets the stop at once.
    pub fn spawn(&self, cmd: &mut Command) -> std::io::Result<Child> {
        let mut g = self.inner.lock().expect("children");
        let child = cmd.spawn()?;
        if g.stop != 0 {
            signals::send(child.id(), g.stop);
        }
        g.pids.insert(child.id());
        Ok(child)
    }

    /// `pid` has been waited for.
    pub fn ended(&self, pid: u32) {
        self.inner.lock().expect("children").pids.remove(&pid);
    }

    /// Forward `sig` to every running child, once; later children get it as they start.
    pub fn stop_all(&self, sig: i32) {
        let mut g = self.inner.lock().expect("children");
        if g.stop == 0 {
            g.stop = sig;
            for &pid in &g.pids {
                signals::send(pid, sig);
            }
        }
    }

    /// The signal sent to stop the children, if any.
    pub fn stopping(&self) -> Option<i32> {
        match self.inner.lock().expect("children").stop {
            0 => None,
            s => Some(s),
        }
    }
}
