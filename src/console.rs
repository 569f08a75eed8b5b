//! The process's standard streams, made safe to lose: logs that are only for a reader
//! ([`Lenient`]) never fail a run when stderr is closed, a broken pipe or a full disk,
//! and [`guard_standard_fds`] keeps a closed descriptor 0, 1 or 2 from being reused by
//! the first file the process opens (a run's file would then receive its log).

use std::io::{self, Write};

/// A writer whose errors are dropped: for logs, where a reader that went away is no
/// reason to stop the work.
#[derive(Debug)]
pub struct Lenient<W: Write>(pub W);

impl<W: Write> Write for Lenient<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let _ = self.0.write_all(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        let _ = self.0.flush();
        Ok(())
    }
}

/// Opens `/dev/null` on each of the descriptors 0, 1 and 2 that is closed (Unix; a
/// no-op elsewhere).
pub fn guard_standard_fds() {
    #[cfg(unix)]
    for fd in 0..=2 {
        // SAFETY: fcntl(F_GETFD) only queries a descriptor number.
        let closed = unsafe { libc::fcntl(fd, libc::F_GETFD) } == -1
            && io::Error::last_os_error().raw_os_error() == Some(libc::EBADF);
        if closed {
            // SAFETY: open(2) of a constant NUL-terminated path; the lowest free
            // descriptor, `fd`, is the one it returns (the lower ones are open).
            unsafe { libc::open(c"/dev/null".as_ptr(), libc::O_RDWR) };
        }
    }
}

/// Whether `e` is a write to a reader that went away (a closed pipe, `doie ... | head`).
pub fn is_broken_pipe(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur = Some(e);
    while let Some(err) = cur {
        if let Some(io) = err.downcast_ref::<io::Error>() {
            if io.kind() == io::ErrorKind::BrokenPipe {
                return true;
            }
        }
        cur = err.source();
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Broken;
    impl Write for Broken {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::Error::from(io::ErrorKind::BrokenPipe))
        }
        fn flush(&mut self) -> io::Result<()> {
            Err(io::Error::from(io::ErrorKind::BrokenPipe))
        }
    }

    #[test]
    fn a_lenient_log_swallows_its_writers_errors() {
        let mut log = Lenient(Broken);
        assert!(writeln!(log, "hello").is_ok() && log.flush().is_ok());
        let e = io::Error::from(io::ErrorKind::BrokenPipe);
        assert!(is_broken_pipe(&e));
        assert!(!is_broken_pipe(&io::Error::other("x")));
    }
}
