//! The system's allocator, which says what an allocation that fails means for a run, in place of
//! the bare "memory allocation of N bytes failed": the memory check before a run
//! (`run::check_fits`) counts the particles, the lists, the outputs and the threads' address
//! space, and a limit it cannot see (another process taking the memory, an overcommitted host)
//! may still end a run here. The command line installs it (`#[global_allocator]` in main.rs).

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;

/// [`System`], with [`out_of_memory`] when an allocation fails.
pub struct Allocator;

/// `n` in decimal digits, without allocating.
fn digits(mut n: usize, buf: &mut [u8; 20]) -> &[u8] {
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            return &buf[i..];
        }
    }
}

/// The message of an allocation of `size` bytes that failed, written to `w` without allocating.
fn write_message(size: usize, w: &mut impl Write) -> std::io::Result<()> {
    let mut buf = [0u8; 20];
    w.write_all(b"error: out of memory: an allocation of ")?;
    w.write_all(digits(size, &mut buf))?;
    w.write_all(
        b" bytes failed, beyond what this machine or its limits (ulimit -v, the cgroup) give. \
          A run keeps its last checkpoint: `deltasph resume DIR` continues it where there is \
          more memory; or lower the resolution (raise `dx` for a tank).\n",
    )
}

/// Say that an allocation of `size` bytes failed, on standard error, and abort.
#[cold]
fn out_of_memory(size: usize) -> ! {
    use std::os::fd::FromRawFd;
    // (straight to file descriptor 2: std's stderr handle may allocate on first use)
    // SAFETY: descriptor 2 is the process's standard error; ManuallyDrop never closes it
    let mut e = std::mem::ManuallyDrop::new(unsafe { std::fs::File::from_raw_fd(2) });
    let _ = write_message(size, &mut *e);
    std::process::abort()
}

// SAFETY: every call goes to the system allocator with the caller's arguments unchanged.
unsafe impl GlobalAlloc for Allocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if p.is_null() {
            out_of_memory(new_size);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_size_and_what_to_do() {
        let mut buf = [0u8; 20];
        for n in [0usize, 7, 10, 1234567890, usize::MAX] {
            assert_eq!(digits(n, &mut buf), n.to_string().as_bytes());
        }
        let mut out = Vec::new();
        write_message(134217728, &mut out).unwrap();
        let m = String::from_utf8(out).unwrap();
        assert!(
            m.starts_with("error: out of memory: an allocation of 134217728 bytes failed")
                && m.contains("deltasph resume DIR")
                && m.ends_with(".\n"),
            "{m}"
        );
    }
}
