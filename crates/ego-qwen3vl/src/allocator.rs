//! mimalloc settings for a process that runs the engine (feature `mimalloc`).
//!
//! Each candle op allocates its output, and in the vision tower and the prefill those are
//! tens to hundreds of megabytes, allocated and freed hundreds of times per step. With
//! mimalloc's default purging, freed memory goes back to the kernel and the next tensor
//! faults it in again, zeroed page by page: issue 22's profile had `clear_page_erms`, the
//! kernel zeroing those pages, at 18 % of a step's CPU time and a tenth to a fifth of the
//! CPUs in system time during the vision tower and the prefill, and a model load took
//! 3 to 11 s from one run to the next. Never purging keeps that memory mapped and reused:
//! system time fell from 10–18 s to 5–6 s per benchmark run on the development machine.
//! The price is that the process keeps its high-water mark of memory, as a model server
//! does anyway.

/// `mi_option_purge_delay` in `mimalloc.h` (v2 and v3; the bindings lack the constant).
const PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Turns off mimalloc's purging of freed memory for this process (see the module doc),
/// unless `MIMALLOC_PURGE_DELAY` is set, which then decides. Call it first thing in
/// `main` of a binary whose global allocator is `mimalloc::MiMalloc`.
pub fn tune_mimalloc() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        // SAFETY: mi_option_set only stores an option's value; it takes no pointers and
        // may be called at any time from any thread.
        #[allow(unsafe_code)]
        unsafe {
            libmimalloc_sys::mi_option_set(PURGE_DELAY, -1);
        }
    }
}
