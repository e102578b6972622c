//! mimalloc's purging turned off for a process that runs the engine.
//!
//! Each candle op allocates its output, and in the vision tower and the prefill those are
//! tens to hundreds of megabytes, allocated and freed hundreds of times per step. With
//! mimalloc's default purging, freed memory goes back to the kernel and the next tensor
//! faults it in again, zeroed page by page: issue 22's profile had `clear_page_erms`, the
//! kernel zeroing those pages, at 18 % of a step's CPU time, 11–15 % of the CPUs in
//! system time during the vision tower and the prefill, and a model load that took 3 to
//! 11 s from one run to the next. Without purging the memory stays mapped and is reused
//! (same machine, same binary: system time 15 s → 3.6 s per benchmark run, load
//! 11.2 s → 3.3 s, vision 10.0 s → 7.8 s). The price is that the process keeps its
//! high-water mark of memory, as a model server does anyway.
//!
//! mimalloc must see the setting when the process starts: its first arenas are reserved
//! before `main`, and `mi_option_set` from `main` left them purging (measured). So the
//! setting is an environment variable, and the process re-executes itself once to have it.

use std::os::unix::process::CommandExt;

/// The variable mimalloc reads at start-up.
const PURGE_DELAY: &str = "MIMALLOC_PURGE_DELAY";

/// Unless `MIMALLOC_PURGE_DELAY` is already set (by the user, or by this function before),
/// re-executes the running binary with the same arguments and `MIMALLOC_PURGE_DELAY=-1`;
/// returns only when the variable is set or the re-execution failed (then the process
/// goes on with mimalloc's defaults, after saying so on stderr). Call it first thing in
/// `main` of a binary whose global allocator is `mimalloc::MiMalloc`.
pub fn tune_mimalloc() {
    if std::env::var_os(PURGE_DELAY).is_some() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let err = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env(PURGE_DELAY, "-1")
        .exec();
    eprintln!("note: could not re-execute with {PURGE_DELAY}=-1 ({err}); mimalloc keeps purging");
}
