//! Network writes without SIGPIPE. The binary restores SIGPIPE's default action (so that
//! `axlediag … | head` ends quietly), and a write to a socket whose peer has gone — a
//! restarted PostgreSQL server, a broker that went away — would then end the whole monitor.
//! While a [`NoSigpipe`] lives, the current thread has SIGPIPE blocked: such a write fails
//! with an error the client handles (reconnect, retry) and the signal it raised is discarded.

/// SIGPIPE blocked on this thread until dropped (then discarded if raised, and the thread's
/// mask restored).
pub(crate) struct NoSigpipe {
    #[cfg(unix)]
    old: libc::sigset_t,
}

#[cfg(unix)]
fn sigpipe_set() -> libc::sigset_t {
    // SAFETY: sigemptyset/sigaddset initialise the set they are given.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGPIPE);
        set
    }
}

impl NoSigpipe {
    /// Blocks SIGPIPE on the current thread.
    pub(crate) fn new() -> NoSigpipe {
        #[cfg(unix)]
        {
            let set = sigpipe_set();
            // SAFETY: pthread_sigmask with valid sets changes only this thread's mask.
            unsafe {
                let mut old: libc::sigset_t = std::mem::zeroed();
                libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old);
                NoSigpipe { old }
            }
        }
        #[cfg(not(unix))]
        NoSigpipe {}
    }
}

impl Drop for NoSigpipe {
    fn drop(&mut self) {
        #[cfg(unix)]
        {
            let set = sigpipe_set();
            let now = libc::timespec {
                tv_sec: 0,
                tv_nsec: 0,
            };
            // SAFETY: sigtimedwait takes a pending SIGPIPE (blocked here) without waiting;
            // pthread_sigmask restores the mask saved in `new`.
            unsafe {
                while libc::sigtimedwait(&set, std::ptr::null_mut(), &now) == libc::SIGPIPE {}
                libc::pthread_sigmask(libc::SIG_SETMASK, &self.old, std::ptr::null_mut());
            }
        }
    }
}
