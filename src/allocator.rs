//! The service's allocator: jemalloc with options that keep freed pages for the next large
//! request, and the two operations the memory budget needs from it: the resident size of the
//! process, and returning the pages it keeps to the kernel.
//!
//! The library does not install an allocator (the tests run on the system one); the binary and
//! the parse-floor benchmark do, with [`use_service_allocator!`]. [`release_free_pages`] talks to
//! the jemalloc linked into the process, which with any other global allocator holds nothing to
//! release.

/// jemalloc's options for the service binary, installed by [`use_service_allocator!`] (the
/// `_RJEM_MALLOC_CONF` environment variable adds to them at run time): freed pages are kept for
/// reuse (`dirty_decay_ms:-1`; the binary returns them to the kernel once the server is idle),
/// also for blocks of 8 MiB and more (`oversize_threshold:0`: by default they get an arena that
/// unmaps them on `free`), in one arena, so that a request on any worker thread reuses what the
/// previous one freed (small blocks still come from per-thread caches). Without this a
/// million-pair request faults in its ~400 MiB of buffers afresh every time.
pub const JEMALLOC_CONF: &std::ffi::CStr =
    c"dirty_decay_ms:-1,muzzy_decay_ms:-1,oversize_threshold:0,narenas:1";

#[doc(hidden)]
pub use tikv_jemallocator as __jemallocator;

/// Makes jemalloc with [`JEMALLOC_CONF`] the global allocator of the binary that invokes it (the
/// service, and the parse-floor benchmark that must allocate as the service does).
#[macro_export]
macro_rules! use_service_allocator {
    () => {
        #[global_allocator]
        static ALLOCATOR: $crate::allocator::__jemallocator::Jemalloc =
            $crate::allocator::__jemallocator::Jemalloc;

        /// jemalloc reads its options from this symbol (`const char *malloc_conf`).
        #[unsafe(export_name = "_rjem_malloc_conf")]
        pub static MALLOC_CONF: Option<&'static std::ffi::c_char> = Some(
            // SAFETY: a pointer to the first byte of a NUL-terminated static string, which is
            // what jemalloc reads this symbol as.
            unsafe { &*$crate::allocator::JEMALLOC_CONF.as_ptr() },
        );
    };
}

/// Returns the pages jemalloc keeps for reuse to the kernel (`arena.<all>.purge`): the resident
/// size drops to what live allocations use. Called when the server is idle, and by the memory
/// budget when the pages kept would push the process past its budget.
pub fn release_free_pages() {
    // SAFETY: `arena.4096.purge` (4096 = MALLCTL_ARENAS_ALL) takes no input and gives no
    // output, so every pointer is null and the length 0, as mallctl(3) requires.
    let rc = unsafe {
        tikv_jemalloc_sys::mallctl(
            c"arena.4096.purge".as_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            0,
        )
    };
    if rc != 0 {
        tracing::warn!(rc, "jemalloc purge failed");
    }
}

/// The process's resident set in bytes (`/proc/self/statm`), where the system tells.
pub fn resident_bytes() -> Option<usize> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: usize = statm.split_whitespace().nth(1)?.parse().ok()?;
    // The page size of every Linux target this service is built for; statm counts in pages.
    const PAGE: usize = 4096;
    pages.checked_mul(PAGE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_resident_size_is_read_and_grows_with_touched_memory() {
        let before = resident_bytes().expect("Linux /proc");
        let mut block = vec![1u8; 64 << 20];
        block[12345] = 2;
        let after = resident_bytes().unwrap();
        assert!(after >= before + (48 << 20), "{before} → {after}");
        assert_eq!(std::hint::black_box(&block)[12345], 2);
        release_free_pages(); // harmless with the system allocator
    }
}
